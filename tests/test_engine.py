"""The population engine equals P separate suite environments."""

import numpy as np
import pytest

from sensecpg_mj import engine, model, suite


def linear_policies(spec, p, seed, scale=1.0):
    rng = np.random.default_rng(seed)
    w = rng.normal(scale=scale, size=(p, spec.action_size, spec.n_mechanosensors))
    b = rng.normal(scale=scale, size=(p, spec.action_size))
    return [(lambda o, wi=w[i], bi=b[i]: wi @ o["mechanosensors"] + bi) for i in range(p)]


def single_env_trajectory(task, time_limit, f, sim=None, **task_kwargs):
    env = suite.load("caterpillar", task, task_kwargs={"time_limit": time_limit, "sim": sim or {}, **task_kwargs})
    ts = env.reset()
    qpos, sensors, ret = [env.physics.data.qpos.copy()], [ts.observation["mechanosensors"]], 0.0
    while not ts.last():
        ts = env.step(f(ts.observation))
        ret += ts.reward
        qpos.append(env.physics.data.qpos.copy())
        sensors.append(ts.observation["mechanosensors"])
    return np.array(qpos), np.array(sensors), ret


@pytest.mark.parametrize("task", ["crawl", "climb_step", "ceiling"])
def test_engine_equals_separate_environments(task):
    spec = suite.task_spec(task, time_limit=3.0)
    fs = linear_policies(spec, 3, seed=1)
    r = engine.Engine(spec, 3, threads=2).run(engine.per_copy(fs), record=True)
    for i, f in enumerate(fs):
        qpos, sensors, ret = single_env_trajectory(task, 3.0, f)
        n = len(qpos)  # a copy that fell stops early, in both
        np.testing.assert_allclose(r.record["qpos"][:n, i], qpos, rtol=0, atol=1e-9)
        np.testing.assert_allclose(r.record["mechanosensors"][:n, i], sensors, rtol=0, atol=1e-9)
        assert r.returns[i] == pytest.approx(ret, abs=1e-9)


def test_thread_count_does_not_change_results():
    spec = suite.task_spec("crawl", time_limit=2.0)
    pol = engine.per_copy(linear_policies(spec, 5, seed=2))
    a = engine.Engine(spec, 5, threads=1).run(pol, record=True, record_inputs=True)
    for threads in (2, 3):
        e = engine.Engine(spec, 5, threads=threads)
        assert len(e.groups) == threads
        b = e.run(pol, record=True, record_inputs=True)
        np.testing.assert_array_equal(a.record["qpos"], b.record["qpos"])
        np.testing.assert_array_equal(a.inputs["ctrl"], b.inputs["ctrl"])
        np.testing.assert_array_equal(a.returns, b.returns)


def test_a_batched_policy_sees_which_copies_it_drives():
    spec = suite.task_spec("crawl", time_limit=0.1)
    seen = []

    def policy(obs):
        seen.append(obs.copies.copy())
        return np.zeros((len(obs.copies), 16))

    engine.Engine(spec, 5, threads=2).run(policy)
    assert sorted(set(np.concatenate(seen).tolist())) == [0, 1, 2, 3, 4]
    assert {tuple(c) for c in seen} == {(0, 1, 2), (3, 4)}


def test_batched_policy_and_records(wave):
    spec = suite.task_spec("crawl", time_limit=2.0)
    e = engine.Engine(spec, 2, threads=1)
    r = e.run(
        np.zeros(16),
        phases=np.stack([wave(spec.config.body), wave(spec.config.body, lag=1.0)]),
        record=True,
        record_inputs=True,
    )
    assert r.record["phases"].shape == (201, 2, 8) and r.record["actions"].shape == (200, 2, 16)
    assert r.inputs["ctrl"].shape == (200, 2, 8)
    np.testing.assert_allclose(r.returns, r.record["middle_x"][-1] - r.record["middle_x"][0], atol=1e-12)
    # a copy of a batch moves as it does alone (the lagged wave is a different gait)
    alone = engine.Engine(spec, 1, threads=1).run(np.zeros(16), phases=wave(spec.config.body, lag=1.0)[None])
    assert r.returns[1] == pytest.approx(alone.returns[0], abs=1e-12) and abs(r.returns[0] - r.returns[1]) > 0.01
    # the replay of the recorded inputs reaches the same state with no controller
    np.testing.assert_array_equal(e.replay(r.inputs), r.record["qpos"][-1])


