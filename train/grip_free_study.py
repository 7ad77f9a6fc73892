"""The open-loop waves with the grippers off (`validate.GAITS_NO_GRIP`), from 16 starts: the
RTTS phases of the travelling wave shifted together by 2 pi k / 16, the grippers open. The
validation's check runs one start; over 16 the two models' mean displacements, their ratio,
the standard error of the start-by-start difference, and the range of the start-by-start
ratios, at two timesteps and under each lever arm (`SimOptions.ts_lever`). The numbers behind
the open item of docs/DECISIONS.md, "The closed-loop gate".

    python train/grip_free_study.py
"""

from __future__ import annotations

import numpy as np

from sensecpg_mj import validate, waves
from sensecpg_mj.engine import Engine
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.task import task_spec

STARTS = 16


def main() -> int:
    head = f"{'task, lag':<12} {'timestep':>8} {'lever':<6} {'mujoco':>8} {'reference':>9} {'ratio':>6} {'se':>7}"
    print(head + "  per start")
    for task, lag in validate.GAITS_NO_GRIP:
        for timestep in (0.001, 0.0005):
            for lever in ("link", "paper"):
                sim = {"timestep": timestep, "ts_lever": lever}
                spec = task_spec(task, time_limit=10.0, body=validate.NO_GRIP, sim=sim)
                n_rtts = spec.config.body.n_rtts
                phases = np.repeat(waves.travelling_wave(spec.config.body, lag)[None], STARTS, axis=0)
                phases[:, :n_rtts] += np.linspace(0.0, 2 * np.pi, STARTS, endpoint=False)[:, None]
                zero = np.zeros(spec.action_size)
                mj = Engine(spec, STARTS, 1).run(zero, phases=phases).returns
                ref = PointMassEngine(spec, STARTS, integrator="verlet").run(zero, phases=phases).returns
                se = (mj - ref).std(ddof=1) / np.sqrt(STARTS)
                ratios = mj / ref
                print(
                    f"{task + ', ' + str(lag):<12} {timestep:>8} {lever:<6} {mj.mean():+8.4f} {ref.mean():+9.4f} "
                    f"{mj.mean() / ref.mean():6.3f} {se:7.4f}  {ratios.min():.2f} to {ratios.max():.2f}"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
