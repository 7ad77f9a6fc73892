"""The configuration: Table 1 defaults, the paper's variants, and bad input."""

import dataclasses
import math

import pytest
from hypothesis import given, strategies as st

from sensecpg_mj import config
from sensecpg_mj.config import BodyConfig, CaterpillarConfig, SimOptions, Terrain

TABLE_1 = {
    "omega": 3.14,
    "theta_grip": 0.0,
    "theta_max": 1.047,
    "theta_min": -1.047,
    "k_ts": 0.007,
    "c_ts": 0.007,
    "k_rtts": 0.07,
    "k_grip": 1000.0,
    "c_grip": 10.0,
    "k_seg": 300.0,
    "c_seg": 10.0,
    "eta_viscosity": 1.0,
    "eta_static": 0.1,
    "eta_dynamic": 0.1,
    "r_seg": 0.035,
    "m_seg": 0.003,
    "g": 9.8,
}


def test_defaults_are_table_1():
    body = BodyConfig()
    for name, value in TABLE_1.items():
        assert getattr(body, name) == value, name
    assert body.n_segments == 5 and body.f_max == 1.0
    assert body.rtts_phase0 == 0.0 and body.gripper_phase0 == 0.0


def test_counts_follow_eq_12():
    body = BodyConfig()
    assert body.n_oscillators == 8 and body.n_mechanosensors == 13 and body.middle == 2
    big = BodyConfig(n_segments=40)
    # "118 sensor inputs ... 38 RTTSs": the paper's 40-segment numbers
    assert big.n_mechanosensors == 118 and big.n_rtts == 38 and big.n_oscillators == 78
    assert BodyConfig(n_segments=80).n_mechanosensors == 238
    assert math.isclose(body.body_length, 0.35)


def test_named_variants():
    # The text's k_RTTS (0.7, 3.0, 5.0) read as N/rad: the torque constant is 2 r_seg times it
    a = config.condition_a()
    assert (a.k_rtts, a.k_seg) == (0.049, 20.0) and a.theta_max == 1.047
    assert a.k_rtts < config.BodyConfig().k_rtts  # "weakened", as the text says
    b = config.condition_b()
    assert (b.k_rtts, b.k_seg, b.theta_max, b.theta_min) == (0.21, 300.0, 1.570, -1.047)
    assert config.condition_b(theta_min=config.THETA_MIN_FIG8_CAPTION).theta_min == -1.407
    gc = config.ground_ceiling()
    assert (gc.k_seg, gc.c_seg, gc.k_rtts) == (300.0, 10.0, 0.35)
    assert math.isclose(gc.theta_grip, math.sin(math.pi / 4))
    assert math.isclose(gc.gripper_phase0, 1.5 * math.pi)
    # the torque reading, the ablation: the text's numbers as they stand
    assert config.condition_a(rtts_reading="torque").k_rtts == 0.7
    assert config.variant("condition_b", rtts_reading="torque").k_rtts == 3.0
    assert config.ground_ceiling(rtts_reading="torque").k_rtts == 5.0
    with pytest.raises(ValueError, match="'force', 'torque'"):
        config.condition_a(rtts_reading="newton")
    # everything not named stays Table 1
    for v in (a, b, gc):
        assert v.k_ts == 0.007 and v.m_seg == 0.003
    assert config.variant("condition_a", 40).n_segments == 40
    with pytest.raises(ValueError, match="condition_a"):
        config.variant("condition_c")


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("n_segments", 2, r"n_segments = 2 is out of range; allowed: \[3, inf\]"),
        ("n_segments", 5.0, "n_segments must be an integer"),
        ("k_seg", -1.0, r"k_seg = -1.0 is out of range; allowed: \[0.0, inf\]"),
        ("c_grip", -0.1, "c_grip"),
        ("m_seg", 0.0, r"m_seg = 0.0 is out of range; allowed: \(0.0, inf\]"),
        ("theta_min", 1.2, r"theta_min = 1.2 is out of range; allowed: \[-3.14159\d*, 1.047\]"),
        ("k_rtts", math.nan, "k_rtts must be a finite number"),
        ("omega", math.inf, "omega must be a finite number"),
        ("theta_grip", 1.5, "theta_grip"),
    ],
)
def test_bad_body_values_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        BodyConfig(**{field: value})


