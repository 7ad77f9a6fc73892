"""The closed-loop gate's ground row under changed numerics: the committed ground controller
(results-v0.2/ground/seed0) from 8 of the gate's starts, 20 s, in MuJoCo under each variant
of its numerics and in the reference under each of its own. Printed per variant: the mean
displacement and its range over the starts, the highest any segment's centre rose, and each
segment's grip duty. The numbers behind the open item of docs/DECISIONS.md, "The paper's
lever arm": the reference's row stays put; MuJoCo's rears up under most changes.

MuJoCo runs 0.2.5's numerics (`validate.MODEL_0_2_5`: the hinges' lever, the contact's
friction, 1 ms) wherever a row does not set its own, so that the committed output stays
what this prints.

    python train/ground_row_study.py
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sensecpg_mj import validate
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import Engine
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
from sensecpg_mj.training.run import RunFolder

RUN = "results-v0.2/ground/seed0"
STARTS = 8
FINE = {"timestep": 0.00025, "contact_timeconst": 0.002, "hold_timeconst": 0.002}
"""A quarter of the timestep with the contact's and the hold's time constants kept at the
default's 2 ms (by default both are two timesteps, so a smaller step also stiffens them)."""
MUJOCO = (
    {},
    {"ts_lever": "paper"},
    {"timestep": 0.0005},
    {"timestep": 0.00025},
    {"ts_lever": "paper", "timestep": 0.00025},
    {"hold_timeconst": 0.01},
    FINE,
    {**FINE, "ts_lever": "paper"},
)
REFERENCE = ({}, {"lever": "link"}, {"dt_sub": 6.25e-5}, {"integrator": "implicit"})


def _row(name: str, rec, returns) -> None:
    high = rec["positions"][..., 1].max()
    duty = np.array2string(rec["gripping"].mean(axis=(0, 1)), precision=2)
    spread = f"({returns.min():+.2f} to {returns.max():+.2f})"
    print(f"{name:<46} {returns.mean():+.3f} m {spread}, top {high:.3f} m, duty {duty}")


def main() -> int:
    run = RunFolder(RUN)
    config = run.read_config()
    theta = final_mu(run)[0]
    base = validate.today_numerics(evaluation_spec(config, validate.CLOSED_LOOP_SECONDS))
    base = dataclasses.replace(base, config=base.config.with_overrides(sim=validate.MODEL_0_2_5))
    phases = validate._starts(base, STARTS)

    def policy(spec):
        return make_controller(config["controller"], spec).policy(np.repeat(theta[None], STARTS, axis=0))

    for sim in MUJOCO:
        spec = dataclasses.replace(base, config=base.config.with_overrides(sim=sim)) if sim else base
        r = Engine(spec, STARTS, threads=1).run(policy(spec), record=True, phases=phases)
        _row(f"MuJoCo {sim or 'as the gate runs it'}", r.record, r.returns)
    for kw in REFERENCE:
        eng = PointMassEngine(base, STARTS, integrator="verlet")
        if kw:  # the NumPy definition, with one of its options
            eng.model = PointMassModel(base.config, STARTS, hamper_sensor=base.hamper_sensor, **kw)
        r = eng.run(policy(base), record=True, phases=phases)
        _row(f"reference {kw or 'as the gate runs it'}", r.record, r.returns)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