def test_diverged_copies_are_marked_not_raised():
    # the ground body at a 10 ms timestep, far past its stability limit: random feedback
    # blows it up within 0.9 s, the open-loop wave (the last copy) lasts 1.5 s
    spec = suite.task_spec("ground", time_limit=1.2, sim={"timestep": 0.01})
    fs = linear_policies(spec, 5, seed=0, scale=2.0) + [lambda obs: np.zeros(spec.action_size)]
    r = engine.Engine(spec, 6, threads=2).run(engine.per_copy(fs))
    assert r.diverged.any() and not r.diverged[-1]
    assert np.all(np.isnan(r.returns[r.diverged])) and np.all(np.isfinite(r.returns[~r.diverged]))
    i = int(np.flatnonzero(r.diverged)[0])
    with pytest.raises(suite.SimulationDiverged, match=rf"control step {r.diverged_at[i]} "):
        single_env_trajectory("ground", 1.2, fs[i], sim={"timestep": 0.01})


def test_fall_matches_the_environment():
    spec = suite.task_spec("ceiling", time_limit=5.0)
    r = engine.Engine(spec, 1, threads=1).run(np.zeros(16))
    assert r.fell[0]
    _, _, ret = single_env_trajectory("ceiling", 5.0, lambda o: np.zeros(16))
    assert r.returns[0] == pytest.approx(ret, abs=1e-12)
    assert r.returns[0] == pytest.approx(-10 * (1 - (r.fell_at[0] + 1) * 0.01 / 5.0), abs=1e-12)


def test_the_fall_penalty_on_the_ground_is_the_ceilings_rule():
    """The other reading of the paper (`fall_penalty=True` on the ground): the stiff body's
    open-loop wave jumps clear of the ground within its first second, which ends the
    episode with -10 (1 - T_on / T_episode), in the engine and the environment alike; the
    ground task as trained here lets the body land again."""
    spec = suite.task_spec("ground", time_limit=5.0, fall_penalty=True)
    r = engine.Engine(spec, 1, threads=1).run(np.zeros(16))
    assert r.fell[0] and 0 < r.fell_at[0] < 100
    assert r.returns[0] == pytest.approx(-10 * (1 - (r.fell_at[0] + 1) * 0.01 / 5.0), abs=1e-12)
    _, _, ret = single_env_trajectory("ground", 5.0, lambda o: np.zeros(16), fall_penalty=True)
    assert r.returns[0] == pytest.approx(ret, abs=1e-12)
    plain = engine.Engine(suite.task_spec("ground", time_limit=5.0), 1, threads=1).run(np.zeros(16), record=True)
    assert not plain.fell[0] and (~plain.record["touching"][:, 0].any(axis=1)).any()  # it flies, and lands
    with pytest.raises(ValueError, match="fall_penalty must be True, False or None"):
        suite.task_spec("ground", fall_penalty="yes")


def test_bad_arguments():
    with pytest.raises(ValueError, match="population"):
        engine.Engine("crawl", 0)
    with pytest.raises(ValueError, match="threads"):
        engine.Engine("crawl", 2, threads=0)
    e = engine.Engine("crawl", 2, threads=1)
    with pytest.raises(ValueError, match=r"action has shape \(2, 15\)"):
        e.run(lambda obs: np.zeros((2, 15)), n_steps=3)
    with pytest.raises(ValueError, match="per_copy got 1 policies for a population of at least 2"):
        e.run(engine.per_copy([lambda o: np.zeros(16)]), n_steps=3)
    with pytest.raises(ValueError, match=r"phases must have shape \(8,\) or \(2, 8\)"):
        e.run(np.zeros(16), phases=np.zeros(5), n_steps=3)


def test_a_body_pushed_through_the_ground_is_a_divergence_in_engine_and_suite():
    # 1e7 m/s^2 of gravity presses the segments through the soft contact (the body's weight
    # is 10^6 times Table 1's); 1e6 sinks them 8 mm, less than r_seg, and is not flagged.
    for g, through in ((1e6, False), (1e7, True)):
        spec = suite.task_spec("crawl", time_limit=0.5, body={"g": g})
        r = engine.Engine(spec, 2, threads=1).run(np.zeros(spec.action_size), record=True)
        z = r.record["positions"][..., 1]
        if through:
            assert list(r.diverged_at) == [0, 0] and np.isnan(r.returns).all()
            env = suite.load("caterpillar", "crawl", task_kwargs={"time_limit": 0.5, "body": {"g": g}})
            env.reset()
            with pytest.raises(suite.SimulationDiverged, match="control step 0 .*passed through the substrate"):
                env.step(np.zeros(spec.action_size))
        else:
            assert not r.diverged.any() and np.isfinite(r.returns).all()
            assert 0.0 < z.min() < spec.config.body.r_seg  # pressed into the contact, not through it


