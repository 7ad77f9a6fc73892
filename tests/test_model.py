"""The generated MJCF: structure, kinematics, signs, contacts and the committed files."""

import pathlib

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sensecpg_mj import config, model
from sensecpg_mj.config import BodyConfig, CaterpillarConfig, SimOptions, Terrain
from sensecpg_mj.layout import Layout

MODELS = pathlib.Path(__file__).resolve().parent.parent / "models"


def compile_(cfg):
    m = mujoco.MjModel.from_xml_string(model.to_xml(cfg))
    return m, mujoco.MjData(m), Layout.from_model(m, cfg)


@pytest.mark.parametrize("fname", sorted(model.STANDARD_MODELS))
def test_committed_models_are_current(fname):
    cfg = model.STANDARD_MODELS[fname]()
    fresh = model.to_xml(cfg, model_name=fname[:-4])
    path = MODELS / fname
    assert path.exists(), f"{path} is missing: run `python -m sensecpg_mj.model --write models/`"
    assert path.read_text() == fresh, f"{path} is stale: regenerate with `python -m sensecpg_mj.model --write models/`"


@pytest.mark.parametrize("fname", sorted(model.STANDARD_MODELS))
def test_committed_models_load_and_have_a_following_camera(fname):
    m = mujoco.MjModel.from_xml_path(str(MODELS / fname))
    n = model.STANDARD_MODELS[fname]().body.n_segments
    assert m.nq == m.nv == 2 * n  # the 2N degrees of freedom of N planar point masses
    # RTTS and x dampers; per gripper an x spring and a z hold, each with a mocap anchor; per
    # segment a dry-friction tendon to a fixed site (SimOptions.coulomb "tendon", the default)
    assert m.nu == (n - 2) + n and m.neq == 2 * n and m.nmocap == 2 * n
    assert m.ntendon == 3 * n  # x springs, z holds, friction
    cam = m.camera("side")
    assert cam.mode[0] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 10)
    assert np.all(np.isfinite(d.qpos))


def test_chain_is_rooted_at_the_middle():
    for n in (3, 4, 5, 40):
        m, _, lay = compile_(CaterpillarConfig(body=BodyConfig(n_segments=n)))
        root = lay.segment_body[n // 2]
        assert m.body_parentid[root] == 0
        depth = max(_depth(m, b) for b in lay.segment_body)
        assert depth == (n - 1) - n // 2 + 1 or depth == n // 2 + 1


def _depth(m, b):
    d = 0
    while b:
        b = m.body_parentid[b]
        d += 1
    return d


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 12), kind=st.sampled_from(["flat", "step", "ceiling"]), seed=st.integers(0, 10**6))
def test_forward_kinematics_matches_mujoco(n, kind, seed):
    cfg = CaterpillarConfig(body=BodyConfig(n_segments=n), terrain=Terrain(kind=kind))
    m, d, lay = compile_(cfg)
    rng = np.random.default_rng(seed)
    d.qpos[:] = rng.normal(scale=0.5, size=m.nq)
    mujoco.mj_kinematics(m, d)
    fk = lay.segment_positions(d.qpos[None])[0]
    np.testing.assert_allclose(fk, d.xpos[lay.segment_body][:, [0, 2]], atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 12), kind=st.sampled_from(["flat", "step", "ceiling"]), seed=st.integers(0, 10**6))
def test_the_full_dampers_tendons_measure_each_links_world_angle(n, kind, seed):
    """seg_damping="full": tendon k's length moves with the world angle of link (k, k+1),
    all with one sign, in any pose; the axial body has no such tendons."""
    cfg = CaterpillarConfig(body=BodyConfig(n_segments=n, seg_damping="full"), terrain=Terrain(kind=kind))
    m, d, lay = compile_(cfg)
    turns = [m.tendon(model.names(cfg).turn(k)).id for k in range(n - 1)]

    def measure():
        mujoco.mj_kinematics(m, d)
        mujoco.mj_tendon(m, d)
        link = np.diff(d.xpos[lay.segment_body][:, [0, 2]], axis=0)
        return np.arctan2(link[:, 1], link[:, 0]), d.ten_length[turns].copy()

    angle0, length0 = measure()
    rng = np.random.default_rng(seed)
    d.qpos[:] = rng.normal(scale=0.5, size=m.nq)
    d.qpos[lay.link_qpos] = rng.normal(scale=0.01, size=len(lay.link_qpos))  # links stretch, never reverse
    angle, length = measure()
    # turning about +y lowers +x; the tendons sum angles unwrapped, the arctan wraps them
    np.testing.assert_allclose(np.angle(np.exp(1j * (length - length0 + angle - angle0))), 0.0, atol=1e-9)
    # the axial body's tendons: the grippers' two and the dry friction's one per segment
    assert compile_(CaterpillarConfig(body=BodyConfig(n_segments=n)))[0].ntendon == 3 * n


