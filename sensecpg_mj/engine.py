"""The population engine: P copies of a task stepped together on `mujoco.batch`.

The copies share one compiled model and the vectorized CPG of `sensecpg_mj.cpg`;
each takes its own actions. `mujoco.batch` steps them in C without the GIL, and its
results are bit-identical to a loop over one MjData per copy, so a rollout here
equals P separate `suite` environments (tests/test_engine.py).

    engine = Engine(task_spec("crawl"), population=20, threads=2)
    rollout = engine.run(policy)          # policy(Observation) -> (len(obs.copies), 2 n_osc)
    rollout.returns                       # (P,) the paper's episodic rewards

With `threads` > 1 the population is split into that many groups, each on its own
one-thread `Batch` and driven by its own Python thread: while one group's physics
runs (without the GIL), another group's CPG and policy run in NumPy, so the
controller's cost hides behind the physics. A policy therefore sees one group at a
time; `Observation.copies` says which copies (rows of the population) it holds.

A copy whose physics diverges (MuJoCo's bad qacc, qvel or qpos warnings, a non-finite
state, or a segment's centre through the substrate: `model.through_substrate`) is
frozen at that step, its return is NaN and `diverged_at` gives
the control step.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import os
import threading
from typing import Callable, Sequence, Union

import mujoco
import mujoco.batch
import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj.layout import Layout
from sensecpg_mj.runtime import IO, Runtime, observation_dict
from sensecpg_mj.task import TaskSpec, task_spec

__all__ = ["Engine", "Rollout", "Policy", "per_copy", "constant_policy", "PHYSICS", "make_engine"]

PHYSICS = ("mujoco", "pointmass")
"""The engines a population can run on: MuJoCo (the model of record) or the paper's own
point-mass model, compiled (`sensecpg_mj.pointmass_engine`)."""

Policy = Callable[[cpg_lib.Observation], np.ndarray]

# The stage to compute after a control step's physics: mj_forward at the new state, so the
# sensors and positions that the CPG reads describe t_k itself (under the commands of the
# step that led there), as the paper's simulator reads them, rather than the start of the
# last substep.
_SENSED = int(mujoco.mjtStage.mjSTAGE_ACC)
# The substeps run with MuJoCo's sensors disabled, and the forward pass at t_k computes them:
# the CPG reads them only there, and no sensor feeds back into the dynamics, so the states are
# bit for bit the same (tests/test_engine.py) while the accelerometers' and force sensors'
# post-constraint pass runs once a control step instead of once a substep.
_SENSORS_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


class _Stopped(Exception):
    """A group's episode was abandoned: the main thread was interrupted."""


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
    (T+1, P, nq); and `actions` (T, P, A). A copy that stopped early (it fell or
    diverged) repeats its last state."""
    inputs: dict[str, np.ndarray] | None = None
    """With `record_inputs=True`: what the CPG wrote before each physics step,
    `ctrl` (T, P, nu), `eq_active` (T, P, neq), `mocap_pos` (T, P, nmocap, 3),
    `qfrc_applied` (T, P, nv), and under SimOptions.coulomb "tendon" the per-copy model
    field `tendon_frictionloss` (T, P, ntendon)."""

    @property
    def diverged(self) -> np.ndarray:
        return self.diverged_at >= 0

    @property
    def fell(self) -> np.ndarray:
        return self.fell_at >= 0


def population_phases(phases, population: int, n_osc: int) -> np.ndarray | None:
    """Initial phases, (n_osc,) or (population, n_osc), as a (population, n_osc) view; None
    keeps the task's own. Shared by both engines."""
    if phases is None:
        return None
    phases = np.asarray(phases, dtype=float)
    if phases.shape not in ((n_osc,), (population, n_osc)):
        raise ValueError(f"phases must have shape ({n_osc},) or ({population}, {n_osc}), got {phases.shape}")
    return np.broadcast_to(phases, (population, n_osc))


def constant_policy(actions: np.ndarray) -> Policy:
    """A policy that gives copy i the actions[i] at every step; actions is (P, A)."""
    actions = np.asarray(actions, dtype=float)
    return lambda obs: actions[obs.copies]


