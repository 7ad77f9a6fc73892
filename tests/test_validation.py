"""The MuJoCo model against the paper's point-mass model (sensecpg_mj.validate)."""

import numpy as np
import pytest

from sensecpg_mj import validate

# The comparisons with the reference model, whose NumPy sub-steps take about 4 s of one core
# a simulated second: the slow tier (`pytest -m "not slow"` leaves them out).
pytestmark = pytest.mark.slow


@pytest.mark.parametrize(
    "check",
    [validate.rest, validate.relaxation, validate.rtts_step, validate.grip_pull, validate.grip_lift],
    ids=lambda f: f.__name__,
)
def test_elementary_responses_agree(check):
    r = check()
    assert r["ok"], r


def test_relaxation_follows_the_analytic_chain():
    r = validate.relaxation()
    assert r["analytic"] == pytest.approx(0.0337, abs=5e-4)  # c / k-scale time of the 5-mass chain
    assert r["mujoco"] == pytest.approx(r["analytic"], rel=0.05)
    assert r["reference"] == pytest.approx(r["analytic"], rel=0.01)


# How far Table 1's open-loop gaits may move from the reference model: set after they were
# measured to agree within 1 % (docs/measurements/validate.txt), a guard on the physics that
# is tighter than the broad gait bound.
TABLE_1_RATIO_TOLERANCE = 0.05


def _ratio(task, lag, sim=None, ref=None):
    dx_mj, dx_ref = validate.wave_displacements(task, lag, 10.0, sim, ref)
    return dx_mj / dx_ref


@pytest.mark.parametrize("task, lag", validate.GAITS)
def test_open_loop_gaits_agree(task, lag):
    r = validate.gait(task, lag)
    assert r["same_grip_sequence"], r
    assert r["grips"] >= 20
    assert r["max_release_difference_s"] <= 0.01  # releases are set by the phase alone
    assert np.sign(r["mujoco"]) == np.sign(r["reference"]) and abs(r["reference"]) > 0.05
    lo, hi = validate.RATIO_BOUNDS
    assert lo <= r["ratio"] <= hi, r
    if task == "crawl":
        # Table 1's body, whose stiffer links make it far less sensitive to the contact model
        # than condition A's: the two models agree within 0.4 % on both waves
        # (docs/DECISIONS.md), so 5 % is a change in the physics, not contact noise.
        assert r["ratio"] == pytest.approx(1.0, abs=TABLE_1_RATIO_TOLERANCE), r


@pytest.mark.parametrize("task, lag", validate.GAITS_NO_GRIP)
def test_gaits_without_grips_agree(task, lag):
    r = validate.gait_without_grips(task, lag)
    # theta_grip = -1: only a phase of exactly 3 pi / 2 grips, which the wave gives the tail
    # at t = 0 for one control step
    assert r["grips"] <= 1 and abs(r["reference"]) > 0.005
    lo, hi = validate.RATIO_BOUNDS
    assert lo <= r["ratio"] <= hi, r


# 0.2.5's numerics, strict: with no grip, from 16 starts, MuJoCo's mean displacement at lag
# 0.5 was 0.67 of the reference's, because MuJoCo's contact friction lifts a pressed, sliding
# segment off the substrate (docs/DECISIONS.md, "The ground row's cause"); under the Coulomb
# tendon it is 0.935 (`python -m sensecpg_mj.validate`). A change that makes it pass has
# changed what 0.2.5's options mean.
@pytest.mark.xfail(strict=True, reason="0.2.5's contact friction lifts a sliding segment (issue 52)")
def test_on_0_2_5s_numerics_the_grip_free_lag_05_wave_under_travels_in_mujoco():
    r = validate.gait_without_grips("crawl", 0.5, sim=validate.MODEL_0_2_5)
    lo, hi = validate.RATIO_BOUNDS
    assert lo <= r["ratio"] <= hi, r


