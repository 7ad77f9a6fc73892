"""One control step of P caterpillars: the rules that the single environment and the
population engine share.

The dm_control environment (`sensecpg_mj.suite`) drives one MjData, a batch of one; the
engine (`sensecpg_mj.engine`) drives groups of a `mujoco.batch.Batch`. Both hand the same
`Runtime` the MuJoCo arrays through an `IO`, and step the physics themselves in between:

    obs = runtime.reset(io, phases)           # after the driver's reset and mj_forward
    runtime.act(io, action)                   # Eq. (1), Eq. (11), the grips
    ...                                       # the driver: control_dt of physics, then mj_forward
    step = runtime.settle(io, warned)         # the sensors, divergence, the reward, the fall

`settle` is the one home of the step's semantics: what counts as diverged (MuJoCo's
bad-state warnings, a non-finite state, a centre through the substrate, an impossible
state), the reward (the middle segment's x displacement over the step, the paper's
episodic reward summed), and the fall that ends a ceiling episode with the paper's
penalty. `observation_dict` is the one observation builder of a single copy.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj import model as model_lib
from sensecpg_mj.layout import Layout
from sensecpg_mj.task import TaskSpec, fall_penalty

__all__ = ["IO", "Runtime", "Step", "observation_dict", "OBSERVATION_KEYS", "DIVERGED_WARNINGS"]

DIVERGED_WARNINGS = tuple(
    int(w)
    for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)
)
"""MuJoCo's warnings that the physics blew up; MuJoCo then resets the simulation and goes
on, so they must be caught."""


class IO:
    """The MuJoCo arrays that the CPG reads and writes, each with a leading batch axis P:
    live views of one MjData (a batch of one) or of a `mujoco.batch.Batch`."""

    FIELDS = (
        "qpos",
        "qvel",
        "ctrl",
        "eq_active",
        "mocap_pos",
        "qfrc_applied",
        "xpos",
        "actuator_force",
        "actuator_velocity",
        "sensordata",
    )

    def __init__(self, arrays: dict[str, np.ndarray], warnings, tendon_frictionloss: np.ndarray | None = None):
        for name in self.FIELDS:
            setattr(self, name, arrays[name])
        self._warnings = warnings
        self.tendon_frictionloss = tendon_frictionloss
        """(P, ntendon) the model's per-copy dry friction of its tendons, where the model has
        friction tendons (SimOptions.coulomb "tendon"): a batch's expanded field, or a single
        model's own array; else None."""

    @classmethod
    def from_data(cls, data: Any) -> "IO":
        data = getattr(data, "ptr", data)  # a dm_control wrapper's MjData
        model = data.model
        return cls(
            {name: getattr(data, name)[None] for name in cls.FIELDS},
            lambda: np.array([sum(int(data.warning[w].number) for w in DIVERGED_WARNINGS)]),
            model.tendon_frictionloss[None] if _has_friction_tendons(model) else None,
        )

    @classmethod
    def from_batch(cls, batch: Any) -> "IO":
        # batch.warning[..., w, 1] counts warning w; the three are neighbours, so a slice
        # views their counters
        lo, hi = min(DIVERGED_WARNINGS), max(DIVERGED_WARNINGS) + 1
        assert hi - lo == len(DIVERGED_WARNINGS)
        counters = batch.warning[:, lo:hi, 1]
        friction = batch.expand("tendon_frictionloss") if _has_friction_tendons(batch.model) else None
        return cls({name: batch.bind(name) for name in cls.FIELDS}, lambda: counters.sum(axis=1), friction)

    def warning_counts(self) -> np.ndarray:
        """(P,) how many bad-state warnings each copy has had."""
        return self._warnings()


def _has_friction_tendons(model: mujoco.MjModel) -> bool:
    """Whether the model was generated with SimOptions.coulomb "tendon"."""
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, model_lib.Names.friction(0)) >= 0


@dataclasses.dataclass
class Step:
    """What one control step did to each copy."""

    observation: cpg_lib.Observation
    reward: np.ndarray
    """(P,) the middle segment's x displacement over the step; for a copy that fell, the
    reward that brings its return to the paper's penalty; 0 for a copy already stopped."""
    diverged: np.ndarray
    """(P,) True where the physics diverged in this step."""
    fell: np.ndarray
    """(P,) True where no segment is on the substrate any more, on a task with a fall penalty."""
    why: list[str]
    """Why the copies of `diverged` diverged, one line each."""


