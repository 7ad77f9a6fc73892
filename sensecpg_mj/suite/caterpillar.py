"""The caterpillar domain: Physics, Task and the paper's task factories.

Each task is described by a `TaskSpec` (`sensecpg_mj.task`: the body, terrain, episode
length, sensors and reward), from which both the single dm_control environment here and
the population engine (`sensecpg_mj.engine`) are built; both step through the same
`sensecpg_mj.runtime.Runtime`.
"""

from __future__ import annotations

import collections
import math
from typing import Any, Callable, Mapping

import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj.layout import Layout
from sensecpg_mj.runtime import IO, Runtime, observation_dict
from sensecpg_mj.task import (
    TASK_LENGTHS,
    TASK_NAMES,
    TASKS,
    SimulationDiverged,
    TaskSpec,
    body_variant,
    fall_penalty,
    task_spec,
)

__all__ = [
    "SUITE",
    "TaskSpec",
    "task_spec",
    "Physics",
    "Caterpillar",
    "SimulationDiverged",
    "make_environment",
    "fall_penalty",
    "TASK_NAMES",
    "TASK_LENGTHS",
    "body_variant",
]

SUITE = containers.TaggedTasks()


class Physics(mujoco.Physics):
    """Physics of the caterpillar, with named accessors."""

    _spec: TaskSpec | None = None
    _layout: Layout | None = None

    @classmethod
    def from_spec(cls, spec: TaskSpec) -> "Physics":
        physics = cls.from_xml_string(spec.xml())
        physics.bind_spec(spec)
        return physics

    def bind_spec(self, spec: TaskSpec) -> None:
        self._spec = spec
        self._layout = Layout.from_model(self.model.ptr, spec.config)

    @property
    def layout(self) -> Layout:
        if self._layout is None:
            raise RuntimeError("Physics was not built from a TaskSpec; use Physics.from_spec")
        return self._layout

    @property
    def io(self) -> IO:
        return IO.from_data(self.data.ptr)

    def middle_x(self) -> float:
        """x of the middle segment (the root of the chain), current."""
        return float(self.data.qpos[self.layout.root_x] + self.layout.root_x0)

    def segment_positions(self) -> np.ndarray:
        """(N, 2) current (x, z) of the segment centres, from qpos."""
        return self.layout.segment_positions(self.data.qpos[None])[0]

    def bending_angles(self) -> np.ndarray:
        """(N-2,) bending angle of interior segments 1..N-2 (positive = bending)."""
        return self.data.qpos[self.layout.bend_qpos].copy()

    def gripping(self) -> np.ndarray:
        return self.data.eq_active[self.layout.grip_eq].astype(bool)

    def step(self, nstep: int = 1) -> None:
        """nstep physics steps, then mj_forward at the new state: the sensors and positions
        describe t_k itself, not the start of the last substep (the engine's
        batch.step(stage=mjSTAGE_ACC)). MuJoCo's bad-state warnings raise SimulationDiverged;
        the task's `Runtime` checks the rest."""
        t0 = float(self.data.time)  # MuJoCo resets a diverged simulation, time included
        try:
            super().step(nstep)
            self.forward()
        except control.PhysicsError as e:
            raise self.diverged(t0, str(e)) from e

    def diverged(self, t0: float, why: str) -> SimulationDiverged:
        name = self._spec.name if self._spec else "caterpillar"
        dt = self._spec.config.sim.control_dt if self._spec else 0.01
        return SimulationDiverged(
            f"caterpillar/{name}: the physics diverged in control step {int(round(t0 / dt))} "
            f"(t = {t0:.2f} s): {why}. The timestep ({self.model.opt.timestep} s) may be too "
            f"large for this body; pass task_kwargs={{'sim': {{'timestep': ...}}}} with a smaller one."
        )


