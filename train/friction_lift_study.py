"""Why the closed-loop gate's ground row parts under the paper's lever: MuJoCo's contact
friction lifts a fast-sliding, pressed segment off the substrate. The numbers behind
docs/DECISIONS.md, "The paper's lever arm".

1. The committed ground controller (results-v0.2/ground/seed0) from the gate's own start,
   under the paper's lever: the tail's height, its contact's normal force and its x damper
   at every MuJoCo substep of the control steps 86 to 89, in which its gripper lets go of it
   while the arched body pulls it forward and down; with the contact's
   Coulomb friction as the model has it, and with the contact frictionless.
2. The same stretch in the reference: how many of its sub-steps the tail is on the
   substrate (z <= r_seg, the paper's rule), and how many of them the substrate pushes.
3. The ground row from 8 of the gate's starts, 20 s, under each lever: the mean
   displacement and its range, the highest any segment's centre rose, and the grip duties,
   in MuJoCo and the reference as they are, with Coulomb friction (eta_dynamic and
   eta_static) off in MuJoCo only, off in both, and in MuJoCo on the dry-friction tendon
   of SimOptions.coulomb "tendon" (the contact frictionless).
4. The same row under the paper's lever with other MuJoCo numerics, the contact's friction
   on: a smaller hold clearance, an overdamped contact, another impratio, a wider touch band.

MuJoCo's contact is the convex, soft model, in which a sliding contact may push its bodies
apart along the normal while it slides (MuJoCo's documentation, "Computation", on
complementarity): the paper's contact keeps a pressed segment on the substrate.

    python train/friction_lift_study.py
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from sensecpg_mj import validate
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import Engine
from sensecpg_mj.layout import Layout
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.runtime import IO, Runtime
from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
from sensecpg_mj.training.run import RunFolder

RUN = "results-v0.2/ground/seed0"
STARTS = 8
TRACE = range(86, 90)
"""Control steps of the trace: the tail's gripper lets go at step 86 of the run's start."""
FRICTIONLESS = {"eta_dynamic": 0.0, "eta_static": 0.0}
MODEL = {"coulomb": "contact", "timestep": 0.001}
"""MuJoCo's numerics of the study, 0.2.5's defaults: the contact's Coulomb friction at 1 ms
(each row sets its lever)."""
VARIANTS = (
    {"hold_clearance": 1.0e-4},
    {"hold_clearance": 2.5e-4},
    {"contact_dampratio": 2.0},
    {"contact_dampratio": 4.0},
    {"impratio": 10.0},
    {"touch_tolerance": 1.0e-3},
)
"""MuJoCo numerics tried under the paper's lever, none of them the contact's friction."""


def _controller():
    run = RunFolder(RUN)
    config = run.read_config()
    base = validate.today_numerics(evaluation_spec(config, validate.CLOSED_LOOP_SECONDS))
    return config, final_mu(run)[0], base


def _spec(base, sim=None, body=None):
    return dataclasses.replace(base, config=base.config.with_overrides(sim=sim, body=body))


def mujoco_trace(base, config, theta, body=None) -> None:
    """The tail at every substep of TRACE, on one MjData, under the paper's lever."""
    spec = _spec(base, {**MODEL, "ts_lever": "paper"}, body)
    m = mujoco.MjModel.from_xml_string(spec.xml())
    d = mujoco.MjData(m)
    lay = Layout.from_model(m, spec.config)
    io, runtime = IO.from_data(d), Runtime(spec, lay, 1)
    policy = make_controller(config["controller"], spec).policy(theta[None])
    mujoco.mj_forward(m, d)
    runtime.reset(io, validate._starts(spec, 1))
    mujoco.mj_forward(m, d)
    obs = runtime.observe(io)
    tail, f6 = lay.segment_body[0], np.zeros(6)
    for k in range(TRACE.stop):
        runtime.act(io, policy(obs))
        rows = []
        for _ in range(spec.config.n_substeps):
            mujoco.mj_step(m, d)
            normal = 0.0
            for i in range(d.ncon):
                c = d.contact[i]
                if tail in (m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]):
                    mujoco.mj_contactForce(m, d, i, f6)
                    normal += f6[0]
            rows.append((d.xpos[tail, 2] - spec.config.body.r_seg, normal))
        if k in TRACE:
            z = " ".join(f"{1e3 * h:+.2f}" for h, _ in rows)
            n = " ".join(f"{f:.2f}" for _, f in rows)
            damper = d.ctrl[lay.damper_x[0]]
            print(f"  step {k}: x damper {damper:.1f}; z - r_seg (mm) {z}")
            print(f"  {'':<25}normal (N)       {n}")
        mujoco.mj_forward(m, d)
        runtime.settle(io)
        obs = runtime.observe(io)


