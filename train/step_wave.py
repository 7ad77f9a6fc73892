"""The open-loop travelling wave on the step in both models: the middle segment's
displacement, the head's farthest x and highest z, and how far apart the bodies are over the
control steps (median, 95th percentile, largest). The numbers behind CHANGELOG 0.2.1 and
`tests/test_validation.py::test_the_open_loop_wave_meets_the_step_alike_in_both_models`.

    python train/step_wave.py
"""

from __future__ import annotations

import numpy as np

from sensecpg_mj import waves
from sensecpg_mj.engine import Engine
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.task import task_spec


def main() -> int:
    spec = task_spec("climb_step", time_limit=10.0)
    phases = waves.travelling_wave(spec.config.body)
    zero = np.zeros(spec.action_size)
    mj = Engine(spec, 1, 1).run(zero, phases=phases, record=True)
    ref = PointMassModel(spec.config, 1).run(zero, spec.n_control_steps, phases=phases)
    a, b = mj.record["positions"][:, 0], ref["positions"][:, 0]
    for name, pos, dx in (
        ("mujoco", a, float(mj.returns[0])),
        ("reference", b, float(ref["middle_x"][-1, 0] - ref["middle_x"][0, 0])),
    ):
        head = f"head at most x {pos[:, -1, 0].max():.4f} m, z {pos[:, -1, 1].max():.4f} m"
        print(f"{name:<10} middle {dx:+.4f} m in 10 s; {head}")
    apart = np.abs(a - b).max(axis=(1, 2))
    mm = [np.median(apart) * 1e3, np.percentile(apart, 95) * 1e3, apart.max() * 1e3]
    print("apart: median {:.2f} mm, p95 {:.2f} mm, max {:.2f} mm".format(*mm))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
