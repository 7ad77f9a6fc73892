"""The paper's lever arm on MuJoCo's bending hinges (`SimOptions.ts_lever`): the numbers
behind docs/DECISIONS.md, "The paper's lever arm".

1. At random bent, stretched and moving states, MuJoCo's generalized forces (passive,
   actuators and the lever's addition) against the reference's forces mapped through the
   segments' Jacobians (no gravity, no contact): equal to rounding under "paper", apart
   under "link".
2. The open-loop travelling wave on the step, 10 s, each MuJoCo lever against the
   reference with each lever: the middle segment's displacement and how far apart the
   bodies are (median, 95th percentile, largest, over the control steps).
3. The head against the step's face at 8.13 s: its link's length and the forces on it
   under the hinges' lever, and its height as segment 1 lands, under each lever.
4. The addition is held over a control step: the same waves with it recomputed at every
   MuJoCo substep instead, how far the bodies then move apart, and each from the reference.

MuJoCo runs 0.2.5's numerics (`validate.MODEL_0_2_5`: the hinges' lever, the contact's
friction, 1 ms) wherever a row does not set its own, so that the committed output stays
what this prints.

    python train/lever_study.py
"""

from __future__ import annotations

import mujoco
import numpy as np

from sensecpg_mj import validate, waves
from sensecpg_mj.engine import Engine
from sensecpg_mj.layout import Layout
from sensecpg_mj.lever import PaperLever
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.runtime import IO, Runtime
from sensecpg_mj.task import task_spec


def generalized_forces(lever: str, seed: int) -> float:
    """Largest |MuJoCo's generalized force - the reference's| at one random state, over the
    largest reference force (Table 1's body, no gravity, contact or grips)."""
    q_mj, q_ref = validate.body_forces_at_random_state("crawl", 5, lever, seed)
    return float(np.abs(q_mj - q_ref).max() / np.abs(q_ref).max())


def mujoco_wave(spec, phases, every_substep: bool) -> np.ndarray:
    """(T+1, N, 2) positions of the open-loop wave on one MjData, the lever's addition held
    over each control step or recomputed at every substep."""
    m = mujoco.MjModel.from_xml_string(spec.xml())
    d = mujoco.MjData(m)
    lay = Layout.from_model(m, spec.config)
    io = IO.from_data(d)
    runtime = Runtime(spec, lay, 1)
    mujoco.mj_forward(m, d)
    runtime.reset(io, phases[None])
    mujoco.mj_forward(m, d)
    lever = PaperLever(lay)
    zero = np.zeros((1, spec.action_size))
    out = [lay.segment_positions(d.qpos[None])[0]]
    for _ in range(spec.n_control_steps):
        runtime.act(io, zero)
        for _ in range(spec.config.n_substeps):
            if every_substep:
                mujoco.mj_kinematics(m, d)
                lever.apply(io)
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        runtime.settle(io)
        out.append(lay.segment_positions(d.qpos[None])[0])
    return np.array(out)