def per_copy(policies: Sequence[Callable[[dict], np.ndarray]]) -> Policy:
    """Combine P single-copy policies, each mapping an observation dict (the suite's
    keys, unbatched) to an (A,) action, into one batched policy."""
    policies = list(policies)

    def policy(obs: cpg_lib.Observation) -> np.ndarray:
        if obs.copies.max() >= len(policies):
            raise ValueError(
                f"per_copy got {len(policies)} policies for a population of at least {obs.copies.max() + 1} copies"
            )
        return np.stack(
            [np.asarray(policies[c](observation_dict(obs, i)), dtype=float) for i, c in enumerate(obs.copies)]
        )

    return policy


class _Group:
    """A contiguous slice of the population on its own one-thread Batch."""

    def __init__(self, engine: "Engine", copies: np.ndarray):
        self.copies = copies
        self.n = len(copies)
        self.batch = mujoco.batch.Batch(engine.model, self.n, 1)
        self.io = IO.from_batch(self.batch)
        self.runtime = Runtime(engine.spec, engine.layout, self.n, copies=copies)
        self.cpg = self.runtime.cpg
        self._flags = self.batch.expand("opt.disableflags")  # this batch's own, per simulation
        self._base_flags = self._flags.copy()

    def advance(self, ids, nstep: int) -> None:
        """One control step of physics for `ids` (None: all), then the sensors at t_k."""
        self._flags[:] = self._base_flags | _SENSORS_OFF
        try:
            self.batch.step(ids, nstep=nstep)
        finally:
            self._flags[:] = self._base_flags
        self.batch.forward(ids, stage=_SENSED)

    def reset(self, phases: np.ndarray | None) -> cpg_lib.Observation:
        self.batch.reset()
        self.runtime.reset(self.io, None if phases is None else phases[self.copies])
        self.batch.forward()  # the first sensors under the first commands, as every later reading
        return self.runtime.observe(self.io)