@pytest.mark.slow
def test_the_contact_failure_pgpe_found_in_condition_b_is_caught_and_gone_with_the_stiff_contacts():
    """A condition-B sample that PGPE found (epoch 56, seed 0) under the torque reading of
    k_RTTS (3 N m/rad), with 1 ms steps and 5 ms contacts: it drives segments through the
    ground, and the energy that released threw the body 271 m forward in 100 s (its reward
    then). The detector stops the copy and its return is NaN, and the last recorded state
    is a segment's centre past the substrate; with the stiff contacts that the rule gives
    this body (0.5 ms, contacts of two steps) the same controller keeps every centre within
    1 cm of its rest height."""
    import json
    import pathlib

    from sensecpg_mj.controllers import make_controller
    from sensecpg_mj.suite import TaskSpec

    d = json.loads((pathlib.Path(__file__).parent / "data" / "condition_b_contact_failure.json").read_text())
    then = TaskSpec.from_dict({**d["task"], "time_limit": 60.0})
    assert then.config.timestep == 0.001 and then.config.contact_timeconst == 0.005
    assert then.config.body.k_rtts == 3.0
    now = suite.task_spec("condition_b", time_limit=21.0, body={"k_rtts": 3.0})
    assert now.config.timestep == 0.0005 and now.config.contact_timeconst == 0.001
    theta = np.array(d["theta"])
    r_then = engine.Engine(then, 1, threads=1).run(make_controller(d["controller"], then).policy(theta), record=True)
    assert r_then.diverged[0] and np.isnan(r_then.returns[0])
    k = r_then.diverged_at[0] + 1  # the state that the detector saw
    assert model.through_substrate(then.config, r_then.record["positions"][k])[0]
    assert not model.through_substrate(then.config, r_then.record["positions"][:k, 0]).any()
    r_now = engine.Engine(now, 1, threads=1).run(make_controller(d["controller"], now).policy(theta), record=True)
    assert not r_now.diverged.any() and np.isfinite(r_now.returns).all()
    z = r_now.record["positions"][:, 0, :, 1]
    assert now.config.body.r_seg - z.min() < 0.01


def test_the_env_and_the_engine_observe_the_same_keys_shapes_and_dtypes():
    """One observation builder: a single-env policy reads in the engine what it reads in the
    suite (`engine.per_copy`), bending angles included."""
    from sensecpg_mj.runtime import OBSERVATION_KEYS

    spec = suite.task_spec("crawl", time_limit=0.05)
    env = suite.load("caterpillar", "crawl", task_kwargs={"time_limit": 0.05})
    ts = env.reset()
    env_obs = ts.observation
    seen = []
    engine.Engine(spec, 2, threads=1).run(engine.per_copy([lambda o: seen.append(o) or np.zeros(16)] * 2))
    assert list(env_obs) == list(OBSERVATION_KEYS) == list(seen[0])
    for key in OBSERVATION_KEYS:
        assert seen[0][key].shape == env_obs[key].shape and seen[0][key].dtype == env_obs[key].dtype, key
        env.observation_spec()[key].validate(seen[0][key])
    np.testing.assert_array_equal(seen[0]["bending_angles"], env_obs["bending_angles"])


def test_an_interrupt_while_the_groups_are_submitted_stops_every_group():
    """Ctrl-C or SIGTERM can reach the main thread while it is still handing the groups to
    its pool: a group already submitted must stop at its next control step, not run its whole
    episode while the interpreter waits on the pool to exit (it once did, for a test's
    1000 s episode)."""
    spec = suite.task_spec("crawl", time_limit=1000.0)
    eng = engine.Engine(spec, 2, threads=2)
    pool, submitted = eng._pool, []

    def submit_then_interrupt(fn, *args):
        if submitted:
            raise KeyboardInterrupt
        submitted.append(pool.__class__.submit(pool, fn, *args))
        return submitted[-1]

    eng._pool = type("Pool", (), {"submit": staticmethod(submit_then_interrupt)})()
    try:
        with pytest.raises(KeyboardInterrupt):
            eng.run(np.zeros(spec.action_size))
        # the first group's thread ends within moments, by the stop flag (its episode is 1000 s)
        assert isinstance(submitted[0].exception(timeout=10), engine._Stopped)
    finally:
        eng._pool = pool