@pytest.mark.parametrize("variant", [{"viscous": False}, {"damping": "full"}])
def test_the_ratio_bound_catches_known_pitfalls(variant):
    lo, hi = validate.RATIO_BOUNDS
    assert not lo <= _ratio("crawl", 0.5, ref=variant) <= hi


REPO = __import__("pathlib").Path(__file__).resolve().parent.parent
# The committed controllers of the fixed model (issue 52's check runs, one seed each); the
# reproduction retrains every experiment into results/.
NEW_RUNS = REPO / "results-v0.2"
CRAWL_SENSE = NEW_RUNS / "crawl-sense" / "seed0"


@pytest.mark.skipif(not (CRAWL_SENSE / "mu.npz").exists(), reason="the committed crawl-sense run is not here")
def test_a_trained_controller_inches_closed_loop_in_both_models():
    """SenseCPG trained in MuJoCo, read by each model's own sensors: both bodies inch
    forward, arch to about the same shape and never turn over (5 s)."""
    r = validate.closed_loop(CRAWL_SENSE, "mu", 5.0)
    for name in ("mujoco", "reference"):
        m = r[name]
        assert m["displacement_m"] > 0.05 and m["gait_type"] == "inching" and m["turned_over_fraction"] == 0.0
        assert 0.1 < m["highest_rise_m"] < 0.3  # an arch of a few segment radii, not a jump
        assert len(m["highest_rise_per_segment_m"]) == 5
    assert r["mujoco"]["highest_rise_m"] == pytest.approx(r["reference"]["highest_rise_m"], rel=0.2)
    # the same arch, segment by segment (tail to head), not only the same top: within a centimetre
    assert r["mujoco"]["highest_rise_per_segment_m"] == pytest.approx(
        r["reference"]["highest_rise_per_segment_m"], abs=0.01
    )


CONDITION_A = NEW_RUNS / "condition-a" / "seed0"


@pytest.mark.skipif(not (CONDITION_A / "mu.npz").exists(), reason="the committed condition-a run is not here")
def test_the_authors_full_damping_resists_the_rearing_of_condition_a():
    """Condition A's trained controller (5 s): with the paper's axial damper both bodies rear
    a segment several radii high (0.16 m, r_seg = 35 mm); with the authors' full-velocity
    damper, which also damps the links' turning, the same controller lifts neither more
    than a third of that. Both models agree on both."""
    axial = validate.closed_loop(CONDITION_A, "mu", 5.0)
    full = validate.closed_loop(CONDITION_A, "mu", 5.0, damping="full")
    assert axial["seg_damping"] == "axial" and full["seg_damping"] == "full"
    for name in ("mujoco", "reference"):
        assert axial[name]["highest_rise_m"] > 3 * 0.035
        assert full[name]["highest_rise_m"] < 0.3 * axial[name]["highest_rise_m"]
    for r in (axial, full):
        assert r["mujoco"]["highest_rise_m"] == pytest.approx(r["reference"]["highest_rise_m"], rel=0.2)


