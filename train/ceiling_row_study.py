"""Why the closed-loop gate's ceiling row sits at its bound: the gripper x tensions of a body
that grips with most of its segments at once. The numbers behind docs/DECISIONS.md, "The
Coulomb friction on a tendon".

1. The committed ceiling controller (results-v0.2/ceiling/seed0) from the gate's own start,
   under the paper's lever and the Coulomb tendon: at a few control steps of a stretch in
   which four or five segments grip, each gripping segment's deflection from its anchor,
   -k_grip times it, and MuJoCo's F_gx sensor; the reference's F_gx; and how far apart the
   two bodies' segments are in x. A grip is a 1 kN/m spring, so 0.1 mm of x is 0.1 N.
2. The gate's measure for each F_gx channel (its mean and its start-by-start 10th-90th
   percentile spread, as fractions of the group's RMS in the reference, `validate
   .closed_loop_compare`) from 16 of the gate's starts: for 0.2.5's MuJoCo (the hinges'
   lever, the contact's friction, 1 ms), under the paper's lever with the Coulomb tendon,
   and so at a quarter of the timestep, with a stiffer grip equality, or with a smaller hold
   clearance; and for the reference's own implicit scheme at 1 ms against its Verlet
   definition.
3. The same measure under the paper's lever and the Coulomb tendon at timesteps of 1, 0.5,
   0.25 and 0.125 ms, each with the default contact and hold (two timesteps: stiffer as the
   step shrinks), to show how the distance goes with the contact's give.

    python train/ceiling_row_study.py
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
from sensecpg_mj.runtime import IO, Runtime
from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
from sensecpg_mj.training.run import RunFolder

RUN = "results-v0.2/ceiling/seed0"
STARTS = 16
STEPS = (177, 192, 208)
"""Control steps of part 1: segment 2 has just gripped (177), and all five grip (208)."""
BEFORE = {"ts_lever": "link", "coulomb": "contact", "timestep": 0.001}
"""0.2.5's MuJoCo: the hinges' lever, the contact's Coulomb friction, 1 ms."""
OPTION = {"ts_lever": "paper", "coulomb": "tendon", "timestep": 0.001}
FINE = {**OPTION, "timestep": 0.00025, "contact_timeconst": 0.002, "hold_timeconst": 0.002}
TIMESTEPS = (0.001, 0.0005, 0.00025, 0.000125)


def _controller():
    run = RunFolder(RUN)
    config = run.read_config()
    return config, final_mu(run)[0]


def deflections(config, theta) -> None:
    spec = validate.today_numerics(evaluation_spec(config, (max(STEPS) + 1) * 0.01))
    spec = dataclasses.replace(spec, config=spec.config.with_overrides(sim=OPTION))
    policy = make_controller(config["controller"], spec).policy(theta[None])
    phases = validate._starts(spec, 1)
    ref = PointMassEngine(spec, 1, integrator="verlet").run(policy, record=True, phases=phases).record
    m = mujoco.MjModel.from_xml_string(spec.xml())
    d = mujoco.MjData(m)
    lay = Layout.from_model(m, spec.config)
    io, runtime = IO.from_data(d), Runtime(spec, lay, 1)
    mujoco.mj_forward(m, d)
    runtime.reset(io, phases)
    mujoco.mj_forward(m, d)
    obs = runtime.observe(io)
    n = spec.config.body.n_segments
    gx = slice(spec.n_mechanosensors - 2 * n, spec.n_mechanosensors - n)
    k_grip = spec.config.body.k_grip
    for k in range(1, max(STEPS) + 1):
        runtime.act(io, policy(obs))
        mujoco.mj_step(m, d, spec.config.n_substeps)
        mujoco.mj_forward(m, d)
        runtime.settle(io)
        obs = runtime.observe(io)
        if k in STEPS:
            x = obs.positions[0, :, 0]
            deflection = (x - runtime.cpg.anchors[0, :, 0]) * obs.gripping[0]
            print(f"  step {k}: gripping {obs.gripping[0].astype(int)}")
            print(f"    MuJoCo deflection (mm)      {np.array2string(1e3 * deflection, precision=3)}")
            print(f"    -k_grip deflection (N)      {np.array2string(-k_grip * deflection, precision=3)}")
            print(f"    MuJoCo F_gx (N)             {np.array2string(obs.mechanosensors[0, gx], precision=3)}")
            print(f"    reference F_gx (N)          {np.array2string(ref['mechanosensors'][k, 0, gx], precision=3)}")
            apart = 1e3 * (x - ref["positions"][k, 0, :, 0])
            print(f"    MuJoCo x - reference x (mm) {np.array2string(apart, precision=2)}")


