"""Tests of the NumPy point-mass reference model (sensecpg_mj.reference).

Each test checks one rule of the paper's model against an analytic result or a
conservation law. Runs are kept short (<= 1 s of simulated time).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sensecpg_mj import config as C
from sensecpg_mj.model import CEILING_HEIGHT
from sensecpg_mj.reference import PointMassModel, SimulationDiverged

SLOW_OMEGA = 1e-9  # oscillators (almost) frozen: phases stay where a test puts them


def make_cfg(terrain: C.Terrain | None = None, **body) -> C.CaterpillarConfig:
    return C.CaterpillarConfig(body=C.BodyConfig(**body), terrain=terrain or C.Terrain())


def phases(cfg: C.CaterpillarConfig, rtts: float, grip: float) -> np.ndarray:
    b = cfg.body
    return np.concatenate([np.full(b.n_rtts, rtts), np.full(b.n_segments, grip)])


def run_zero(model: PointMassModel, seconds: float) -> None:
    zero = np.zeros((model.p, model.action_size))
    for _ in range(int(round(seconds / model.control_dt))):
        model.step(zero)


NO_GRIP = math.pi / 2  # sin = 1 > theta_grip: grippers open
GRIP = 1.5 * math.pi  # sin = -1: grippers hold


# -- rest ------------------------------------------------------------------------------
def test_rest_without_rtts_stays_at_rest():
    """Table 1 body on the ground, k_RTTS = 0, zero actions: grips come and go, nothing moves."""
    cfg = make_cfg(k_rtts=0.0)
    m = PointMassModel(cfg)
    x0, z0 = m.x.copy(), m.z.copy()
    rec = m.run(np.zeros(m.action_size), 50)
    assert rec["gripping"].any() and not rec["gripping"].all()  # the grips did change
    np.testing.assert_allclose(m.x, x0, atol=1e-12)
    np.testing.assert_allclose(m.z, z0, atol=1e-12)
    np.testing.assert_allclose(m.vx, 0.0, atol=1e-12)
    assert rec["touching"].all()


def test_rest_with_zero_target_stays_at_rest():
    """Phases with Eq. (11) target 0 (phi = arccos(1 + 2 Theta_min / (Theta_max - Theta_min)))."""
    cfg = make_cfg(omega=SLOW_OMEGA)
    b = cfg.body
    phi0 = math.acos(1.0 + 2.0 * b.theta_min / (b.theta_max - b.theta_min))
    m = PointMassModel(cfg)
    m.reset(phases(cfg, phi0, NO_GRIP))
    np.testing.assert_allclose(m.targets, 0.0, atol=1e-12)
    x0, z0 = m.x.copy(), m.z.copy()
    run_zero(m, 0.3)
    np.testing.assert_allclose(m.x, x0, atol=1e-9)
    np.testing.assert_allclose(m.z, z0, atol=1e-9)
    obs = m.observe()
    np.testing.assert_allclose(obs["mechanosensors"], 0.0, atol=1e-9)
    assert obs["touching"].all() and not obs["gripping"].any()


# -- links --------------------------------------------------------------------------------
def _free_body(n: int = 3, damping: str = "axial", **body) -> PointMassModel:
    """No gravity, no substrate, no bending springs: only the links act."""
    params = dict(n_segments=n, k_ts=0.0, c_ts=0.0, k_rtts=0.0, omega=SLOW_OMEGA)
    params.update(body)
    m = PointMassModel(make_cfg(**params), damping=damping)
    m.gravity_scale = 0.0
    m.contact = False
    m.reset()  # no substrate: no grips
    assert not m.gripping.any()
    return m


def _overdamped(t, k, c, m, u0):
    """u(t) of m u'' + c u' + k u = 0, u(0) = u0, u'(0) = 0 (overdamped)."""
    disc = math.sqrt(c * c - 4.0 * m * k)
    s1, s2 = (-c + disc) / (2 * m), (-c - disc) / (2 * m)
    return u0 * (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)


def test_symmetric_link_relaxation_matches_analytic():
    """Both links stretched by d: the middle stays put, each end mass relaxes as
    m u'' + c_seg u' + k_seg u = 0 (overdamped with Table 1)."""
    m = _free_body()
    b = m.cfg.body
    d = 0.2 * b.r_seg
    m.x = m.x + np.array([-d, 0.0, d])
    t, u = [], []
    for k in range(1, 11):
        run_zero(m, m.control_dt)
        t.append(k * m.control_dt)
        u.append(m.x[0, 2] - m.x[0, 1] - 2 * b.r_seg)
        assert abs(m.x[0, 1] - 2 * b.r_seg) < 1e-12
    expected = _overdamped(np.array(t), b.k_seg, b.c_seg, b.m_seg, d)
    np.testing.assert_allclose(u, expected, rtol=0, atol=2e-3 * d)


