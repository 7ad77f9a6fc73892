"""The caterpillar domain: Physics, Task and the paper's task factories.

Each task is described by a `TaskSpec` (data: the body, terrain, episode length,
sensors and reward), from which both the single dm_control environment here and
the population engine (`sensecpg_mj.engine`) are built.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Any, Callable, Mapping

import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from sensecpg_mj import config as config_lib
from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj import model as model_lib
from sensecpg_mj.config import CaterpillarConfig
from sensecpg_mj.layout import Layout

__all__ = ["SUITE", "TaskSpec", "task_spec", "Physics", "Caterpillar", "SimulationDiverged",
           "make_environment", "DataIO", "fall_penalty", "TASK_NAMES",
           "TASK_LENGTHS"]

SUITE = containers.TaggedTasks()

# The paper's fall penalty (Different environmental conditions): the episodic
# reward of a body that fell is -10 (1 - T_on_substrate / T_episode).
FALL_PENALTY_SCALE = 10.0


class SimulationDiverged(control.PhysicsError):
    """The physics blew up (MuJoCo's mjWARN_BADQACC, a non-finite state, or a segment's
    centre through the substrate: `model.through_substrate`)."""


def fall_penalty(t_on_substrate: np.ndarray | float, t_episode: float) -> np.ndarray | float:
    """The paper's episodic reward of a body that fell off the ceiling."""
    return -FALL_PENALTY_SCALE * (1.0 - np.asarray(t_on_substrate) / t_episode)


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """Everything that defines a caterpillar task; shared by the env and the engine."""

    name: str
    config: CaterpillarConfig
    time_limit: float
    """Episode length, s."""
    hamper_sensor: bool = False
    """Append the head's Eq. (14) hamper flag to the mechanosensors."""
    fall_penalty: bool = False
    """End the episode with the paper's penalty when no segment is on the substrate."""

    def __post_init__(self) -> None:
        if not (isinstance(self.time_limit, (int, float)) and math.isfinite(self.time_limit)
                and self.time_limit > 0):
            raise ValueError(f"time_limit must be a positive number of seconds, got {self.time_limit!r}")

    @property
    def n_control_steps(self) -> int:
        return int(round(self.time_limit / self.config.sim.control_dt))

    @property
    def n_mechanosensors(self) -> int:
        return self.config.body.n_mechanosensors + int(self.hamper_sensor)

    @property
    def action_size(self) -> int:
        return cpg_lib.action_size(self.config)

    @property
    def sensor_names(self) -> list[str]:
        return cpg_lib.sensor_names(self.config, self.hamper_sensor)

    def xml(self) -> str:
        return model_lib.to_xml(self.config, model_name=f"caterpillar_{self.name}")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["config"] = self.config.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TaskSpec":
        d = dict(d)
        d["config"] = CaterpillarConfig.from_dict(d["config"])
        return cls(**d)


# name -> (segments, terrain, body variant, episode seconds, hamper, fall penalty)
_TASKS = {
    "crawl": (5, "flat", "table1", 50.0, False, False),
    "climb_step": (5, "step", "table1", 100.0, True, False),
    "condition_a": (5, "flat", "condition_a", 100.0, False, False),
    "condition_b": (5, "flat", "condition_b", 100.0, False, False),
    "ground": (5, "flat", "ground_ceiling", 100.0, False, False),
    "ceiling": (5, "ceiling", "ground_ceiling", 100.0, False, True),
    "crawl_40": (40, "flat", "table1", 100.0, False, False),
    "crawl_80": (80, "flat", "table1", 100.0, False, False),
}
TASK_NAMES = tuple(_TASKS)
TASK_LENGTHS = {name: v[3] for name, v in _TASKS.items()}
"""Each task's episode length, s (the paper's: 50 s for crawl, 100 s for the rest)."""


def task_spec(name: str, *, time_limit: float | None = None, body: Mapping[str, Any] | None = None,
              terrain: Mapping[str, Any] | None = None, sim: Mapping[str, Any] | None = None,
              n_segments: int | None = None, fall_penalty: bool | None = None) -> TaskSpec:
    """The spec of a named task, with optional overrides of the body, terrain and numerics,
    and of whether a fall ends the episode with the paper's penalty (`fall_penalty`: the
    ceiling's by default; True on the ground is the other reading of the paper,
    docs/DECISIONS.md).

    >>> task_spec("condition_b", body={"theta_min": -1.407}).config.body.theta_min
    -1.407
    """
    if name not in _TASKS:
        raise ValueError(f"unknown caterpillar task {name!r}; the tasks are: {', '.join(TASK_NAMES)}")
    n, kind, variant, seconds, hamper, fall = _TASKS[name]
    if n_segments is not None:
        n = n_segments
    if fall_penalty is not None:
        if not isinstance(fall_penalty, (bool, np.bool_)):
            raise ValueError(f"fall_penalty must be True, False or None, got {fall_penalty!r}")
        fall = bool(fall_penalty)
    base_cfg = CaterpillarConfig(body=config_lib.variant(variant, n), terrain=config_lib.Terrain(kind=kind))
    cfg = base_cfg.with_overrides(body=body, terrain=terrain, sim=sim)
    if cfg.terrain.kind != kind:
        raise ValueError(f"task {name!r} is defined on {kind!r} terrain; terrain kind cannot be overridden")
    return TaskSpec(name=name, config=cfg, time_limit=seconds if time_limit is None else time_limit,
                    hamper_sensor=hamper, fall_penalty=fall)


