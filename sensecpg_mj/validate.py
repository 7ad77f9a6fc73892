"""The MuJoCo model against the paper's point-mass model (`sensecpg_mj.reference`).

Both models take the same configuration and the same inputs. Each comparison
returns a dict with the two measurements and whether they agree within the bound
stated in it; `python -m sensecpg_mj.validate` prints them as a table, and
tests/test_validation.py asserts them.

* rest: the straight body with no drive stays where it starts;
* relaxation: one stretched link relaxes in the air, against the analytic solution
  of the linear Kelvin-Voigt chain;
* RTTS step: the bending angle's response to a step of its target, in the air;
* grip pull: a gripper holds a pulled body, with deflection F / k_grip;
* grip lift: a gripping segment pulled away from the substrate keeps its z;
* gaits: open-loop travelling waves on flat ground for the Table 1, A and B
  bodies: the same gripping sequence, the same direction and a displacement ratio
  within [0.8, 1.25] (docs/DECISIONS.md explains the bound).

* sensors: on the same open-loop waves, each mechanosensor's time series (Eq. 12)
  against the reference's, channel by channel (`sensors`, `SENSOR_BOUNDS`);
* closed loop (`--closed-loop`): trained controllers of every kind, each model reading
  its own sensors, for 20 s from the same start: the displacement ratio in the gait
  bound, the grip pattern and every sensor channel's statistics (`closed_loop_gate`).
  Its last output line is JSON, one entry per controller.

`--run RUN` instead runs one trained controller (a run folder's mu.npz or best.npz)
closed loop in both models and describes what each body does (`closed_loop`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import mujoco
import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj import model as model_lib, waves
from sensecpg_mj.config import SEG_DAMPING, BodyConfig, CaterpillarConfig
from sensecpg_mj.engine import Engine
from sensecpg_mj.layout import Layout
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.reference.pointmass import PointMassModel
from sensecpg_mj.runtime import IO
from sensecpg_mj.task import task_spec

__all__ = [
    "rest",
    "relaxation",
    "rtts_step",
    "grip_pull",
    "grip_lift",
    "gait",
    "GAITS",
    "GAITS_NO_GRIP",
    "NO_GRIP_STARTS",
    "gait_without_grips",
    "body_forces_at_random_state",
    "RATIO_BOUNDS",
    "sensors",
    "SENSOR_BOUNDS",
    "SENSOR_GAITS",
    "closed_loop_compare",
    "closed_loop_gate",
    "CLOSED_LOOP_RUNS",
    "CLOSED_LOOP_SE",
    "closed_loop_samples",
    "start_percentiles",
    "today_numerics",
    "SIZES",
    "sizes",
    "PITFALLS",
    "wave_displacements",
    "pitfalls",
    "closed_loop",
    "run_all",
    "main",
]

RATIO_BOUNDS = (0.8, 1.25)
"""Allowed ratio of MuJoCo's to the reference model's displacement in a gait. The
two models differ by design in how contact and friction are resolved (MuJoCo's soft
constraints against the paper's clamp-and-cancel rules), so the ratio is not exactly 1
(it is within 1.3 % on every wave of `GAITS`); the bound is tight enough that putting back
two of the known fidelity pitfalls moves some gait outside it (damping the full relative
velocity, dropping the viscous term; `python -m sensecpg_mj.validate --pitfalls`). The two
others change these gaits by less than the bound and are tested directly: a springy z hold
by `grip_lift`, rolling segments by the segment probe (tests/test_model.py)."""

# (task, lag): the open-loop waves compared; all are periodic (not chaotic) in both
# models, as `python -m sensecpg_mj.stability --accuracy` shows.
GAITS = (("crawl", 0.5), ("crawl", 1.0), ("condition_a", 0.5), ("condition_a", 1.0), ("condition_b", 1.57))
# The same waves with the grippers off (theta_grip = -1: sin(phi) <= -1 holds only at
# phi = 3 pi / 2 exactly, where the travelling wave starts the tail's gripper, so that
# gripper holds for the first control step, 0.01 s, in both models, and none after):
# friction and contact alone, where the shared notes' prototypes differed by 2x.
NO_GRIP = {"theta_grip": -1.0}
GAITS_NO_GRIP = (("crawl", 0.5), ("crawl", 1.0))
NO_GRIP_STARTS = 16
"""Starts of each grip-free wave (`gait_without_grips`): its RTTS phases shifted together by
2 pi k / 16. With no grip the displacement is a small residual of friction, and one start's
ratio ranges from 0.05 to 0.92 at lag 0.5 (`python train/grip_free_study.py`): one start
passed or failed by its luck, as the closed-loop gate's rows did on few starts."""


def _phase_for_target(body: BodyConfig, target: float) -> float:
    """The RTTS phase whose Eq. (11) target is `target`."""
    u = 1.0 - 2.0 * (target - body.theta_min) / (body.theta_max - body.theta_min)
    return math.acos(float(np.clip(u, -1.0, 1.0)))


class _Probe:
    """One MuJoCo caterpillar with the suite's CPG, for hand-made experiments."""

    def __init__(self, cfg: CaterpillarConfig, in_air: bool = False):
        self.cfg = cfg
        self.m = mujoco.MjModel.from_xml_string(model_lib.to_xml(cfg))
        self.d = mujoco.MjData(self.m)
        self.layout = Layout.from_model(self.m, cfg)
        self.cpg = cpg_lib.CPG(cfg, self.layout, 1)
        self.io = IO.from_data(self.d)
        if in_air:
            self.d.qpos[self.layout.root_z] = 1.0
        mujoco.mj_forward(self.m, self.d)

    def reset(self, phases):
        self.cpg.reset(self.io, phases)

    def step(self, n_control_steps: int = 1, action=None):
        a = np.zeros((1, 2 * self.cfg.body.n_oscillators)) if action is None else action
        for _ in range(n_control_steps):
            self.cpg.observe(self.io)
            self.cpg.apply(self.io, a)
            mujoco.mj_step(self.m, self.d, self.cfg.n_substeps)

    def positions(self) -> np.ndarray:
        return self.layout.segment_positions(self.d.qpos[None])[0]


def _frozen_body(**changes) -> BodyConfig:
    # omega -> 0 holds every oscillator at its initial phase (omega must be positive)
    return BodyConfig(omega=1e-9, **changes)


def _middle_grips(body: BodyConfig) -> np.ndarray:
    """Phases under which only the middle segment's gripper holds (with omega -> 0)."""
    grip = np.full(body.n_segments, 0.5 * math.pi)  # sin = 1 > theta_grip: free
    grip[body.middle] = 1.5 * math.pi  # sin = -1: grip
    return np.concatenate([np.zeros(body.n_rtts), grip])


def rest(seconds: float = 5.0) -> dict:
    """No drive (k_RTTS = 0), no grips: both bodies stay where they start."""
    cfg = CaterpillarConfig(body=_frozen_body(k_rtts=0.0, theta_grip=-1.0))
    phases = np.zeros(cfg.body.n_oscillators)
    steps = int(round(seconds / cfg.sim.control_dt))
    mj = _Probe(cfg)
    mj.reset(phases)
    start = mj.positions().copy()
    mj.step(steps)
    ref = PointMassModel(cfg, 1)
    rec = ref.run(np.zeros(ref.action_size), steps, phases=phases)
    drift_mj = float(np.abs(mj.positions() - start).max())
    drift_ref = float(np.abs(rec["positions"][-1, 0] - start).max())
    return {
        "name": "rest",
        "quantity": "max drift in 5 s (m)",
        "mujoco": drift_mj,
        "reference": drift_ref,
        "bound": "both < 5e-4 m",
        "ok": drift_mj < 5e-4 and drift_ref < 5e-4,
    }


def _chain_relaxation(body: BodyConfig, stretch: float, link: int, times: np.ndarray) -> np.ndarray:
    """Length change of `link` in the linear 1-D Kelvin-Voigt chain, exactly: M x'' + C x' + K x = 0."""
    n, m = body.n_segments, body.m_seg
    lap = np.zeros((n, n))
    for i in range(n - 1):
        lap[i, i] += 1
        lap[i + 1, i + 1] += 1
        lap[i, i + 1] -= 1
        lap[i + 1, i] -= 1
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-body.k_seg * lap / m, -body.c_seg * lap / m]])
    x0 = np.zeros(2 * n)
    x0[link + 1 : n] = stretch  # everything beyond the link moved out by `stretch`
    w, v = np.linalg.eig(a)
    coef = np.linalg.solve(v, x0)
    xs = np.real((v[None] * (coef * np.exp(w[None] * times[:, None]))[:, None, :]).sum(axis=2))
    return xs[:, link + 1] - xs[:, link]


