"""The native Gymnasium environments (sensecpg_mj.gym_envs; the optional extra `.[gym]`)."""

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from sensecpg_mj import gym_envs  # noqa: E402
from sensecpg_mj import suite  # noqa: E402


@pytest.mark.parametrize("task", ["crawl", "climb_step", "ceiling"])
def test_gymnasiums_checker_passes_without_warnings(task):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(gym_envs.ENV_IDS[task], time_limit=0.5, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails the test
        check_env(env.unwrapped)
    frame = env.unwrapped.render()
    assert frame.shape == (360, 640, 3) and frame.std() > 0


def test_stable_baselines3s_checker_passes_without_warnings():
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3.check_env(gym_envs.CaterpillarEnv("crawl", time_limit=0.5))


def test_every_task_is_registered_and_bounded():
    for task, env_id in gym_envs.ENV_IDS.items():
        assert env_id in gymnasium.registry, task
    env = gymnasium.make("sensecpg/ClimbStep-v0")
    space = env.observation_space
    assert np.isfinite(space.low).all() and np.isfinite(space.high).all() and space.dtype == np.float32
    assert env.action_space.low.min() == -1.0 and env.action_space.high.max() == 1.0
    assert space.shape == (3 + 10 + 1 + 2 * 8 + 3 + 10,)  # T, F, H, cos, sin, bends, grips, touches


def _single_run(task, actions, **overrides):
    """Observations, rewards and flags of single envs fed `actions` (T, P, A), each reset
    when its episode ends, as the vector env's autoreset does on the next step."""
    p = actions.shape[1]
    envs = [gym_envs.CaterpillarEnv(task, **overrides) for _ in range(p)]
    obs = [[e.reset()[0]] for e in envs]
    out = {"obs": [], "reward": [], "terminated": [], "truncated": []}
    ended = [False] * p
    for a in actions:
        step = []
        for i, e in enumerate(envs):
            if ended[i]:
                o, _ = e.reset()
                step.append((o, 0.0, False, False))
                ended[i] = False
            else:
                o, r, term, trunc, _ = e.step(a[i])
                step.append((o, r, term, trunc))
                ended[i] = term or trunc
        for key, k in (("obs", 0), ("reward", 1), ("terminated", 2), ("truncated", 3)):
            out[key].append(np.array([s[k] for s in step]))
    return {k: np.array(v) for k, v in out.items()}, np.array([o[0] for o in obs])


@pytest.mark.parametrize("task, seconds", [("crawl", 0.3), ("ceiling", 1.0)])
def test_the_vector_env_steps_each_copy_as_a_single_env(task, seconds):
    """Random actions over several episodes (the ceiling's bodies fall and end early): each
    copy of the batched vector env gives exactly the single env's observations, rewards and
    flags, resets included."""
    rng = np.random.default_rng(0)
    steps, p = int(2.5 * seconds / 0.01), 3
    actions = rng.uniform(-1, 1, size=(steps, p, 16)).astype(np.float32)
    single, first = _single_run(task, actions, time_limit=seconds)
    vec = gymnasium.make_vec(gym_envs.ENV_IDS[task], num_envs=p, time_limit=seconds, threads=2)
    obs, _ = vec.reset()
    np.testing.assert_array_equal(obs, first)
    for k, a in enumerate(actions):
        o, r, term, trunc, _ = vec.step(a)
        np.testing.assert_array_equal(o, single["obs"][k], err_msg=f"step {k}")
        np.testing.assert_array_equal(r, single["reward"][k], err_msg=f"step {k}")
        np.testing.assert_array_equal(term, single["terminated"][k])
        np.testing.assert_array_equal(trunc, single["truncated"][k])
    if task == "ceiling":
        assert single["terminated"].any(), "random feedback makes bodies fall off the ceiling"
    else:
        assert single["truncated"].any(), "episodes end at the time limit and start over"


def test_the_single_env_follows_the_dm_control_suite():
    """The same actions in the Gymnasium env and the suite's environment: the same rewards."""
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, size=(50, 16))
    env = gym_envs.CaterpillarEnv("crawl", time_limit=0.5)
    env.reset()
    dm = suite.load("caterpillar", "crawl", task_kwargs={"time_limit": 0.5})
    dm.reset()
    for a in actions:
        _, r, *_ = env.step(a.astype(np.float32))
        ts = dm.step(np.float32(a) * dm.task.spec.config.body.f_max)
        assert r == ts.reward


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="render_mode"):
        gym_envs.CaterpillarEnv("crawl", render_mode="human")
    with pytest.raises(ValueError, match="num_envs"):
        gym_envs.CaterpillarVectorEnv(0)
    env = gym_envs.CaterpillarEnv("crawl")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(16, np.float32))
    env.reset()
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full(16, np.nan, np.float32))