@pytest.mark.parametrize("seg_damping", ["axial", "full"])
def test_only_the_full_damper_resists_a_rigid_turn_in_the_air(seg_damping):
    """The straight body spun about its middle in the air with no gravity: the axial
    damper (along the links) lets it turn on, the authors' full damper brakes the turn
    of every link at about the rigid-body rate (N-1) c_seg (2 r_seg)^2 / I (the body
    bends a little under it, so not exactly), and neither moves the centre of mass."""
    b = BodyConfig(g=0.0, theta_grip=-1.0, k_rtts=0.0, k_ts=5.0, seg_damping=seg_damping)
    cfg = CaterpillarConfig(body=b, sim=SimOptions(timestep=1e-4))
    m, d, lay = compile_(cfg)
    d.qpos[lay.root_z] = 1.0
    d.qvel[m.joint("root_pitch").dofadr[0]] = 1.0
    mujoco.mj_forward(m, d)
    root = lay.segment_body[b.middle]
    com0 = d.subtree_com[root].copy()
    while d.time < 1e-3 - 1e-9:
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    inertia = b.m_seg * sum(((i - b.middle) * 2 * b.r_seg) ** 2 for i in range(b.n_segments))
    rate = (b.n_segments - 1) * b.c_seg * (2 * b.r_seg) ** 2 / inertia
    # each link's turning rate: the velocity of its far end across it, over its length
    pos, vel = d.xpos[lay.segment_body][:, [0, 2]], np.array([_point_velocity(m, d, i) for i in lay.segment_body])
    link, dv = np.diff(pos, axis=0), np.diff(vel, axis=0)
    turning = (link[:, 0] * dv[:, 1] - link[:, 1] * dv[:, 0]) / np.sum(link**2, axis=1)
    if seg_damping == "axial":
        np.testing.assert_allclose(np.abs(turning), 1.0, rtol=1e-3)
    else:
        expected = np.exp(-rate * d.time)
        assert np.all((0.8 * expected < np.abs(turning)) & (np.abs(turning) < 1.3 * expected)), (turning, expected)
    assert np.linalg.norm(d.subtree_com[root] - com0) < 1e-9


def _point_velocity(m, d, body):
    """World (x, z) velocity of a body's origin."""
    v = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, v, 0)
    return v[[3, 5]]


@pytest.mark.parametrize("kind", ["flat", "ceiling"])
@pytest.mark.parametrize("i", [1, 2, 3])
def test_positive_rtts_target_bends_away_from_the_substrate(kind, i):
    cfg = CaterpillarConfig(terrain=Terrain(kind=kind))
    m, d, lay = compile_(cfg)
    d.eq_active[lay.grip_eq[[0, -1]]] = 1  # hold the ends (the anchors start at the segments)
    d.ctrl[lay.rtts_actuator[i - 1]] = 0.8
    mujoco.mj_step(m, d, 1000)  # 2 s
    z = lay.segment_positions(d.qpos[None])[0][:, 1]
    away = model.substrate_sign(cfg) * (z[i] - 0.5 * (z[i - 1] + z[i + 1]))
    assert away > 0.01, "segment i must rise above its neighbours (away from the substrate)"
    # the joint goes towards the target, short of it (the TS and the other RTTS resist)
    assert 0.3 < d.qpos[lay.bend_qpos[i - 1]] < 0.8


