"""The CPG, the gripper rule and the mechanosensors (sensecpg_mj.cpg)."""

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj import config, model
from sensecpg_mj.model import initial_positions
from sensecpg_mj.config import BodyConfig, CaterpillarConfig, SimOptions
from sensecpg_mj.layout import Layout
from sensecpg_mj.runtime import IO


def setup(cfg=None, hamper=False):
    cfg = cfg or CaterpillarConfig()
    m = mujoco.MjModel.from_xml_string(model.to_xml(cfg))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    lay = Layout.from_model(m, cfg)
    return cfg, m, d, lay, cpg_lib.CPG(cfg, lay, 1, hamper)


def eq_11(phi, theta_min, theta_max):  # the paper's Eq. (11), written independently
    return (theta_max - theta_min) / 2 * (1 - np.cos(phi)) + theta_min


def eq_1(phi, f_cos, f_sin, omega):  # the paper's Eq. (1)
    return omega + f_cos * np.cos(phi) + f_sin * np.sin(phi)


def test_rtts_targets_span_warping_to_bending():
    cfg, m, d, lay, c = setup()
    io = IO.from_data(d)
    for phi, target in [(0.0, -1.047), (math.pi, 1.047), (math.pi / 2, 0.0)]:
        c.reset(io, np.concatenate([np.full(3, phi), np.zeros(5)]))
        np.testing.assert_allclose(d.ctrl[lay.rtts_actuator], target, atol=1e-12)


def test_action_layout_and_sensor_names():
    cfg = CaterpillarConfig()
    assert cpg_lib.action_size(cfg) == 16  # as in the paper
    names = cpg_lib.sensor_names(cfg)
    assert names[:3] == ["T_s1", "T_s2", "T_s3"] and names[3] == "F_gx0" and names[8] == "F_gz0"
    assert len(names) == 13 and cpg_lib.sensor_names(cfg, hamper=True)[-1] == "H"


def test_phases_follow_eq_1_and_targets_eq_11():
    cfg, m, d, lay, c = setup()
    io = IO.from_data(d)
    c.reset(io)
    rng = np.random.default_rng(0)
    phi = c.phases.copy()
    a = rng.uniform(-1, 1, (1, 16))
    c.apply(io, a)
    expect = phi + 0.01 * eq_1(phi, a[:, :8], a[:, 8:], 3.14)
    np.testing.assert_allclose(c.phases, expect, rtol=0, atol=1e-15)
    b = cfg.body
    np.testing.assert_allclose(d.ctrl[lay.rtts_actuator], eq_11(c.phases[0, :3], b.theta_min, b.theta_max), atol=1e-15)


def test_actions_are_clipped_and_checked():
    _, _, d, _, c = setup()
    c.reset(IO.from_data(d))
    np.testing.assert_array_equal(c.check_action(np.full(16, 5.0)), np.ones((1, 16)))
    np.testing.assert_array_equal(c.check_action(np.full(16, -5.0)), -np.ones((1, 16)))
    with pytest.raises(ValueError, match=r"shape \(15,\), expected \(16,\)"):
        c.check_action(np.zeros(15))
    with pytest.raises(ValueError, match="NaN"):
        c.check_action(np.full(16, np.nan))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0, 2 * math.pi), min_size=5, max_size=5), st.lists(st.booleans(), min_size=5, max_size=5))
def test_gripper_rule(grip_phases, lifted):
    """Grip while sin(phi_grip) <= theta_grip, starting only on the substrate."""
    cfg, m, d, lay, c = setup()
    io = IO.from_data(d)
    lifted = np.array(lifted)
    # lift chosen segments 5 mm off the ground by raising the whole body and resting the others
    # is not possible kinematically; instead move the collision state through xpos directly.
    phases = np.concatenate([np.zeros(3), grip_phases])
    d.xpos[lay.segment_body[lifted], 2] += 0.005
    c.reset(io, phases)
    wants = np.sin(np.array(grip_phases)) <= cfg.body.theta_grip
    np.testing.assert_array_equal(c.touching[0], ~lifted)
    np.testing.assert_array_equal(c.gripping[0], wants & ~lifted)
    np.testing.assert_array_equal(d.eq_active[lay.grip_eq].astype(bool), wants & ~lifted)
    # viscous friction on touching free segments, the grip's damping on gripping ones
    expect_dx = np.where(wants & ~lifted, cfg.body.c_grip, np.where(~lifted, cfg.body.eta_viscosity, 0.0))
    np.testing.assert_array_equal(d.ctrl[lay.damper_x], expect_dx)
    np.testing.assert_array_equal(d.eq_active[lay.hold_eq].astype(bool), wants & ~lifted)
    # the anchors of new grips sit hold_clearance above the segments' resting height: the x
    # spring's a tendon's length ahead of the segment, the z hold's as far below it
    held = c.gripping[0]
    pos = lay.segment_positions(d.qpos[None])[0]
    want = np.stack([pos[held, 0], np.full(held.sum(), cfg.body.r_seg + cfg.sim.hold_clearance)], axis=1)
    np.testing.assert_allclose(c.anchors[0, held], want, atol=1e-15)
    ahead = want + [model.HOLD_LENGTH, 0.0]
    np.testing.assert_allclose(d.mocap_pos[lay.anchor_mocap][held][:, [0, 2]], ahead, atol=1e-12)
    below = want - [0.0, model.HOLD_LENGTH]
    np.testing.assert_allclose(d.mocap_pos[lay.hold_mocap][held][:, [0, 2]], below, atol=1e-12)


