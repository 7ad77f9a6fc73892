"""The dm_control task suite: loading, specs, rewards, termination and bad input."""

import numpy as np
import pytest
from dm_control.rl import control

from sensecpg_mj import suite
from sensecpg_mj.suite import caterpillar


def test_all_tasks_are_listed():
    names = [t for _, t in suite.ALL_TASKS]
    assert names == ["crawl", "climb_step", "condition_a", "condition_b", "ground", "ceiling", "crawl_40", "crawl_80"]
    assert suite.TASKS_BY_DOMAIN["caterpillar"] == tuple(names)


def test_unknown_names_list_the_tasks():
    with pytest.raises(ValueError, match="the tasks are: crawl, climb_step"):
        suite.load("caterpillar", "swim")
    with pytest.raises(ValueError, match="domains are: caterpillar"):
        suite.load("inchworm", "crawl")


@pytest.mark.parametrize(
    "task, n, episode, sensors",
    [
        ("crawl", 5, 50.0, 13),
        ("climb_step", 5, 100.0, 14),
        ("condition_a", 5, 100.0, 13),
        ("condition_b", 5, 100.0, 13),
        ("ground", 5, 100.0, 13),
        ("ceiling", 5, 100.0, 13),
        ("crawl_40", 40, 100.0, 118),
        ("crawl_80", 80, 100.0, 238),
    ],
)
def test_every_task_loads_and_steps(task, n, episode, sensors):
    spec = suite.task_spec(task)
    assert spec.config.body.n_segments == n and spec.time_limit == episode
    env = suite.load("caterpillar", task, task_kwargs={"time_limit": 0.05})
    before_reset = env.observation_spec()
    a = env.action_spec()
    assert a.shape == (2 * (2 * n - 2),) and np.all(a.minimum == -1) and np.all(a.maximum == 1)
    ts = env.reset()
    obs = ts.observation
    assert list(obs) == ["mechanosensors", "phases", "segment_positions", "gripping", "touching", "bending_angles"]
    assert obs["mechanosensors"].shape == (sensors,) and obs["phases"].shape == (2 * n - 2,)
    assert obs["segment_positions"].shape == (n, 2)
    assert list(before_reset) == list(obs)
    for k, s in env.observation_spec().items():
        assert obs[k].shape == s.shape and obs[k].dtype == s.dtype, k
    steps = 0
    while not ts.last():
        ts = env.step(np.zeros(a.shape))
        steps += 1
        assert np.all(np.isfinite(ts.observation["mechanosensors"]))
    assert steps == 5


def test_variants_reach_the_physics():
    env = suite.load("caterpillar", "condition_b")
    m = env.physics.model
    assert m.actuator("rtts1").gainprm[0] == pytest.approx(3.0 * 2 * 0.035)  # 3.0 N/rad, as a torque constant
    assert m.actuator("rtts1").ctrlrange[1] == pytest.approx(1.570)
    assert m.joint("link0").stiffness[0] == pytest.approx(300.0)
    env = suite.load("caterpillar", "crawl", task_kwargs={"body": {"k_seg": 42.0}, "sim": {"timestep": 0.001}})
    assert env.physics.model.joint("link0").stiffness[0] == pytest.approx(42.0)
    assert env.physics.timestep() == 0.001 and env.control_timestep() == pytest.approx(0.01)
    with pytest.raises(ValueError, match="k_sg"):
        suite.load("caterpillar", "crawl", task_kwargs={"body": {"k_sg": 1}})


def test_return_is_the_middle_segments_displacement(wave):
    spec = suite.task_spec("crawl")
    env = suite.load("caterpillar", "crawl", task_kwargs={"time_limit": 3.0, "initial_phases": wave(spec.config.body)})
    ts = env.reset()
    x0 = env.physics.middle_x()
    assert x0 == pytest.approx(2 * 2 * 0.035)
    ret = 0.0
    while not ts.last():
        ts = env.step(np.zeros(16))
        ret += ts.reward
    assert ret == pytest.approx(env.physics.middle_x() - x0, abs=1e-12)
    assert ret > 0.05  # the travelling wave moves the body forward