def test_one_link_relaxation_matches_linear_solution():
    """One stretched link of a straight 3-mass chain: exact solution of the linear ODE."""
    m = _free_body()
    b = m.cfg.body
    d = 0.2 * b.r_seg
    m.x = m.x + np.array([0.0, 0.0, d])
    lap = np.array([[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-b.k_seg / b.m_seg * lap, -b.c_seg / b.m_seg * lap]])
    w, v = np.linalg.eig(a)
    y0 = np.concatenate([[0.0, 0.0, d], np.zeros(3)])
    c0 = np.linalg.solve(v, y0)
    x_rest = 2 * b.r_seg * np.arange(3)
    for k in range(1, 11):
        run_zero(m, m.control_dt)
        y = (v @ (np.exp(w * k * m.control_dt) * c0)).real
        np.testing.assert_allclose(m.x[0] - x_rest, y[:3], atol=2e-3 * d)
        np.testing.assert_allclose(m.z[0], b.r_seg, atol=1e-12)


@pytest.mark.parametrize("damping", ["axial", "full"])
def test_rigid_rotation_is_damped_only_with_full_damping(damping):
    m = _free_body(damping=damping)
    b = m.cfg.body
    omega = 2.0
    m.vz = omega * (m.x - m.x[:, 1:2])  # rigid rotation about the middle mass
    f = m.forces()[0]
    if damping == "axial":
        np.testing.assert_allclose(f, 0.0, atol=1e-12)
    else:
        # c_seg times the relative velocity of each link, on each end.
        dv = omega * 2 * b.r_seg
        np.testing.assert_allclose(f[:, 1], [b.c_seg * dv, 0.0, -b.c_seg * dv], atol=1e-12)
        np.testing.assert_allclose(f[:, 0], 0.0, atol=1e-12)