def test_body_rests_on_the_substrate():
    for kind in ("flat", "ceiling"):
        cfg = CaterpillarConfig(
            body=config.ground_ceiling() if kind == "ceiling" else BodyConfig(k_rtts=0.0), terrain=Terrain(kind=kind)
        )
        m, d, lay = compile_(cfg)
        if kind == "ceiling":  # hold on with every gripper (x spring and z hold), as the ceiling task starts
            d.eq_active[lay.grip_eq] = 1
            d.eq_active[lay.hold_eq] = 1
            d.ctrl[lay.rtts_actuator] = 0.0
        mujoco.mj_step(m, d, 2500)  # 5 s
        pos = lay.segment_positions(d.qpos[None])[0]
        start = np.array(model.initial_positions(cfg))
        np.testing.assert_allclose(pos, start, atol=1e-3)


def test_a_turned_segment_slides_instead_of_rolling():
    """The paper's segments are point masses. A turned MuJoCo sphere of radius r_seg would
    roll r_seg * angle; with the contact at the centre the segment stays put."""

    def turn(contact_radius):
        # MuJoCo's contact friction, which rolls a sphere; under the default coulomb "tendon"
        # the contact is frictionless and cannot roll a segment at all
        cfg = CaterpillarConfig(sim=SimOptions(contact_radius=contact_radius, coulomb="contact"))
        m = mujoco.MjModel.from_xml_string(model.segment_probe_xml(cfg))
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, 200)
        x0 = d.qpos[0]
        for _ in range(round(1.0 / m.opt.timestep)):  # turn at 2 rad/s for 1 s
            d.qvel[2] = 2.0
            mujoco.mj_step(m, d)
        assert d.ncon == 1, "the segment must stay in contact"
        return abs(d.qpos[0] - x0), abs(d.qpos[2])

    rho = SimOptions().contact_radius
    moved, angle = turn(rho)
    assert angle > 1.9
    assert moved <= 1.05 * rho * angle  # at most the collision sphere's own roll, 0.2 mm
    rolled, _ = turn(0.0349)  # a sphere of (almost) the segment radius
    assert rolled > 10 * moved


def test_weld_and_connect_grippers_are_the_same_constraint(wave):
    """The 3-D x springs of sensecpg-mj 0.1 (the default is now a tendon along x)."""
    from sensecpg_mj.engine import Engine
    from sensecpg_mj.suite import task_spec

    out = []
    for kind in ("connect", "weld"):
        spec = task_spec("crawl", time_limit=3.0, sim={"grip_constraint": kind})
        assert f"<{kind} " in spec.xml()
        r = Engine(spec, 1, 1).run(np.zeros(spec.action_size), phases=wave(spec.config.body), record=True)
        assert r.record["gripping"].any()
        out.append(r.record["qpos"])
    np.testing.assert_allclose(out[0], out[1], atol=1e-12)


def test_mujocos_contact_friction_needs_one_coefficient():
    """Under coulomb "contact" (the tendon takes both: tests/test_coulomb.py)."""
    with pytest.raises(ValueError, match="eta_static"):
        model.to_xml(CaterpillarConfig(body=BodyConfig(eta_static=0.2), sim=SimOptions(coulomb="contact")))
    with pytest.raises(ValueError, match="contact_radius"):
        model.to_xml(CaterpillarConfig(sim=SimOptions(contact_radius=0.05)))