def test_actions_outside_the_bounds_are_clipped():
    def run(a):
        env = suite.load("caterpillar", "crawl", task_kwargs={"time_limit": 0.5})
        ts = env.reset()
        while not ts.last():
            ts = env.step(a)
        return ts.observation["phases"]

    np.testing.assert_array_equal(run(np.full(16, 7.0)), run(np.full(16, 1.0)))
    env = suite.load("caterpillar", "crawl")
    env.reset()
    with pytest.raises(ValueError, match="expected \\(16,\\)"):
        env.step(np.zeros(13))


def test_bad_initial_phases():
    with pytest.raises(ValueError, match="initial_phases must be 8 finite phases"):
        suite.load("caterpillar", "crawl", task_kwargs={"initial_phases": np.zeros(5)})


def test_initial_phase_noise_is_seeded():
    def phases(seed):
        env = suite.load("caterpillar", "crawl", task_kwargs={"random": seed, "initial_phase_noise": 0.3})
        return env.reset().observation["phases"]

    np.testing.assert_array_equal(phases(3), phases(3))
    assert not np.array_equal(phases(3), phases(4))
    assert np.all(np.abs(phases(3)) <= 0.3)


def test_environment_kwargs_are_passed():
    env = suite.load("caterpillar", "crawl", environment_kwargs={"flat_observation": True})
    assert env.reset().observation["observations"].ndim == 1


def test_climb_step_has_the_hamper_sensor():
    env = suite.load("caterpillar", "climb_step")
    assert env.task.spec.sensor_names[-1] == "H"
    assert env.reset().observation["mechanosensors"][-1] == 0.0


def test_falling_off_the_ceiling_ends_with_the_papers_penalty():
    # With no feedback and all grippers in phase, every gripper lets go once
    # sin(phi) > sin(pi/4), i.e. after (9 pi / 4 - 3 pi / 2) / omega = 0.75 s.
    env = suite.load("caterpillar", "ceiling")
    ts = env.reset()
    assert ts.observation["gripping"].all(), "the ceiling body starts gripping"
    ret, steps = 0.0, 0
    while not ts.last():
        ts = env.step(np.zeros(16))
        ret += ts.reward
        steps += 1
    assert ts.discount == 0.0 and env.task.fell
    t_on = steps * 0.01
    # it falls clear of the 1 mm touch band within a couple of control steps of the release
    # (1 mm of free fall: 14 ms), when the paper's point-mass model does
    assert 0.75 < t_on <= 0.77
    from sensecpg_mj.reference.pointmass import PointMassModel

    ref = PointMassModel(env.task.spec.config, 1).run(np.zeros(16), 100)
    ref_steps = int(np.flatnonzero(~ref["touching"][:, 0].any(axis=1))[0])  # record k: after k control steps
    assert abs(steps - ref_steps) <= 1
    assert ret == pytest.approx(-10 * (1 - t_on / 100.0), abs=1e-9)


def test_divergence_is_an_error_naming_the_task_and_step():
    env = suite.load("caterpillar", "ground", task_kwargs={"sim": {"timestep": 0.01}})
    env.reset()
    rng = np.random.default_rng(0)
    with pytest.raises(
        suite.SimulationDiverged, match=r"caterpillar/ground: the physics diverged in control step \d+ \(t = "
    ):
        for _ in range(2000):
            env.step(rng.uniform(-1, 1, 16))
    assert issubclass(suite.SimulationDiverged, control.PhysicsError)


def test_task_spec_round_trip_and_bad_time_limit():
    spec = suite.task_spec("climb_step", body={"k_rtts": 0.1}, terrain={"step_height": 0.07})
    again = caterpillar.TaskSpec.from_dict(spec.to_dict())
    assert again.to_dict() == spec.to_dict() and again.xml() == spec.xml()  # the same physics
    with pytest.raises(ValueError, match="time_limit"):
        suite.task_spec("crawl", time_limit=-1.0)
    with pytest.raises(ValueError, match="terrain kind cannot be overridden"):
        suite.task_spec("crawl", terrain={"kind": "step"})