def at_the_face(step: int = 812) -> None:
    """The head against the step's face under the hinges' lever, after control step `step`
    of the default wave (8.13 s): its link's length, the face's push and the ground's normal
    force on it in MuJoCo, and the z force on it by the paper's forces and by the hinges'
    (T / L) at MuJoCo's state; then the head's height above r_seg as segment 1 lands, under
    each lever."""
    for lever in ("link", "paper"):
        spec = task_spec("climb_step", time_limit=10.0, sim={**validate.MODEL_0_2_5, "ts_lever": lever})
        b = spec.config.body
        eng = Engine(spec, 1, 1)
        rec = eng.run(np.zeros(spec.action_size), phases=waves.travelling_wave(b), record=True, record_inputs=True)
        z = rec.record["positions"][step + 1 : step + 5, 0, -1, 1] - b.r_seg
        heights = ", ".join(f"{v * 1e3:+.2f}" for v in z)
        print(f"   {lever:<5} the head above r_seg after 8.13 to 8.16 s, mm: {heights}")
        if lever != "link":
            continue
        m, inputs = eng.model, rec.inputs
        d = mujoco.MjData(m)
        for k in range(step + 1):  # the recorded inputs, replayed: the state after control step `step`
            for name in ("ctrl", "eq_active", "mocap_pos", "qfrc_applied"):
                getattr(d, name)[:] = inputs[name][k, 0]
            mujoco.mj_step(m, d, spec.config.n_substeps)
        mujoco.mj_forward(m, d)
        lay = eng.layout
        head = m.geom(f"seg{b.n_segments - 1}_contact").id
        f6, push, normal = np.zeros(6), 0.0, 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if head in (c.geom1, c.geom2):
                mujoco.mj_contactForce(m, d, i, f6)
                other = m.geom(c.geom2 if c.geom1 == head else c.geom1).name
                push, normal = (f6[0], normal) if other == "step_contact" else (push, normal + f6[0])
        jac = np.zeros((3, m.nv))
        vel = []
        for body in lay.segment_body:
            mujoco.mj_jacBody(m, d, jac, None, body)
            vel.append(jac[[0, 2]] @ d.qvel)
        vel = np.array(vel)
        pos = d.xpos[lay.segment_body][:, [0, 2]]
        fz = {}
        for ref_lever in ("paper", "link"):
            ref = PointMassModel(spec.config, 1, lever=ref_lever)
            ref.x, ref.z, ref.vx, ref.vz = pos[None, :, 0], pos[None, :, 1], vel[None, :, 0], vel[None, :, 1]
            ref.targets = d.ctrl[lay.rtts_actuator][None].copy()
            ref.gripping[...] = False
            free = np.zeros((1, b.n_segments), bool)
            fz[ref_lever] = float(ref._forces(ref._x, ref._z, ref._vx, ref._vz, free)[1][0, -1])
        length = float(np.hypot(*(pos[-1] - pos[-2])))
        print(f"   after 8.13 s: the head's link {length * 1e3:.1f} mm, the face pushes it with {push:.2f} N")
        print(f"   MuJoCo's ground holds it with {normal:.3f} N")
        print(
            f"   the z force on it from the body and gravity: {fz['link']:+.3f} N by T / L, "
            f"{fz['paper']:+.3f} N by T / (2 r_seg)"
        )


def apart(a: np.ndarray, b: np.ndarray) -> str:
    gap = np.abs(a - b).max(axis=(1, 2)) * 1e3
    return f"median {np.median(gap):.2f} mm, p95 {np.percentile(gap, 95):.2f} mm, max {gap.max():.2f} mm"


def main() -> int:
    print("1. generalized forces at 20 random states, largest |MuJoCo - reference| / largest |reference|:")
    for lever in ("paper", "link"):
        worst = max(generalized_forces(lever, seed) for seed in range(20))
        print(f"   MuJoCo ts_lever={lever:<5}  {worst:.1e}")

    print("2. the open-loop wave on the step, 10 s:")
    refs = {}
    for lever in ("paper", "link"):
        spec = task_spec("climb_step", time_limit=10.0, sim={**validate.MODEL_0_2_5, "ts_lever": lever})
        phases = waves.travelling_wave(spec.config.body)
        zero = np.zeros(spec.action_size)
        mj = Engine(spec, 1, 1).run(zero, phases=phases, record=True)
        pos = mj.record["positions"][:, 0]
        for ref_lever in ("paper", "link"):
            if ref_lever not in refs:
                r = PointMassModel(spec.config, 1, lever=ref_lever).run(zero, spec.n_control_steps, phases=phases)
                refs[ref_lever] = (r["positions"][:, 0], float(r["middle_x"][-1, 0] - r["middle_x"][0, 0]))
            rpos, rdx = refs[ref_lever]
            print(
                f"   MuJoCo {lever:<5} {float(mj.returns[0]):+.4f} m, reference {ref_lever:<5} {rdx:+.4f} m; "
                f"apart {apart(pos, rpos)}"
            )

    print("3. the head at the step's face, where the two levers part:")
    at_the_face()

    print("4. the addition held over each control step against recomputed at every substep:")
    for task, lag in (("climb_step", None), ("crawl", 0.5), ("crawl", 1.0)):
        spec = task_spec(task, time_limit=10.0, sim={**validate.MODEL_0_2_5, "ts_lever": "paper"})
        phases = waves.travelling_wave(spec.config.body, lag) if lag else waves.travelling_wave(spec.config.body)
        held, every = mujoco_wave(spec, phases, False), mujoco_wave(spec, phases, True)
        ref = PointMassModel(spec.config, 1).run(np.zeros(spec.action_size), spec.n_control_steps, phases=phases)
        dx = [p[-1, spec.config.body.middle, 0] - p[0, spec.config.body.middle, 0] for p in (held, every)]
        name = task if lag is None else f"{task}, lag {lag}"
        print(f"   {name:<16} middle {dx[0]:+.4f} against {dx[1]:+.4f} m; apart {apart(held, every)}")
        for label, pos in (("held", held), ("every substep", every)):
            print(f"   {'':<16} {label}, from the reference: {apart(pos, ref['positions'][:, 0])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
