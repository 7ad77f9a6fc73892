"""The population engine on the compiled point-mass model (sensecpg_mj.pointmass_engine):
the same rollouts as the NumPy reference, per-copy divergence, the fall, the interface."""

import json

import numpy as np
import pytest

from sensecpg_mj import waves
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import Engine
from sensecpg_mj.reference import PointMassModel, compiled
from sensecpg_mj.task import task_spec

pytestmark = pytest.mark.skipif(not compiled.available(), reason=compiled.MISSING)

PointMassEngine = pytest.importorskip("sensecpg_mj.pointmass_engine").PointMassEngine


def _policy(spec, copies, seed=0):
    controller = make_controller("sense", spec)
    thetas = np.random.default_rng(seed).normal(0, 2, (copies, controller.num_params))
    return controller.policy(thetas)


@pytest.mark.parametrize("integrator", ["verlet", "implicit"])
@pytest.mark.parametrize("task", ["crawl", "climb_step"])
def test_a_rollout_is_the_reference_models_closed_loop(task, integrator):
    """SenseCPG policies closed loop for 0.5 s: the engine's returns and records are those of
    the NumPy reference stepped with the same policy and scheme: bit for bit on the explicit
    one, to rounding on the implicit one (its compiled solve is banded, NumPy's dense)."""
    spec = task_spec(task, time_limit=0.5)
    policy = _policy(spec, 3)
    rollout = PointMassEngine(spec, 3, integrator=integrator).run(policy, record=True)
    ref = PointMassModel(spec.config, 3, hamper_sensor=spec.hamper_sensor, integrator=integrator)
    from sensecpg_mj import cpg as cpg_lib

    rec = ref.run(lambda o: policy(cpg_lib.Observation(**o, copies=np.arange(3))), spec.n_control_steps)
    tol = 0.0 if integrator == "verlet" else 1e-9
    np.testing.assert_allclose(rollout.returns, rec["middle_x"][-1] - rec["middle_x"][0], rtol=0, atol=tol)
    for key in ("positions", "mechanosensors", "phases"):  # the phases read the sensors
        np.testing.assert_allclose(rollout.record[key], rec[key], rtol=0, atol=tol, err_msg=key)
    np.testing.assert_array_equal(rollout.record["gripping"], rec["gripping"])
    assert not rollout.diverged.any()


def test_the_engine_steps_the_implicit_scheme_at_its_default_sub_step():
    from sensecpg_mj.reference import IMPLICIT_DT_SUB

    model = PointMassEngine(task_spec("crawl_40"), 2).model
    assert model.integrator == "implicit" and model.dt_sub == IMPLICIT_DT_SUB
    assert model.n_substeps == round(0.01 / IMPLICIT_DT_SUB)


def test_a_diverged_copy_is_frozen_and_the_others_run_on():
    """A copy flung past any plausible speed diverges: its return is NaN, it stays where it
    was, and the other copies' returns are those of a run without it."""
    spec = task_spec("crawl", time_limit=0.3)
    policy = _policy(spec, 3, seed=4)
    clean = PointMassEngine(spec, 3).run(policy).returns
    engine = PointMassEngine(spec, 3)
    engine.model.external_force[1, :, 1] = 1e4  # 3e6 m/s^2 on copy 1
    r = engine.run(policy, record=True)
    assert r.diverged_at[1] == 0 and np.isnan(r.returns[1])
    assert (r.diverged_at[[0, 2]] == -1).all()
    np.testing.assert_array_equal(r.returns[[0, 2]], clean[[0, 2]])
    assert np.isfinite(r.record["positions"][:, 1]).all()
    np.testing.assert_array_equal(r.record["positions"][-1, 1], r.record["positions"][0, 1])


def test_a_fall_from_the_ceiling_ends_with_the_papers_penalty():
    """With gravity's pull and no grip the ceiling body falls: the fall penalty,
    -10 (1 - T_on / T_episode), as on MuJoCo."""
    from sensecpg_mj.task import fall_penalty

    spec = task_spec("ceiling", time_limit=1.0)
    engine = PointMassEngine(spec, 2)
    never = np.zeros(spec.config.body.n_oscillators)
    never[spec.config.body.n_rtts :] = np.pi / 2  # sin(phi) = 1 > theta_grip: no gripper holds
    r = engine.run(np.zeros(spec.action_size), phases=never)
    assert (r.fell_at >= 0).all()
    np.testing.assert_allclose(r.returns, fall_penalty((r.fell_at[0] + 1) * 0.01, 1.0))