def relaxation(stretch: float = 0.005, seconds: float = 0.2) -> dict:
    """A link stretched by 5 mm relaxes in the air (no gravity, no RTTS, straight body)."""
    body = _frozen_body(k_rtts=0.0, theta_grip=-1.0, g=0.0)
    cfg = CaterpillarConfig(body=body)
    link = body.middle
    steps = int(round(seconds / cfg.sim.control_dt))
    times = np.arange(steps + 1) * cfg.sim.control_dt
    phases = np.zeros(body.n_oscillators)
    mj = _Probe(cfg, in_air=True)
    mj.d.qpos[mj.layout.link_qpos[link]] = stretch
    mujoco.mj_forward(mj.m, mj.d)
    mj.reset(phases)
    mj_len = [mj.positions()[link + 1, 0] - mj.positions()[link, 0]]
    for _ in range(steps):
        mj.step()
        p = mj.positions()
        mj_len.append(np.hypot(*(p[link + 1] - p[link])))
    ref = PointMassModel(cfg, 1)
    ref.reset(phases)
    ref.contact = False
    ref.gravity_scale = 0.0
    x = ref.x.copy()
    x[:, link + 1 :] += stretch
    ref.x = x
    ref_len = [ref.x[0, link + 1] - ref.x[0, link]]
    for _ in range(steps):
        ref.step(np.zeros(ref.action_size))
        ref_len.append(float(np.hypot(ref.x[0, link + 1] - ref.x[0, link], ref.z[0, link + 1] - ref.z[0, link])))
    rest_len = 2 * body.r_seg
    mj_d = np.array(mj_len) - rest_len
    ref_d = np.array(ref_len) - rest_len
    exact = _chain_relaxation(body, stretch, link, times)

    def t_e(d):  # when the stretch first falls to 1/e of its start, interpolated
        k = int(np.argmax(d < stretch / math.e))
        frac = (d[k - 1] - stretch / math.e) / (d[k - 1] - d[k])
        return float(times[k - 1] + frac * (times[k] - times[k - 1]))

    tau = {"mujoco": t_e(mj_d), "reference": t_e(ref_d), "analytic": t_e(exact)}
    err = max(np.abs(mj_d - exact).max(), np.abs(ref_d - exact).max()) / stretch
    return {
        "name": "relaxation",
        "quantity": "1/e time of a 5 mm stretch (s)",
        "mujoco": tau["mujoco"],
        "reference": tau["reference"],
        "analytic": tau["analytic"],
        "max_error_vs_analytic": float(err),
        "bound": "both within 5 % of the stretch of the analytic curve",
        "ok": bool(err < 0.05),
    }


def rtts_step(target: float = 0.5, seconds: float = 0.3) -> dict:
    """The middle RTTS's target steps from 0 to 0.5 rad, in the air."""
    body = _frozen_body(theta_grip=-1.0, g=0.0)
    cfg = CaterpillarConfig(body=body)
    i = body.middle  # interior segment index; its oscillator is i - 1
    phases = np.concatenate([np.full(body.n_rtts, _phase_for_target(body, 0.0)), np.zeros(body.n_segments)])
    phases[i - 1] = _phase_for_target(body, target)
    steps = int(round(seconds / cfg.sim.control_dt))
    mj = _Probe(cfg, in_air=True)
    mj.reset(phases)
    ref = PointMassModel(cfg, 1)
    ref.reset(phases)
    ref.contact = False
    ref.gravity_scale = 0.0
    th_mj, th_ref = [0.0], [0.0]
    for _ in range(steps):
        mj.step()
        ref.step(np.zeros(ref.action_size))
        th_mj.append(float(mj.d.qpos[mj.layout.bend_qpos[i - 1]]))
        th_ref.append(float(ref.bending_angles()[0, i - 1]))
    th_mj, th_ref = np.array(th_mj), np.array(th_ref)
    diff = float(np.abs(th_mj - th_ref).max())
    return {
        "name": "rtts_step",
        "quantity": "bending angle after 0.3 s (rad)",
        "mujoco": float(th_mj[-1]),
        "reference": float(th_ref[-1]),
        "max_difference": diff,
        "bound": "curves within 0.05 rad (10 % of the step)",
        "ok": diff < 0.05,
    }


def grip_pull(force: float = 0.05, seconds: float = 1.0) -> dict:
    """Only the middle segment grips; the head is pulled forward (no gravity, so no friction)."""
    body = _frozen_body(k_rtts=0.0, g=0.0)
    cfg = CaterpillarConfig(body=body)
    n, mid = body.n_segments, body.middle
    phases = _middle_grips(body)
    steps = int(round(seconds / cfg.sim.control_dt))
    mj = _Probe(cfg)
    mj.reset(phases)
    x0 = mj.positions()[mid, 0]
    mj.d.xfrc_applied[mj.layout.segment_body[-1], 0] = force
    mj.step(steps)
    f_mj = float(mj.cpg.observe(mj.io).mechanosensors[0, body.n_rtts + mid])
    defl_mj = float(mj.positions()[mid, 0] - x0)
    ref = PointMassModel(cfg, 1)
    ref.reset(phases)
    ef = np.zeros((1, n, 2))
    ef[0, -1, 0] = force
    ref.external_force = ef
    for _ in range(steps):
        ref.step(np.zeros(ref.action_size))
    f_ref = float(ref.observe()["mechanosensors"][0, body.n_rtts + mid])
    defl_ref = float(ref.x[0, mid] - 2 * body.r_seg * mid)
    expect = force / body.k_grip
    ok = all(abs(v - expect) < 0.05 * expect for v in (defl_mj, defl_ref)) and all(
        abs(f + force) < 0.02 * force for f in (f_mj, f_ref)
    )
    return {
        "name": "grip_pull",
        "quantity": "deflection under 0.05 N (m)",
        "mujoco": defl_mj,
        "reference": defl_ref,
        "analytic": expect,
        "F_gx": {"mujoco": f_mj, "reference": f_ref},
        "bound": "deflection within 5 % of F / k_grip, F_gx within 2 % of -F",
        "ok": ok,
    }


def grip_lift(force: float = 0.5, seconds: float = 0.5) -> dict:
    """A gripping middle segment pulled away from the substrate by 0.5 N keeps its z."""
    body = _frozen_body(k_rtts=0.0)
    cfg = CaterpillarConfig(body=body)
    n, mid = body.n_segments, body.middle
    phases = _middle_grips(body)
    steps = int(round(seconds / cfg.sim.control_dt))
    mj = _Probe(cfg)
    mj.reset(phases)
    z0 = body.r_seg + cfg.sim.hold_clearance  # where MuJoCo's hold keeps it, off its soft contact
    mj.d.xfrc_applied[mj.layout.segment_body[mid], 2] = force
    mj.step(steps)
    lift_mj = float(mj.positions()[mid, 1] - z0)
    fz_mj = float(mj.cpg.observe(mj.io).mechanosensors[0, body.n_rtts + n + mid])
    ref = PointMassModel(cfg, 1)
    ref.reset(phases)
    ef = np.zeros((1, n, 2))
    ef[0, mid, 1] = force
    ref.external_force = ef
    for _ in range(steps):
        ref.step(np.zeros(ref.action_size))
    lift_ref = float(ref.z[0, mid] - body.r_seg)
    fz_ref = float(ref.observe()["mechanosensors"][0, body.n_rtts + n + mid])
    expect = -(force - body.m_seg * body.g)
    ok = (
        abs(lift_mj) < 2e-4
        and abs(lift_ref) < 2e-4
        and all(abs(f - expect) < 0.05 * abs(expect) for f in (fz_mj, fz_ref))
    )
    return {
        "name": "grip_lift",
        "quantity": "z change under a 0.5 N lift (m)",
        "mujoco": lift_mj,
        "reference": lift_ref,
        "F_gz": {"mujoco": fz_mj, "reference": fz_ref, "expected": expect},
        "bound": "|z change| < 0.2 mm, F_gz within 5 % of -(F - m g)",
        "ok": ok,
    }


