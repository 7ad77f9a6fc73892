"""The caterpillar tasks as native Gymnasium environments (optional extra: `.[gym]`).

    import gymnasium
    import sensecpg_mj.gym_envs                      # registers the ids below
    env = gymnasium.make("sensecpg/Crawl-v0", render_mode="rgb_array")
    envs = gymnasium.make_vec("sensecpg/Crawl-v0", num_envs=16)   # on mujoco.batch, one process

or without the import, `gymnasium.make("sensecpg_mj.gym_envs:sensecpg/Crawl-v0")`.

Both step the same `sensecpg_mj.runtime.Runtime` as the dm_control suite and the PGPE
engine, so a copy of the vector environment follows the single environment exactly
(tests/test_gym.py), and both follow the suite.

* **Action**: Box [-1, 1] of float32, [f_cos of every oscillator, then f_sin] in units of
  f_max (Eqs. 1-3).
* **Observation**: one flat float32 vector, every part bounded:

  | part | size | bounds |
  |---|---|---|
  | the RTTS torques T_s (Eq. 12) | N-2 | k_RTTS (max abs Theta + max_bend): the torque at the hinges' limits |
  | the grippers' x and z tensions | 2N | +-`FORCE_BOUND` N |
  | the hamper flag (the step) | 1 | [0, 1] |
  | cos and sin of every oscillator's phase | 2 (2N-2) | [-1, 1] |
  | the bending angles | N-2 | +-max_bend, the hinges' limits |
  | gripping, touching | 2N | [0, 1] |

  The tensions have no bound that the physics sets: `FORCE_BOUND`, 1000 N, is over ten
  thousand times a segment's weight, far beyond any tension of a sound episode; a value
  beyond a bound is clipped to it, and `info["clipped"]` says so. (A soft hinge limit can
  be passed by a little; the angle is clipped the same way.)
* **Reward**: the middle segment's x displacement in the control step (the paper's
  episodic reward, summed); the step of a fall off the ceiling brings the return to the
  paper's penalty. **terminated**: the body fell, or its physics diverged
  (`info["diverged"]`, reward 0 for that step); **truncated**: the task's episode length.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import mujoco
import mujoco.batch
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from sensecpg_mj.layout import Layout
from sensecpg_mj.runtime import IO, Runtime
from sensecpg_mj.task import TASK_NAMES, TaskSpec, task_spec

__all__ = ["CaterpillarEnv", "CaterpillarVectorEnv", "ENV_IDS", "FORCE_BOUND", "register_envs"]

FORCE_BOUND = 1000.0
"""N: the bound of a gripper tension in the observation (see the module docstring)."""

_STEM = {
    "crawl": "Crawl",
    "climb_step": "ClimbStep",
    "condition_a": "ConditionA",
    "condition_b": "ConditionB",
    "ground": "Ground",
    "ceiling": "Ceiling",
    "crawl_40": "Crawl40",
    "crawl_80": "Crawl80",
}
ENV_IDS = {task: f"sensecpg/{_STEM[task]}-v0" for task in TASK_NAMES}
"""Gymnasium id of each task of the suite."""


def _spec(task: str | TaskSpec, overrides: dict[str, Any]) -> TaskSpec:
    if isinstance(task, TaskSpec):
        if overrides:
            raise ValueError("give either a TaskSpec or a task name with overrides, not both")
        return task
    return task_spec(task, **overrides)


class _Spaces:
    """The spaces of a task, and the map from the CPG's observation to the flat vector."""

    def __init__(self, spec: TaskSpec):
        b, s = spec.config.body, spec.config.sim
        n, nr, n_osc = b.n_segments, b.n_rtts, b.n_oscillators
        torque = b.k_rtts * (max(abs(b.theta_max), abs(b.theta_min)) + s.max_bend)
        parts = [np.full(nr, torque), np.full(2 * n, FORCE_BOUND)]
        low = [-parts[0], -parts[1]]
        if spec.hamper_sensor:
            parts.append(np.ones(1))
            low.append(np.zeros(1))
        parts += [np.ones(2 * n_osc), np.full(nr, s.max_bend), np.ones(2 * n)]
        low += [-np.ones(2 * n_osc), -np.full(nr, s.max_bend), np.zeros(2 * n)]
        self.high = np.concatenate(parts).astype(np.float32)
        self.low = np.concatenate(low).astype(np.float32)
        self.observation = spaces.Box(self.low, self.high, dtype=np.float32)
        self.action = spaces.Box(-1.0, 1.0, shape=(spec.action_size,), dtype=np.float32)
        self.f_max = b.f_max

    def flat(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """(P, D) float32 observations, and (P,) whether any value was clipped."""
        v = np.concatenate(
            [
                obs.mechanosensors,
                np.cos(obs.phases),
                np.sin(obs.phases),
                obs.bending_angles,
                obs.gripping,
                obs.touching,
            ],
            axis=1,
        )
        clipped = ((v < self.low) | (v > self.high)).any(axis=1)
        return np.clip(v, self.low, self.high).astype(np.float32), clipped

    def action_to_feedback(self, action: np.ndarray) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError("the action holds a non-finite value")
        return np.clip(a, -1.0, 1.0) * self.f_max


class CaterpillarEnv(gymnasium.Env):
    """One caterpillar task, on one MjData. `task` is a task name (with the suite's
    overrides: `body`, `terrain`, `sim`, `time_limit`, `fall_penalty`) or a TaskSpec."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: str | TaskSpec = "crawl",
        render_mode: str | None = None,
        width: int = 640,
        height: int = 360,
        **overrides,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task = _spec(task, overrides)
        self.render_mode = render_mode
        self.model = mujoco.MjModel.from_xml_string(self.task.xml())
        self.data = mujoco.MjData(self.model)
        self.layout = Layout.from_model(self.model, self.task.config)
        self.runtime = Runtime(self.task, self.layout, 1)
        self.io = IO.from_data(self.data)
        self._spaces = _Spaces(self.task)
        self.observation_space, self.action_space = self._spaces.observation, self._spaces.action
        self._n_sub = self.task.config.n_substeps
        self._size = (width, height)
        self._renderer = None
        self._done = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """The paper's start: the straight body at rest, the configured initial phases, or
        `options["phases"]`. The task is deterministic; `seed` seeds `np_random` only."""
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        self.runtime.reset(self.io, None if options is None else options.get("phases"))
        mujoco.mj_forward(self.model, self.data)
        self._done = False
        obs, clipped = self._spaces.flat(self.runtime.observe(self.io))
        return obs[0], {"clipped": bool(clipped[0])}

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode is over: call reset() first")
        self.runtime.act(self.io, self._spaces.action_to_feedback(action)[None])
        mujoco.mj_step(self.model, self.data, self._n_sub)
        mujoco.mj_forward(self.model, self.data)
        step = self.runtime.settle(self.io)
        obs, clipped = self._spaces.flat(step.observation)
        terminated = bool(step.diverged[0] or step.fell[0])
        truncated = not terminated and self.runtime.steps >= self.task.n_control_steps
        self._done = terminated or truncated
        info = {"diverged": bool(step.diverged[0]), "fell": bool(step.fell[0]), "clipped": bool(clipped[0])}
        if step.diverged[0]:
            info["why"] = step.why[0]
        reward = 0.0 if step.diverged[0] else float(step.reward[0])
        return obs[0], reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from sensecpg_mj.render import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.model, self.layout, *self._size)
        return self._renderer.render(self.data, self.runtime.cpg.gripping[0])

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class CaterpillarVectorEnv(VectorEnv):
    """`num_envs` copies of a task on one `mujoco.batch.Batch` (no process per copy), each
    stepping as a `CaterpillarEnv`. Copies reset on the step after they end
    (`AutoresetMode.NEXT_STEP`, Gymnasium's default): that step returns the reset
    observation, reward 0 and neither flag."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, task: str | TaskSpec = "crawl", threads: int = 1, **overrides):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        self.task = _spec(task, overrides)
        self.num_envs = int(num_envs)
        self.model = mujoco.MjModel.from_xml_string(self.task.xml())
        self.layout = Layout.from_model(self.model, self.task.config)
        self.batch = mujoco.batch.Batch(self.model, self.num_envs, int(threads))
        self.io = IO.from_batch(self.batch)
        self.runtime = Runtime(self.task, self.layout, self.num_envs)
        sp = _Spaces(self.task)
        self._spaces = sp
        self.single_observation_space, self.single_action_space = sp.observation, sp.action
        self.observation_space = gymnasium.vector.utils.batch_space(sp.observation, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(sp.action, self.num_envs)
        self._n_sub = self.task.config.n_substeps
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._steps = np.zeros(self.num_envs, dtype=int)
        self._started = False

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.batch.reset()
        phases = None if options is None else options.get("phases")
        self.runtime.reset(self.io, phases)
        self.batch.forward()
        self._ended[:] = False
        self._steps[:] = 0
        self._started = True
        obs, clipped = self._spaces.flat(self.runtime.observe(self.io))
        return obs, {"clipped": clipped}

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() first")
        feedback = self._spaces.action_to_feedback(np.asarray(actions).reshape(self.num_envs, -1))
        restart = self._ended.copy()  # Gymnasium's next-step autoreset: these start over, their action unused
        self.runtime.act(self.io, feedback)
        run = np.flatnonzero(~restart)
        if len(run):
            self.batch.step(
                None if len(run) == self.num_envs else run, nstep=self._n_sub, stage=int(mujoco.mjtStage.mjSTAGE_ACC)
            )
        step = self.runtime.settle(self.io)
        obs, clipped = self._spaces.flat(step.observation)
        self._steps[~restart] += 1
        terminated = (step.diverged | step.fell) & ~restart
        truncated = ~terminated & ~restart & (self._steps >= self.task.n_control_steps)
        reward = np.where(step.diverged | restart, 0.0, step.reward)
        if restart.any():
            ids = np.flatnonzero(restart)
            self.batch.reset(ids)
            self.runtime.reset(self.io, None, restart)
            self.batch.forward(ids)
            fresh, fresh_clipped = self._spaces.flat(self.runtime.observe(self.io))
            obs[restart], clipped[restart] = fresh[restart], fresh_clipped[restart]
            self._steps[restart] = 0
        self._ended = terminated | truncated
        info = {"diverged": step.diverged & ~restart, "fell": step.fell & ~restart, "clipped": clipped}
        return obs, reward, terminated, truncated, info


def _make_vec(env_id: str | None = None, num_envs: int = 1, task: str = "crawl", **kwargs) -> CaterpillarVectorEnv:
    return CaterpillarVectorEnv(num_envs, task, **kwargs)


def register_envs() -> None:
    """Register every task under `ENV_IDS` (done on import)."""
    for task, env_id in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            env_id,
            entry_point=f"{__name__}:CaterpillarEnv",
            vector_entry_point=_make_vec,
            kwargs={"task": task},
            disable_env_checker=False,
        )


register_envs()