class DataIO:
    """A single MjData seen as a batch of one: the arrays `cpg.CPG` reads and writes."""

    def __init__(self, data: Any):
        self.qpos = data.qpos[None]
        self.ctrl = data.ctrl[None]
        self.eq_active = data.eq_active[None]
        self.mocap_pos = data.mocap_pos[None]
        self.xpos = data.xpos[None]
        self.actuator_force = data.actuator_force[None]
        self.sensordata = data.sensordata[None]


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
    def io(self) -> DataIO:
        return DataIO(self.data.ptr)

    def middle_x(self) -> float:
        """x of the middle segment (the root of the chain), current."""
        return float(self.data.qpos[self.layout.root_x] + self.layout.root_x0)

    def segment_positions(self) -> np.ndarray:
        """(N, 2) current (x, z) of the segment centres, from qpos."""
        return self.layout.segment_positions(self.data.qpos[None])[0]

    def bending_angles(self) -> np.ndarray:
        """(N-2,) bending angle of interior segments 1..N-2 (positive = bending)."""
        return self.data.qpos[self.layout.bend_qpos].copy()

    def link_lengths(self) -> np.ndarray:
        """(N-1,) distance between neighbouring segment centres."""
        return 2 * self._spec.config.body.r_seg + self.data.qpos[self.layout.link_qpos]

    def gripping(self) -> np.ndarray:
        return self.data.eq_active[self.layout.grip_eq].astype(bool)

    def step(self, nstep: int = 1) -> None:
        t0 = float(self.data.time)  # MuJoCo resets a diverged simulation, time included
        try:
            super().step(nstep)
        except control.PhysicsError as e:
            raise self._diverged(t0, str(e)) from e
        if not np.all(np.isfinite(self.data.qpos)):
            raise self._diverged(t0, "the state is not finite")
        # the positions the CPG observes (MuJoCo's, from the last substep), as the engine checks them
        if self._spec is not None and model_lib.through_substrate(
                self._spec.config, self.data.xpos[self.layout.segment_body][:, ::2]):
            raise self._diverged(t0, "a segment's centre passed through the substrate (the contact failed)")

    def _diverged(self, t0: float, why: str) -> SimulationDiverged:
        name = self._spec.name if self._spec else "caterpillar"
        dt = self._spec.config.sim.control_dt if self._spec else 0.01
        return SimulationDiverged(
            f"caterpillar/{name}: the physics diverged in control step {int(round(t0 / dt))} "
            f"(t = {t0:.2f} s): {why}. The timestep ({self.model.opt.timestep} s) may be too "
            f"large for this body; pass task_kwargs={{'sim': {{'timestep': ...}}}} with a smaller one.")