class Runtime:
    """The CPG and the step rules of P copies of a task on one model."""

    def __init__(self, spec: TaskSpec, layout: Layout, batch_size: int = 1, copies: np.ndarray | None = None):
        self.spec = spec
        self.layout = layout
        self.cpg = cpg_lib.CPG(spec.config, layout, batch_size, spec.hamper_sensor, copies=copies)
        self.p = batch_size
        self._dt = spec.config.sim.control_dt
        self.steps = 0
        self.alive = np.ones(batch_size, dtype=bool)
        self._x0 = self._x_prev = np.zeros(batch_size)
        self._warned = np.zeros(batch_size)
        self._previous: np.ndarray | None = None
        self.fell_return = np.zeros(batch_size)
        self._root_x0 = np.zeros(batch_size)
        self._steps = np.zeros(batch_size, dtype=int)
        """Each copy's control steps in its episode (copies reset apart keep their own count)."""

    @property
    def copies(self) -> np.ndarray:
        return self.cpg.copies

    def middle_x(self, io: IO) -> np.ndarray:
        """(P,) x of the middle segment (the root of the chain), current."""
        return io.qpos[:, self.layout.root_x] + self.layout.root_x0

    def reset(self, io: IO, phases: np.ndarray | None = None, rows: np.ndarray | None = None) -> cpg_lib.Observation:
        """Start an episode: initial phases, targets and grips, of every copy or of the
        copies where the (P,) bool `rows` is True. `io` must hold their initial state with its
        derived fields (mj_forward); the driver runs mj_forward again after this, so that the
        first observation reads the first commands (`observe`)."""
        every = np.ones(self.p, dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
        self.cpg.reset(io, phases, rows)
        if rows is None:
            self.steps = 0
        self.alive[every] = True
        self.fell_return[every] = 0.0
        x = self.middle_x(io)
        self._x0 = np.where(every, x, self._x0)
        self._x_prev = np.where(every, x, self._x_prev)
        self._root_x0 = np.where(every, io.qpos[:, self.layout.root_x], self._root_x0)
        self._warned = np.where(every, io.warning_counts(), self._warned).astype(float)
        self._steps = np.where(every, 0, self._steps)
        return self.cpg.observe(io)

    def observe(self, io: IO) -> cpg_lib.Observation:
        return self.cpg.observe(io)

    def act(self, io: IO, action: np.ndarray) -> None:
        """Eq. (1), Eq. (11) and the gripper rule for the next control step."""
        self._previous = io.xpos[:, self.layout.segment_body, ::2].copy()
        self.cpg.apply(io, action)

    def settle(self, io: IO) -> Step:
        """After the driver's control_dt of physics and mj_forward: the sensors, and what the
        step did to each copy that was still running."""
        obs = self.cpg.observe(io)
        cfg = self.spec.config
        counts = io.warning_counts()
        warned = counts > self._warned
        self._warned = counts.astype(float)
        finite = np.isfinite(io.qpos).all(axis=1)
        through = model_lib.through_substrate(cfg, obs.positions)
        impossible = model_lib.implausible(cfg, obs.positions, self._previous, self._dt)
        diverged = self.alive & (warned | ~finite | through | impossible)
        why = [
            (
                "MuJoCo warned of a bad state"
                if warned[i]
                else "the state is not finite"
                if not finite[i]
                else "a segment's centre passed through the substrate (the contact failed)"
                if through[i]
                else f"a segment left any plausible state (faster than {model_lib.MAX_SPEED:g} m/s, or out of "
                f"the workspace)"
            )
            for i in np.flatnonzero(diverged)
        ]
        x = self.middle_x(io)
        reward = np.where(self.alive, x - self._x_prev, 0.0)
        self.steps += 1
        self._steps += self.alive
        fell = np.zeros(self.p, dtype=bool)
        if self.spec.fall_penalty:
            fell = self.alive & ~diverged & ~obs.touching.any(axis=1)
            if fell.any():
                earned = self._x_prev - self._x0  # the sum of the rewards so far
                self.fell_return[fell] = fall_penalty(self._steps[fell] * self._dt, self.spec.time_limit)
                reward = np.where(fell, self.fell_return - earned, reward)
        self._x_prev = np.where(self.alive, x, self._x_prev)
        self.alive &= ~(diverged | fell)
        return Step(observation=obs, reward=reward, diverged=diverged, fell=fell, why=why)

    def episode_return(self, io: IO, diverged: np.ndarray, fell: np.ndarray) -> np.ndarray:
        """(P,) the paper's episodic reward: the middle segment's displacement over the
        episode, the fall penalty for a copy that fell, NaN for one that diverged."""
        returns = io.qpos[:, self.layout.root_x] - self._root_x0
        returns = np.where(fell, self.fell_return, returns)
        return np.where(diverged, np.nan, returns)


OBSERVATION_KEYS = ("mechanosensors", "phases", "segment_positions", "gripping", "touching", "bending_angles")


def observation_dict(obs: cpg_lib.Observation, row: int = 0) -> dict[str, np.ndarray]:
    """One copy's observation as the suite gives it: every key of `OBSERVATION_KEYS`, each a
    float64 array (grips and touches as 0.0 or 1.0)."""
    return {
        "mechanosensors": obs.mechanosensors[row].copy(),
        "phases": obs.phases[row].copy(),
        "segment_positions": obs.positions[row].copy(),
        "gripping": obs.gripping[row].astype(np.float64),
        "touching": obs.touching[row].astype(np.float64),
        "bending_angles": obs.bending_angles[row].copy(),
    }
