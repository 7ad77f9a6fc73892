"""The population engine on the paper's own point-mass model: `engine.Engine`'s interface,
stepped by the compiled sub-steps of `reference.compiled`.

MuJoCo stays the model of record (the suite, the videos, the 5-segment reproduction);
this engine trains the many-segment bodies fast, on the equations that the MuJoCo model is
validated against (`python -m sensecpg_mj.validate`). It runs the same tasks, controllers
and sensors: a policy gets the same `cpg.Observation`, and the rollout the same `Rollout`.

    engine = PointMassEngine(task_spec("crawl_40"), population=20)
    engine.run(controller.policy(thetas)).returns

The step's rules are the ones `runtime.Runtime.settle` applies on MuJoCo: the reward is
the middle segment's x displacement, a copy whose state becomes non-finite or impossible
is frozen at that step (return NaN, `diverged_at`), and on a task with a fall penalty a
copy with no segment on the substrate stops with the paper's penalty (`fell_at`).
"""

from __future__ import annotations

from typing import Callable, Union

import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj.engine import Policy, Rollout, constant_policy, population_phases
from sensecpg_mj.reference import PointMassModel
from sensecpg_mj.task import TaskSpec, fall_penalty, task_spec

__all__ = ["PointMassEngine", "ENGINE_INTEGRATOR"]

ENGINE_INTEGRATOR = "implicit"
"""The engine's sub-step scheme: the implicit dampers at `reference.IMPLICIT_DT_SUB`, which
`python -m sensecpg_mj.reference.convergence` checks against the explicit definition."""

_STATE = ("_x", "_z", "_vx", "_vz", "_ax", "_az", "x_grip", "z_grip", "gripping", "phases", "targets")


class PointMassEngine:
    """P copies of a caterpillar task on the compiled point-mass model."""

    physics = "pointmass"

    def __init__(
        self,
        spec: Union[TaskSpec, str],
        population: int,
        threads: int | None = None,
        compiled: bool = True,
        integrator: str = ENGINE_INTEGRATOR,
        dt_sub: float | None = None,
    ):
        if isinstance(spec, str):
            spec = task_spec(spec)
        if isinstance(population, bool) or not isinstance(population, (int, np.integer)) or population < 1:
            raise ValueError(f"population must be a positive integer, got {population!r}")
        bad_threads = isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1
        if threads is not None and bad_threads:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        self.spec = spec
        self.population = int(population)
        self.threads = 1  # one core: the kernel steps the population in one call
        self.model = PointMassModel(
            spec.config,
            self.population,
            hamper_sensor=spec.hamper_sensor,
            compiled=compiled,
            integrator=integrator,
            dt_sub=dt_sub,
        )

    def close(self) -> None:
        pass

    def _phases(self, phases):
        return population_phases(phases, self.population, self.spec.config.body.n_oscillators)

    def _observation(self) -> cpg_lib.Observation:
        o = self.model.observe()
        return cpg_lib.Observation(
            mechanosensors=o["mechanosensors"],
            phases=o["phases"],
            positions=o["positions"],
            gripping=o["gripping"],
            touching=o["touching"],
            hampered=o["hampered"],
            copies=np.arange(self.population),
            bending_angles=o["bending_angles"],
        )

    def run(
        self,
        policy: Policy | np.ndarray,
        *,
        n_steps: int | None = None,
        phases: np.ndarray | None = None,
        record: bool = False,
        progress: Callable[[int, int], None] | None = None,
    ) -> Rollout:
        """One episode of every copy, as `Engine.run` (without `record_inputs`: there are no
        MuJoCo inputs to replay)."""
        if not callable(policy):
            policy = constant_policy(
                np.broadcast_to(np.asarray(policy, dtype=float), (self.population, self.spec.action_size))
            )
        t_total = self.spec.n_control_steps if n_steps is None else int(n_steps)
        if t_total < 0:
            raise ValueError(f"n_steps must be >= 0, got {n_steps}")
        m, p, dt = self.model, self.population, self.spec.config.sim.control_dt
        m.reset(self._phases(phases))
        mid = self.spec.config.body.middle
        x0 = m.x[:, mid].copy()
        alive = np.ones(p, dtype=bool)
        diverged_at, fell_at = np.full(p, -1), np.full(p, -1)
        fell_return = np.zeros(p)
        obs = self._observation()
        rec = _Record(self.spec, t_total, obs) if record else None
        for k in range(t_total):
            action = np.asarray(policy(obs), dtype=float)
            saved = {name: getattr(m, name).copy() for name in _STATE}
            running = alive.copy()
            with np.errstate(all="ignore"):
                bad = m.advance(action)
            diverged = running & bad
            # a copy stopped before, or diverged now, stays as it was (its last sound state)
            frozen = ~running | diverged
            if frozen.any():
                for name, before in saved.items():
                    getattr(m, name)[frozen] = before[frozen]
            obs = self._observation()
            fell = np.zeros(p, dtype=bool)
            if self.spec.fall_penalty:
                fell = running & ~diverged & ~obs.touching.any(axis=1)
                fell_return[fell] = fall_penalty((k + 1) * dt, self.spec.time_limit)
            diverged_at[diverged], fell_at[fell] = k, k
            alive &= ~(diverged | fell)
            if rec is not None:
                rec.add(k + 1, obs, action.reshape(p, -1))
            if progress is not None:
                progress(k + 1, t_total)
            if not alive.any():
                if rec is not None:
                    rec.fill(k + 1)
                break
        returns = m.x[:, mid] - x0
        returns = np.where(fell_at >= 0, fell_return, returns)
        returns = np.where(diverged_at >= 0, np.nan, returns)
        return Rollout(
            returns=returns,
            diverged_at=diverged_at,
            fell_at=fell_at,
            n_steps=t_total,
            record=rec.result() if rec is not None else None,
        )


