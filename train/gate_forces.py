"""Why a closed-loop gate row's gripper tensions differ: one start of a run's controller, run
to control step K in both models, then the tail gripper's z tension on each model's own
state, the reference's force formula applied to MuJoCo's state, and the z force on the tail
term by term (link spring and damper, TS, TS damper, RTTS, gravity) on both states.

    python train/gate_forces.py results-v0.2/step-sense/seed0 --step 1469 --start 1

If the formula on MuJoCo's state gives MuJoCo's reading, the sensor reads the quantity the
paper defines and the difference is in the states (the last line shows the CPG's RTTS
targets, where the feedback's history shows first).
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from sensecpg_mj import validate
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import Engine
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
from sensecpg_mj.training.run import RunFolder


def tail_z_terms(spec, x, z, vx, vz, targets) -> dict:
    """The z force on segment 0 from each element, the reference's equations."""
    b = spec.config.body
    r = b.r_seg
    dx, dz, dvx, dvz = np.diff(x), np.diff(z), np.diff(vx), np.diff(vz)
    length = np.hypot(dx, dz)
    ux, uz = dx / length, dz / length
    theta = np.arctan2(uz[:-1] * ux[1:] - ux[:-1] * uz[1:], ux[:-1] * ux[1:] + uz[:-1] * uz[1:])
    dalpha = (dx * dvz - dz * dvx) / length**2
    dtheta = dalpha[:-1] - dalpha[1:]
    lever = 2 * r
    return {
        "link spring": b.k_seg * (length[0] - lever) * uz[0],
        "link damper": b.c_seg * (dvx[0] * ux[0] + dvz[0] * uz[0]) * uz[0],
        "TS": b.k_ts * theta[0] / lever * ux[0],
        "TS damper": b.c_ts * dtheta[0] / lever * ux[0],
        "RTTS": -b.k_rtts * (targets[0] - theta[0]) / lever * ux[0],
        "gravity": -b.m_seg * b.g,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run")
    p.add_argument("--step", type=int, required=True, help="control step K")
    p.add_argument("--start", type=int, default=0, help=f"which of the gate's {validate.CLOSED_LOOP_STARTS} starts")
    args = p.parse_args(argv)
    starts, c, k = validate.CLOSED_LOOP_STARTS, args.start, args.step
    run = RunFolder(args.run)
    config = run.read_config()
    spec = evaluation_spec(config, (k + 1) * 0.01)
    policy = make_controller(config["controller"], spec).policy(np.repeat(final_mu(run)[0][None], starts, axis=0))
    phases = validate._starts(spec, starts)
    names = spec.sensor_names
    gz = [names.index(f"F_gz{i}") for i in range(spec.config.body.n_segments)]

    eng = Engine(spec, starts, threads=1)
    mj = eng.run(policy, n_steps=k, phases=phases, record=True).record
    batch = eng.groups[0].batch
    m, d = eng.model, mujoco.MjData(eng.model)
    d.qpos[:], d.qvel[:] = batch.bind("qpos")[c], batch.bind("qvel")[c]
    mujoco.mj_forward(m, d)
    vel = np.zeros((len(eng.layout.segment_body), 6))
    for i, body in enumerate(eng.layout.segment_body):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, vel[i], 0)
    seg = eng.layout.segment_body
    state_mj = (d.xpos[seg, 0], d.xpos[seg, 2], vel[:, 3], vel[:, 5])
    b = spec.config.body
    ph = mj["phases"][-1, c]
    targets_mj = 0.5 * (b.theta_max - b.theta_min) * (1 - np.cos(ph[: b.n_rtts])) + b.theta_min

    probe = PointMassModel(spec.config, 1, hamper_sensor=spec.hamper_sensor)
    probe.x, probe.z, probe.vx, probe.vz = (s[None] for s in state_mj)
    probe.gripping[...] = mj["gripping"][-1, c][None]
    probe.targets = targets_mj[None]
    on = probe._on_substrate(probe._x, probe._z) & ~probe.gripping
    formula = probe._forces(probe._x, probe._z, probe._vx, probe._vz, on)[3][0]

    pe = PointMassEngine(spec, starts, integrator="verlet")
    ref = pe.run(policy, n_steps=k, phases=phases, record=True).record
    M = pe.model
    np.set_printoptions(precision=3, suppress=True, linewidth=160)
    print(f"{args.run}, start {c}, control step {k} ({k * 0.01:.2f} s)")
    print("F_gz, MuJoCo's sensor:          ", mj["mechanosensors"][-1, c, gz])
    print("F_gz, the formula on its state: ", formula)
    print("F_gz, the reference's own:      ", ref["mechanosensors"][-1, c, gz])
    print("gripping, MuJoCo / reference:   ", mj["gripping"][-1, c].astype(int), ref["gripping"][-1, c].astype(int))
    a = tail_z_terms(spec, *state_mj, targets_mj)
    r = tail_z_terms(spec, M.x[c], M.z[c], M.vx[c], M.vz[c], M.targets[c])
    print("z force on the tail, N:          MuJoCo's state  the reference's")
    for key in a:
        print(f"  {key:<14} {a[key]:+15.3f} {r[key]:+16.3f}")
    print("RTTS targets, MuJoCo / reference:", targets_mj, M.targets[c])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