class Caterpillar(base.Task):
    """A caterpillar driven by the SenseCPG action interface.

    Action: [f_cos of every oscillator, then f_sin], bounded by [-f_max, f_max]
    (values outside are clipped, as Eqs. 2-3 clip the feedback). Reward: the
    middle segment's x displacement in the control step, so the return is the
    paper's episodic reward; with `fall_penalty`, a fall ends the episode and the
    last reward brings the return to -10 (1 - T_on / T_episode).
    """

    def __init__(
        self, spec: TaskSpec, random=None, initial_phase_noise: float = 0.0, initial_phases: np.ndarray | None = None
    ):
        super().__init__(random=random)
        if not (initial_phase_noise >= 0 and math.isfinite(initial_phase_noise)):
            raise ValueError(f"initial_phase_noise must be >= 0, got {initial_phase_noise!r}")
        b = spec.config.body
        if initial_phases is None:
            initial_phases = np.concatenate([np.full(b.n_rtts, b.rtts_phase0), np.full(b.n_segments, b.gripper_phase0)])
        initial_phases = np.asarray(initial_phases, dtype=float)
        if initial_phases.shape != (b.n_oscillators,) or not np.all(np.isfinite(initial_phases)):
            raise ValueError(
                f"initial_phases must be {b.n_oscillators} finite phases (RTTS 1..{b.n_segments - 2}, "
                f"then grippers 0..{b.n_segments - 1}), got shape {initial_phases.shape}"
            )
        self.spec = spec
        self._noise = initial_phase_noise
        self._phases0 = initial_phases
        self._runtime: Runtime | None = None
        self._step = None
        self.flat_observation = False
        """Set by `make_environment` when the environment flattens the observation, so
        that the spec says what the timestep holds."""

    @property
    def cpg(self) -> cpg_lib.CPG:
        return self._runtime.cpg

    def action_spec(self, physics):
        f = self.spec.config.body.f_max
        n = self.spec.action_size
        return specs.BoundedArray((n,), np.float64, -f * np.ones(n), f * np.ones(n), name="f_cos_f_sin")

    def observation_spec(self, physics):
        b = self.spec.config.body
        n = b.n_segments
        shapes = {
            "mechanosensors": (self.spec.n_mechanosensors,),
            "phases": (b.n_oscillators,),
            "segment_positions": (n, 2),
            "gripping": (n,),
            "touching": (n,),
            "bending_angles": (b.n_rtts,),
        }
        if self.flat_observation:  # what dm_control's flatten_observation makes of them, in this order
            size = sum(int(np.prod(shape)) for shape in shapes.values())
            return collections.OrderedDict(observations=specs.Array((size,), np.float64, name="observations"))
        return collections.OrderedDict((k, specs.Array(shape, np.float64, name=k)) for k, shape in shapes.items())

    def initialize_episode(self, physics: Physics) -> None:
        if self._runtime is None or self._runtime.layout is not physics.layout:
            self._runtime = Runtime(self.spec, physics.layout, 1)
        physics.forward()
        phases = self._phases0
        if self._noise:
            phases = phases + self.random.uniform(-self._noise, self._noise, phases.shape)
        io = physics.io
        self._runtime.reset(io, phases)
        physics.forward()  # the first sensors under the first commands, as the engine reads them
        self._obs = self._runtime.observe(io)
        self._step = None

    def before_step(self, action, physics: Physics) -> None:
        self._runtime.act(physics.io, np.asarray(action)[None])

    def after_step(self, physics: Physics) -> None:
        t0 = float(physics.data.time) - physics.timestep() * self.spec.config.n_substeps
        self._step = self._runtime.settle(physics.io)
        self._obs = self._step.observation
        if self._step.diverged[0]:
            raise physics.diverged(max(t0, 0.0), self._step.why[0])

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        return collections.OrderedDict(observation_dict(self._obs))

    def get_reward(self, physics: Physics) -> float:
        """The middle segment's x displacement in the control step, so the return is the
        paper's episodic reward; the step of a fall brings the return to its penalty."""
        return 0.0 if self._step is None else float(self._step.reward[0])

    def get_termination(self, physics: Physics):
        return 0.0 if self.fell else None

    @property
    def fell(self) -> bool:
        return self._step is not None and not self._runtime.alive[0] and not self._step.diverged[0]


def make_environment(
    spec: TaskSpec,
    random=None,
    environment_kwargs: Mapping[str, Any] | None = None,
    initial_phase_noise: float = 0.0,
    initial_phases=None,
) -> control.Environment:
    physics = Physics.from_spec(spec)
    task = Caterpillar(spec, random=random, initial_phase_noise=initial_phase_noise, initial_phases=initial_phases)
    kwargs = dict(environment_kwargs or {})
    kwargs.setdefault("legacy_step", False)  # plain mj_step: what mujoco.batch runs too
    task.flat_observation = bool(kwargs.get("flat_observation", False))
    return control.Environment(
        physics, task, time_limit=spec.time_limit, control_timestep=spec.config.sim.control_dt, **kwargs
    )


def _factory(name: str) -> Callable[..., control.Environment]:
    def make(
        time_limit: float | None = None,
        random=None,
        environment_kwargs=None,
        *,
        body: Mapping[str, Any] | None = None,
        terrain: Mapping[str, Any] | None = None,
        sim: Mapping[str, Any] | None = None,
        fall_penalty: bool | None = None,
        initial_phase_noise: float = 0.0,
        initial_phases=None,
    ):
        spec = task_spec(name, time_limit=time_limit, body=body, terrain=terrain, sim=sim, fall_penalty=fall_penalty)
        return make_environment(
            spec,
            random=random,
            environment_kwargs=environment_kwargs,
            initial_phase_noise=initial_phase_noise,
            initial_phases=initial_phases,
        )

    t = TASKS[name]
    make.__name__ = name
    make.__doc__ = f"{t.n_segments} segments, {t.terrain} terrain, {t.body} body, {t.episode_seconds:g} s episodes."
    return make


for _name in TASK_NAMES:
    SUITE.add("paper")(_factory(_name))