class Caterpillar(base.Task):
    """A caterpillar driven by the SenseCPG action interface.

    Action: [f_cos of every oscillator, then f_sin], bounded by [-f_max, f_max]
    (values outside are clipped, as Eqs. 2-3 clip the feedback). Reward: the
    middle segment's x displacement in the control step, so the return is the
    paper's episodic reward; with `fall_penalty`, a fall ends the episode and the
    last reward brings the return to -10 (1 - T_on / T_episode).
    """

    def __init__(self, spec: TaskSpec, random=None, initial_phase_noise: float = 0.0,
                 initial_phases: np.ndarray | None = None):
        super().__init__(random=random)
        if not (initial_phase_noise >= 0 and math.isfinite(initial_phase_noise)):
            raise ValueError(f"initial_phase_noise must be >= 0, got {initial_phase_noise!r}")
        b = spec.config.body
        if initial_phases is None:
            initial_phases = np.concatenate([np.full(b.n_rtts, b.rtts_phase0), np.full(b.n_segments, b.gripper_phase0)])
        initial_phases = np.asarray(initial_phases, dtype=float)
        if initial_phases.shape != (b.n_oscillators,) or not np.all(np.isfinite(initial_phases)):
            raise ValueError(f"initial_phases must be {b.n_oscillators} finite phases (RTTS 1..{b.n_segments - 2}, "
                             f"then grippers 0..{b.n_segments - 1}), got shape {initial_phases.shape}")
        self.spec = spec
        self._noise = initial_phase_noise
        self._phases0 = initial_phases
        self._cpg: cpg_lib.CPG | None = None
        self._obs: cpg_lib.Observation | None = None
        self._x0 = self._x_prev = 0.0
        self._fell = False

    @property
    def cpg(self) -> cpg_lib.CPG:
        return self._cpg

    def action_spec(self, physics):
        f = self.spec.config.body.f_max
        n = self.spec.action_size
        return specs.BoundedArray((n,), np.float64, -f * np.ones(n), f * np.ones(n), name="f_cos_f_sin")

    def observation_spec(self, physics):
        b = self.spec.config.body
        n = b.n_segments
        shapes = {"mechanosensors": (self.spec.n_mechanosensors,), "phases": (b.n_oscillators,),
                  "segment_positions": (n, 2), "gripping": (n,), "touching": (n,), "bending_angles": (b.n_rtts,)}
        return collections.OrderedDict(
            (k, specs.Array(shape, np.float64, name=k)) for k, shape in shapes.items())

    def initialize_episode(self, physics: Physics) -> None:
        if self._cpg is None or self._cpg.layout is not physics.layout:
            self._cpg = cpg_lib.CPG(self.spec.config, physics.layout, 1, self.spec.hamper_sensor)
        physics.forward()
        phases = self._phases0
        if self._noise:
            phases = phases + self.random.uniform(-self._noise, self._noise, phases.shape)
        self._cpg.reset(physics.io, phases)
        self._obs = self._cpg.observe(physics.io)
        self._x0 = self._x_prev = physics.middle_x()
        self._fell = False

    def before_step(self, action, physics: Physics) -> None:
        self._cpg.apply(physics.io, np.asarray(action)[None])

    def after_step(self, physics: Physics) -> None:
        self._obs = self._cpg.observe(physics.io)

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        o = self._obs
        return collections.OrderedDict(
            mechanosensors=o.mechanosensors[0].copy(),
            phases=o.phases[0].copy(),
            segment_positions=o.positions[0].copy(),
            gripping=o.gripping[0].astype(np.float64),
            touching=o.touching[0].astype(np.float64),
            bending_angles=physics.bending_angles(),
        )

    def get_reward(self, physics: Physics) -> float:
        x = physics.middle_x()
        reward = x - self._x_prev
        earned = self._x_prev - self._x0  # the sum of the rewards so far
        self._x_prev = x
        if self.spec.fall_penalty and not self._obs.touching[0].any():
            self._fell = True
            # The last reward makes the return the paper's penalty.
            reward = float(fall_penalty(physics.data.time, self.spec.time_limit)) - earned
        return float(reward)

    def get_termination(self, physics: Physics):
        return 0.0 if self._fell else None

    @property
    def fell(self) -> bool:
        return self._fell


def make_environment(spec: TaskSpec, random=None, environment_kwargs: Mapping[str, Any] | None = None,
                     initial_phase_noise: float = 0.0, initial_phases=None) -> control.Environment:
    physics = Physics.from_spec(spec)
    task = Caterpillar(spec, random=random, initial_phase_noise=initial_phase_noise,
                       initial_phases=initial_phases)
    kwargs = dict(environment_kwargs or {})
    kwargs.setdefault("legacy_step", False)  # plain mj_step: what mujoco.batch runs too
    return control.Environment(physics, task, time_limit=spec.time_limit,
                               control_timestep=spec.config.sim.control_dt, **kwargs)


def _factory(name: str) -> Callable[..., control.Environment]:
    def make(time_limit: float | None = None, random=None, environment_kwargs=None, *,
             body: Mapping[str, Any] | None = None, terrain: Mapping[str, Any] | None = None,
             sim: Mapping[str, Any] | None = None, fall_penalty: bool | None = None,
             initial_phase_noise: float = 0.0, initial_phases=None):
        spec = task_spec(name, time_limit=time_limit, body=body, terrain=terrain, sim=sim,
                         fall_penalty=fall_penalty)
        return make_environment(spec, random=random, environment_kwargs=environment_kwargs,
                                initial_phase_noise=initial_phase_noise, initial_phases=initial_phases)
    n, kind, variant, seconds, _, _ = _TASKS[name]
    make.__name__ = name
    make.__doc__ = f"{n} segments, {kind} terrain, {variant} body, {seconds:g} s episodes."
    return make


for _name in TASK_NAMES:
    SUITE.add("paper")(_factory(_name))