def _grip_intervals(gripping: np.ndarray) -> list[list[tuple[int, int]]]:
    """Per segment, the [start, end) control-step intervals of its grips, from (T, N) bools."""
    g = np.vstack(
        [np.zeros((1, gripping.shape[1]), bool), gripping.astype(bool), np.zeros((1, gripping.shape[1]), bool)]
    ).astype(int)
    d = np.diff(g, axis=0)
    out = []
    for j in range(gripping.shape[1]):
        starts, ends = np.flatnonzero(d[:, j] == 1), np.flatnonzero(d[:, j] == -1)
        out.append(list(zip(starts.tolist(), ends.tolist())))
    return out


def gait(task: str, lag: float, seconds: float = 10.0, body: dict | None = None, sim: dict | None = None) -> dict:
    """An open-loop travelling wave on flat ground in both models (`sim`: MuJoCo's numerics).

    The gripping sequences are the same when every segment makes the same number
    of grips in both models and each grip overlaps its counterpart; the timing
    differences of the onsets (which wait for a touch-down, so depend on the
    contact model) and releases (set by the phase alone) are reported.
    """
    spec = task_spec(task, time_limit=seconds, body=body, sim=sim)
    phases = waves.travelling_wave(spec.config.body, lag=lag)
    mj = Engine(spec, 1, threads=1).run(np.zeros(spec.action_size), phases=phases, record=True)
    ref = PointMassModel(spec.config, 1).run(np.zeros(spec.action_size), spec.n_control_steps, phases=phases)
    g_mj, g_ref = mj.record["gripping"][:, 0], ref["gripping"][:, 0]
    iv_mj, iv_ref = _grip_intervals(g_mj), _grip_intervals(g_ref)
    same = all(
        len(a) == len(b) and all(sa < eb and sb < ea for (sa, ea), (sb, eb) in zip(a, b)) for a, b in zip(iv_mj, iv_ref)
    )
    pairs = [(p, q) for a, b in zip(iv_mj, iv_ref) for p, q in zip(a, b)]
    dt = spec.config.sim.control_dt
    onset = max((abs(p[0] - q[0]) for p, q in pairs), default=0) * dt
    release = max((abs(p[1] - q[1]) for p, q in pairs), default=0) * dt
    dx_mj = float(mj.returns[0])
    dx_ref = float(ref["middle_x"][-1, 0] - ref["middle_x"][0, 0])
    ratio = dx_mj / dx_ref if dx_ref else math.nan
    ok = same and np.sign(dx_mj) == np.sign(dx_ref) and RATIO_BOUNDS[0] <= ratio <= RATIO_BOUNDS[1]
    label = f"gait {task} lag {lag}" + (" " + ",".join(f"{k}={v}" for k, v in body.items()) if body else "")
    return {
        "name": label,
        "quantity": f"displacement in {seconds:g} s (m)",
        "mujoco": dx_mj,
        "reference": dx_ref,
        "ratio": ratio,
        "same_grip_sequence": bool(same),
        "grip_state_agreement": float((g_mj == g_ref).mean()),
        "grips": len(pairs),
        "max_onset_difference_s": onset,
        "max_release_difference_s": release,
        "bound": f"same grip sequence, same sign, ratio in {list(RATIO_BOUNDS)}",
        "ok": bool(ok),
    }


def gait_without_grips(
    task: str,
    lag: float,
    seconds: float = 10.0,
    body: dict | None = None,
    starts: int = NO_GRIP_STARTS,
    sim: dict | None = None,
) -> dict:
    """A travelling wave with the grippers off (`NO_GRIP`) in both models, from `starts`
    starts (`NO_GRIP_STARTS`): the ratio of the mean displacements within `RATIO_BOUNDS`,
    with the standard error of the start-by-start difference and the range of the
    start-by-start ratios reported."""
    spec = task_spec(task, time_limit=seconds, body={**NO_GRIP, **(body or {})}, sim=sim)
    n_rtts = spec.config.body.n_rtts
    phases = np.repeat(waves.travelling_wave(spec.config.body, lag=lag)[None], starts, axis=0)
    phases[:, :n_rtts] += np.linspace(0.0, 2 * math.pi, starts, endpoint=False)[:, None]
    zero = np.zeros(spec.action_size)
    mj = Engine(spec, starts, threads=1).run(zero, phases=phases, record=True)
    ref = PointMassEngine(spec, starts, integrator="verlet").run(zero, phases=phases)
    dx_mj, dx_ref = mj.returns, ref.returns
    ratio = float(dx_mj.mean() / dx_ref.mean()) if dx_ref.mean() else math.nan
    # the grip onsets of each start; only a phase of exactly 3 pi / 2 grips, which the wave
    # gives the tail at t = 0
    held = mj.record["gripping"].astype(int)
    grips = int((np.diff(held, axis=0, prepend=0) > 0).sum(axis=(0, 2)).max())
    label = f"gait {task} lag {lag} " + ",".join(f"{k}={v}" for k, v in {**NO_GRIP, **(body or {})}.items())
    return {
        "name": label,
        "quantity": f"mean displacement in {seconds:g} s, {starts} starts (m)",
        "mujoco": float(dx_mj.mean()),
        "reference": float(dx_ref.mean()),
        "ratio": ratio,
        "se": float((dx_mj - dx_ref).std(ddof=1) / math.sqrt(starts)),
        "start_ratios": [float(x) for x in (np.min(dx_mj / dx_ref), np.max(dx_mj / dx_ref))],
        "grips": grips,
        "bound": f"ratio of the means in {list(RATIO_BOUNDS)}",
        "ok": bool(np.sign(dx_mj.mean()) == np.sign(dx_ref.mean()) and RATIO_BOUNDS[0] <= ratio <= RATIO_BOUNDS[1]),
    }


