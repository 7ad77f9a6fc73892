"""Why a gait that grazes the substrate parts the two models: a trained controller's grip
duties (each segment's fraction of the time gripping) over the closed-loop gate's 20 s and
eight starts (`STARTS`, the gate's number when this study was made),

* in the point-mass model, when a segment may start a grip within a band above the
  substrate (0 is the paper's z <= r_seg; a probe of this study, not a model option), and
* in MuJoCo, with contacts of decreasing time constant (5 ms was the soft bodies' before
  0.2.3; two timesteps is the stiffest a timestep integrates), so that the step and the
  contact are told apart.

Both with the landing rule of 0.2.3 (a segment is on the substrate once its contact has
begun). A controller whose segments come down within a fraction of a millimetre of the
substrate grips or not on that fraction: the reference's band and MuJoCo's contact
penetration on landing (about v tc / 2) decide it.

MuJoCo runs 0.2.5's numerics (`validate.MODEL_0_2_5`: the hinges' lever, the contact's
friction, 1 ms) wherever a row does not set its own, so that the committed output stays
what this prints.

    python train/graze_study.py results-v0.2/crawl-local/seed0
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj import validate
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import Engine
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
from sensecpg_mj.training.run import RunFolder

BANDS = (0.0, 2e-4, 6e-4, 1e-3)
"""m: the reference's grip-start bands."""
CONTACTS = (
    (0.002, 0.005),
    (0.002, 0.004),
    (0.001, 0.005),
    (0.001, 0.002),
    (0.0005, 0.001),
    (0.00025, 0.0005),
)
"""(timestep, contact time constant), s: the soft bodies' of before 0.2.3, the stiffest
contact at its step, its contact at today's step, and contacts of two timesteps."""


class _BandedReference(PointMassModel):
    """The point-mass model in which a segment within `band` above the substrate may start a
    grip (its forces are the model's own)."""

    band = 0.0

    def _set_targets_and_grips(self) -> None:
        def near(x, z):
            if not self.contact:
                return np.zeros(x.shape, dtype=bool)
            return z <= self._floor(x) + self.band

        self._on_substrate = near
        try:
            super()._set_targets_and_grips()
        finally:
            del self._on_substrate


STARTS = 8
"""The starts of the study (docs/measurements/graze_study.txt); the gate now takes more."""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run")
    args = p.parse_args(argv)
    starts = STARTS
    run = RunFolder(args.run)
    config = run.read_config()
    theta = final_mu(run)[0]
    spec = validate.today_numerics(evaluation_spec(config, validate.CLOSED_LOOP_SECONDS))
    spec = dataclasses.replace(spec, config=spec.config.with_overrides(sim=validate.MODEL_0_2_5))
    phases = validate._starts(spec, starts)
    np.set_printoptions(precision=3, suppress=True)

    def policy():
        return make_controller(config["controller"], spec).policy(np.repeat(theta[None], starts, axis=0))

    print(f"{args.run}: grip duty per segment, {validate.CLOSED_LOOP_SECONDS:g} s, {starts} starts")
    for band in BANDS:
        model = _BandedReference(spec.config, starts, hamper_sensor=spec.hamper_sensor)
        model.band = band
        pol = policy()
        rec = model.run(
            lambda obs, pol=pol: pol(cpg_lib.Observation(**obs, copies=np.arange(starts))),
            spec.n_control_steps,
            phases=phases,
        )
        dx = rec["middle_x"][-1] - rec["middle_x"][0]
        duty = rec["gripping"].mean(axis=(0, 1))
        print(f"reference, grips start within {band * 1e3:.1f} mm:   {duty}  {dx.mean():+.3f} m")
    for timestep, tc in CONTACTS:
        sim = {"timestep": timestep, "contact_timeconst": tc}
        mj_spec = dataclasses.replace(spec, config=spec.config.with_overrides(sim=sim))
        rec = Engine(mj_spec, starts, threads=1).run(policy(), record=True, phases=phases).record
        dx = rec["middle_x"][-1] - rec["middle_x"][0]
        duty = rec["gripping"].mean(axis=(0, 1))
        print(f"MuJoCo, {timestep * 1e3:g} ms step, {tc * 1e3:g} ms contacts: {duty}  {dx.mean():+.3f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