def test_the_closed_loop_comparison_refuses_bad_input(tmp_path):
    with pytest.raises(ValueError, match="params"):
        validate.closed_loop(CRAWL_SENSE, "worst")
    with pytest.raises(ValueError, match="seg_damping"):
        validate.closed_loop(CRAWL_SENSE, "mu", 1.0, damping="radial")
    step = NEW_RUNS / "step-sense" / "seed0"
    if step.exists():
        with pytest.raises(ValueError, match="terrain"):
            validate.closed_loop(step, "best", 1.0)
    with pytest.raises(SystemExit):
        validate.main(["--run", str(tmp_path / "nothing-here")])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--sizes", "--sim", "timestep=0.0005"], "--sim applies to --closed-loop and the open-loop checks"),
        (["--sim", "timstep=1"], "unknown field 'timstep'"),
        (["--closed-loop", "results-v0.2/crawl-sense/seed0", "--sim", "timstep=1"], "unknown field 'timstep'"),
        (["--closed-loop", "results-v0.2/crawl-sense/seed0", "--sim", "timestep"], "KEY=VALUE"),
        (["--mujoco-body", "eta_dynamic=0"], "--mujoco-body applies to --closed-loop"),
        (["--closed-loop", "results-v0.2/crawl-sense/seed0", "--mujoco-body", "eta=0"], "unknown field 'eta'"),
    ],
)
def test_the_gate_command_refuses_a_bad_sim_option(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        validate.main(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err


def test_a_mujoco_body_diagnosis_changes_mujoco_alone():
    """`mujoco_body` (the gate's --mujoco-body): MuJoCo's body without the contact's Coulomb
    friction moves differently, and the reference's side of the comparison is the same."""
    folder = NEW_RUNS / "crawl-sense" / "seed0"
    if not (folder / "mu.npz").exists():
        pytest.skip(f"{folder} is not trained yet")
    as_is = validate.closed_loop_compare(folder, seconds=2.0, starts=2)
    frictionless = validate.closed_loop_compare(
        folder, seconds=2.0, starts=2, mujoco_body={"eta_dynamic": 0.0, "eta_static": 0.0}
    )
    assert frictionless["reference_m_per_start"] == as_is["reference_m_per_start"]
    assert frictionless["mujoco_m_per_start"] != as_is["mujoco_m_per_start"]


@pytest.mark.parametrize("task,lag", [("crawl", 1.0), ("condition_a", 1.0), ("condition_b", 1.57)])
def test_the_full_damper_agrees_with_the_reference(task, lag):
    """seg_damping="full" (the authors' damper: a fixed tendon on each link's world angle
    in MuJoCo, the whole relative velocity in the point-mass model): the same open-loop
    wave moves both bodies the same way, within the gait bound."""
    r = validate.gait(task, lag, 10.0, body={"seg_damping": "full"})
    lo, hi = validate.RATIO_BOUNDS
    assert r["same_grip_sequence"] and lo <= r["ratio"] <= hi, r


@pytest.mark.parametrize("task", ["crawl", "condition_a"])
def test_the_full_damper_stops_the_lag_05_wave_in_both_models(task):
    """On Table 1's body and condition A's the full damper resists bending so much that a
    wave that carries the axial body 0.19-0.30 m in 10 s leaves it where it was, in both
    models."""
    axial = validate.gait(task, 0.5, 10.0)
    full = validate.gait(task, 0.5, 10.0, body={"seg_damping": "full"})
    assert axial["mujoco"] > 0.15 and axial["reference"] > 0.15
    assert abs(full["mujoco"]) < 0.02 and abs(full["reference"]) < 0.02


# -- the sensors, open loop --------------------------------------------------------------------
@pytest.mark.parametrize("task, lag", validate.SENSOR_GAITS)
def test_the_sensor_time_series_match_the_references(task, lag):
    """Each channel of Eq. (12) on an open-loop wave, against the reference's, outside the
    windows in which a touch-down or a new grip settles (validate.SENSOR_BOUNDS); the largest
    z impulse a gripper passes inside one of those windows agrees within a factor of 1.5
    either way (0.79 to 1.03 at 0.5 and 1 ms and on 0.2.5's numerics; 27 to 89 times with the
    hold fighting the contact, the next test)."""
    r = validate.sensors(task, lag)
    assert r["ok"], [c for c in r["channels"] if not c["ok"]]
    assert r["settling_fraction"] < 0.3
    impulse, factor = r["onset_impulse_F_gz"], validate.ONSET_IMPULSE_FACTOR
    assert impulse["reference"] / factor <= impulse["mujoco"] <= factor * impulse["reference"], impulse


def test_the_sensor_comparison_catches_the_hold_fighting_the_contact():
    """The negative control: the hold anchored where the segment is, as in sensecpg-mj 0.1,
    fights the contact, and its z tensions miss the reference's by many times their scale."""
    r = validate.sensors("crawl", 0.5, sim={"hold_clearance": None})
    assert not r["ok"]
    assert r["worst"]["F_gz"] > 5 * validate.SENSOR_BOUNDS["F_gz"]
    impulse = r["onset_impulse_F_gz"]
    assert impulse["mujoco"] > 10 * impulse["reference"], impulse


# -- the closed-loop gate ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "run",
    [
        "crawl-sense/seed0",
        "crawl-local/seed0",
        "step-sense/seed0",
        "step-local/seed0",
        "condition-a/seed0",
        "ground/seed0",
    ],
)
def test_the_closed_loop_gate_passes_on_controllers_of_the_fixed_model(run):
    """Trained controllers on today's numerics, each model reading its own sensors, over the
    gate's 20 s from its 32 starts: the mean displacements, the grip duties and every
    sensor channel's statistics agree. (The Kuramoto controller's crawl row is the next
    test's; its step row, condition B's chaotic one and the ceiling's are in `python -m
    sensecpg_mj.validate --closed-loop`. Over 10 s from four starts the percentiles are too
    noisy for the bounds: three of the rows part there.)"""
    folder = NEW_RUNS / run
    if not (folder / "mu.npz").exists():
        pytest.skip(f"{folder} is not trained yet")
    r = validate.closed_loop_compare(folder)  # the gate's 20 s from its 32 starts
    assert r["ok"], r


def test_the_touch_rules_pass_the_gate_where_the_1_mm_band_and_0_2_3s_grip_start_fail():
    """The Kuramoto controller over the gate's 20 s from its 32 starts: with the 1 mm band
    of before 0.2.2, in which any segment was on the substrate, hovering segments start grips
    and the gate fails; so it does with 0.2.3's rule, under which a grip could begin on a
    segment up to 0.6 mm off its contact (segment 1 gripped 0.072 of the time against the
    reference's 0.031). With today's rules (on the substrate from the contact, staying on
    within the hold's clearance and 0.1 mm; a grip begins on the contact) the gate passes."""
    folder = NEW_RUNS / "crawl-kuramoto" / "seed0"
    if not (folder / "mu.npz").exists():
        pytest.skip(f"{folder} is not trained yet")
    old = validate.closed_loop_compare(folder, seconds=20.0, sim={"touch_tolerance": 1e-3, "landing_tolerance": 1e-3})
    band = validate.closed_loop_compare(folder, seconds=20.0, sim={"grip_start": "touching"})
    new = validate.closed_loop_compare(folder, seconds=20.0)
    assert not old["ok"] and not band["ok"] and new["ok"], (old, band, new)
    assert new["grip_duty_difference"] < band["grip_duty_difference"] < old["grip_duty_difference"]


def test_the_soft_contacts_of_before_0_2_3_part_the_grips_of_a_gait_that_grazes_the_substrate():
    """LocalSenseCPG's gait brings its middle segments down to within a fraction of a
    millimetre of the substrate. With the 5 ms contacts of before 0.2.3 at a 2 ms step,
    landings a few millimetres deep bring them down onto it, and they grip more often than in
    the paper's rigid contact. With today's 2 ms contacts the grip duties and the sensor
    statistics agree better (`python train/graze_study.py`; the row still fails on one
    channel: the xfail above)."""
    folder = NEW_RUNS / "crawl-local" / "seed0"
    if not (folder / "mu.npz").exists():
        pytest.skip(f"{folder} is not trained yet")
    old = validate.closed_loop_compare(folder, sim={"timestep": 0.002, "contact_timeconst": 0.005})
    new = validate.closed_loop_compare(folder)
    assert not old["sensors_ok"], old
    assert new["grip_duty_difference"] < old["grip_duty_difference"], (old, new)
    assert new["sensor_spread_difference"] < old["sensor_spread_difference"], (old, new)


def test_the_closed_loop_gate_catches_the_hold_fighting_the_contact():
    """The negative control: with the hold anchored where the segment is (sensecpg-mj 0.1),
    the gate fails on the same controller."""
    folder = NEW_RUNS / "crawl-sense" / "seed0"
    if not (folder / "mu.npz").exists():
        pytest.skip(f"{folder} is not trained yet")
    r = validate.closed_loop_compare(folder, seconds=10.0, starts=4, sim={"hold_clearance": None})
    assert not r["sensors_ok"] and not r["ok"], r


def test_the_open_loop_wave_meets_the_step_alike_in_both_models(wave):
    _step_wave_agrees(wave, sim=None)


# 0.2.5's numerics, strict. Since 0.2.4 a grip begins only on the contact (within its 20 um
# give). At 8.14 s of this wave the head, pushed against the step's face at its foot, rides
# 0.12 mm up the face in MuJoCo and is denied the grip the reference's takes; the bodies part
# (95th percentile 8.8 cm). The cause is the hinges' lever arm: the head's link is shortened to
# 66 mm, and a hinge's T / L presses the head on the ground with half the paper's
# T / (2 r_seg). The paper's lever alone makes it pass (the next test), and the reference with
# the hinges' lever reproduces MuJoCo's wave (`python train/lever_study.py`).
@pytest.mark.xfail(strict=True, reason="the hinges' lever arm, T / L (issue 52; ts_lever)")
def test_on_0_2_5s_numerics_the_wave_parts_at_the_steps_face(wave):
    _step_wave_agrees(wave, sim=validate.MODEL_0_2_5)


def test_the_papers_lever_alone_makes_0_2_5s_wave_meet_the_step_alike(wave):
    """0.2.5's numerics with ts_lever="paper": MuJoCo's bending forces are the reference's,
    and the head at the face's foot keeps its grip as the reference's does."""
    _step_wave_agrees(wave, sim={**validate.MODEL_0_2_5, "ts_lever": "paper"})


def _step_wave_agrees(wave, sim):
    """The default travelling wave on the step: the head is stopped at the face, reaches the
    top over the edge between 2 and 5 s, is pulled back off it, and presses on the face
    again. Both models follow that path: every segment within 1 cm in 95 % of the control
    steps (the soft contact's landings and the reference's instant ones part the bodies by up
    to 1.3 cm for a few steps of a fast swing; the median is 0.5 mm under the paper's lever: `python
    train/step_wave.py`), the head above 10 cm
    over the same steps within 5, and the middle segment's displacement within RATIO_BOUNDS.
    (Before 0.2.1 MuJoCo blocked a centre up to the top's height, and its head went on over
    the top: farthest x 0.512 m against the reference's 0.359 m. The numbers under each lever
    are `python train/lever_study.py`'s.)"""
    from sensecpg_mj.engine import Engine
    from sensecpg_mj.reference import PointMassModel
    from sensecpg_mj.task import task_spec

    spec = task_spec("climb_step", time_limit=10.0, sim=sim)
    phases = wave(spec.config.body)
    mj = Engine(spec, 1, 1).run(np.zeros(spec.action_size), phases=phases, record=True)
    ref = PointMassModel(spec.config, 1).run(np.zeros(spec.action_size), spec.n_control_steps, phases=phases)
    pos_mj, pos_ref = mj.record["positions"][:, 0], ref["positions"][:, 0]
    t = spec.config.terrain
    assert pos_ref[:, -1, 0].max() > t.step_x and pos_ref[:, -1, 1].max() > t.step_height  # once on the top
    assert pos_ref[:, -1, 0].max() < t.step_x + 0.05  # and back off it
    apart = np.abs(pos_mj - pos_ref).max(axis=(1, 2))
    assert np.percentile(apart, 95) < 0.01
    high_mj, high_ref = (np.flatnonzero(p[:, -1, 1] > 0.1) for p in (pos_mj, pos_ref))
    assert abs(len(high_mj) - len(high_ref)) <= 5 and abs(high_mj[-1] - high_ref[-1]) <= 5
    dx_mj, dx_ref = float(mj.returns[0]), float(ref["middle_x"][-1, 0] - ref["middle_x"][0, 0])
    assert validate.RATIO_BOUNDS[0] <= dx_mj / dx_ref <= validate.RATIO_BOUNDS[1]