def test_the_engine_has_the_mujoco_engines_interface():
    spec = task_spec("crawl", time_limit=0.05)
    a = PointMassEngine(spec, 2).run(np.zeros(spec.action_size), record=True)
    b = Engine(spec, 2, threads=1).run(np.zeros(spec.action_size), record=True)
    assert a.returns.shape == b.returns.shape and a.n_steps == b.n_steps
    assert set(a.record) == set(b.record) - {"qpos"}
    for key in a.record:
        assert a.record[key].shape == b.record[key].shape, key
    with pytest.raises(ValueError, match="population"):
        PointMassEngine(spec, 0)
    with pytest.raises(ValueError, match="phases"):
        PointMassEngine(spec, 2).run(np.zeros(spec.action_size), phases=np.zeros(3))


def test_the_open_loop_wave_agrees_with_mujoco():
    """The engines' open-loop gaits agree as the validation's do (RATIO_BOUNDS)."""
    from sensecpg_mj.validate import RATIO_BOUNDS

    spec = task_spec("crawl", time_limit=3.0)
    phases = waves.travelling_wave(spec.config.body)
    a = PointMassEngine(spec, 1).run(np.zeros(spec.action_size), phases=phases).returns[0]
    b = Engine(spec, 1, threads=1).run(np.zeros(spec.action_size), phases=phases).returns[0]
    assert RATIO_BOUNDS[0] <= a / b <= RATIO_BOUNDS[1]


def test_training_on_the_point_mass_engine_is_recorded_and_evaluated_on_both(tmp_path):
    """`--physics pointmass`: config.json records it, the report is MuJoCo's with the same
    episode on the point-mass engine beside it, and --resume keeps the engine."""
    from sensecpg_mj.training.run import RunError
    from sensecpg_mj.training.trainer import TrainSettings, resume_command, train

    small = dict(episode_seconds=0.5, pairs=2, threads=1, eval_seconds=0.5, physics="pointmass")
    out = tmp_path / "pm"
    run = train(TrainSettings("crawl-sense", epochs=2, out=str(out), **small), progress=False, log=lambda s: None)
    config = run.read_config()
    assert config["physics"] == "pointmass"
    report = json.loads(run.file("report.json").read_text())
    assert report["physics"] == "pointmass"
    assert np.isfinite(report["displacement_m"]) and np.isfinite(report["pointmass"]["displacement_m"])
    assert "--physics pointmass" in resume_command(config, out)
    with pytest.raises(RunError, match="physics"):
        train(TrainSettings("crawl-sense", epochs=3, out=str(out), resume=True, **{**small, "physics": "mujoco"}))
    with pytest.raises(ValueError, match="--physics must be one of"):
        train(TrainSettings("crawl-sense", out=str(tmp_path / "x"), physics="bullet"))


@pytest.mark.slow
def test_pgpe_learns_on_the_point_mass_engine(tmp_path):
    """The small budget of tests/test_training.py on the point-mass engine: 25 epochs of 5-s
    episodes, and the population's mean reward grows severalfold."""
    import csv

    from sensecpg_mj.training.trainer import TrainSettings, train

    s = TrainSettings(
        "crawl-sense", epochs=25, episode_seconds=5.0, out=str(tmp_path / "r"), evaluate=False, physics="pointmass"
    )
    run = train(s, progress=False, log=lambda s: None)
    with open(run.file("metrics.csv")) as f:
        mean = [float(r["mean"]) for r in csv.DictReader(f)]
    assert np.mean(mean[-5:]) > 3 * max(np.mean(mean[:5]), 0.01)


@pytest.mark.slow
def test_the_engines_agree_at_several_sizes():
    """`validate --sizes` at N = 5 and 20 for 5 s: open-loop waves and random feedback, every
    ratio within RATIO_BOUNDS (the 40 and 80 rows are the command's, minutes)."""
    from sensecpg_mj import validate

    rows = validate.sizes(5.0, segments=(5, 20), log=lambda s: None)
    assert len(rows) == 6 and all(r["ok"] for r in rows), rows