@given(
    st.sampled_from(
        [
            "k_ts",
            "c_ts",
            "k_rtts",
            "k_grip",
            "c_grip",
            "k_seg",
            "c_seg",
            "eta_viscosity",
            "eta_static",
            "eta_dynamic",
            "g",
            "f_max",
        ]
    ),
    st.floats(max_value=-1e-12, allow_nan=False, allow_infinity=False),
)
def test_any_negative_coefficient_is_rejected(field, value):
    with pytest.raises(ValueError, match=field):
        BodyConfig(**{field: value})


@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_theta_order(lo, hi):
    if lo <= hi:
        BodyConfig(theta_min=lo, theta_max=hi)
    else:
        with pytest.raises(ValueError, match="theta_min"):
            BodyConfig(theta_min=lo, theta_max=hi)


def test_terrain_and_sim_validation():
    assert Terrain().kind == "flat"
    step = Terrain(kind="step")
    assert (step.step_height, step.step_x, step.eps_hampered) == (0.08, 0.35, 1e-3)
    assert list(step.height([0.0, 0.349, 0.35, 1.0])) == [0.0, 0.0, 0.08, 0.08]
    with pytest.raises(ValueError, match="kind"):
        Terrain(kind="stairs")
    with pytest.raises(ValueError, match="step_height"):
        Terrain(kind="step", step_height=-0.01)
    with pytest.raises(ValueError, match="whole number of substeps"):
        SimOptions(timestep=0.003)
    with pytest.raises(ValueError, match="timestep"):
        SimOptions(timestep=0.02)
    with pytest.raises(ValueError, match="grip_impedance"):
        SimOptions(grip_impedance=1.0)
    with pytest.raises(ValueError, match="solver"):
        SimOptions(solver="Euler")


def test_overrides_and_round_trip():
    cfg = CaterpillarConfig().with_overrides(body={"k_rtts": 0.5}, sim={"timestep": 0.001})
    assert cfg.body.k_rtts == 0.5 and cfg.timestep == 0.001 and cfg.n_substeps == 10
    # a saved config writes its resolved numerics, so it reloads to the same physics
    again = CaterpillarConfig.from_dict(cfg.to_dict())
    assert again.to_dict() == cfg.to_dict() and again.sim.contact_timeconst == cfg.contact_timeconst == 0.002
    assert again.timestep == cfg.timestep and again.body == cfg.body and again.terrain == cfg.terrain
    with pytest.raises(ValueError, match=r"unknown body field\(s\) \['k_rts'\]"):
        CaterpillarConfig().with_overrides(body={"k_rts": 0.5})
    with pytest.raises(ValueError, match="k_seg"):
        CaterpillarConfig().with_overrides(body={"k_seg": -3})
    assert dataclasses.is_dataclass(cfg) and CaterpillarConfig().n_substeps == 20


def test_key_value_assignments_take_the_fields_types_and_refuse_bad_items():
    got = config.parse_assignments(BodyConfig, ["m_seg=0.03", "n_segments = 7"], "--body")
    assert got == {"m_seg": 0.03, "n_segments": 7} and isinstance(got["n_segments"], int)
    assert config.parse_assignments(SimOptions, ["timestep=0.0005"], "--sim") == {"timestep": 0.0005}
    assert config.parse_assignments(Terrain, [], "--terrain") == {}
    for items, match in [
        (["m_seg"], "takes KEY=VALUE"),
        (["=1"], "takes KEY=VALUE"),
        (["m_seg="], "KEY=VALUE"),
        (["mseg=1"], "unknown field 'mseg'; valid: .*m_seg"),
        (["m_seg=heavy"], "is not a float"),
        (["n_segments=5.5"], "is not a int"),
        (["m_seg=1", "m_seg=2"], "given twice"),
    ]:
        with pytest.raises(ValueError, match=match):
            config.parse_assignments(BodyConfig, items, "--body")