class Engine:
    """P copies of a caterpillar task on `mujoco.batch`."""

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
        self.groups = [_Group(self, c) for c in np.array_split(np.arange(self.population), self.threads)]
        self._pool = (
            concurrent.futures.ThreadPoolExecutor(self.threads, thread_name_prefix="sensecpg-engine")
            if self.threads > 1
            else None
        )
        self._replay_batch: mujoco.batch.Batch | None = None
        self._stop = threading.Event()
        self._n_sub = spec.config.n_substeps

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    def reset(self, phases: np.ndarray | None = None) -> list[cpg_lib.Observation]:
        """Reset every copy to the initial state; returns each group's first observation."""
        phases = self._phases(phases)
        return [g.reset(phases) for g in self.groups]

    def _phases(self, phases):
        return population_phases(phases, self.population, self.spec.config.body.n_oscillators)

    def run(
        self,
        policy: Policy | np.ndarray,
        *,
        n_steps: int | None = None,
        phases: np.ndarray | None = None,
        record: bool = False,
        record_inputs: bool = False,
        progress: Callable[[int, int], None] | None = None,
    ) -> Rollout:
        """Run one episode of every copy.

        `policy` maps an `Observation` of some copies (`obs.copies`) to their
        (len(obs.copies), 2 n_osc) actions; an array, (2 n_osc,) or (P, 2 n_osc), is
        used as constant actions. `n_steps` defaults to the task's episode. `phases`
        overrides the initial oscillator phases, (n_osc,) or (P, n_osc). `progress`
        is called with (step, n_steps) as the first group advances.
        """
        if not callable(policy):
            policy = constant_policy(
                np.broadcast_to(np.asarray(policy, dtype=float), (self.population, self.spec.action_size))
            )
        t_total = self.spec.n_control_steps if n_steps is None else int(n_steps)
        if t_total < 0:
            raise ValueError(f"n_steps must be >= 0, got {n_steps}")
        phases = self._phases(phases)
        jobs = [
            (g, policy, t_total, phases, record, record_inputs, progress if i == 0 else None)
            for i, g in enumerate(self.groups)
        ]
        if self._pool is None:
            parts = [self._run_group(*j) for j in jobs]
        else:
            self._stop.clear()
            futures = []
            try:
                for j in jobs:
                    futures.append(self._pool.submit(self._run_group, *j))
                parts = [f.result() for f in futures]
            except BaseException:
                # Ctrl-C or SIGTERM reaches the main thread while the groups' threads step: they
                # stop at their next control step, so the episode is dropped within milliseconds.
                # The flag stays set until the next run: a group submitted in the instant the
                # interrupt came, and so missing from `futures`, stops too, rather than running
                # its whole episode while the interpreter waits on the pool to exit.
                self._stop.set()
                concurrent.futures.wait(futures)
                raise
        cat = np.concatenate
        returns = cat([p["returns"] for p in parts])
        rec = inp = None
        if record:
            rec = {
                k: (parts[0]["record"][k] if k == "time" else cat([p["record"][k] for p in parts], axis=1))
                for k in parts[0]["record"]
            }
        if record_inputs:
            inp = {k: cat([p["inputs"][k] for p in parts], axis=1) for k in parts[0]["inputs"]}
        return Rollout(
            returns=returns,
            diverged_at=cat([p["diverged_at"] for p in parts]),
            fell_at=cat([p["fell_at"] for p in parts]),
            n_steps=t_total,
            record=rec,
            inputs=inp,
        )

    def _run_group(
        self, g: _Group, policy: Policy, t_total: int, phases, record: bool, record_inputs: bool, progress
    ) -> dict:
        io, runtime, n = g.io, g.runtime, g.n
        obs = g.reset(phases)
        diverged_at = np.full(n, -1)
        fell_at = np.full(n, -1)
        rec = _Recorder(self, g, t_total, obs) if record else None
        inputs = _InputRecorder(self, g, t_total) if record_inputs else None
        ids = None
        for k in range(t_total):
            if self._stop.is_set():
                raise _Stopped
            action = policy(obs)
            runtime.act(io, action)
            if inputs is not None:
                inputs.add(k)
            g.advance(ids, self._n_sub)
            step = runtime.settle(io)
            obs = step.observation
            diverged_at[step.diverged] = k
            fell_at[step.fell] = k
            if step.diverged.any() or step.fell.any():
                ids = None if runtime.alive.all() else np.flatnonzero(runtime.alive)
            if rec is not None:
                rec.add(k + 1, obs, action, runtime.alive)
            if progress is not None:
                progress(k + 1, t_total)
            if ids is not None and not len(ids):
                if rec is not None:
                    rec.fill(k + 1)
                break
        returns = runtime.episode_return(io, diverged_at >= 0, fell_at >= 0)
        return {
            "returns": returns,
            "diverged_at": diverged_at,
            "fell_at": fell_at,
            "record": rec.result() if rec else None,
            "inputs": inputs.result() if inputs else None,
        }

    def replay(self, inputs: dict[str, np.ndarray]) -> np.ndarray:
        """Step all copies through recorded inputs with no controller work, on one
        Batch with `threads` threads: the benchmark's floor. Returns the final qpos."""
        if self._replay_batch is None:
            self._replay_batch = mujoco.batch.Batch(self.model, self.population, self.threads)
        batch = self._replay_batch
        batch.reset()
        flags = batch.expand("opt.disableflags")
        flags[:] = flags | _SENSORS_OFF  # the bare physics: reading the sensors is the controller's work
        names = ("ctrl", "eq_active", "mocap_pos", "qfrc_applied")
        bound = [batch.bind(name) for name in names]
        if "tendon_frictionloss" in inputs:  # SimOptions.coulomb "tendon": a per-copy model field
            names += ("tendon_frictionloss",)
            bound.append(batch.expand("tendon_frictionloss"))
        for k in range(inputs["ctrl"].shape[0]):
            for name, io in zip(names, bound):
                io[:] = inputs[name][k]
            batch.step(nstep=self._n_sub)
        return batch.bind("qpos").copy()


