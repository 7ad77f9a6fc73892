"""The step-based RL baselines: the paper's policy and critic, the run folder, resume.

Needs the optional extra (pip install -e ".[baselines]"); skipped without it.
"""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")
pytest.importorskip("shimmy")

from sensecpg_mj import cli  # noqa: E402
from sensecpg_mj.baselines import sb3  # noqa: E402
from sensecpg_mj.baselines.env import make_env  # noqa: E402
from sensecpg_mj.controllers import make_controller  # noqa: E402
from sensecpg_mj.cpg import Observation  # noqa: E402
from sensecpg_mj.task import task_spec  # noqa: E402
from sensecpg_mj.training.run import RunError  # noqa: E402


def test_the_env_sees_the_13_mechanosensors_and_acts_in_minus_one_to_one():
    env = make_env("crawl", seed=0)
    assert env.observation_space.shape == (13,) and env.action_space.shape == (16,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    obs, _ = env.reset(seed=0)
    obs2, r, term, trunc, _ = env.step(np.ones(16))
    assert obs.shape == (13,) and np.isfinite(r) and not term and not trunc
    env.close()


@pytest.mark.parametrize("algo", sb3.ALGOS)
def test_the_agents_policy_is_the_tanh_linear_controller(algo):
    """tanh(W F + b) of the agent, scaled to [-f_max, f_max], is what the engine runs."""
    env = make_env("crawl", seed=1)
    model = sb3._make_model(algo, env, seed=1)
    spec = task_spec("crawl")
    ctrl = make_controller("tanh-linear", spec)
    w, b = sb3.policy_theta(model, algo)
    assert w.shape == (16, 13) and b.shape == (16,)
    theta = ctrl.flatten({"W": w, "b": b})
    rng = np.random.default_rng(0)
    f = rng.normal(scale=0.5, size=(4, 13))
    agent, _ = model.predict(f.astype(np.float32), deterministic=True)
    obs = Observation(
        mechanosensors=f,
        phases=np.zeros((4, 8)),
        positions=np.zeros((4, 5, 2)),
        gripping=np.zeros((4, 5), bool),
        touching=np.zeros((4, 5), bool),
        hampered=np.zeros(4, bool),
        copies=np.arange(4),
        bending_angles=np.zeros((4, 3)),
    )
    ours = ctrl.policy(np.repeat(theta[None], 4, axis=0))(obs) / spec.config.body.f_max
    np.testing.assert_allclose(ours, agent, atol=2e-6)
    env.close()


def test_ddpg_has_the_papers_critic_and_noise():
    env = make_env("crawl", seed=0)
    model = sb3._make_model("ddpg", env, seed=0)
    q = model.critic.q_networks[0]
    # the paper: the 13 sensors feed a 7-unit layer, whose output and the 16 actions feed the next
    assert (q.inp.in_features, q.inp.out_features) == (13, 7)
    assert q.hidden.in_features == 7 + 16
    assert model.critic.qf0 is q and len(model.critic.q_networks) == 1
    assert model.buffer_size == 100_000 and model.learning_starts == 10_000 and model.gamma == 0.99
    # the noise is an Ornstein-Uhlenbeck process of theta 0.15 and sigma 0.4 (dt = 0.01 s, the
    # control step): estimated from a long sample of it, not read from its attributes
    noise = model.action_noise
    noise.reset()
    x = np.array([noise()[0] for _ in range(40_000)])
    dt, step = 0.01, np.diff(x)
    theta = -np.dot(step, x[:-1] - x[:-1].mean()) / np.dot(x[:-1] - x[:-1].mean(), x[:-1] - x[:-1].mean()) / dt
    sigma = np.std(step + theta * dt * x[:-1]) / np.sqrt(dt)
    assert theta == pytest.approx(0.15, rel=0.5) and sigma == pytest.approx(0.4, rel=0.05)
    # the actor is exactly tanh(W F + b)
    assert [type(m).__name__ for m in model.actor.mu] == ["Linear", "Tanh"]
    env.close()


@pytest.mark.slow
def test_a_short_run_writes_the_run_folder_and_resumes(tmp_path):
    out = tmp_path / "crawl-ppo" / "seed0"
    s = dict(episode_seconds=0.5, out=str(out), checkpoint_every=1)
    run = sb3.train_baseline(sb3.BaselineSettings("ppo", epochs=2, evaluate=False, **s), progress=False)
    rows = run.read_metrics()
    assert [r["epoch"] for r in rows] == [1, 2]
    assert all(np.isfinite(r["mean"]) and r["sigma_mean"] > 0 for r in rows)
    cfg = run.read_config()
    assert cfg["controller"] == "tanh-linear" and cfg["baseline"]["algo"] == "ppo"
    assert cfg["baseline"]["gamma"] == 0.99 and cfg["baseline"]["steps_per_epoch"] == 50
    for f in ("best.npz", "mu.npz", sb3.MODEL_FILE, sb3.STATE_FILE):
        assert run.file(f).exists(), f
    with pytest.raises(RunError, match="already holds a run"):
        sb3.train_baseline(sb3.BaselineSettings("ppo", epochs=2, evaluate=False, **s), progress=False)
    run = sb3.train_baseline(sb3.BaselineSettings("ppo", epochs=3, resume=True, **s), progress=False)
    assert [r["epoch"] for r in run.read_metrics()] == [1, 2, 3]
    report = json.loads(run.file("report.json").read_text())
    assert report["controller"] == "tanh-linear" and report["epochs_trained"] == 3
    assert cli.main(["plot", str(run.path), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "crawl-ppo_seed0_weights.png").exists()
    with pytest.raises(RunError, match="not a crawl-trpo run"):
        sb3.train_baseline(sb3.BaselineSettings("trpo", epochs=3, resume=True, **s), progress=False)


def test_bad_baseline_input_is_refused(tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown baseline"):
        sb3.train_baseline(sb3.BaselineSettings("sac", out=str(tmp_path / "x")))
    with pytest.raises(RunError, match="no ppo checkpoint"):
        sb3.train_baseline(sb3.BaselineSettings("ppo", out=str(tmp_path / "none"), resume=True))
    with pytest.raises(SystemExit):
        cli.main(["baseline", "ppo", "--epochs", "0"])
    assert "positive integer" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()
