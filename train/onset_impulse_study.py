"""What the open-loop sensor check compares inside the settling windows: the largest sample of
|F_gz| (until 0.2.6) against the largest z impulse a gripper passes in one window (0.2.7,
`validate._largest_window_impulse`). The numbers behind docs/DECISIONS.md, "The gripper's
onset is compared as an impulse".

For each of `validate.SENSOR_GAITS` and each of MuJoCo's numerics below, both models run the
open-loop wave for 10 s, and the study prints MuJoCo's value over the reference's for both
statistics, and the reference's own values. The settling windows are the check's own (each
model's touch-downs and grip onsets, `validate.SENSOR_SETTLE_STEPS`). Then each model's F_gz,
step by step, around the reference's largest sample on Table 1's lag-0.5 wave and MuJoCo's
on condition A's lag-1.0 wave.

    python train/onset_impulse_study.py
"""

from __future__ import annotations

import numpy as np

from sensecpg_mj import validate, waves
from sensecpg_mj.engine import Engine
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.task import task_spec

NUMERICS = {
    "defaults (0.2.7)": None,
    "1 ms": {"timestep": 0.001},
    "0.2.6 (MODEL_0_2_5)": validate.MODEL_0_2_5,
    "3-D grip spring": {"grip_constraint": "connect"},
    "hold fights the contact": {"hold_clearance": None},
}
"""MuJoCo's numerics compared; the last is the negative control."""


def _records(task: str, lag: float, sim):
    spec = task_spec(task, time_limit=10.0, sim=sim)
    phases = waves.travelling_wave(spec.config.body, lag=lag)
    mj = Engine(spec, 1, threads=1).run(np.zeros(spec.action_size), phases=phases, record=True).record
    ref = PointMassModel(spec.config, 1).run(np.zeros(spec.action_size), spec.n_control_steps, phases=phases)
    settling = np.zeros(spec.n_control_steps + 1, dtype=bool)
    for rec in (mj, ref):
        for key in ("touching", "gripping"):
            settling |= validate._settling(rec[key][:, 0], validate.SENSOR_SETTLE_STEPS)
    gz = validate._sensor_groups(spec.sensor_names)["F_gz"]
    return spec, mj["mechanosensors"][:, 0][:, gz], ref["mechanosensors"][:, 0][:, gz], settling


def main() -> int:
    print(f"{'numerics':<24} {'wave':<20} {'peak mj/ref':>11} {'impulse mj/ref':>14}  ref peak (N)  ref impulse (N s)")
    for label, sim in NUMERICS.items():
        for task, lag in validate.SENSOR_GAITS:
            spec, a, b, settling = _records(task, lag, sim)
            dt = spec.config.sim.control_dt
            peak = (np.abs(a[settling]).max(), np.abs(b[settling]).max())
            imp = (
                validate._largest_window_impulse(a, settling, dt),
                validate._largest_window_impulse(b, settling, dt),
            )
            print(
                f"{label:<24} {task + ' lag ' + str(lag):<20} {peak[0] / peak[1]:>11.3f} {imp[0] / imp[1]:>14.3f}"
                f"  {peak[1]:>12.3f}  {imp[1]:>17.4f}",
                flush=True,
            )
    for task, lag, whose in (("crawl", 0.5, "reference"), ("condition_a", 1.0, "mujoco")):
        spec, a, b, settling = _records(task, lag, None)
        largest = b if whose == "reference" else a
        k = int(np.argmax(np.where(settling, np.abs(largest).max(axis=1), 0.0)))
        window = np.arange(max(k - 1, 0), min(k + 5, len(b)))
        print(f"\n{task} lag {lag} at the defaults, around the {whose}'s largest sample: F_gz (N) of segments 1-5")
        for step in window:
            print(
                f"  step {step:4d}  mujoco {np.round(a[step], 2).tolist()}  reference {np.round(b[step], 2).tolist()}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