def test_write_command(tmp_path, capsys):
    assert model.main(["--write", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(model.STANDARD_MODELS)
    assert model.main(["--segments", "7", "--terrain", "step"]) == 0
    assert 'model="caterpillar7_step"' in capsys.readouterr().out
    with pytest.raises(SystemExit):
        model.main(["--segments", "2"])


def test_internal_forces_conserve_momentum_in_the_air(wave):
    """In the air with no gravity, the RTTS, springs and dampers are internal forces: the
    body wiggles but its centre of mass stays at rest, up to the integrator's first-order
    error (semi-implicit Euler in joint coordinates), which halves with the timestep."""
    from sensecpg_mj.cpg import CPG
    from sensecpg_mj.runtime import IO

    def drift(dt):
        cfg = CaterpillarConfig(body=BodyConfig(g=0.0, theta_grip=-1.0), sim=SimOptions(timestep=dt))
        m, d, lay = compile_(cfg)
        d.qpos[lay.root_z] = 1.0
        mujoco.mj_forward(m, d)
        c = CPG(cfg, lay, 1)
        io = IO.from_data(d)
        c.reset(io, wave(cfg.body))
        root = lay.segment_body[cfg.body.middle]
        com0 = d.subtree_com[root].copy()
        spread = 0.0
        for _ in range(200):  # 2 s
            c.observe(io)
            c.apply(io, np.zeros((1, 16)))
            mujoco.mj_step(m, d, cfg.n_substeps)
            spread = max(spread, np.ptp(d.qpos[lay.bend_qpos]))
        mujoco.mj_forward(m, d)
        assert spread > 0.5, "the body must actually bend"
        return np.linalg.norm(d.subtree_com[root] - com0)

    coarse, fine = drift(0.002), drift(0.001)
    assert coarse < 2e-3  # against segment excursions of centimetres
    assert 0.4 < fine / coarse < 0.6


def test_passive_energy_decays_without_drive():
    """With no RTTS and no gravity, a bent and stretched body only loses energy."""
    cfg = CaterpillarConfig(body=BodyConfig(k_rtts=0.0, g=0.0))
    m, d, lay = compile_(cfg)
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d.qpos[lay.root_z] = 1.0
    d.qpos[lay.bend_qpos] = [0.6, -0.4, 0.8]
    d.qpos[lay.link_qpos] = [0.01, -0.01, 0.005, 0.0]
    mujoco.mj_forward(m, d)
    energy = [d.energy.sum()]
    for _ in range(round(0.5 / m.opt.timestep)):  # 0.5 s
        mujoco.mj_step(m, d)
        energy.append(d.energy.sum())
    energy = np.array(energy)
    assert energy[0] > 1e-4
    assert np.all(np.diff(energy) <= 1e-12)
    assert energy[-1] < 0.05 * energy[0]


def test_through_substrate_is_the_centre_past_the_ground_plane_or_the_ceiling():
    from sensecpg_mj.model import CEILING_HEIGHT, through_substrate

    flat = CaterpillarConfig()
    step = CaterpillarConfig(terrain=Terrain(kind="step"))
    ceiling = CaterpillarConfig(terrain=Terrain(kind="ceiling"))
    pos = np.zeros((3, 5, 2))
    pos[..., 1] = 0.035
    pos[1, 2, 1] = -1e-6  # one centre just below the ground plane
    pos[2, 4, 1] = 0.0  # on the plane: a contact pressed a whole r_seg deep, not yet through
    assert list(through_substrate(flat, pos)) == [False, True, False]
    assert list(through_substrate(step, pos)) == [False, True, False]
    assert through_substrate(flat, pos[1]) and not through_substrate(flat, pos[0])  # one body, (N, 2)
    hanging = np.zeros((2, 5, 2))
    hanging[..., 1] = CEILING_HEIGHT - 0.035
    hanging[1, 0, 1] = CEILING_HEIGHT + 1e-6
    assert list(through_substrate(ceiling, hanging)) == [False, True]
    assert not through_substrate(ceiling, np.zeros((5, 2)))  # fallen to the floor is a fall, not this
    on_step = np.zeros((3, 5, 2))
    on_step[..., 1] = 0.035
    on_step[1, 4] = (0.35 + 0.036, 0.035)  # pushed 3.6 cm through the step's face
    on_step[2, 4] = (0.35 + 0.001, 0.035)  # blocked at the face, 1 mm into it
    assert list(through_substrate(step, on_step)) == [False, True, False]
    assert not through_substrate(flat, on_step).any()  # no step there


def test_depth_into_the_substrate_is_measured_from_the_rest_height_over_ground_step_and_ceiling():
    from sensecpg_mj.model import CEILING_HEIGHT, depth_into_substrate

    r = 0.035
    flat, step = CaterpillarConfig(), CaterpillarConfig(terrain=Terrain(kind="step"))
    ceiling = CaterpillarConfig(terrain=Terrain(kind="ceiling"))
    pos = np.array([[0.0, r], [0.1, r - 0.002], [0.2, r + 0.05], [0.40, 0.08 + r - 0.003], [0.3502, r]])
    np.testing.assert_allclose(depth_into_substrate(flat, pos), [0.0, 0.002, -0.05, -0.077, 0.0], atol=1e-12)
    # on the step (x >= 0.35) the rest height is its top plus r_seg; a centre blocked at the
    # step's face and 0.2 mm into it is 0.2 mm deep, not the step's height
    np.testing.assert_allclose(depth_into_substrate(step, pos), [0.0, 0.002, -0.05, 0.003, 0.0002], atol=1e-12)
    hanging = np.array([[0.0, CEILING_HEIGHT - r + 0.004], [0.1, CEILING_HEIGHT - r - 0.01]])
    np.testing.assert_allclose(depth_into_substrate(ceiling, hanging), [0.004, -0.01], atol=1e-12)


def test_the_steps_face_only_blocks_and_its_top_rubs():
    """The paper's face stops a segment's forward motion and nothing else: a segment pushed
    against it falls as freely as through the air. On the top, the substrate's friction acts:
    a push smaller than eta N moves a resting segment by no more than the contact's give."""
    from sensecpg_mj.config import Terrain

    # the probe has no CPG to set the friction tendon's limit, so the top's friction is
    # MuJoCo's contact friction here; tests/test_coulomb.py checks the tendon's
    cfg = CaterpillarConfig(
        body=BodyConfig(eta_viscosity=0.0), terrain=Terrain(kind="step"), sim=SimOptions(coulomb="contact")
    )
    t, r = cfg.terrain, cfg.body.r_seg
    m = mujoco.MjModel.from_xml_string(model.segment_probe_xml(cfg))
    d = mujoco.MjData(m)
    x0, z0 = 0.0, r  # the probe's body frame starts at the first segment's place
    d.qpos[:2] = [t.step_x - x0 - 2e-4, 0.07 - z0]  # against the face, 3.5 cm up
    d.xfrc_applied[1, 0] = 0.05  # pressed into it
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, int(round(0.05 / m.opt.timestep)))
    drop = 0.07 - (d.qpos[1] + z0)
    n, dt = int(round(0.05 / m.opt.timestep)), m.opt.timestep
    free = cfg.body.g * dt**2 * n * (n + 1) / 2  # free fall, in the integrator's own steps
    assert d.qpos[0] + x0 <= t.step_x + 1e-3, "the face did not block"
    assert drop == pytest.approx(free, rel=0.02), "the face rubbed"
    # on the top, pushed with half of what static friction can hold
    mujoco.mj_resetData(m, d)
    d.qpos[:2] = [t.step_x + 0.1 - x0, t.step_height + r - z0]
    d.xfrc_applied[1, 0] = 0.5 * cfg.body.eta_static * cfg.body.m_seg * cfg.body.g
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, int(round(0.5 / m.opt.timestep)))
    assert abs(d.qpos[0] + x0 - (t.step_x + 0.1)) < 2e-3, "the top does not hold by friction"


