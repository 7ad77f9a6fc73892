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

`--run RUN` instead runs a trained controller (a run folder's mu.npz or best.npz)
closed loop in both models, each reading its own mechanosensors, and reports what
each body does (`closed_loop`). Closed-loop trajectories part ways within a few
cycles, so this is a description, with no bound: it tells whether a behaviour seen
in MuJoCo (for example a body that jumps and flips) also happens in the point-mass
model under the same parameters.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import mujoco
import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj import gaits, model as model_lib
from sensecpg_mj.config import SEG_DAMPING, BodyConfig, CaterpillarConfig
from sensecpg_mj.engine import Engine
from sensecpg_mj.layout import Layout
from sensecpg_mj.reference.pointmass import PointMassModel
from sensecpg_mj.suite.caterpillar import DataIO, task_spec

__all__ = ["rest", "relaxation", "rtts_step", "grip_pull", "grip_lift", "gait", "GAITS", "GAITS_NO_GRIP", "RATIO_BOUNDS",
           "PITFALLS", "wave_displacements", "pitfalls", "closed_loop", "run_all", "main"]

RATIO_BOUNDS = (0.8, 1.25)
"""Allowed ratio of MuJoCo's to the reference model's displacement in a gait. The
two models differ by design in how contact and friction are resolved (MuJoCo's soft
constraints against the paper's clamp-and-cancel rules), so the ratio is not 1; the
bound is tight enough that putting back three of the known fidelity pitfalls moves
some gait outside it (damping the full relative velocity, dropping the viscous
term, rolling segments); `python -m sensecpg_mj.validate --pitfalls` shows it. The
fourth, a springy z hold, changes the gaits by less than the bound and is tested
directly by `grip_lift` (docs/DECISIONS.md)."""

# (task, lag): the open-loop waves compared; all are periodic (not chaotic) in both
# models, as `python -m sensecpg_mj.stability --accuracy` shows.
GAITS = (("crawl", 0.5), ("crawl", 1.0), ("condition_a", 0.5), ("condition_a", 1.0), ("condition_b", 1.57))
# The same waves with the grippers off (theta_grip = -1: sin(phi) <= -1 holds only at
# phi = 3 pi / 2 exactly, where the travelling wave starts the tail's gripper, so that
# gripper holds for the first control step, 0.01 s, in both models, and none after):
# friction and contact alone, where the shared notes' prototypes differed by 2x.
NO_GRIP = {"theta_grip": -1.0}
GAITS_NO_GRIP = (("crawl", 0.5), ("crawl", 1.0))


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
        self.io = DataIO(self.d)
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
    return {"name": "rest", "quantity": "max drift in 5 s (m)", "mujoco": drift_mj, "reference": drift_ref,
            "bound": "both < 5e-4 m", "ok": drift_mj < 5e-4 and drift_ref < 5e-4}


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
    x0[link + 1:n] = stretch  # everything beyond the link moved out by `stretch`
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
    x[:, link + 1:] += stretch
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
    return {"name": "relaxation", "quantity": "1/e time of a 5 mm stretch (s)", "mujoco": tau["mujoco"],
            "reference": tau["reference"], "analytic": tau["analytic"],
            "max_error_vs_analytic": float(err), "bound": "both within 5 % of the stretch of the analytic curve",
            "ok": bool(err < 0.05)}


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
    return {"name": "rtts_step", "quantity": "bending angle after 0.3 s (rad)", "mujoco": float(th_mj[-1]),
            "reference": float(th_ref[-1]), "max_difference": diff,
            "bound": "curves within 0.05 rad (10 % of the step)", "ok": diff < 0.05}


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
    ok = all(abs(v - expect) < 0.05 * expect for v in (defl_mj, defl_ref)) and \
        all(abs(f + force) < 0.02 * force for f in (f_mj, f_ref))
    return {"name": "grip_pull", "quantity": "deflection under 0.05 N (m)", "mujoco": defl_mj, "reference": defl_ref,
            "analytic": expect, "F_gx": {"mujoco": f_mj, "reference": f_ref},
            "bound": "deflection within 5 % of F / k_grip, F_gx within 2 % of -F", "ok": ok}


def grip_lift(force: float = 0.5, seconds: float = 0.5) -> dict:
    """A gripping middle segment pulled away from the substrate by 0.5 N keeps its z."""
    body = _frozen_body(k_rtts=0.0)
    cfg = CaterpillarConfig(body=body)
    n, mid = body.n_segments, body.middle
    phases = _middle_grips(body)
    steps = int(round(seconds / cfg.sim.control_dt))
    mj = _Probe(cfg)
    mj.reset(phases)
    z0 = mj.positions()[mid, 1]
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
    ok = abs(lift_mj) < 2e-4 and abs(lift_ref) < 2e-4 and all(abs(f - expect) < 0.05 * abs(expect)
                                                                 for f in (fz_mj, fz_ref))
    return {"name": "grip_lift", "quantity": "z change under a 0.5 N lift (m)", "mujoco": lift_mj,
            "reference": lift_ref, "F_gz": {"mujoco": fz_mj, "reference": fz_ref, "expected": expect},
            "bound": "|z change| < 0.2 mm, F_gz within 5 % of -(F - m g)", "ok": ok}


def _grip_intervals(gripping: np.ndarray) -> list[list[tuple[int, int]]]:
    """Per segment, the [start, end) control-step intervals of its grips, from (T, N) bools."""
    g = np.vstack([np.zeros((1, gripping.shape[1]), bool), gripping.astype(bool),
                   np.zeros((1, gripping.shape[1]), bool)]).astype(int)
    d = np.diff(g, axis=0)
    out = []
    for j in range(gripping.shape[1]):
        starts, ends = np.flatnonzero(d[:, j] == 1), np.flatnonzero(d[:, j] == -1)
        out.append(list(zip(starts.tolist(), ends.tolist())))
    return out


def gait(task: str, lag: float, seconds: float = 10.0, body: dict | None = None) -> dict:
    """An open-loop travelling wave on flat ground in both models.

    The gripping sequences are the same when every segment makes the same number
    of grips in both models and each grip overlaps its counterpart; the timing
    differences of the onsets (which wait for a touch-down, so depend on the
    contact model) and releases (set by the phase alone) are reported.
    """
    spec = task_spec(task, time_limit=seconds, body=body)
    phases = gaits.travelling_wave(spec.config.body, lag=lag)
    mj = Engine(spec, 1, threads=1).run(np.zeros(spec.action_size), phases=phases, record=True)
    ref = PointMassModel(spec.config, 1).run(np.zeros(spec.action_size), spec.n_control_steps, phases=phases)
    g_mj, g_ref = mj.record["gripping"][:, 0], ref["gripping"][:, 0]
    iv_mj, iv_ref = _grip_intervals(g_mj), _grip_intervals(g_ref)
    same = all(len(a) == len(b) and all(sa < eb and sb < ea for (sa, ea), (sb, eb) in zip(a, b))
               for a, b in zip(iv_mj, iv_ref))
    pairs = [(p, q) for a, b in zip(iv_mj, iv_ref) for p, q in zip(a, b)]
    dt = spec.config.sim.control_dt
    onset = max((abs(p[0] - q[0]) for p, q in pairs), default=0) * dt
    release = max((abs(p[1] - q[1]) for p, q in pairs), default=0) * dt
    dx_mj = float(mj.returns[0])
    dx_ref = float(ref["middle_x"][-1, 0] - ref["middle_x"][0, 0])
    ratio = dx_mj / dx_ref if dx_ref else math.nan
    ok = same and np.sign(dx_mj) == np.sign(dx_ref) and RATIO_BOUNDS[0] <= ratio <= RATIO_BOUNDS[1]
    label = f"gait {task} lag {lag}" + (" " + ",".join(f"{k}={v}" for k, v in body.items()) if body else "")
    return {"name": label, "quantity": f"displacement in {seconds:g} s (m)", "mujoco": dx_mj,
            "reference": dx_ref, "ratio": ratio, "same_grip_sequence": bool(same),
            "grip_state_agreement": float((g_mj == g_ref).mean()), "grips": len(pairs),
            "max_onset_difference_s": onset, "max_release_difference_s": release,
            "bound": f"same grip sequence, same sign, ratio in {list(RATIO_BOUNDS)}", "ok": bool(ok)}


PITFALLS = {
    "reference damps the full relative velocity": ({}, {"damping": "full"}),
    "reference without the viscous term": ({}, {"viscous": False}),
    "reference holds a gripping z with the x spring": ({}, {"grip_z": "spring"}),
    "MuJoCo segments roll (collision sphere of r_seg)": ({"contact_radius": 0.0349}, {}),
}


def wave_displacements(task: str, lag: float, seconds: float = 10.0, sim: dict | None = None,
                       reference: dict | None = None) -> tuple[float, float]:
    """(MuJoCo, reference) displacement of the middle segment under an open-loop wave;
    `sim` changes MuJoCo's numerics and `reference` the point-mass model's options (a
    pitfall put back)."""
    spec = task_spec(task, time_limit=seconds, sim=sim)
    phases = gaits.travelling_wave(spec.config.body, lag=lag)
    dx_mj = float(Engine(spec, 1, threads=1).run(np.zeros(spec.action_size), phases=phases).returns[0])
    ref = PointMassModel(spec.config, 1, **(reference or {})).run(np.zeros(spec.action_size), spec.n_control_steps,
                                                                  phases=phases)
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
        rows.append({"pitfall": label, "ratios": ratios, "displacements": moved,
                     "caught_by": [f"{t} {lag}" for (t, lag), c in zip(GAITS, caught) if c]})
        log(f"{label:<50} ratios {[round(r, 3) for r in ratios]}  outside the bound: {sum(caught)}/{len(GAITS)}")
        log(f"{'':<50} (MuJoCo, reference) displacements {[(round(a, 4), round(b, 4)) for a, b in moved]}")
    return rows


def closed_loop(run_path, params: str = "best", seconds: float = 20.0, damping: str | None = None) -> dict:
    """A run's trained controller (`params`: "mu" or "best") for `seconds` on its own task in
    MuJoCo and in the point-mass model: per model the middle segment's displacement, the
    highest a segment's centre rose above its rest height r_seg (over the body, and per
    segment from the tail, segment 0, to the head), the fraction of the time
    the body was turned over, and the gait type (`sensecpg_mj.analysis.gait`). `damping`, if given,
    replaces the body's intersegment damper (`BodyConfig.seg_damping`) in both models:
    "axial" (the paper's Kelvin-Voigt element) or "full" (the whole relative velocity, as
    the authors' code does)."""
    from sensecpg_mj.analysis import gait as gait_lib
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
        raise ValueError(f"{run.path} is on {spec.config.terrain.kind!r} terrain; the closed-loop comparison "
                         "reads heights above flat ground")
    policy = make_controller(config["controller"], spec).policy(theta)
    mj = Engine(spec, 1, threads=1).run(policy, record=True).record
    # The reference's observation has the CPG's fields, so the policy reads it as it reads MuJoCo's.
    ref = PointMassModel(spec.config, 1).run(lambda obs: policy(cpg_lib.Observation(**obs, copies=np.array([0]))),
                                             spec.n_control_steps)
    body = spec.config.body
    out = {"run": str(run_path), "params": params, "seconds": seconds, "seg_damping": spec.config.body.seg_damping}
    for name, rec in (("mujoco", mj), ("reference", ref)):
        pos = rec["positions"][:, 0]
        dx = float(rec["middle_x"][-1, 0] - rec["middle_x"][0, 0])
        rise = pos[:, :, 1].max(axis=0) - body.r_seg  # per segment, tail first
        out[name] = {"displacement_m": dx, "highest_rise_m": float(rise.max()),
                     "highest_rise_per_segment_m": [float(z) for z in rise],
                     "turned_over_fraction": gait_lib.turned_over_fraction(pos),
                     "flight_fraction": gait_lib.flight_fraction(rec["touching"][:, 0]),
                     "gait_type": gait_lib.gait_type(rec["touching"][:, 0], dx, body.body_length, pos)}
    return out


def run_all(seconds: float = 10.0, log=print, damping: str | None = None) -> list[dict]:
    """Every check; `damping` ("axial" or "full") sets the intersegment damper of both
    models in the gait comparisons (default: each body's own, axial)."""
    results = []
    for f in (rest, relaxation, rtts_step, grip_pull, grip_lift):
        results.append(f())
        _row(results[-1], log)
    extra = {} if damping is None else {"seg_damping": damping}
    for task, lag in GAITS:
        results.append(gait(task, lag, seconds, body=extra or None))
        _row(results[-1], log)
    for task, lag in GAITS_NO_GRIP:
        results.append(gait(task, lag, seconds, body={**NO_GRIP, **extra}))
        _row(results[-1], log)
    return results


def _fmt(v) -> str:
    return f"{v:+.4g}" if isinstance(v, float) else str(v)


def _row(r: dict, log) -> None:
    extra = ""
    if "ratio" in r:
        extra = (f"ratio {r['ratio']:.3f}; {r['grips']} grips, same sequence {r['same_grip_sequence']}, "
                 f"onsets within {r['max_onset_difference_s']:.2f} s, releases within "
                 f"{r['max_release_difference_s']:.2f} s")
    elif "analytic" in r:
        extra = f"analytic {_fmt(r['analytic'])}"
    elif "max_difference" in r:
        extra = f"max difference {r['max_difference']:.4f}"
    log(f"{r['name']:<26} {r['quantity']:<36} mujoco {_fmt(r['mujoco']):>10}  reference {_fmt(r['reference']):>10}"
        f"  {'OK  ' if r['ok'] else 'FAIL'}  {extra}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sensecpg_mj.validate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0, help="length of the gait comparisons (default 10)")
    parser.add_argument("--json", action="store_true", help="also print the results as one JSON line")
    parser.add_argument("--pitfalls", action="store_true",
                        help="instead, show how far each known fidelity pitfall moves the gait ratios")
    parser.add_argument("--run", metavar="RUN",
                        help="instead, run this run folder's trained controller closed loop in both models "
                             "(flat-ground tasks; --seconds, default 10)")
    parser.add_argument("--params", choices=["mu", "best"], default="best",
                        help="with --run: the final mu (checkpoint, else mu.npz) or best.npz (default)")
    parser.add_argument("--damping", choices=list(SEG_DAMPING), default=None,
                        help="the intersegment damper of both models in the gait comparisons and --run: along "
                             "the link (the paper's Kelvin-Voigt element) or on the full relative velocity (the "
                             "authors' code); default: each body's own (axial unless a run set it)")
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error("--seconds must be positive")
    if args.pitfalls and args.damping is not None:
        parser.error("--damping applies to the gait comparisons and --run, not to --pitfalls")
    if args.run:
        from sensecpg_mj.training.run import RunError
        try:
            r = closed_loop(args.run, args.params, args.seconds, args.damping)
        except (RunError, ValueError, FileNotFoundError) as e:
            parser.error(str(e))
        for name in ("mujoco", "reference"):
            m = r[name]
            print(f"{name:<10} displacement {m['displacement_m']:+.3f} m in {args.seconds:g} s, highest rise "
                  f"{m['highest_rise_m']:.3f} m, turned over {100 * m['turned_over_fraction']:.1f} % of the time, "
                  f"in flight {100 * m['flight_fraction']:.1f} %, "
                  f"{m['gait_type']}; highest rise per segment, tail to head: "
                  + " ".join(f"{z:.3f}" for z in m["highest_rise_per_segment_m"]) + " m")
        if args.json:
            print(json.dumps(r))
        return 0
    if args.pitfalls:
        rows = pitfalls(args.seconds)
        if args.json:
            print(json.dumps(rows))
        return 0
    results = run_all(args.seconds, damping=args.damping)
    if args.json:
        print(json.dumps(results))
    return 0 if all(r["ok"] for r in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
