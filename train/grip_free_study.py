"""The open-loop waves with the grippers off (`validate.GAITS_NO_GRIP`), from 16 starts: the
RTTS phases of the travelling wave shifted together by 2 pi k / 16, the grippers open. The
validation's check runs one start; over 16 the two models' mean displacements, their ratio,
the standard error of the start-by-start difference, and the range of the start-by-start
ratios, at two timesteps and under each lever arm (`SimOptions.ts_lever`); then at 1 ms with
the viscous friction off, and with the Coulomb friction off; lag 0.5 with the contact's time
constant and the timestep set apart; and with MuJoCo's viscous damper switched at every
substep. The numbers behind the open item of docs/DECISIONS.md, "The closed-loop gate".

MuJoCo runs 0.2.5's numerics (`validate.MODEL_0_2_5`: the hinges' lever, the contact's
friction, 1 ms) wherever a row does not set its own, so that the committed output stays
what this prints.

    python train/grip_free_study.py
"""

from __future__ import annotations

import numpy as np

from sensecpg_mj import validate, waves
from sensecpg_mj.engine import Engine
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.task import task_spec

STARTS = 16
CONTACT_VARIANTS = (
    {"timestep": 0.0005, "contact_timeconst": 0.001},
    {"timestep": 0.00025, "contact_timeconst": 0.002},
    {"contact_timeconst": 0.005},
)


def main() -> int:
    head = f"{'task, lag':<12} {'timestep':>8} {'lever':<6} {'mujoco':>8} {'reference':>9} {'ratio':>6} {'se':>7}"
    print(head + "  per start")
    for task, lag in validate.GAITS_NO_GRIP:
        for timestep in (0.001, 0.0005):
            for lever in ("link", "paper"):
                sim = {**validate.MODEL_0_2_5, "timestep": timestep, "ts_lever": lever}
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
    print("the friction's two terms apart, at 1 ms (validate.gait_without_grips):")
    for body in ({"eta_viscosity": 0.0}, {"eta_static": 0.0, "eta_dynamic": 0.0}):
        for task, lag in validate.GAITS_NO_GRIP:
            r = validate.gait_without_grips(task, lag, body=body, starts=STARTS, sim=validate.MODEL_0_2_5)
            validate._row(r, print)
    print("lag 0.5 with the contact's time constant and the timestep apart (default: 2 ms at 1 ms):")
    for sim in CONTACT_VARIANTS:
        spec = task_spec("crawl", time_limit=10.0, body=validate.NO_GRIP, sim={**validate.MODEL_0_2_5, **sim})
        phases = np.repeat(waves.travelling_wave(spec.config.body, 0.5)[None], STARTS, axis=0)
        phases[:, : spec.config.body.n_rtts] += np.linspace(0.0, 2 * np.pi, STARTS, endpoint=False)[:, None]
        zero = np.zeros(spec.action_size)
        mj = Engine(spec, STARTS, 1).run(zero, phases=phases).returns
        ref = PointMassEngine(spec, STARTS, integrator="verlet").run(zero, phases=phases).returns
        print(f"   {sim}: mujoco {mj.mean():+.4f} m, reference {ref.mean():+.4f} m, ratio {mj.mean() / ref.mean():.3f}")
    print("the viscous damper switched at every substep on the contact (z <= r_seg), lag 0.5, 1 ms:")
    mj, ref = substep_damper("crawl", 0.5)
    print(f"   mujoco {mj.mean():+.4f} m, reference {ref.mean():+.4f} m, ratio {mj.mean() / ref.mean():.3f}")
    return 0


def substep_damper(task: str, lag: float):
    """The grip-free wave from the same starts on one MjData each, the CPG's damper command
    replaced at every substep by eta_viscosity on the segments whose centre is at most r_seg
    high (the reference's rule) and 0 on the others."""
    import mujoco

    from sensecpg_mj.layout import Layout
    from sensecpg_mj.runtime import IO, Runtime

    spec = task_spec(task, time_limit=10.0, body=validate.NO_GRIP, sim=validate.MODEL_0_2_5)
    b = spec.config.body
    phases = np.repeat(waves.travelling_wave(b, lag)[None], STARTS, axis=0)
    phases[:, : b.n_rtts] += np.linspace(0.0, 2 * np.pi, STARTS, endpoint=False)[:, None]
    m = mujoco.MjModel.from_xml_string(spec.xml())
    lay = Layout.from_model(m, spec.config)
    zero = np.zeros((1, spec.action_size))
    out = []
    for phase in phases:
        d = mujoco.MjData(m)
        io, runtime = IO.from_data(d), Runtime(spec, lay, 1)
        mujoco.mj_forward(m, d)
        runtime.reset(io, phase[None])
        mujoco.mj_forward(m, d)
        x0 = d.qpos[lay.root_x]
        for _ in range(spec.n_control_steps):
            runtime.act(io, zero)
            for _ in range(spec.config.n_substeps):
                mujoco.mj_kinematics(m, d)
                on = d.xpos[lay.segment_body, 2] - b.r_seg <= 0.0
                d.ctrl[lay.damper_x] = np.where(on, b.eta_viscosity, 0.0)
                mujoco.mj_step(m, d)
            mujoco.mj_forward(m, d)
            runtime.settle(io)
        out.append(d.qpos[lay.root_x] - x0)
    ref = PointMassEngine(spec, STARTS, integrator="verlet").run(zero[0], phases=phases).returns
    return np.array(out), ref


if __name__ == "__main__":
    raise SystemExit(main())