def body_forces_at_random_state(
    task: str, n_segments: int, lever: str, seed: int, ref_lever: str = "paper"
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's generalized forces under `SimOptions.ts_lever = lever` (passive, actuators and
    the lever's addition) and the reference's forces under `ref_lever` mapped through the
    segments' Jacobians, (nv,) each, at one random state: bent, links 45 to 85 mm, turned,
    moving, random RTTS targets; no gravity, contact or grip."""
    from sensecpg_mj.lever import PaperLever

    rng = np.random.default_rng(seed)
    spec = task_spec(task, n_segments=n_segments, sim={"ts_lever": lever}, body={"g": 0.0})
    b, ceiling = spec.config.body, spec.config.terrain.kind == "ceiling"
    m = mujoco.MjModel.from_xml_string(spec.xml())
    d = mujoco.MjData(m)
    lay = Layout.from_model(m, spec.config)
    d.qpos[lay.bend_qpos] = rng.uniform(-1.0, 1.0, b.n_rtts)
    d.qpos[lay.link_qpos] = rng.uniform(-0.025, 0.015, n_segments - 1)
    d.qpos[lay.root_pitch] = rng.uniform(-0.6, 0.6)
    d.qvel[:] = rng.normal(0.0, 0.5, m.nv)
    d.ctrl[lay.rtts_actuator] = rng.uniform(b.theta_min, b.theta_max, b.n_rtts)
    d.ctrl[lay.damper_x] = 0.0
    if lever == "paper":
        d.qfrc_applied[:] = PaperLever(lay).forces(d.qpos[None], d.qvel[None], d.ctrl[None])[0]
    mujoco.mj_forward(m, d)
    q_mj = d.qfrc_passive + d.qfrc_actuator + d.qfrc_applied
    jac, rows = np.zeros((3, m.nv)), []
    for body in lay.segment_body:
        mujoco.mj_jacBody(m, d, jac, None, body)
        rows.append(jac[[0, 2]].copy())
    vel = np.array([j @ d.qvel for j in rows])
    pos = d.xpos[lay.segment_body][:, [0, 2]]
    s = -1.0 if ceiling else 1.0  # the reference's z is measured from the substrate
    ref = PointMassModel(spec.config, 1, lever=ref_lever)
    ref.x, ref.vx = pos[None, :, 0], vel[None, :, 0]
    ref.z = (spec.config.terrain.ceiling_height - pos[:, 1] if ceiling else pos[:, 1])[None]
    ref.vz = s * vel[None, :, 1]
    ref.targets = d.ctrl[lay.rtts_actuator][None].copy()
    ref.gripping[...] = False  # no gripper and no substrate: the body's own forces
    fx, fz = ref._forces(ref._x, ref._z, ref._vx, ref._vz, np.zeros((1, n_segments), bool))[:2]
    q_ref = sum(j.T @ np.array([fx[0, i], s * fz[0, i]]) for i, j in enumerate(rows))
    return q_mj, q_ref


SENSOR_GROUPS = {"T_s": "RTTS torque", "F_gx": "gripper x tension", "F_gz": "gripper z tension"}

SENSOR_SETTLE_STEPS = 4
"""Control steps around each touch-down and each grip's onset (in either model: from the
step before to this many after) left out of the sensor comparison of open-loop waves. The
reference stops a landing segment at once (its contact clamps z and zeroes the downward
speed, so its neighbours' link dampers jerk the gripping segments' z tensions by up to 1 N
in that step) and freezes a gripping segment's z at once; MuJoCo's soft contact stops it over
a few milliseconds, a few millimetres deep, and its hold then brings a segment that grips as
it lands to its held height over a few tens of milliseconds, the z tensions of it and its
gripping neighbours swinging by up to about 1 N meanwhile (docs/DECISIONS.md, "The
gripper"). What a gripper passes inside those windows is compared as an impulse
(`_largest_window_impulse`)."""

ONSET_IMPULSE_FACTOR = 1.5
"""Open-loop waves: the largest z impulse a gripper passes in one settling window
(`_largest_window_impulse`) agrees within this factor either way. Measured 0.79 to 1.03 over
the four `SENSOR_GAITS` at 0.5 and 1 ms and on 0.2.5's numerics, 27 to 89 with the hold
fighting the contact (docs/DECISIONS.md, "The gripper's onset is compared as an impulse")."""

SENSOR_BOUNDS = {"T_s": 0.1, "F_gx": 0.2, "F_gz": 0.3}
"""Open-loop waves, outside the settling windows: the largest RMS difference of a channel's
time series between the two models, as a fraction of its group's RMS in the reference (the
group: the N-2 RTTS torques, the N x tensions or the N z tensions; a group's scale, because
a channel that the wave barely loads, such as the middle gripper's, has no scale of its
own). Why these bounds: the gaits agree to 1 % with the grips in the same sequence, so the
torques, set by the bending, agree to a few per cent of their scale; the tensions differ
where a grip begins or ends a control step apart in the two models (a grip's onset waits for
a touch-down, which MuJoCo's soft contact can shift by 0.01 s): a release a step early
drops a tension that the other model still reads, for one step. The mean of every channel
must also agree within `SENSOR_MEAN_BOUND` of the group's RMS. Reading F_gz with the hold
fighting the contact (`hold_clearance=None`, sensecpg-mj 0.1) misses both by far."""

SENSOR_MEAN_BOUND = 0.1


def _sensor_groups(names: list[str]) -> dict[str, np.ndarray]:
    return {g: np.array([i for i, n in enumerate(names) if n.startswith(g)]) for g in SENSOR_GROUPS}


def _quiet(rec: dict) -> np.ndarray:
    """(T, starts) True outside the settling windows of touch-downs and grip onsets."""
    starts = rec["gripping"].shape[1]
    return ~np.stack(
        [
            _settling(rec["touching"][:, c], SENSOR_SETTLE_STEPS)
            | _settling(rec["gripping"][:, c], SENSOR_SETTLE_STEPS)
            for c in range(starts)
        ],
        axis=1,
    )


def closed_loop_samples(rec: dict, names: list[str]) -> list[np.ndarray]:
    """Each sensor channel's samples outside the settling windows of touch-downs and grip
    onsets (`SENSOR_SETTLE_STEPS`), pooled over the starts of a run's record (the gate takes
    their percentiles start by start: `start_percentiles`)."""
    quiet = _quiet(rec)
    ms = rec["mechanosensors"]
    return [ms[:, :, i][quiet] for i in range(len(names))]


def start_percentiles(rec: dict, names: list[str]) -> np.ndarray:
    """(starts, channels, 2): each start's 10th and 90th percentiles of each sensor channel,
    over its samples outside the settling windows (`closed_loop_samples`, start by start)."""
    quiet = _quiet(rec)
    ms = rec["mechanosensors"]
    out = np.full((quiet.shape[1], len(names), 2), np.nan)
    for c in range(quiet.shape[1]):
        if quiet[:, c].any():
            out[c] = np.percentile(ms[:, c][quiet[:, c]], [10, 90], axis=0).T
    return out


def _spread_difference(a: np.ndarray, b: np.ndarray) -> float:
    """The larger difference of the 10th and the 90th percentiles of two channels' samples."""
    return float(np.abs(np.percentile(a, [10, 90]) - np.percentile(b, [10, 90])).max())


def _start_spread_difference(pa: np.ndarray, pb: np.ndarray) -> tuple[float, float]:
    """Two models' (starts, 2) percentiles of one channel: the larger difference of their
    means over the starts, and its ratio to the standard error of that difference."""
    d = np.nanmean(pa, axis=0) - np.nanmean(pb, axis=0)
    n = np.sum(~np.isnan(pa[:, 0]))
    se = np.sqrt((np.nanvar(pa, axis=0, ddof=1) + np.nanvar(pb, axis=0, ddof=1)) / max(n, 1)) if n > 1 else 0 * d
    k = int(np.argmax(np.abs(d)))
    return float(abs(d[k])), float(abs(d[k]) / se[k]) if se[k] > 0 else math.inf


def _settling(events: np.ndarray, steps: int) -> np.ndarray:
    """(T,) True from the control step before any segment's event (a rising edge of the (T, N)
    bools: a touch-down or a grip's onset) to `steps` steps after it."""
    g = np.asarray(events, dtype=bool)
    onset = np.zeros(len(g), dtype=bool)
    onset[1:] = (g[1:] & ~g[:-1]).any(axis=1)
    out = onset.copy()
    out[:-1] |= onset[1:]
    for k in range(1, steps):
        out[k:] |= onset[:-k]
    return out