def test_a_held_grip_survives_leaving_the_contact_band():
    cfg, m, d, lay, c = setup()
    io = IO.from_data(d)
    c.reset(io, np.concatenate([np.zeros(3), np.full(5, 1.5 * math.pi)]))  # all grip
    assert c.gripping.all()
    d.xpos[lay.segment_body, 2] += 0.01  # out of the touch band
    c.observe(io)
    c.apply(io, np.zeros((1, 16)))
    assert c.gripping.all(), "a held segment keeps its grip while its phase says grip"
    c.phases[0, 3:] = 0.5 * math.pi - cfg.body.omega * cfg.sim.control_dt  # the next step lands on sin = 1
    c.apply(io, np.zeros((1, 16)))
    assert not c.gripping.any()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-2e-3, 3e-3), min_size=3, max_size=12), st.integers(0, 11))
def test_a_segment_lands_at_its_contact_and_leaves_above_the_touch_tolerance(heights, grip_at):
    """Off the substrate, a segment lands only when its centre reaches its resting height
    (its contact begins: the paper's z <= r_seg), so one grazing the substrate from above is
    not on it; once on it, it stays on until it rises more than touch_tolerance above that
    height. A gripping segment is on the substrate wherever its hold has it. A grip begins
    only on the contact (within the contact's give, grip_tolerance), or on a segment its
    gripper has just released that is still settling within the band: not on one lifting
    off its contact (grip_start "contact")."""
    cfg, m, d, lay, c = setup()
    io = IO.from_data(d)
    tol, land = cfg.sim.touch_tolerance, cfg.sim.landing_tolerance
    assert land == 0.0 and cfg.sim.hold_clearance < tol
    grip, free = np.full(5, 1.5 * math.pi), np.full(5, 0.5 * math.pi)
    c.reset(io, np.concatenate([np.zeros(3), free]))
    rest = d.xpos[lay.segment_body[0], 2]
    assert c.touching.all() and not c.gripping.any(), "the straight body starts resting on the substrate"
    assert cfg.sim.grip_start == "contact"
    on, from_hold = True, False
    for k, h in enumerate(heights):
        d.xpos[lay.segment_body[0], 2] = rest + h
        h = d.xpos[lay.segment_body[0], 2] - cfg.body.r_seg  # the height as stored
        was_gripping, contact = bool(c.gripping[0, 0]), h <= land
        on = was_gripping or contact or (on and h <= tol)
        released = from_hold and not was_gripping and not contact and h <= tol
        from_hold = was_gripping or released
        assert bool(c.observe(io).touching[0, 0]) == on, (k, h)
        may_start = was_gripping or h <= land + cfg.sim.grip_tolerance or released
        held = k == grip_at and may_start  # one control step of grip, where it may start
        c.phases[0, 3:] = (grip if k == grip_at else free) - cfg.body.omega * cfg.sim.control_dt
        c.apply(io, np.zeros((1, 16)))
        assert bool(c.gripping[0, 0]) == held


@pytest.mark.parametrize(
    "above_ground, dx, on",
    [
        (0.0, 0.0005, True),  # a head blocked at the foot of the face is on the ground
        (0.042, 0.0005, False),  # pushed up the face, 38 mm below the top: on no substrate
        (0.0755, 0.0005, False),  # 4.5 mm below the top, still against the face
        (0.0765, 0.0015, True),  # 3.5 mm below: pressed into the top (or on its edge ramp)
        (0.08, 0.01, True),  # resting on the top
    ],
)
def test_a_head_against_the_step_face_is_on_the_substrate_only_at_its_foot_or_on_the_top(above_ground, dx, on):
    """Past step_x a centre is on the top from cpg.TOP_DEPTH below the top's resting height
    up; lower it is against the face, on the ground only at the face's foot (Eq. 14's blocked
    head), and a head pushed up the face cannot grip it."""
    from sensecpg_mj.config import Terrain

    cfg, m, d, lay, c = setup(CaterpillarConfig(terrain=Terrain(kind="step")))
    t = cfg.terrain
    io = IO.from_data(d)
    c.reset(io, np.concatenate([np.zeros(3), np.full(5, 0.5 * math.pi)]))
    head = lay.segment_body[-1]
    d.xpos[head, 0] = t.step_x + dx
    d.xpos[head, 2] = cfg.body.r_seg + above_ground
    assert bool(c.observe(io).touching[0, -1]) == on
    assert cpg_lib.TOP_DEPTH > t.eps_hampered