class _Record:
    """The keys of `Rollout.record`, but `qpos` (the point-mass state is positions)."""

    def __init__(self, spec: TaskSpec, t_total: int, obs0: cpg_lib.Observation):
        b, n1, p = spec.config.body, t_total + 1, len(obs0.copies)
        self.mid = b.middle
        self.data = {
            "time": np.arange(n1) * spec.config.sim.control_dt,
            "phases": np.zeros((n1, p, b.n_oscillators)),
            "positions": np.zeros((n1, p, b.n_segments, 2)),
            "gripping": np.zeros((n1, p, b.n_segments), dtype=bool),
            "touching": np.zeros((n1, p, b.n_segments), dtype=bool),
            "mechanosensors": np.zeros((n1, p, spec.n_mechanosensors)),
            "middle_x": np.zeros((n1, p)),
            "actions": np.zeros((t_total, p, spec.action_size)),
        }
        self.n = 1
        self._put(0, obs0)

    def _put(self, k: int, obs: cpg_lib.Observation) -> None:
        d = self.data
        d["phases"][k], d["positions"][k] = obs.phases, obs.positions
        d["gripping"][k], d["touching"][k] = obs.gripping, obs.touching
        d["mechanosensors"][k] = obs.mechanosensors
        d["middle_x"][k] = obs.positions[:, self.mid, 0]

    def add(self, k: int, obs: cpg_lib.Observation, action: np.ndarray) -> None:
        self._put(k, obs)
        self.data["actions"][k - 1] = action
        self.n = k + 1

    def fill(self, k: int) -> None:
        for key, v in self.data.items():
            if key == "actions":
                v[k:] = 0.0
            elif key != "time":
                v[k + 1 :] = v[k]
        self.n = len(self.data["time"])

    def result(self) -> dict[str, np.ndarray]:
        return {key: (v[: self.n - 1] if key == "actions" else v[: self.n]) for key, v in self.data.items()}