def _largest_window_impulse(f: np.ndarray, windows: np.ndarray, dt: float) -> float:
    """The largest |sum of f dt| over one run of consecutive True steps of `windows` (T,), of
    any channel of f (T, K), N s: the impulse a gripper passes while a touch-down or a grip
    settles. Not the largest sample: there the reference's contact stops a landing segment
    within one substep and MuJoCo's soft one over about a millisecond, so a force sampled
    every control step catches that jerk, or not, by where the sample falls (the reference's
    largest |F_gz| on Table 1's lag-0.5 wave is 1.90 N, one sample as a neighbour lands,
    where MuJoCo's reads 0.36 N, and on condition A's the other way round). The momentum it
    passes does not depend on how fast the contact stops it (docs/DECISIONS.md, "The
    gripper's onset")."""
    steps = np.flatnonzero(windows)
    if not len(steps):
        return 0.0
    runs = np.split(steps, np.flatnonzero(np.diff(steps) > 1) + 1)
    return float(max(np.abs(f[run].sum(axis=0)).max() for run in runs) * dt)


def sensors(task: str, lag: float, seconds: float = 10.0, sim: dict | None = None) -> dict:
    """An open-loop wave in both models: each sensor channel's time series against the
    reference's (`SENSOR_BOUNDS`), outside the windows in which a new grip settles
    (`SENSOR_SETTLE_STEPS`); `onset_impulse_F_gz` is the largest z impulse a gripper passes
    in one of those windows (`_largest_window_impulse`), in each model. `sim` changes
    MuJoCo's numerics (a negative control)."""
    spec = task_spec(task, time_limit=seconds, sim=sim)
    phases = waves.travelling_wave(spec.config.body, lag=lag)
    mj = Engine(spec, 1, threads=1).run(np.zeros(spec.action_size), phases=phases, record=True).record
    ref = PointMassModel(spec.config, 1).run(np.zeros(spec.action_size), spec.n_control_steps, phases=phases)
    a, b = mj["mechanosensors"][:, 0], ref["mechanosensors"][:, 0]
    settling = np.zeros(spec.n_control_steps + 1, dtype=bool)
    for rec in (mj, ref):
        for key in ("touching", "gripping"):
            settling |= _settling(rec[key][:, 0], SENSOR_SETTLE_STEPS)
    keep = ~settling
    names = spec.sensor_names
    channels, worst = [], {}
    for group, idx in _sensor_groups(names).items():
        scale = float(np.sqrt(np.mean(b[:, idx] ** 2)))
        for i in idx:
            rms = float(np.sqrt(np.mean((a[keep, i] - b[keep, i]) ** 2))) / scale
            mean = abs(float(a[:, i].mean() - b[:, i].mean())) / scale
            channels.append(
                {
                    "sensor": names[i],
                    "rms_difference": rms,
                    "mean_difference": mean,
                    "ok": rms <= SENSOR_BOUNDS[group] and mean <= SENSOR_MEAN_BOUND,
                }
            )
            worst[group] = max(worst.get(group, 0.0), rms)
    gz = _sensor_groups(names)["F_gz"]
    impulse = {
        "mujoco": _largest_window_impulse(a[:, gz], settling, spec.config.sim.control_dt),
        "reference": _largest_window_impulse(b[:, gz], settling, spec.config.sim.control_dt),
    }
    label = f"sensors {task} lag {lag}" + (" " + ",".join(f"{k}={v}" for k, v in sim.items()) if sim else "")
    return {
        "name": label,
        "quantity": "worst RMS difference / group RMS",
        "mujoco": max(worst.values()),
        "reference": 0.0,
        "worst": worst,
        "channels": channels,
        "settling_fraction": float(settling.mean()),
        "onset_impulse_F_gz": impulse,
        "bound": f"per group {SENSOR_BOUNDS}, means within {SENSOR_MEAN_BOUND}, "
        f"onset impulses within a factor of {ONSET_IMPULSE_FACTOR}",
        "ok": all(c["ok"] for c in channels)
        and impulse["reference"] / ONSET_IMPULSE_FACTOR
        <= impulse["mujoco"]
        <= ONSET_IMPULSE_FACTOR * impulse["reference"],
    }


SENSOR_GAITS = (("crawl", 0.5), ("crawl", 1.0), ("condition_a", 1.0), ("condition_b", 1.57))

# -- the closed loop -------------------------------------------------------------------------
CLOSED_LOOP_SECONDS = 20.0

CLOSED_LOOP_RUNS = (
    "results-v0.2/crawl-sense/seed0",
    "results-v0.2/crawl-local/seed0",
    "results-v0.2/crawl-kuramoto/seed0",
    "results-v0.2/step-sense/seed0",
    "results-v0.2/step-local/seed0",
    "results-v0.2/step-kuramoto/seed0",
    "results-v0.2/condition-a/seed0",
    "results-v0.2/condition-b/seed0",
    "results-v0.2/ground/seed0",
    "results-v0.2/ceiling/seed0",
)
"""The trained controllers of the closed-loop gate: SenseCPG, LocalSenseCPG and Kuramoto on
`crawl` and `climb_step`, and SenseCPG on the bodies A, B, the ground and the ceiling (whose
gripper tensions point the other way), each trained on the fixed model (the step's on 0.2.1,
whose edge follows Eq. 14). Controllers trained on 0.1 are no test of it: tuned to 0.1's
sensors, 0.1's `step-sense` seed 0 switches on its grips so hard that the two models' bodies
part by 5 mm within 0.02 to 2.5 s of most starts, with 0.1's 3-D grip spring or with today's
(ratio 2.2 either way)."""

GRIP_DUTY_BOUND = 0.1
"""Closed loop: each segment's fraction of the time gripping may differ by this much."""
CLOSED_SENSOR_MEAN_BOUND = 2 * SENSOR_MEAN_BOUND
CLOSED_SENSOR_BOUNDS = {group: 2 * bound for group, bound in SENSOR_BOUNDS.items()}
"""Closed loop: each channel's mean over the run may differ by `CLOSED_SENSOR_MEAN_BOUND`, and
its 10th and 90th percentiles outside the settling windows of touch-downs and grip onsets
(`SENSOR_SETTLE_STEPS`, each model its own), taken start by start and averaged over the
starts (`start_percentiles`), by these, as fractions of its group's RMS in the reference, or
by up to `CLOSED_LOOP_SE` standard errors of their difference over the starts, as the
displacements. Pooled over the starts, a gripper channel's 10th percentile is ill-
conditioned: the channel is zero while its segment does not grip, and where it grips a sixth
of the time the percentile sits near the edge between that zero and the grip's tail, so that
grips a little different in a few starts move it by most of the channel's scale
(LocalSenseCPG's segment 1: 0.6 of its scale pooled, 0.30 averaged over the starts, `python
train/gate_channels.py results-v0.2/crawl-local/seed0`). Closed-loop trajectories are not
compared step by step: a controller that switches on its sensors amplifies the models' small
differences (a grip's onset a control step apart) into a phase offset that grows over the
cycles, so the two series drift apart in time while describing the same gait. Their
statistics, which describe the gait, must agree; the bounds are twice the open-loop waves'
(`SENSOR_MEAN_BOUND`, `SENSOR_BOUNDS`), for that drift."""


CLOSED_LOOP_SE = 2.0
"""Closed loop: the mean displacements also agree when their difference is within this many
standard errors (of the difference, over the starts). A controller whose gait is chaotic
(condition B's flips: its starts move -0.4 to +0.7 m in 20 s in either model) gives means
near zero whose ratio measures noise; for a periodic gait the standard error is a fraction
of a millimetre, and the ratio bound decides."""

CLOSED_LOOP_STARTS = 32
"""Closed loop: the starts compared, the run's own and ones whose initial phases are jittered
by up to `PHASE_JITTER`. A gait that climbs a step, or switches on its sensors, can branch on
a small difference (the body gets over the edge, or falls back), so one trajectory of each
model is a sample, not a measurement; the means over these starts are compared. Eight
starts were too few on the step: which of them climbed decided the verdict (LocalSenseCPG's
step row at 0.5 ms failed on 8 starts, its gripper tensions 0.73 of their scale and 2.6
standard errors apart, and passed on 32, 0.42). The reference's side costs little: the
compiled Verlet engine gives the NumPy definition's records to the bit."""
PHASE_JITTER = 0.05
"""rad: the largest change of an initial phase between the gate's starts."""