# -- internal forces conserve momentum -----------------------------------------------------
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(3, 7), seed=st.integers(0, 2**31 - 1), damping=st.sampled_from(["axial", "full"]))
def test_internal_forces_conserve_momentum(n, seed, damping):
    rng = np.random.default_rng(seed)
    m = _free_body(n=n, damping=damping, k_ts=0.007, c_ts=0.007, k_rtts=3.0)
    r = m.cfg.body.r_seg
    m.reset(rng.uniform(0, 2 * np.pi, m.n_osc))
    # A bent, stretched chain with random velocities (links stay well away from zero length).
    angles = np.cumsum(rng.uniform(-0.8, 0.8, n - 1))
    lengths = 2 * r * rng.uniform(0.8, 1.2, n - 1)
    m.x = np.concatenate([[0.0], np.cumsum(lengths * np.cos(angles))])
    m.z = np.concatenate([[0.0], np.cumsum(lengths * np.sin(angles))])
    m.vx = rng.normal(0, 0.1, n)
    m.vz = rng.normal(0, 0.1, n)
    f = m.forces()[0]
    scale = np.abs(f).max() + 1e-12
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-12 * scale * n)
    p0 = np.array([m.vx.sum(), m.vz.sum()])
    m.step(np.zeros(m.action_size))
    assert np.isfinite(m.x).all()
    np.testing.assert_allclose([m.vx.sum(), m.vz.sum()], p0, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_bending_forces_drive_theta_towards_the_target(seed):
    """The RTTS forces alone (no links, no TS): positive torque makes theta grow."""
    rng = np.random.default_rng(seed)
    m = _free_body(k_seg=0.0, c_seg=0.0, k_rtts=0.07)
    r = m.cfg.body.r_seg
    m.reset(np.concatenate([rng.uniform(0, 2 * np.pi, 1), np.full(3, NO_GRIP)]))
    a1, a2 = rng.uniform(-1.2, 1.2, 2)
    l1, l2 = 2 * r * rng.uniform(0.9, 1.1, 2)
    m.x = [0.0, l1 * math.cos(a1), l1 * math.cos(a1) + l2 * math.cos(a2)]
    m.z = [0.0, l1 * math.sin(a1), l1 * math.sin(a1) + l2 * math.sin(a2)]
    theta = m.bending_angles()[0, 0]
    torque = m.cfg.body.k_rtts * (m.targets[0, 0] - theta)
    f = m.forces()[0]
    # Numerical gradient of theta with respect to every coordinate.
    grad = np.zeros((3, 2))
    h = 1e-7
    for i in range(3):
        for j, arr in enumerate(("x", "z")):
            base = getattr(m, arr).copy()
            plus, minus = base.copy(), base.copy()
            plus[0, i] += h
            minus[0, i] -= h
            setattr(m, arr, plus)
            tp = m.bending_angles()[0, 0]
            setattr(m, arr, minus)
            tm = m.bending_angles()[0, 0]
            setattr(m, arr, base)
            grad[i, j] = (tp - tm) / (2 * h)
    # Each force is T / (2 r) along the gradient direction of its mass (|grad| = 1 / |link|).
    for i, length in ((0, l1), (2, l2)):
        np.testing.assert_allclose(f[i], torque * grad[i] * length / (2 * r), atol=1e-9)
    assert np.sign(np.sum(f * grad)) == np.sign(torque) or abs(torque) < 1e-12


# -- bending sign --------------------------------------------------------------------------
def _bend(target_phase: float, free: bool, seconds: float = 0.4):
    cfg = make_cfg(n_segments=3, omega=SLOW_OMEGA)
    m = PointMassModel(cfg)
    if free:
        m.gravity_scale = 0.0
        m.contact = False
    m.reset(phases(cfg, target_phase, NO_GRIP))
    run_zero(m, seconds)
    return m


def test_positive_target_arches_the_body_away_from_the_substrate_in_the_air():
    m = _bend(math.pi, free=True, seconds=0.7)  # Eq. (11): target Theta_max
    b = m.cfg.body
    assert m.targets[0, 0] == pytest.approx(b.theta_max)
    assert m.z[0, 1] > 0.5 * (m.z[0, 0] + m.z[0, 2]) + 0.01
    # Equilibrium of TS and RTTS: k_TS theta = k_RTTS (Theta_max - theta).
    expected = b.k_rtts * b.theta_max / (b.k_rtts + b.k_ts)
    assert m.bending_angles()[0, 0] == pytest.approx(expected, abs=2e-3)


@pytest.mark.slow
def test_negative_target_warps_the_body_in_the_air():
    m = _bend(0.0, free=True, seconds=0.7)  # target Theta_min < 0
    b = m.cfg.body
    assert m.z[0, 1] < 0.5 * (m.z[0, 0] + m.z[0, 2]) - 0.01
    expected = b.k_rtts * b.theta_min / (b.k_rtts + b.k_ts)
    assert m.bending_angles()[0, 0] == pytest.approx(expected, abs=2e-3)


@pytest.mark.slow
def test_bending_on_the_ground_lifts_the_middle_and_warping_the_ends():
    r = C.BodyConfig().r_seg
    m = _bend(math.pi, free=False)
    assert m.z[0, 1] > r + 0.02 and m.bending_angles()[0, 0] > 0.5
    m = _bend(0.0, free=False)
    assert m.z[0, 1] == pytest.approx(r) and (m.z[0, [0, 2]] > r + 0.02).all()
    assert m.bending_angles()[0, 0] < -0.5


# -- grippers and friction -----------------------------------------------------------------
def test_gripper_holds_against_a_constant_pull():
    cfg = make_cfg(k_rtts=0.0, omega=SLOW_OMEGA)
    b = cfg.body
    m = PointMassModel(cfg)
    m.reset(phases(cfg, 0.0, GRIP))
    assert m.gripping.all()
    force = 0.05
    m.external_force[..., 0] = force
    x0 = m.x.copy()
    run_zero(m, 0.3)
    assert m.gripping.all()
    np.testing.assert_allclose(m.x - x0, force / b.k_grip, rtol=1e-6)
    np.testing.assert_allclose(m.z, b.r_seg, atol=0)
    sens = m.observe()["mechanosensors"][0]
    n, nr = b.n_segments, b.n_rtts
    np.testing.assert_allclose(sens[nr : nr + n], -force, rtol=1e-6)  # F_gx
    np.testing.assert_allclose(sens[nr + n :], b.m_seg * b.g, rtol=1e-9)  # F_gz cancels gravity


def test_static_friction_holds_a_mass_pushed_below_the_limit():
    cfg = make_cfg(k_rtts=0.0, omega=SLOW_OMEGA)
    b = cfg.body
    m = PointMassModel(cfg)
    m.reset(phases(cfg, 0.0, NO_GRIP))
    m.external_force[..., 0] = 0.9 * b.eta_static * b.m_seg * b.g
    x0 = m.x.copy()
    run_zero(m, 0.2)
    assert not m.gripping.any()
    np.testing.assert_array_equal(m.x, x0)


@pytest.mark.parametrize("viscous", [True, False])
def test_dynamic_friction_matches_analytic(viscous):
    """Push 2 eta m g on every mass: m v' = F - eta_dynamic m g (- eta_viscosity v)."""
    cfg = make_cfg(k_rtts=0.0, omega=SLOW_OMEGA)
    b = cfg.body
    m = PointMassModel(cfg, viscous=viscous)
    m.reset(phases(cfg, 0.0, NO_GRIP))
    force = 2.0 * b.eta_static * b.m_seg * b.g
    m.external_force[..., 0] = force
    t = 0.1
    run_zero(m, t)
    net = force - b.eta_dynamic * b.m_seg * b.g
    if viscous:
        rate = b.eta_viscosity / b.m_seg
        v = net / b.eta_viscosity * (1 - math.exp(-rate * t))
    else:
        v = net / b.m_seg * t
    np.testing.assert_allclose(m.vx, v, rtol=2e-3)
    np.testing.assert_allclose(m.z, b.r_seg, atol=0)


# -- ceiling -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_ceiling_body_starts_gripping_and_hangs_on():
    """Gripper phases 3 pi / 2: the body starts gripping. With zero action the grips
    release at phi = 2 pi + pi / 4 (t = 0.75 s) and it falls; slowing the oscillators
    (f = -(cos phi, sin phi): phi' = omega - 1) keeps it on for the first second."""
    cfg = C.CaterpillarConfig(body=C.ground_ceiling(), terrain=C.Terrain(kind="ceiling"))
    b = cfg.body
    m = PointMassModel(cfg, 2)
    obs0 = m.observe()
    assert obs0["gripping"].all() and obs0["touching"].all()
    np.testing.assert_allclose(obs0["positions"][..., 1], CEILING_HEIGHT - b.r_seg)
    n = b.n_segments
    # The grippers cancel every z force: gravity pulls away from the ceiling.
    np.testing.assert_allclose(obs0["mechanosensors"][:, -n:].sum(axis=1), -n * b.m_seg * b.g, rtol=1e-9)

    def policy(obs):
        ph = obs["phases"]
        a = np.concatenate([-np.cos(ph), -np.sin(ph)], axis=1)
        a[0] = 0.0
        return a

    rec = m.run(policy, 100)
    zw = rec["positions"][..., 1]
    t = rec["time"]
    held = t <= 0.7
    assert rec["gripping"][held].all()
    np.testing.assert_allclose(zw[held], CEILING_HEIGHT - b.r_seg, atol=1e-12)
    # Copy 1 (slowed oscillators) still hangs on at 1 s; copy 0 has let go and fallen.
    assert rec["gripping"][:, 1].all()
    np.testing.assert_allclose(zw[:, 1], CEILING_HEIGHT - b.r_seg, atol=1e-12)
    assert not rec["gripping"][-1, 0].any()
    assert (zw[-1, 0] < CEILING_HEIGHT - b.r_seg - 0.05).all()


# -- step ----------------------------------------------------------------------------------------
def _step_model(z_offset: float, gravity: bool) -> PointMassModel:
    r = C.BodyConfig().r_seg
    terrain = C.Terrain(kind="step", step_x=4 * r + 0.01)
    cfg = make_cfg(terrain, n_segments=3, k_rtts=0.0, omega=SLOW_OMEGA)
    m = PointMassModel(cfg, viscous=False, hamper_sensor=True)
    if not gravity:
        m.gravity_scale = 0.0
    m.reset(phases(cfg, 0.0, NO_GRIP))
    m.z = m.z + z_offset
    b = cfg.body
    m.external_force[..., 0] = 3.0 * b.eta_dynamic * b.m_seg * b.g
    return m


def test_step_face_blocks_a_low_mass_and_hampers_the_head():
    m = _step_model(0.0, gravity=True)
    t = m.cfg.terrain
    assert not m.hampered().any()
    run_zero(m, 0.3)  # unblocked the head would travel ~9 cm
    head = m.x[0, -1]
    assert t.step_x - 1e-6 < head < t.step_x
    assert m.vx[0, -1] <= 0.0
    obs = m.observe()
    assert obs["hampered"][0] and obs["mechanosensors"][0, -1] == 1.0
    assert m.z[0, -1] == pytest.approx(m.cfg.body.r_seg)


def test_step_lets_a_high_mass_pass():
    b, t = C.BodyConfig(), C.Terrain(kind="step")
    m = _step_model(t.step_height + 0.005, gravity=False)
    run_zero(m, 0.1)
    assert m.x[0, -1] > m.cfg.terrain.step_x
    assert not m.observe()["hampered"][0]
    assert (m.z > b.r_seg + t.step_height).all()


# -- numerics -------------------------------------------------------------------------------
@pytest.mark.slow
def test_default_substep_is_converged():
    """An open-loop wave for 0.5 s: the default dt_sub and half of it agree to 20 um."""
    cfg = make_cfg()
    b = cfg.body
    wave = np.concatenate([-1.0 * np.arange(1, b.n_segments - 1), -1.0 * np.arange(b.n_segments)])
    coarse = PointMassModel(cfg)
    fine = PointMassModel(cfg, dt_sub=coarse.dt_sub / 2)
    a = np.zeros(coarse.action_size)
    pc = coarse.run(a, 50, phases=wave)["positions"]
    pf = fine.run(a, 50, phases=wave)["positions"]
    assert np.abs(pc[-1] - pc[0]).max() > 0.01  # the body did move
    np.testing.assert_allclose(pc, pf, atol=2e-5)


# -- interface ------------------------------------------------------------------------------
def test_run_record_shapes_and_batch_independence():
    cfg = make_cfg()
    a = np.random.default_rng(0).uniform(-1, 1, (2, 2 * cfg.body.n_oscillators))
    m2 = PointMassModel(cfg, 2, hamper_sensor=True)
    rec = m2.run(a, 10)
    n, n_osc, m_s = cfg.body.n_segments, cfg.body.n_oscillators, cfg.body.n_mechanosensors + 1
    shapes = {
        "time": (11,),
        "phases": (11, 2, n_osc),
        "positions": (11, 2, n, 2),
        "gripping": (11, 2, n),
        "touching": (11, 2, n),
        "mechanosensors": (11, 2, m_s),
        "middle_x": (11, 2),
        "actions": (10, 2, 2 * n_osc),
    }
    assert {k: v.shape for k, v in rec.items()} == shapes
    np.testing.assert_array_equal(rec["middle_x"], rec["positions"][:, :, cfg.body.middle, 0])
    for i in range(2):
        single = PointMassModel(cfg, 1, hamper_sensor=True).run(a[i], 10)
        np.testing.assert_allclose(single["positions"][:, 0], rec["positions"][:, i], atol=1e-12)


def test_bad_inputs_raise_value_error():
    cfg = make_cfg()
    with pytest.raises(ValueError, match="CaterpillarConfig"):
        PointMassModel(cfg.body)
    with pytest.raises(ValueError, match="batch_size"):
        PointMassModel(cfg, 0)
    with pytest.raises(ValueError, match="damping"):
        PointMassModel(cfg, damping="radial")
    with pytest.raises(ValueError, match="whole number"):
        PointMassModel(cfg, dt_sub=3e-5)
    with pytest.raises(ValueError, match="dt_sub"):
        PointMassModel(cfg, dt_sub=-1.0)
    with pytest.raises(ValueError, match="viscous"):
        PointMassModel(cfg, viscous="yes")
    m = PointMassModel(cfg, 2)
    with pytest.raises(ValueError, match="action must have shape"):
        m.step(np.zeros(m.action_size))  # (A,) only when P == 1
    with pytest.raises(ValueError, match="action must have shape"):
        m.step(np.zeros((2, m.action_size + 1)))
    bad = np.zeros((2, m.action_size))
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        m.step(bad)
    with pytest.raises(ValueError, match="phases"):
        m.reset(np.zeros(3))
    with pytest.raises(ValueError, match="broadcast"):
        m.x = np.zeros(7)
    with pytest.raises(ValueError, match="n_steps"):
        m.run(np.zeros(m.action_size), -1)


def test_divergence_raises_floating_point_error():
    m = PointMassModel(make_cfg(), dt_sub=C.SimOptions().control_dt)  # one explicit step of 0.01 s
    with pytest.raises(FloatingPointError, match="control step") as err:
        run_zero(m, 5.0)
    assert isinstance(err.value, SimulationDiverged)
    assert 0 <= err.value.step == m.step_count - 1


@pytest.mark.slow
def test_grip_z_spring_variant_lets_a_held_mass_rise():
    import math
    from sensecpg_mj.config import BodyConfig, CaterpillarConfig
    from sensecpg_mj.reference.pointmass import PointMassModel

    cfg = CaterpillarConfig(body=BodyConfig(omega=1e-9, k_rtts=0.0))
    phases = np.concatenate([np.zeros(3), [0.5 * math.pi, 0.5 * math.pi, 1.5 * math.pi, 0.5 * math.pi, 0.5 * math.pi]])
    lifts = {}
    for mode in ("frozen", "spring"):
        ref = PointMassModel(cfg, 1, grip_z=mode)
        ref.reset(phases)
        ef = np.zeros((1, 5, 2))
        ef[0, 2, 1] = 0.5
        ref.external_force = ef
        for _ in range(50):
            ref.step(np.zeros(16))
        lifts[mode] = float(ref.z[0, 2] - cfg.body.r_seg)
    assert lifts["frozen"] == 0.0
    weight = cfg.body.m_seg * cfg.body.g
    assert lifts["spring"] == pytest.approx((0.5 - weight) / cfg.body.k_grip, rel=0.05)
    with pytest.raises(ValueError, match="grip_z"):
        PointMassModel(cfg, 1, grip_z="loose")
