"""The tasks of the paper as configuration: one home for each task's defaults.

A task is a body, a terrain and the numerics (a `CaterpillarConfig`), an episode length,
the sensors it reads and its reward. `TaskSpec` holds them; `TASKS` lists the paper's
tasks as data rows, in the style of mujoco_playground's `default_config()`; `task_spec`
builds one, with overrides. The dm_control suite (`sensecpg_mj.suite`), the population
engine (`sensecpg_mj.engine`), the controllers and the trainer all build from a
`TaskSpec`, and none of them repeats a default written here.

    spec = task_spec("climb_step")
    spec.config.sim.control_dt, spec.config.timestep, spec.time_limit   # ctrl_dt, sim_dt, episode
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np

from sensecpg_mj import config as config_lib
from sensecpg_mj.config import CaterpillarConfig

__all__ = [
    "TaskDefaults",
    "TASKS",
    "TASK_NAMES",
    "TASK_LENGTHS",
    "EVAL_SECONDS",
    "TaskSpec",
    "task_spec",
    "body_variant",
    "fall_penalty",
    "FALL_PENALTY_SCALE",
    "SimulationDiverged",
]

EVAL_SECONDS = 100.0
"""The length of an evaluation episode, s: the paper reports every result over 100 s."""

# The paper's fall penalty (Different environmental conditions): the episodic
# reward of a body that fell is -10 (1 - T_on_substrate / T_episode).
FALL_PENALTY_SCALE = 10.0


def fall_penalty(t_on_substrate: np.ndarray | float, t_episode: float) -> np.ndarray | float:
    """The paper's episodic reward of a body that fell off the ceiling."""
    return -FALL_PENALTY_SCALE * (1.0 - np.asarray(t_on_substrate) / t_episode)


def _physics_error():
    from dm_control.rl.control import PhysicsError

    return PhysicsError


class SimulationDiverged(_physics_error(), FloatingPointError):
    """The physics blew up: MuJoCo's bad-state warnings, a non-finite state, a segment's centre
    through the substrate (`model.through_substrate`), or a state no caterpillar can reach
    (`model.implausible`); in the reference model, a non-finite or impossible state. It is a
    dm_control PhysicsError, as the suite's environments raise it. `step` is the control
    step and `rows` the copies (batch rows) it happened to, where known."""

    def __init__(self, message: str, step: int | None = None, rows=None):
        super().__init__(message)
        self.step = None if step is None else int(step)
        self.rows = None if rows is None else np.asarray(rows)


@dataclasses.dataclass(frozen=True)
class TaskDefaults:
    """One task of the paper, as data: what `task_spec` builds from."""

    name: str
    n_segments: int
    terrain: str
    body: str
    """The body variant, a key of `config.VARIANTS`."""
    episode_seconds: float
    """The training episode's length, s: 50 s for the method comparison, 100 s for the rest."""
    hamper_sensor: bool = False
    fall_penalty: bool = False


TASKS = {
    t.name: t
    for t in (
        TaskDefaults("crawl", 5, "flat", "table1", 50.0),
        TaskDefaults("climb_step", 5, "step", "table1", 100.0, hamper_sensor=True),
        TaskDefaults("condition_a", 5, "flat", "condition_a", 100.0),
        TaskDefaults("condition_b", 5, "flat", "condition_b", 100.0),
        TaskDefaults("ground", 5, "flat", "ground_ceiling", 100.0),
        TaskDefaults("ceiling", 5, "ceiling", "ground_ceiling", 100.0, fall_penalty=True),
        TaskDefaults("crawl_40", 40, "flat", "table1", 100.0),
        TaskDefaults("crawl_80", 80, "flat", "table1", 100.0),
    )
}
TASK_NAMES = tuple(TASKS)
TASK_LENGTHS = {name: t.episode_seconds for name, t in TASKS.items()}
"""Each task's episode length, s (the paper's: 50 s for crawl, 100 s for the rest)."""


def body_variant(task: str) -> str:
    """The name of the body variant (`config.VARIANTS`) that a task is built on."""
    return _defaults(task).body


def _defaults(name: str) -> TaskDefaults:
    if name not in TASKS:
        raise ValueError(f"unknown caterpillar task {name!r}; the tasks are: {', '.join(TASK_NAMES)}")
    return TASKS[name]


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
        if not (isinstance(self.time_limit, (int, float)) and math.isfinite(self.time_limit) and self.time_limit > 0):
            raise ValueError(f"time_limit must be a positive number of seconds, got {self.time_limit!r}")

    @property
    def n_control_steps(self) -> int:
        return int(round(self.time_limit / self.config.sim.control_dt))

    @property
    def n_mechanosensors(self) -> int:
        return self.config.body.n_mechanosensors + int(self.hamper_sensor)

    @property
    def action_size(self) -> int:
        """2 (N-2 + N): f_cos then f_sin for every oscillator; 16 for 5 segments."""
        return 2 * self.config.body.n_oscillators

    @property
    def sensor_names(self) -> list[str]:
        """Labels of the mechanosensors in Eq. (12) order, as the paper writes them."""
        from sensecpg_mj.cpg import sensor_names

        return sensor_names(self.config, self.hamper_sensor)

    def xml(self) -> str:
        from sensecpg_mj import model as model_lib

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


def task_spec(
    name: str,
    *,
    time_limit: float | None = None,
    body: Mapping[str, Any] | None = None,
    terrain: Mapping[str, Any] | None = None,
    sim: Mapping[str, Any] | None = None,
    n_segments: int | None = None,
    fall_penalty: bool | None = None,
) -> TaskSpec:
    """The spec of a named task, with optional overrides of the body, terrain and numerics,
    and of whether a fall ends the episode with the paper's penalty (`fall_penalty`: the
    ceiling's by default; True on the ground is the other reading of the paper,
    docs/DECISIONS.md).

    >>> task_spec("condition_b", body={"theta_min": -1.407}).config.body.theta_min
    -1.407
    """
    t = _defaults(name)
    n = t.n_segments if n_segments is None else n_segments
    fall = t.fall_penalty
    if fall_penalty is not None:
        if not isinstance(fall_penalty, (bool, np.bool_)):
            raise ValueError(f"fall_penalty must be True, False or None, got {fall_penalty!r}")
        fall = bool(fall_penalty)
    base_cfg = CaterpillarConfig(body=config_lib.variant(t.body, n), terrain=config_lib.Terrain(kind=t.terrain))
    cfg = base_cfg.with_overrides(body=body, terrain=terrain, sim=sim)
    if cfg.terrain.kind != t.terrain:
        raise ValueError(f"task {name!r} is defined on {t.terrain!r} terrain; terrain kind cannot be overridden")
    return TaskSpec(
        name=name,
        config=cfg,
        time_limit=t.episode_seconds if time_limit is None else time_limit,
        hamper_sensor=t.hamper_sensor,
        fall_penalty=fall,
    )