def _starts(spec, n: int, seed: int = 0) -> np.ndarray:
    b = spec.config.body
    phases = np.concatenate([np.full(b.n_rtts, b.rtts_phase0), np.full(b.n_segments, b.gripper_phase0)])
    jitter = np.random.default_rng(seed).uniform(-PHASE_JITTER, PHASE_JITTER, (n, b.n_oscillators))
    jitter[0] = 0.0  # the run's own start
    return phases + jitter


MODEL_0_2_5 = {"ts_lever": "link", "coulomb": "contact", "timestep": 0.001}
"""MuJoCo's numerics of 0.2.5 on the 5-segment bodies (the hinges' lever, the contact's
Coulomb friction, 1 ms with 2 ms contacts), which the studies of that model pin so that
their committed outputs stay what their commands print (train/*_study.py)."""


def today_numerics(spec):
    """`spec` with today's default SimOptions (its own control step kept): a trained run's
    body and task in the MuJoCo model as it is now."""
    from sensecpg_mj.config import SimOptions

    sim = SimOptions(control_dt=spec.config.sim.control_dt)
    return dataclasses.replace(spec, config=dataclasses.replace(spec.config, sim=sim))


def closed_loop_compare(
    run_path,
    params: str = "mu",
    seconds: float = CLOSED_LOOP_SECONDS,
    sim: dict | None = None,
    starts: int = CLOSED_LOOP_STARTS,
    mujoco_body: dict | None = None,
) -> dict:
    """One trained controller closed loop in both models, from the same `starts` starts
    (`CLOSED_LOOP_STARTS`): the ratio of the mean displacements (`RATIO_BOUNDS`), each
    segment's grip duty (`GRIP_DUTY_BOUND`), and each sensor channel's mean, pooled over the
    starts, and its percentiles, start by start (`CLOSED_SENSOR_BOUNDS`). The gate checks today's MuJoCo model:
    the run's body, terrain, control step and controller with today's numerics
    (`today_numerics`), not the ones the run was trained with, which its config.json keeps
    for its own evaluation. `sim` then changes MuJoCo's numerics, and `mujoco_body` MuJoCo's
    body alone (a diagnosis: the reference keeps the run's body)."""
    from sensecpg_mj.controllers import make_controller
    from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
    from sensecpg_mj.training.run import RunFolder

    run = RunFolder(run_path)
    config = run.read_config()
    theta = final_mu(run)[0] if params == "mu" else run.load_params("best.npz")[0]
    spec = today_numerics(evaluation_spec(config, seconds))
    if sim:
        spec = dataclasses.replace(spec, config=spec.config.with_overrides(sim=sim))
    policy = make_controller(config["controller"], spec).policy(np.repeat(theta[None], starts, axis=0))
    phases = _starts(spec, starts)
    mj_spec = spec
    if mujoco_body:
        mj_spec = dataclasses.replace(spec, config=spec.config.with_overrides(body=mujoco_body))
    mj = Engine(mj_spec, starts, threads=1).run(policy, record=True, phases=phases).record
    # the reference's explicit Verlet sub-steps, compiled: the NumPy definition's records to the
    # bit (`tests/test_validation.py`), some twenty times faster
    ref = PointMassEngine(spec, starts, integrator="verlet").run(policy, record=True, phases=phases).record
    dx_mj = mj["middle_x"][-1] - mj["middle_x"][0]
    dx_ref = ref["middle_x"][-1] - ref["middle_x"][0]
    m_mj, m_ref = float(dx_mj.mean()), float(dx_ref.mean())
    ratio = m_mj / m_ref if m_ref else math.nan
    duty_mj, duty_ref = mj["gripping"].mean(axis=(0, 1)), ref["gripping"].mean(axis=(0, 1))
    grips_ok = bool(np.abs(duty_mj - duty_ref).max() <= GRIP_DUTY_BOUND)
    names = spec.sensor_names
    a, b = (rec["mechanosensors"].reshape(-1, len(names)) for rec in (mj, ref))
    pa, pb = start_percentiles(mj, names), start_percentiles(ref, names)
    worst = {"mean": 0.0, "spread": 0.0, "spread_se": 0.0}
    sensors_ok = True
    for group, idx in _sensor_groups(names).items():
        scale = max(float(np.sqrt(np.mean(b[:, idx] ** 2))), 1e-12)
        for i in idx:
            mean = abs(float(a[:, i].mean() - b[:, i].mean())) / scale
            spread, in_se = _start_spread_difference(pa[:, i], pb[:, i])
            spread /= scale
            worst["mean"] = max(worst["mean"], mean)
            if spread > worst["spread"]:
                worst["spread"], worst["spread_se"] = spread, in_se
            # as for the displacement: within the bound, or within CLOSED_LOOP_SE standard
            # errors of the difference over the starts (a branching gait's starts are samples)
            spread_ok = spread <= CLOSED_SENSOR_BOUNDS[group] or in_se <= CLOSED_LOOP_SE
            sensors_ok &= mean <= CLOSED_SENSOR_MEAN_BOUND and spread_ok
    # a chaotic closed loop's starts are samples: its mean displacements agree when they are
    # within CLOSED_LOOP_SE standard errors of their difference (docs/DECISIONS.md)
    se = float(np.sqrt((dx_mj.var(ddof=1) + dx_ref.var(ddof=1)) / starts)) if starts > 1 else 0.0
    within_noise = abs(m_mj - m_ref) <= CLOSED_LOOP_SE * se
    ratio_ok = bool(within_noise or (np.sign(m_mj) == np.sign(m_ref) and RATIO_BOUNDS[0] <= ratio <= RATIO_BOUNDS[1]))
    return {
        "run": str(run_path),
        "controller": config["controller"],
        "task": spec.name,
        "mujoco_m": m_mj,
        "reference_m": m_ref,
        "ratio": ratio,
        "starts": starts,
        "mujoco_m_per_start": [float(v) for v in dx_mj],
        "reference_m_per_start": [float(v) for v in dx_ref],
        "displacement_se": se,
        "grip_duty_difference": float(np.abs(duty_mj - duty_ref).max()),
        "sensor_mean_difference": worst["mean"],
        "sensor_spread_difference": worst["spread"],
        "sensor_spread_in_se": worst["spread_se"],
        "grips_ok": grips_ok,
        "sensors_ok": bool(sensors_ok),
        "ok": bool(ratio_ok and grips_ok and sensors_ok),
    }


def closed_loop_gate(
    runs=CLOSED_LOOP_RUNS,
    seconds: float = CLOSED_LOOP_SECONDS,
    log=print,
    sim: dict | None = None,
    mujoco_body: dict | None = None,
) -> list[dict]:
    """`closed_loop_compare` for each run; prints one row each."""
    rows = []
    log(
        f"{'run':<36} {'controller':<9} {'task':<12} {'mujoco':>8} {'reference':>9} {'ratio':>6} {'se':>6} "
        f"{'duty':>5} {'mean':>5} {'p10-90':>6} {'in se':>5}  ok"
    )
    for run in runs:
        r = closed_loop_compare(run, seconds=seconds, sim=sim, mujoco_body=mujoco_body)
        rows.append(r)
        log(
            f"{r['run']:<36} {r['controller']:<9} {r['task']:<12} {r['mujoco_m']:>+8.3f} {r['reference_m']:>+9.3f} "
            f"{r['ratio']:>6.3f} {r['displacement_se']:>6.3f} {r['grip_duty_difference']:>5.3f} "
            f"{r['sensor_mean_difference']:>5.3f} "
            f"{r['sensor_spread_difference']:>6.3f} {min(r['sensor_spread_in_se'], 99.9):>5.1f}  "
            f"{'OK' if r['ok'] else 'FAIL'}"
        )
    return rows