class _Recorder:
    def __init__(self, engine: Engine, group: _Group, t_total: int, obs0: cpg_lib.Observation):
        n, spec = group.n, engine.spec
        self.engine, self.group = engine, group
        n1 = t_total + 1
        self.n = 1
        self.data = {
            "time": np.arange(n1) * spec.config.sim.control_dt,
            "phases": np.zeros((n1, n, spec.config.body.n_oscillators)),
            "positions": np.zeros((n1, n, spec.config.body.n_segments, 2)),
            "gripping": np.zeros((n1, n, spec.config.body.n_segments), dtype=bool),
            "touching": np.zeros((n1, n, spec.config.body.n_segments), dtype=bool),
            "mechanosensors": np.zeros((n1, n, spec.n_mechanosensors)),
            "middle_x": np.zeros((n1, n)),
            "qpos": np.zeros((n1, n, engine.model.nq)),
            "actions": np.zeros((t_total, n, spec.action_size)),
        }
        self._put(0, obs0)

    def _put(self, k: int, obs: cpg_lib.Observation) -> None:
        d, io, lay = self.data, self.group.io, self.engine.layout
        d["phases"][k] = obs.phases
        d["positions"][k] = obs.positions
        d["gripping"][k] = obs.gripping
        d["touching"][k] = obs.touching
        d["mechanosensors"][k] = obs.mechanosensors
        d["qpos"][k] = io.qpos
        d["middle_x"][k] = io.qpos[:, lay.root_x] + lay.root_x0

    def add(self, k: int, obs: cpg_lib.Observation, action: np.ndarray, alive: np.ndarray) -> None:
        self._put(k, obs)
        self.data["actions"][k - 1] = self.group.cpg.check_action(action)
        self.n = k + 1

    def fill(self, k: int) -> None:
        """Every copy stopped at step k: repeat the last state to the end."""
        for key, v in self.data.items():
            if key == "time":
                continue
            if key == "actions":
                v[k:] = 0.0
            else:
                v[k + 1 :] = v[k]
        self.n = len(self.data["time"])

    def result(self) -> dict[str, np.ndarray]:
        return {key: (v[: self.n - 1] if key == "actions" else v[: self.n]) for key, v in self.data.items()}


class _InputRecorder:
    def __init__(self, engine: Engine, group: _Group, t_total: int):
        self.io = group.io
        n, m = group.n, engine.model
        self.data = {
            "ctrl": np.zeros((t_total, n, m.nu)),
            "eq_active": np.zeros((t_total, n, m.neq)),
            "mocap_pos": np.zeros((t_total, n, m.nmocap, 3)),
            "qfrc_applied": np.zeros((t_total, n, m.nv)),
        }
        if self.io.tendon_frictionloss is not None:
            self.data["tendon_frictionloss"] = np.zeros((t_total, n, m.ntendon))
        self.n = 0

    def add(self, k: int) -> None:
        self.data["ctrl"][k] = self.io.ctrl
        self.data["eq_active"][k] = self.io.eq_active
        self.data["mocap_pos"][k] = self.io.mocap_pos
        self.data["qfrc_applied"][k] = self.io.qfrc_applied
        if self.io.tendon_frictionloss is not None:
            self.data["tendon_frictionloss"][k] = self.io.tendon_frictionloss
        self.n = k + 1

    def result(self) -> dict[str, np.ndarray]:
        return {k: v[: self.n] for k, v in self.data.items()}


def make_engine(spec: Union[TaskSpec, str], population: int, threads: int | None = None, physics: str = "mujoco"):
    """The population engine of `physics` (`PHYSICS`): `Engine` on MuJoCo, or
    `PointMassEngine` on the compiled point-mass model (one core)."""
    if physics == "mujoco":
        return Engine(spec, population, threads=threads)
    if physics == "pointmass":
        from sensecpg_mj.pointmass_engine import PointMassEngine

        return PointMassEngine(spec, population, threads=threads)
    raise ValueError(f"--physics must be one of {', '.join(PHYSICS)}, got {physics!r}")