def _channels(name: str, a: dict, b: dict, names: list[str]) -> None:
    """The gate's two measures of each F_gx channel, `a` against `b`."""
    pa, pb = validate.start_percentiles(a, names), validate.start_percentiles(b, names)
    sa, sb = (r["mechanosensors"].reshape(-1, len(names)) for r in (a, b))
    idx = validate._sensor_groups(names)["F_gx"]
    scale = float(np.sqrt(np.mean(sb[:, idx] ** 2)))
    cells = []
    for i in idx:
        spread, _ = validate._start_spread_difference(pa[:, i], pb[:, i])
        cells.append(f"{names[i]} {abs(sa[:, i].mean() - sb[:, i].mean()) / scale:.3f}/{spread / scale:.3f}")
    print(f"  {name:<44} " + "  ".join(cells))


def channels(config, theta) -> None:
    base = validate.today_numerics(evaluation_spec(config, validate.CLOSED_LOOP_SECONDS))
    phases = validate._starts(base, STARTS)

    def policy(spec):
        return make_controller(config["controller"], spec).policy(np.repeat(theta[None], STARTS, axis=0))

    names = base.sensor_names
    verlet = PointMassEngine(base, STARTS, integrator="verlet").run(policy(base), record=True, phases=phases).record
    print(
        f"  {'(mean / p10-90 spread, fractions of the RMS)':<44} bound {validate.CLOSED_SENSOR_MEAN_BOUND}/"
        f"{validate.CLOSED_SENSOR_BOUNDS['F_gx']}"
    )
    for label, sim in (
        ("MuJoCo of 0.2.5 (hinges' lever, contact friction)", BEFORE),
        ("MuJoCo, paper's lever, Coulomb tendon", OPTION),
        ("the same at 0.25 ms, 2 ms contacts and hold", FINE),
        ("the same at 1 ms, grip impedance 0.01", {**OPTION, "grip_impedance": 0.01}),
        ("the same at 1 ms, hold clearance 0.2 mm", {**OPTION, "hold_clearance": 2.0e-4}),
    ):
        spec = dataclasses.replace(base, config=base.config.with_overrides(sim=sim)) if sim else base
        mj = Engine(spec, STARTS, threads=1).run(policy(spec), record=True, phases=phases).record
        _channels(label, mj, verlet, names)
    implicit = PointMassEngine(base, STARTS, integrator="implicit").run(policy(base), record=True, phases=phases)
    _channels("reference, implicit at 1 ms", implicit.record, verlet, names)
    print("  the paper's lever and the Coulomb tendon, contacts and hold of two timesteps:")
    for timestep in TIMESTEPS:
        spec = dataclasses.replace(base, config=base.config.with_overrides(sim={**OPTION, "timestep": timestep}))
        mj = Engine(spec, STARTS, threads=1).run(policy(spec), record=True, phases=phases).record
        _channels(f"MuJoCo at {1e3 * timestep:g} ms", mj, verlet, names)


def main() -> int:
    config, theta = _controller()
    print(f"{RUN}, the gate's own start, the paper's lever and the Coulomb tendon:")
    deflections(config, theta)
    print(f"{RUN}, {STARTS} of the gate's starts, 20 s, each against the reference's Verlet definition:")
    channels(config, theta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