@pytest.mark.parametrize("below_top, climbs", [(0.5e-3, True), (1.5e-3, False)])
def test_the_step_blocks_a_centre_only_where_eq_14_holds(below_top, climbs):
    """The paper blocks a centre at the face while z <= h + r_seg - eps_hampered (Eq. 14):
    a segment pushed forward 0.5 mm below the top's resting height goes on over the edge,
    onto the top, as the reference's does; 1.5 mm below, the face stops it."""
    from sensecpg_mj.config import Terrain

    cfg = CaterpillarConfig(terrain=Terrain(kind="step"))
    t, r = cfg.terrain, cfg.body.r_seg
    m = mujoco.MjModel.from_xml_string(model.segment_probe_xml(cfg))
    d = mujoco.MjData(m)
    x0, z0 = 0.0, r
    rest = t.step_height + r  # the centre's height resting on the top
    d.qpos[:2] = [t.step_x - 1e-4 - x0, rest - below_top - z0]
    d.xfrc_applied[1, 0] = 0.05  # about 1.7 m g, forward
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, int(round(0.1 / m.opt.timestep)))
    x, z = d.qpos[0] + x0, d.qpos[1] + z0
    if climbs:
        assert x > t.step_x + 0.01, "the edge stopped a centre that Eq. (14) lets pass"
        assert z == pytest.approx(rest, abs=5e-4), "it is not on the top"
    else:
        assert x <= t.step_x + 1e-3, "the face did not block"