def test_gripper_tension_balances_a_pull():
    """With no weight (so no friction), a pull of 0.05 N on a body held by one gripper reads
    F_gx = -0.05 N on that gripper, the deflection is F / k_grip and F_gz is zero."""
    cfg, m, d, lay, c = setup(CaterpillarConfig(body=BodyConfig(k_rtts=0.0, g=0.0)))
    io = IO.from_data(d)
    hold = np.r_[0.5, 0.5, 1.5, 0.5, 0.5] * math.pi  # only segment 2 grips
    c.reset(io, np.concatenate([np.zeros(3), hold]))
    np.testing.assert_array_equal(c.gripping[0], [False, False, True, False, False])
    x_grip = c.anchors[0, 2, 0]
    d.xfrc_applied[lay.segment_body[4], 0] = 0.05  # pull the head
    for _ in range(100):  # 1 s, with the gripper phases held
        c.phases[0, 3:] = hold
        c.apply(io, np.zeros((1, 16)))
        mujoco.mj_step(m, d, cfg.n_substeps)
    f = c.observe(io).mechanosensors[0]
    fgx, fgz = f[3:8], f[8:13]
    assert fgx[2] == pytest.approx(-0.05, rel=0.02)
    assert np.all(np.delete(fgx, 2) == 0) and np.all(np.delete(fgz, 2) == 0)
    assert abs(fgz[2]) < 1e-3
    moved = lay.segment_positions(d.qpos[None])[0, 2, 0] - x_grip
    assert moved == pytest.approx(0.05 / cfg.body.k_grip, rel=0.05)


@pytest.mark.parametrize("kind", ["flat", "ceiling"])
def test_a_gripping_segment_holds_its_z(kind):
    """The paper cancels the z force on a gripping segment: lifted with 0.5 N (17 times
    its weight), it stays within a fraction of a millimetre and F_gz reads the pull."""
    from sensecpg_mj.config import Terrain

    cfg, m, d, lay, c = setup(CaterpillarConfig(body=BodyConfig(k_rtts=0.0), terrain=Terrain(kind=kind)))
    io = IO.from_data(d)
    hold = np.r_[0.5, 0.5, 1.5, 0.5, 0.5] * math.pi
    c.reset(io, np.concatenate([np.zeros(3), hold]))
    sign = model.substrate_sign(cfg)
    z0 = initial_positions(cfg)[2][1] + sign * cfg.sim.hold_clearance  # where the grip holds it
    pull = 0.5
    d.xfrc_applied[lay.segment_body[2], 2] = sign * pull  # away from the substrate
    fz, zs = [], []
    for k in range(200):
        c.phases[0, 3:] = hold
        c.apply(io, np.zeros((1, 16)))
        mujoco.mj_step(m, d, cfg.n_substeps)
        if k >= 100:  # the last second: the hold at two timesteps chatters by about 10 um
            fz.append(c.observe(io).mechanosensors[0, 8 + 2])
            zs.append(lay.segment_positions(d.qpos[None])[0, 2, 1])
    assert np.abs(np.array(zs) - z0).max() < 2e-4
    weight = cfg.body.m_seg * cfg.body.g
    # the gripper pulls towards the substrate against the pull, less the segment's weight
    # on the ground; on the ceiling it carries the whole body, which hangs from it
    expect = pull + 5 * weight if kind == "ceiling" else pull - weight
    assert np.mean(fz) == pytest.approx(-expect, rel=0.02)


def _grip_all_at_rest(kind: str, seconds: float = 1.0):
    """The body with no drive, every gripper holding, for `seconds`: (cfg, model, data,
    layout, cpg, mechanosensors)."""
    from sensecpg_mj.config import Terrain

    body = config.ground_ceiling(5) if kind == "ceiling" else BodyConfig()
    body = body.replace(k_rtts=0.0, omega=1e-9, gripper_phase0=1.5 * math.pi)
    cfg, m, d, lay, c = setup(CaterpillarConfig(body=body, terrain=Terrain(kind=kind)))
    io = IO.from_data(d)
    c.reset(io)
    assert c.gripping.all()
    for _ in range(int(round(seconds / cfg.sim.control_dt))):
        c.observe(io)
        c.apply(io, np.zeros((1, 16)))
        mujoco.mj_step(m, d, cfg.n_substeps)
    return cfg, m, d, lay, c, c.observe(io).mechanosensors[0]