def test_the_timestep_and_the_contacts_follow_the_rtts_stiffness():
    bodies = {name: CaterpillarConfig(body=config.variant(name)) for name in config.VARIANTS}
    # every 5-segment body: 0.5 ms, with contacts of two timesteps (0.2.7; until 0.2.6 1 ms)
    assert all(c.timestep == 0.0005 and c.contact_timeconst == 0.001 for c in bodies.values())
    # the soft body with 40 segments or more: 2.5 ms, 5 ms contacts (docs/DECISIONS.md, "The timestep")
    many = {n: CaterpillarConfig(body=BodyConfig(n_segments=n)) for n in (20, 39, 40, 80)}
    assert {n: c.timestep for n, c in many.items()} == {20: 0.0005, 39: 0.0005, 40: 0.0025, 80: 0.0025}
    assert many[80].contact_timeconst == 0.005
    stiff40 = dataclasses.replace(config.condition_b(), n_segments=40)
    assert CaterpillarConfig(body=stiff40).timestep == 0.0005  # the stiff bodies keep theirs
    # the torque reading's bodies too, with the stiffest stable contact
    stiff = [
        CaterpillarConfig(body=config.variant(name, rtts_reading="torque"))
        for name in ("condition_a", "condition_b", "ground_ceiling")
    ]
    assert all(c.timestep == 0.0005 and c.contact_timeconst == 2 * c.timestep for c in stiff)
    chosen = CaterpillarConfig(body=config.variant("condition_b"), sim=SimOptions(contact_timeconst=0.003))
    assert chosen.contact_timeconst == 0.003  # an explicit value wins
    with pytest.raises(ValueError, match="contact_timeconst"):
        SimOptions(contact_timeconst=0.0)


def test_a_saved_none_timestep_is_read_with_the_rule_it_ran_with():
    for variant_name, then in (
        ("table1", 0.002),
        ("condition_a", 0.001),
        ("condition_b", 0.001),
        ("ground_ceiling", 0.0005),
    ):
        d = CaterpillarConfig(body=config.variant(variant_name, rtts_reading="torque")).to_dict()
        d["sim"]["timestep"] = None
        assert CaterpillarConfig.from_dict(d).timestep == then, variant_name


def test_a_config_saved_before_0_2_3_keeps_its_contacts_and_its_touch_band():
    """Before 0.2.3 a segment was on the substrate anywhere within its touch tolerance, and
    the soft bodies' contacts took 5 ms: a saved config without landing_tolerance, or with a
    None contact time constant, is read with those rules."""
    d = CaterpillarConfig().to_dict()
    assert d["sim"]["landing_tolerance"] == 0.0 and CaterpillarConfig.from_dict(d).sim.landing_tolerance == 0.0
    del d["sim"]["landing_tolerance"]
    d["sim"]["touch_tolerance"] = 1e-3
    d["sim"]["contact_timeconst"] = None
    old = CaterpillarConfig.from_dict(d)
    assert old.sim.landing_tolerance == old.sim.touch_tolerance == 1e-3 and old.contact_timeconst == 0.005
    stiff = CaterpillarConfig(body=config.variant("condition_b", rtts_reading="torque")).to_dict()
    stiff["sim"]["contact_timeconst"] = None
    assert CaterpillarConfig.from_dict(stiff).contact_timeconst == 2 * 0.0005
    with pytest.raises(ValueError, match="landing_tolerance"):
        SimOptions(landing_tolerance=1e-3, touch_tolerance=6e-4)


def test_seg_damping_is_axial_or_full_and_can_be_set_from_the_command_line():
    assert BodyConfig().seg_damping == "axial"
    with pytest.raises(ValueError, match="seg_damping must be one of 'axial', 'full'"):
        BodyConfig(seg_damping="radial")
    assert config.parse_assignments(BodyConfig, ["seg_damping=full"], "--body") == {"seg_damping": "full"}
    cfg = CaterpillarConfig(body=BodyConfig(seg_damping="full"))
    assert CaterpillarConfig.from_dict(cfg.to_dict()).body.seg_damping == "full"
    old = cfg.to_dict()
    del old["body"]["seg_damping"]  # a config saved before the field existed ran with the axial damper
    assert CaterpillarConfig.from_dict(old).body.seg_damping == "axial"


def test_a_config_saved_before_0_2_4_starts_its_grips_anywhere_on_the_substrate():
    """Before 0.2.4 a grip could begin on any segment on the substrate, the 0.6 mm band
    included: a saved config without grip_start is read with that rule; a bad value is
    refused, saying what is valid."""
    d = CaterpillarConfig().to_dict()
    assert d["sim"]["grip_start"] == "contact" and CaterpillarConfig.from_dict(d).sim.grip_start == "contact"
    del d["sim"]["grip_start"]
    assert CaterpillarConfig.from_dict(d).sim.grip_start == "touching"
    with pytest.raises(ValueError, match="'contact' or 'touching'"):
        SimOptions(grip_start="band")