def test_the_step_blocks_the_head_and_raises_the_hamper_flag(wave):
    from sensecpg_mj.engine import Engine

    spec = suite.task_spec("climb_step", time_limit=10.0)
    r = Engine(spec, 1, 1).run(np.zeros(16), phases=wave(spec.config.body), record=True)
    head = r.record["positions"][:, 0, -1]
    flag = r.record["mechanosensors"][:, 0, -1]
    t = spec.config.terrain
    assert flag.max() == 1.0 and flag[0] == 0.0, "the head reaches the step face"
    # well below the step top (5 mm: a head on the top sinks into it by a millimetre or two,
    # MuJoCo's soft contact) the face blocks the head: the soft contact lets it sink into
    # the face by a fraction of a millimetre, a tenth of a segment radius at most
    low = head[:, 1] < t.step_height + 0.035 - 0.005
    assert head[low, 0].max() > t.step_x - 0.005, "the head pressed on the face"
    assert np.all(head[low, 0] <= t.step_x + 0.1 * spec.config.body.r_seg)
    # what Eq. (14) says of the situations the head is in: hampered where it presses the face
    # below the top's edge, not on the flat ground behind the step, not on the top
    at_face = (np.abs(head[:, 0] - t.step_x) < 1e-3) & (head[:, 1] < t.step_height + 0.035 - 2 * t.eps_hampered)
    on_top = (head[:, 0] > t.step_x + 0.002) & (np.abs(head[:, 1] - (t.step_height + 0.035)) < t.eps_hampered)
    behind = (head[:, 0] < t.step_x - 0.02) & (head[:, 1] > 0.035 - t.eps_hampered + 1e-4)
    assert at_face.sum() > 20 and flag[at_face].all()
    assert behind.sum() > 100 and not flag[behind].any()
    if on_top.any():
        assert not flag[on_top].any()
    # on the flat ground before the step the head of this wave sinks more than eps_hampered
    # only in the control step of a landing (MuJoCo's soft contact), so the flag, which the
    # paper's hard contact never raises there, fires in few steps (trained gaits that press
    # harder raise it more: docs/DECISIONS.md, "The hamper flag"). The hardest landing is at
    # 5.3 s, when the head, pulled back off the top as in the reference, falls 8 cm to the
    # ground: 2.9 mm deep for a control step
    flat = head[:, 0] < t.step_x - 0.02
    assert flat.sum() > 100 and flag[flat].mean() < 0.01
    sink = 0.035 - head[flat, 1]  # r_seg = 0.035, as above
    assert sink.max() < 4 * t.eps_hampered and (sink > t.eps_hampered).sum() <= 3


def test_a_flat_observation_is_what_its_spec_says():
    env = suite.load(
        "caterpillar", "crawl", task_kwargs={"time_limit": 0.1}, environment_kwargs={"flat_observation": True}
    )
    spec = env.observation_spec()
    ts = env.reset()
    assert list(spec) == list(ts.observation) == ["observations"]
    spec["observations"].validate(ts.observation["observations"])
    ts = env.step(np.zeros(16))
    spec["observations"].validate(ts.observation["observations"])


def test_load_takes_dm_controls_arguments():
    env = suite.load("caterpillar", "crawl", visualize_reward=True)
    assert env.task.visualize_reward


@pytest.mark.slow
def test_headless_rendering_works_whatever_was_imported_first():
    """With no display and MUJOCO_GL unset, dm_control (imported first) picks GLFW, which
    cannot render here; importing sensecpg_mj switches it, and MuJoCo's, to EGL."""
    import os
    import subprocess
    import sys

    code = (
        "import dm_control.suite\n"
        "from sensecpg_mj import suite\n"
        "from sensecpg_mj.render import render_frames\n"
        "env = suite.load('caterpillar', 'crawl')\n"
        "env.reset()\n"
        "a = env.physics.render(48, 64, camera_id='side')\n"
        "b = render_frames(suite.task_spec('crawl'), env.physics.data.qpos[None].copy(),\n"
        "                  env.physics.gripping()[None], width=64, height=48)\n"
        "print('rendered', a.shape, b.shape, a.std() > 0, b.std() > 0)\n"
    )
    env = {
        k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")
    }
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert "rendered (48, 64, 3) (1, 48, 64, 3) True True" in out.stdout, out.stderr[-2000:]
