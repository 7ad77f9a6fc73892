"""The population engine: P copies of a task stepped together on `mujoco.batch`.

The copies share one compiled model and the vectorized CPG of `sensecpg_mj.cpg`;
each takes its own actions. `mujoco.batch` steps them on C threads without the
GIL, and its results are bit-identical to a loop over one MjData per copy, so a
rollout here equals P separate `suite` environments (tests/test_engine.py).

    engine = Engine(task_spec("crawl"), population=20, threads=2)
    rollout = engine.run(policy)          # policy(Observation) -> (P, 2 n_osc)
    rollout.returns                       # (P,) the paper's episodic rewards

A copy whose physics diverges (MuJoCo's bad qacc, qvel or qpos warnings, or a
non-finite state) is
frozen at that step, its return is NaN and `diverged_at` gives the control step.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Callable, Sequence, Union

import mujoco
import mujoco.batch
import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj.layout import Layout
from sensecpg_mj.suite.caterpillar import TaskSpec, fall_penalty, task_spec

__all__ = ["Engine", "Rollout", "Policy", "per_copy", "constant_policy", "BatchIO"]

Policy = Callable[[cpg_lib.Observation], np.ndarray]

# Warnings that mean the physics blew up; MuJoCo then resets the simulation and
# goes on, so they must be caught. batch.warning[..., w, 1] counts warning w.
_DIVERGED = [int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADQVEL),
             int(mujoco.mjtWarning.mjWARN_BADQPOS)]


class BatchIO:
    """The arrays of a `mujoco.batch.Batch` that the CPG reads and writes."""

    def __init__(self, batch: mujoco.batch.Batch):
        self.qpos = batch.bind("qpos")
        self.ctrl = batch.bind("ctrl")
        self.eq_active = batch.bind("eq_active")
        self.mocap_pos = batch.bind("mocap_pos")
        self.xpos = batch.bind("xpos")
        self.actuator_force = batch.bind("actuator_force")
        self.sensordata = batch.bind("sensordata")


@dataclasses.dataclass
class Rollout:
    """The outcome of one episode of every copy."""

    returns: np.ndarray
    """(P,) the episodic reward: x displacement of the middle segment, or the fall
    penalty; NaN for a diverged copy."""
    diverged_at: np.ndarray
    """(P,) control step at which the physics diverged, or -1."""
    fell_at: np.ndarray
    """(P,) control step after which no segment was on the substrate (tasks with a
    fall penalty only), or -1."""
    n_steps: int
    record: dict[str, np.ndarray] | None = None
    """With `record=True`: per control step k = 0..T, `time` (T+1,), `phases`
    (T+1, P, n_osc), `positions` (T+1, P, N, 2), `gripping` and `touching`
    (T+1, P, N), `mechanosensors` (T+1, P, M), `middle_x` (T+1, P), `qpos`
    (T+1, P, nq); and `actions` (T, P, A)."""
    inputs: dict[str, np.ndarray] | None = None
    """With `record_inputs=True`: what the CPG wrote before each physics step,
    `ctrl` (T, P, nu), `eq_active` (T, P, neq), `mocap_pos` (T, P, nmocap, 3)."""

    @property
    def diverged(self) -> np.ndarray:
        return self.diverged_at >= 0

    @property
    def fell(self) -> np.ndarray:
        return self.fell_at >= 0


def constant_policy(actions: np.ndarray) -> Policy:
    """A policy that returns the same (P, A) actions at every step."""
    actions = np.asarray(actions, dtype=float)
    return lambda obs: actions


def per_copy(policies: Sequence[Callable[[dict], np.ndarray]]) -> Policy:
    """Combine P single-copy policies, each mapping an observation dict (the suite's
    keys, unbatched) to an (A,) action, into one batched policy."""
    policies = list(policies)

    def policy(obs: cpg_lib.Observation) -> np.ndarray:
        if len(policies) != obs.phases.shape[0]:
            raise ValueError(f"per_copy got {len(policies)} policies for {obs.phases.shape[0]} copies")
        return np.stack([
            np.asarray(f({"mechanosensors": obs.mechanosensors[i], "phases": obs.phases[i],
                          "segment_positions": obs.positions[i], "gripping": obs.gripping[i],
                          "touching": obs.touching[i]}), dtype=float)
            for i, f in enumerate(policies)])
    return policy


class Engine:
    """P copies of a caterpillar task on one `mujoco.batch.Batch`."""

    def __init__(self, spec: Union[TaskSpec, str], population: int, threads: int | None = None):
        if isinstance(spec, str):
            spec = task_spec(spec)
        if isinstance(population, bool) or not isinstance(population, (int, np.integer)) or population < 1:
            raise ValueError(f"population must be a positive integer, got {population!r}")
        if threads is None:
            threads = os.cpu_count() or 1
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        self.spec = spec
        self.population = int(population)
        self.threads = int(min(threads, population))
        self.model = mujoco.MjModel.from_xml_string(spec.xml())
        self.layout = Layout.from_model(self.model, spec.config)
        self.batch = mujoco.batch.Batch(self.model, self.population, self.threads)
        self.io = BatchIO(self.batch)
        self.cpg = cpg_lib.CPG(spec.config, self.layout, self.population, spec.hamper_sensor)
        self._n_sub = spec.config.n_substeps

    def reset(self, phases: np.ndarray | None = None) -> cpg_lib.Observation:
        """Reset every copy to the initial state; returns the first observation."""
        self.batch.reset()
        self.cpg.reset(self.io, phases)
        return self.cpg.observe(self.io)

    def run(self, policy: Policy | np.ndarray, *, n_steps: int | None = None,
            phases: np.ndarray | None = None, record: bool = False, record_inputs: bool = False,
            progress: Callable[[int, int], None] | None = None) -> Rollout:
        """Run one episode of every copy.

        `policy` maps an `Observation` (batched over P) to (P, 2 n_osc) actions; an
        array is used as constant actions. `n_steps` defaults to the task's episode.
        `phases` overrides the initial oscillator phases, (n_osc,) or (P, n_osc).
        """
        if not callable(policy):
            policy = constant_policy(np.broadcast_to(np.asarray(policy, dtype=float),
                                                     (self.population, self.spec.action_size)))
        spec, p, io, cpg = self.spec, self.population, self.io, self.cpg
        t_total = spec.n_control_steps if n_steps is None else int(n_steps)
        if t_total < 0:
            raise ValueError(f"n_steps must be >= 0, got {n_steps}")
        obs = self.reset(phases)
        x0 = io.qpos[:, self.layout.root_x].copy()
        diverged_at = np.full(p, -1)
        fell_at = np.full(p, -1)
        fell_return = np.zeros(p)
        alive = np.ones(p, dtype=bool)
        warn0 = self.batch.warning[:, _DIVERGED, 1].sum(axis=1)
        rec = _Recorder(self, t_total, obs) if record else None
        inputs = _InputRecorder(self, t_total) if record_inputs else None
        ids = None
        for k in range(t_total):
            action = policy(obs)
            cpg.apply(io, action)
            if inputs is not None:
                inputs.add(k)
            self.batch.step(ids, nstep=self._n_sub)
            obs = cpg.observe(io)
            warn = self.batch.warning[:, _DIVERGED, 1].sum(axis=1)
            bad = alive & ((warn > warn0) | ~np.isfinite(io.qpos).all(axis=1))
            if spec.fall_penalty:
                fall = alive & ~bad & ~obs.touching.any(axis=1)
                if fall.any():
                    fell_at[fall] = k
                    fell_return[fall] = fall_penalty((k + 1) * spec.config.sim.control_dt, spec.time_limit)
                    alive &= ~fall
                    ids = None if alive.all() else np.flatnonzero(alive)
            if bad.any():
                diverged_at[bad] = k
                alive &= ~bad
                ids = None if alive.all() else np.flatnonzero(alive)
            if rec is not None:
                rec.add(k + 1, obs, action)
            if progress is not None:
                progress(k + 1, t_total)
            if not alive.any():
                break
        returns = io.qpos[:, self.layout.root_x] - x0
        returns = np.where(fell_at >= 0, fell_return, returns)
        returns = np.where(diverged_at >= 0, np.nan, returns)
        return Rollout(returns=returns, diverged_at=diverged_at, fell_at=fell_at, n_steps=t_total,
                       record=rec.result() if rec else None, inputs=inputs.result() if inputs else None)

    def replay(self, inputs: dict[str, np.ndarray]) -> np.ndarray:
        """Step the batch through recorded inputs with no controller work (the
        benchmark's floor); returns the final qpos, (P, nq)."""
        self.batch.reset()
        io = self.io
        ctrl, eq, mocap = inputs["ctrl"], inputs["eq_active"], inputs["mocap_pos"]
        for k in range(ctrl.shape[0]):
            io.ctrl[:] = ctrl[k]
            io.eq_active[:] = eq[k]
            io.mocap_pos[:] = mocap[k]
            self.batch.step(nstep=self._n_sub)
        return io.qpos.copy()


class _Recorder:
    def __init__(self, engine: Engine, t_total: int, obs0: cpg_lib.Observation):
        p, spec = engine.population, engine.spec
        self.engine = engine
        n1 = t_total + 1
        self.n = 1
        self.data = {
            "time": np.arange(n1) * spec.config.sim.control_dt,
            "phases": np.zeros((n1, p, spec.config.body.n_oscillators)),
            "positions": np.zeros((n1, p, spec.config.body.n_segments, 2)),
            "gripping": np.zeros((n1, p, spec.config.body.n_segments), dtype=bool),
            "touching": np.zeros((n1, p, spec.config.body.n_segments), dtype=bool),
            "mechanosensors": np.zeros((n1, p, spec.n_mechanosensors)),
            "middle_x": np.zeros((n1, p)),
            "qpos": np.zeros((n1, p, engine.model.nq)),
            "actions": np.zeros((t_total, p, spec.action_size)),
        }
        self._put(0, obs0)

    def _put(self, k: int, obs: cpg_lib.Observation) -> None:
        d, io, lay = self.data, self.engine.io, self.engine.layout
        d["phases"][k] = obs.phases
        d["positions"][k] = obs.positions
        d["gripping"][k] = obs.gripping
        d["touching"][k] = obs.touching
        d["mechanosensors"][k] = obs.mechanosensors
        d["qpos"][k] = io.qpos
        d["middle_x"][k] = io.qpos[:, lay.root_x] + lay.root_x0

    def add(self, k: int, obs: cpg_lib.Observation, action: np.ndarray) -> None:
        self._put(k, obs)
        self.data["actions"][k - 1] = self.engine.cpg.check_action(action)
        self.n = k + 1

    def result(self) -> dict[str, np.ndarray]:
        out = {}
        for key, v in self.data.items():
            out[key] = v[: self.n - 1] if key == "actions" else v[: self.n]
        return out


class _InputRecorder:
    def __init__(self, engine: Engine, t_total: int):
        self.io = engine.io
        p, m = engine.population, engine.model
        self.data = {"ctrl": np.zeros((t_total, p, m.nu)), "eq_active": np.zeros((t_total, p, m.neq)),
                     "mocap_pos": np.zeros((t_total, p, m.nmocap, 3))}
        self.n = 0

    def add(self, k: int) -> None:
        self.data["ctrl"][k] = self.io.ctrl
        self.data["eq_active"][k] = self.io.eq_active
        self.data["mocap_pos"][k] = self.io.mocap_pos
        self.n = k + 1

    def result(self) -> dict[str, np.ndarray]:
        return {k: v[: self.n] for k, v in self.data.items()}