@pytest.mark.parametrize("kind", ["flat", "ceiling"])
def test_a_gripped_segment_at_rest_reads_its_weight(kind):
    """The paper cancels the z force of a gripping segment, so at rest F_gz is the force that
    carries its weight: +m g on the ground, -m g on the ceiling (the substrate frame, positive
    away from the substrate), with no contact and so no contact force sharing the load."""
    cfg, m, d, lay, c, f = _grip_all_at_rest(kind)
    weight = cfg.body.m_seg * cfg.body.g
    sign = 1.0 if kind == "flat" else -1.0
    np.testing.assert_allclose(f[8:13], sign * weight, rtol=1e-3)
    np.testing.assert_allclose(f[3:8], 0.0, atol=1e-9)
    assert d.ncon == 0, "a gripping segment must not touch its substrate"


def test_no_friction_acts_on_a_gripping_segment():
    """A gripped body pushed along x is held by the grippers' springs alone: the contacts,
    and with them friction, are off, so each gripper carries the push's share exactly
    (F_gx = -F / N) and the body deflects by F / (N k_grip)."""
    cfg, m, d, lay, c, _ = _grip_all_at_rest("flat", 0.2)
    io = IO.from_data(d)
    push = 0.05
    d.xfrc_applied[lay.segment_body, 0] = push / 5
    x0 = lay.segment_positions(d.qpos[None])[0, :, 0].copy()
    for _ in range(100):
        c.observe(io)
        c.apply(io, np.zeros((1, 16)))
        mujoco.mj_step(m, d, cfg.n_substeps)
        assert d.ncon == 0
    f = c.observe(io).mechanosensors[0]
    np.testing.assert_allclose(f[3:8], -push / 5, rtol=2e-3)
    moved = lay.segment_positions(d.qpos[None])[0, :, 0] - x0
    np.testing.assert_allclose(moved, push / 5 / cfg.body.k_grip, rtol=0.02)


def test_the_force_reading_of_the_rtts_sensor_divides_the_torque_by_two_r_seg():
    """rtts_sensor="force" (the ablation) reads T_s as the torque over the lever arm 2 r_seg,
    in both the MuJoCo model and the reference; the grip sensors do not change."""
    from sensecpg_mj.reference import PointMassModel

    phases = np.concatenate([np.full(3, 1.0), np.zeros(5)])
    readings = {}
    for sensor in config.RTTS_SENSORS:
        cfg, m, d, lay, c = setup(CaterpillarConfig(body=BodyConfig(rtts_sensor=sensor)))
        io = IO.from_data(d)
        c.reset(io, phases)
        mujoco.mj_forward(m, d)  # the actuator forces of the new targets, as Runtime.reset does
        ref = PointMassModel(cfg, 1)
        ref.reset(phases[None])
        readings[sensor] = (c.observe(io).mechanosensors[0].copy(), ref.observe()["mechanosensors"][0])
    two_r = 2 * BodyConfig().r_seg
    for engine in (0, 1):
        torque, force = readings["torque"][engine], readings["force"][engine]
        assert np.abs(torque[:3]).max() > 1e-3  # the targets are off the rest angle
        np.testing.assert_allclose(force[:3], torque[:3] / two_r, rtol=1e-12)
        np.testing.assert_array_equal(force[3:], torque[3:])
    with pytest.raises(ValueError, match="rtts_sensor must be one of 'torque', 'force'"):
        BodyConfig(rtts_sensor="newton")


@pytest.mark.parametrize("grip_start, starts", [("contact", False), ("touching", True)])
def test_a_grip_begins_on_the_contact_not_on_a_segment_lifting_off_it(grip_start, starts):
    """A segment that has come 0.3 mm off its contact is still on the substrate (the band,
    for its friction), but its grip cannot begin there, as the paper's z > r_seg; with the
    rule of 0.2.3 (grip_start "touching") it could. Back on its contact it can."""
    cfg = CaterpillarConfig(sim=SimOptions(grip_start=grip_start))
    cfg, m, d, lay, c = setup(cfg)
    io = IO.from_data(d)
    c.reset(io, np.concatenate([np.zeros(3), np.full(5, 0.5 * math.pi)]))  # none grips
    rest = d.xpos[lay.segment_body[0], 2]
    d.xpos[lay.segment_body[0], 2] = rest + 3e-4
    assert c.observe(io).touching[0, 0]
    c.phases[0, 3:] = 1.5 * math.pi - cfg.body.omega * cfg.sim.control_dt  # every gripper wants to grip
    c.apply(io, np.zeros((1, 16)))
    assert bool(c.gripping[0, 0]) == starts and c.gripping[0, 1:].all()
    d.xpos[lay.segment_body[0], 2] = rest
    c.observe(io)
    c.apply(io, np.zeros((1, 16)))
    assert c.gripping[0].all()