PITFALLS = {
    "reference damps the full relative velocity": ({}, {"damping": "full"}),
    "reference without the viscous term": ({}, {"viscous": False}),
    "reference holds a gripping z with the x spring": ({}, {"grip_z": "spring"}),
    "MuJoCo segments roll (collision sphere of r_seg)": ({"contact_radius": 0.0349}, {}),
}


def wave_displacements(
    task: str, lag: float, seconds: float = 10.0, sim: dict | None = None, reference: dict | None = None
) -> tuple[float, float]:
    """(MuJoCo, reference) displacement of the middle segment under an open-loop wave;
    `sim` changes MuJoCo's numerics and `reference` the point-mass model's options (a
    pitfall put back)."""
    spec = task_spec(task, time_limit=seconds, sim=sim)
    phases = waves.travelling_wave(spec.config.body, lag=lag)
    dx_mj = float(Engine(spec, 1, threads=1).run(np.zeros(spec.action_size), phases=phases).returns[0])
    ref = PointMassModel(spec.config, 1, **(reference or {})).run(
        np.zeros(spec.action_size), spec.n_control_steps, phases=phases
    )
    return dx_mj, float(ref["middle_x"][-1, 0] - ref["middle_x"][0, 0])


def pitfalls(seconds: float = 10.0, log=print) -> list[dict]:
    """The displacement ratio of each gait when one known fidelity pitfall is put back:
    the evidence that RATIO_BOUNDS is tight enough to catch each of them."""
    rows = []
    for label, (sim, ref_kw) in PITFALLS.items():
        ratios, moved = [], []
        for task, lag in GAITS:
            dx_mj, dx_ref = wave_displacements(task, lag, seconds, sim, ref_kw)
            ratios.append(dx_mj / dx_ref if dx_ref else math.nan)
            moved.append((dx_mj, dx_ref))
        caught = [not (RATIO_BOUNDS[0] <= r <= RATIO_BOUNDS[1]) for r in ratios]
        rows.append(
            {
                "pitfall": label,
                "ratios": ratios,
                "displacements": moved,
                "caught_by": [f"{t} {lag}" for (t, lag), c in zip(GAITS, caught) if c],
            }
        )
        log(f"{label:<50} ratios {[round(r, 3) for r in ratios]}  outside the bound: {sum(caught)}/{len(GAITS)}")
        log(f"{'':<50} (MuJoCo, reference) displacements {[(round(a, 4), round(b, 4)) for a, b in moved]}")
    return rows


def closed_loop(run_path, params: str = "best", seconds: float = 20.0, damping: str | None = None) -> dict:
    """A run's trained controller (`params`: "mu" or "best") for `seconds` on its own task in
    MuJoCo and in the point-mass model: per model the middle segment's displacement, the
    highest a segment's centre rose above its rest height r_seg (over the body, and per
    segment from the tail, segment 0, to the head), the fraction of the time
    the body was turned over, and the gait type (`sensecpg_mj.gait`). `damping`, if given,
    replaces the body's intersegment damper (`BodyConfig.seg_damping`) in both models:
    "axial" (the paper's Kelvin-Voigt element) or "full" (the whole relative velocity, as
    the authors' code does)."""
    from sensecpg_mj import gait as gait_lib
    from sensecpg_mj.controllers import make_controller
    from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
    from sensecpg_mj.training.run import RunFolder

    if params not in ("mu", "best"):
        raise ValueError(f"params must be 'mu' or 'best', got {params!r}")
    run = RunFolder(run_path)
    config = run.read_config()
    theta = final_mu(run)[0] if params == "mu" else run.load_params("best.npz")[0]
    spec = evaluation_spec(config, seconds)
    if damping is not None:
        body = dataclasses.replace(spec.config.body, seg_damping=damping)
        spec = dataclasses.replace(spec, config=dataclasses.replace(spec.config, body=body))
    if spec.config.terrain.kind != "flat":
        raise ValueError(
            f"{run.path} is on {spec.config.terrain.kind!r} terrain; the closed-loop comparison "
            "reads heights above flat ground"
        )
    policy = make_controller(config["controller"], spec).policy(theta)
    mj = Engine(spec, 1, threads=1).run(policy, record=True).record
    # The reference's observation has the CPG's fields, so the policy reads it as it reads MuJoCo's.
    ref = PointMassModel(spec.config, 1).run(
        lambda obs: policy(cpg_lib.Observation(**obs, copies=np.array([0]))), spec.n_control_steps
    )
    body = spec.config.body
    out = {"run": str(run_path), "params": params, "seconds": seconds, "seg_damping": spec.config.body.seg_damping}
    for name, rec in (("mujoco", mj), ("reference", ref)):
        pos = rec["positions"][:, 0]
        dx = float(rec["middle_x"][-1, 0] - rec["middle_x"][0, 0])
        rise = pos[:, :, 1].max(axis=0) - body.r_seg  # per segment, tail first
        out[name] = {
            "displacement_m": dx,
            "highest_rise_m": float(rise.max()),
            "highest_rise_per_segment_m": [float(z) for z in rise],
            "turned_over_fraction": gait_lib.turned_over_fraction(pos),
            "flight_fraction": gait_lib.flight_fraction(rec["touching"][:, 0]),
            "gait_type": gait_lib.gait_type(rec["touching"][:, 0], dx, body.body_length, pos),
        }
    return out


SIZES = (5, 20, 40, 80)
"""The body sizes that `sizes` compares the engines at: the paper's 5, 40 and 80, and 20."""
SIZE_LAGS = (0.5, 1.0)
SIZE_FEEDBACK_COPIES = 8
"""Copies of the random-feedback closed loop whose mean displacement `sizes` compares."""


def sizes(seconds: float = 10.0, segments=SIZES, log=print) -> list[dict]:
    """The MuJoCo engine against the compiled point-mass engine at every size, on the
    many-segment task's body (Table 1, flat ground): the open-loop travelling waves of
    SIZE_LAGS, and a closed loop with the benchmark's random linear feedback from the
    sensors (SIZE_FEEDBACK_COPIES copies, waves of lags 0.3 to 1.5), each a displacement
    ratio within RATIO_BOUNDS. A random-feedback body is chaotic, so its copies part one by
    one; their mean is what the two engines must share (`docs/measurements/validate_sizes.txt`:
    within 3.6 % open loop at every size, 0.96 to 1.10 closed loop)."""
    from sensecpg_mj import bench
    from sensecpg_mj.pointmass_engine import PointMassEngine

    rows = []
    for n in segments:
        spec = task_spec("crawl", n_segments=n, time_limit=seconds)
        zero = np.zeros(spec.action_size)
        cases = [(f"wave lag {lag}", zero, waves.travelling_wave(spec.config.body, lag=lag), 1) for lag in SIZE_LAGS]
        p = SIZE_FEEDBACK_COPIES
        lags = np.linspace(0.3, 1.5, p)
        phases = np.stack([waves.travelling_wave(spec.config.body, lag=lag) for lag in lags])
        cases.append(("random feedback", bench._policy(spec, p, 0), phases, p))
        for label, policy, ph, copies in cases:
            a = Engine(spec, copies, threads=1).run(policy, phases=ph).returns
            b = PointMassEngine(spec, copies).run(policy, phases=ph).returns
            ratio = float(a.mean() / b.mean()) if b.mean() else math.nan
            ok = bool(np.isfinite(a).all() and np.isfinite(b).all() and RATIO_BOUNDS[0] <= ratio <= RATIO_BOUNDS[1])
            rows.append(
                {
                    "N": n,
                    "gait": label,
                    "copies": copies,
                    "mujoco_m": float(a.mean()),
                    "pointmass_m": float(b.mean()),
                    "ratio": ratio,
                    "ok": ok,
                }
            )
            log(
                f"N={n:<3} {label:<16} mujoco {a.mean():+.4f} m  point-mass {b.mean():+.4f} m  ratio {ratio:.3f}  "
                f"{'ok' if ok else 'FAIL'}"
            )
    return rows