class _Logged(PointMassModel):
    """The reference, logging the tail's on-substrate and pushed flags at every sub-step."""

    log: list = []

    def _forces(self, x, z, vx, vz, on):
        out = super()._forces(x, z, vx, vz, on)
        self.log.append((self.time, bool(on[0, 0]), bool(out[5][0, 0])))
        return out


def reference_trace(base, config, theta) -> None:
    spec = dataclasses.replace(base, time_limit=base.config.sim.control_dt * TRACE.stop)
    eng = PointMassEngine(spec, 1, integrator="verlet")
    eng.model = _Logged(spec.config, 1, hamper_sensor=spec.hamper_sensor)
    eng.model.log = []  # this instance's own, from its first control step
    eng.run(make_controller(config["controller"], spec).policy(theta[None]), phases=validate._starts(spec, 1))
    log = np.array(eng.model.log)
    dt = spec.config.sim.control_dt
    for k in TRACE:
        inside = (log[:, 0] >= k * dt - 1e-12) & (log[:, 0] < (k + 1) * dt - 1e-12)
        print(
            f"  step {k}: on the substrate in {int(log[inside, 1].sum())} of {int(inside.sum())} force "
            f"evaluations, pushed by it in {int(log[inside, 2].sum())}"
        )


def _row(name: str, result) -> None:
    rec, returns = result.record, result.returns
    duty = np.array2string(rec["gripping"].mean(axis=(0, 1)), precision=2)
    spread = f"({returns.min():+.2f} to {returns.max():+.2f})"
    print(f"{name:<52} {returns.mean():+.3f} m {spread}, top {rec['positions'][..., 1].max():.3f} m, duty {duty}")


def ground_rows(base, config, theta) -> None:
    phases = validate._starts(base, STARTS)

    def policy(spec):
        return make_controller(config["controller"], spec).policy(np.repeat(theta[None], STARTS, axis=0))

    for lever in ("link", "paper"):
        for label, mj_sim, mj_body, ref_body in (
            ("as they are", {}, None, None),
            ("no Coulomb friction in MuJoCo", {}, FRICTIONLESS, None),
            ("no Coulomb friction in either", {}, FRICTIONLESS, FRICTIONLESS),
            ("MuJoCo's Coulomb friction on the tendon", {"coulomb": "tendon"}, None, None),
        ):
            mj = _spec(base, {**MODEL, "ts_lever": lever, **mj_sim}, mj_body)
            ref = _spec(base, None, ref_body)
            result = Engine(mj, STARTS, threads=1).run(policy(mj), record=True, phases=phases)
            _row(f"{lever} lever, {label}: MuJoCo", result)
            eng = PointMassEngine(ref, STARTS, integrator="verlet")
            _row(f"{'':<{len(lever) + len(label) + 8}}reference", eng.run(policy(ref), record=True, phases=phases))
    for sim in VARIANTS:
        mj = _spec(base, {**MODEL, "ts_lever": "paper", **sim})
        _row(f"paper lever, {sim}: MuJoCo", Engine(mj, STARTS, threads=1).run(policy(mj), record=True, phases=phases))


def main() -> int:
    config, theta, base = _controller()
    print(f"{RUN}, the gate's own start, the paper's lever; the tail (segment 0) at every MuJoCo substep:")
    print(" MuJoCo as it is:")
    mujoco_trace(base, config, theta)
    print(" MuJoCo with a frictionless contact:")
    mujoco_trace(base, config, theta, FRICTIONLESS)
    print(" the reference (its explicit Verlet sub-steps, two force evaluations each):")
    reference_trace(base, config, theta)
    print(f"{RUN}, {STARTS} of the gate's starts, 20 s:")
    ground_rows(base, config, theta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