def run_all(seconds: float = 10.0, log=print, damping: str | None = None, sim: dict | None = None) -> list[dict]:
    """Every check; `damping` ("axial" or "full") sets the intersegment damper of both
    models in the gait comparisons (default: each body's own, axial), and `sim` MuJoCo's
    numerics in the gaits and the sensor checks (the elementary checks keep their own)."""
    results = []
    for f in (rest, relaxation, rtts_step, grip_pull, grip_lift):
        results.append(f())
        _row(results[-1], log)
    extra = {} if damping is None else {"seg_damping": damping}
    for task, lag in GAITS:
        results.append(gait(task, lag, seconds, body=extra or None, sim=sim))
        _row(results[-1], log)
    for task, lag in GAITS_NO_GRIP:
        results.append(gait_without_grips(task, lag, seconds, body=extra or None, sim=sim))
        _row(results[-1], log)
    if damping is None:
        for task, lag in SENSOR_GAITS:
            results.append(sensors(task, lag, seconds, sim=sim))
            _row(results[-1], log)
    return results


def _fmt(v) -> str:
    return f"{v:+.4g}" if isinstance(v, float) else str(v)


def _row(r: dict, log) -> None:
    extra = ""
    if "start_ratios" in r:
        lo, hi = r["start_ratios"]
        extra = f"ratio {r['ratio']:.3f}; se {r['se']:.4f} m; start by start {lo:.2f} to {hi:.2f}"
    elif "ratio" in r:
        extra = (
            f"ratio {r['ratio']:.3f}; {r['grips']} grips, same sequence {r['same_grip_sequence']}, "
            f"onsets within {r['max_onset_difference_s']:.2f} s, releases within "
            f"{r['max_release_difference_s']:.2f} s"
        )
    elif "analytic" in r:
        extra = f"analytic {_fmt(r['analytic'])}"
    elif "worst" in r:
        extra = "worst per group " + ", ".join(f"{k} {v:.3f}" for k, v in r["worst"].items())
        if "onset_impulse_F_gz" in r:
            i = r["onset_impulse_F_gz"]
            extra += f"; onset impulse F_gz {i['mujoco']:.4f} against {i['reference']:.4f} N s"
    elif "max_difference" in r:
        extra = f"max difference {r['max_difference']:.4f}"
    log(
        f"{r['name']:<26} {r['quantity']:<36} mujoco {_fmt(r['mujoco']):>10}  reference {_fmt(r['reference']):>10}"
        f"  {'OK  ' if r['ok'] else 'FAIL'}  {extra}"
    )


def _strict_json(x) -> str:
    """One strict JSON line (NaN and inf as null)."""
    from sensecpg_mj.training.run import json_safe

    return json.dumps(json_safe(x), allow_nan=False)


GATE_FIELDS = ("run", "controller", "task", "mujoco_m", "reference_m", "ratio", "sensors_ok", "grips_ok", "ok")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m sensecpg_mj.validate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=10.0, help="length of the gait comparisons (default 10)")
    parser.add_argument("--json", action="store_true", help="also print the results as one JSON line")
    parser.add_argument(
        "--pitfalls",
        action="store_true",
        help="instead, show how far each known fidelity pitfall moves the gait ratios",
    )
    parser.add_argument(
        "--closed-loop",
        nargs="*",
        metavar="RUN",
        default=None,
        help="instead, the closed-loop gate: trained controllers (run folders; default: "
        "the gate's list, CLOSED_LOOP_RUNS) in both models for 20 s (--seconds)",
    )
    parser.add_argument(
        "--run",
        metavar="RUN",
        help="instead, run this run folder's trained controller closed loop in both models "
        "(flat-ground tasks; --seconds, default 10)",
    )
    parser.add_argument(
        "--sizes",
        action="store_true",
        help="instead, the MuJoCo engine against the compiled point-mass engine at N = 5, 20, 40 and 80, "
        "open loop and with random feedback (needs the .[fast] extra)",
    )
    parser.add_argument(
        "--params",
        choices=["mu", "best"],
        default="best",
        help="with --run: the final mu (checkpoint, else mu.npz) or best.npz (default)",
    )
    parser.add_argument(
        "--damping",
        choices=list(SEG_DAMPING),
        default=None,
        help="the intersegment damper of both models in the gait comparisons and --run: along "
        "the link (the paper's Kelvin-Voigt element) or on the full relative velocity (the "
        "authors' code); default: each body's own (axial unless a run set it)",
    )
    parser.add_argument(
        "--sim",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="with --closed-loop or the open-loop checks: change one of MuJoCo's SimOptions from today's, "
        "e.g. timestep=0.0005 (repeatable; contacts follow the timestep unless contact_timeconst is given)",
    )
    parser.add_argument(
        "--mujoco-body",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="with --closed-loop: a diagnosis, change one BodyConfig field in MuJoCo alone (the reference "
        "keeps the run's), e.g. eta_dynamic=0 (repeatable)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error("--seconds must be positive")
    if args.pitfalls and args.damping is not None:
        parser.error("--damping applies to the gait comparisons and --run, not to --pitfalls")
    if args.sim and (args.run or args.sizes or args.pitfalls):
        parser.error("--sim applies to --closed-loop and the open-loop checks")
    if args.mujoco_body and args.closed_loop is None:
        parser.error("--mujoco-body applies to --closed-loop")
    from sensecpg_mj.config import BodyConfig, SimOptions, parse_assignments

    try:
        sim = parse_assignments(SimOptions, args.sim, "--sim")
        body = parse_assignments(BodyConfig, args.mujoco_body, "--mujoco-body")
    except ValueError as e:
        parser.error(str(e))
    if args.closed_loop is not None:
        seconds = args.seconds if args.seconds != parser.get_default("seconds") else CLOSED_LOOP_SECONDS
        return _main_gate(parser, args.closed_loop or CLOSED_LOOP_RUNS, seconds, sim or None, body or None)
    if args.run:
        return _main_run(parser, args)
    if args.sizes:
        rows = sizes(args.seconds)
        print(_strict_json(rows))
        return 0 if all(r["ok"] for r in rows) else 1
    if args.pitfalls:
        rows = pitfalls(args.seconds)
        if args.json:
            print(_strict_json(rows))
        return 0
    results = run_all(args.seconds, damping=args.damping, sim=sim or None)
    if args.json:
        print(_strict_json(results))
    return 0 if all(r["ok"] for r in results) else 1


def _main_gate(
    parser: argparse.ArgumentParser, runs, seconds: float, sim: dict | None = None, body: dict | None = None
) -> int:
    """--closed-loop: the table, then the JSON line; exit 1 unless every row passes."""
    from sensecpg_mj.training.run import RunError

    try:
        rows = closed_loop_gate(runs, seconds, sim=sim, mujoco_body=body)
    except (RunError, ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    print(_strict_json([{k: r[k] for k in GATE_FIELDS} for r in rows]))
    return 0 if all(r["ok"] for r in rows) else 1


def _main_run(parser: argparse.ArgumentParser, args) -> int:
    """--run: one trained controller closed loop in both models, a line each."""
    from sensecpg_mj.training.run import RunError

    try:
        r = closed_loop(args.run, args.params, args.seconds, args.damping)
    except (RunError, ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    for name in ("mujoco", "reference"):
        m = r[name]
        print(
            f"{name:<10} displacement {m['displacement_m']:+.3f} m in {args.seconds:g} s, highest rise "
            f"{m['highest_rise_m']:.3f} m, turned over {100 * m['turned_over_fraction']:.1f} % of the time, "
            f"in flight {100 * m['flight_fraction']:.1f} %, "
            f"{m['gait_type']}; highest rise per segment, tail to head: "
            + " ".join(f"{z:.3f}" for z in m["highest_rise_per_segment_m"])
            + " m"
        )
    if args.json:
        print(_strict_json(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
