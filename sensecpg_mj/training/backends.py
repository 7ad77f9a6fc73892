"""Where an epoch's population runs: in this process, or spread over Ray workers.

A backend maps the (P, l) parameter sets of an epoch to their P episodic rewards (NaN
for a diverged episode). Both backends give the same rewards for the same parameters:
every copy's trajectory on the engine is independent of which batch it runs in
(tests/test_engine.py), so splitting the population differently changes nothing.

* `LocalBackend`: one `Engine` in this process, on T threads.
* `RayBackend`: W Ray actors, each holding an `Engine` for one contiguous slice of the
  population. Only the parameter slice goes to a worker and only its rewards come back;
  the task spec travels once, when the worker starts. A worker that dies is restarted
  by Ray (`max_restarts`) and its slice re-run (`max_task_retries`), so the epoch
  completes with the same result; if Ray gives up, the slice is re-run on a new worker.

Ray is an optional extra (`pip install -e ".[ray]"`).
"""

from __future__ import annotations

import signal
import socket
import threading
from typing import Callable

import numpy as np

from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import make_engine
from sensecpg_mj.task import TaskSpec

__all__ = ["LocalBackend", "RayBackend", "make_backend", "BACKENDS", "MISSING_RAY", "check_address", "ray_init"]

BACKENDS = ("local", "ray")
MISSING_RAY = 'the Ray backend needs the optional extra: pip install -e ".[ray]"'
CONNECT_TIMEOUT_S = 5.0
WORKER_RESTARTS = 3


class LocalBackend:
    """The population engine in this process."""

    name = "local"

    def __init__(self, spec: TaskSpec, controller_name: str, population: int, threads: int, physics: str = "mujoco"):
        self.controller = make_controller(controller_name, spec)
        self.engine = make_engine(spec, population, threads=threads, physics=physics)
        self.workers = 1

    def evaluate(self, thetas: np.ndarray) -> np.ndarray:
        self.last_rollout = self.engine.run(self.controller.policy(thetas))
        return self.last_rollout.returns

    def close(self) -> None:
        self.engine.close()


def check_address(address: str | None, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Fail fast, with a clear message, when a Ray address does not answer.

    `ray.init` on an address where nothing listens keeps retrying for a long time; a
    TCP connect with a timeout tells in seconds. "auto", "local" and None are Ray's own
    ways to find or start a cluster and are left to it.
    """
    if address in (None, "", "auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"--address must look like HOST:PORT or ray://HOST:PORT (or 'auto'), got {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as e:
        raise ConnectionError(
            f"cannot reach a Ray cluster at {address} ({e}); start one with `ray start --head` "
            f"and pass the address it prints (see docs/CLUSTER.md)"
        ) from None


def ray_init(address: str | None = None, num_cpus: int | None = None):
    """Connect to (or start) Ray; returns the module. Clear errors, no hang."""
    try:
        import ray
    except ImportError as e:
        raise ImportError(f"{MISSING_RAY} ({e})") from None
    check_address(address)
    if ray.is_initialized():
        return ray
    kwargs = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    # ray.init replaces the SIGTERM handler with a bare exit; keep ours (the CLI's, which
    # stops a training like Ctrl-C does).
    keep = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGTERM) if keep else None
    try:
        if address in (None, "", "local"):
            ray.init(num_cpus=num_cpus, **kwargs)
        else:
            ray.init(address=address, **kwargs)
    finally:
        if keep and handler is not None:
            signal.signal(signal.SIGTERM, handler)
    return ray


def _worker_class(ray):
    @ray.remote(num_cpus=1, max_restarts=WORKER_RESTARTS, max_task_retries=WORKER_RESTARTS)
    class PopulationWorker:
        """An engine for one slice of the population."""

        def __init__(self, spec: dict, controller_name: str, size: int, threads: int, physics: str = "mujoco"):
            spec = TaskSpec.from_dict(spec)
            self.controller = make_controller(controller_name, spec)
            self.engine = make_engine(spec, size, threads=threads, physics=physics)

        def evaluate(self, thetas: np.ndarray) -> np.ndarray:
            return self.engine.run(self.controller.policy(thetas)).returns

        def pid(self) -> int:
            import os

            return os.getpid()

    return PopulationWorker


class RayBackend:
    """The population spread over W Ray actors, one contiguous slice each."""

    name = "ray"

    def __init__(
        self,
        spec: TaskSpec,
        controller_name: str,
        population: int,
        workers: int | None = None,
        address: str | None = None,
        threads_per_worker: int = 1,
        log: Callable[[str], None] = lambda s: None,
        physics: str = "mujoco",
    ):
        self.ray = ray_init(address)
        if workers is None:
            workers = max(1, int(self.ray.cluster_resources().get("CPU", 1)) // threads_per_worker)
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"--workers must be a positive integer, got {workers!r}")
        self.workers = min(workers, population)
        self.slices = np.array_split(np.arange(population), self.workers)
        self._args = (spec.to_dict(), controller_name)
        self._threads = threads_per_worker
        self._physics = physics
        self._cls = _worker_class(self.ray)
        self.actors = [self._new_actor(len(s)) for s in self.slices]
        self._log = log

    def _new_actor(self, size: int):
        return self._cls.options(num_cpus=self._threads).remote(*self._args, size, self._threads, self._physics)

    def evaluate(self, thetas: np.ndarray) -> np.ndarray:
        thetas = np.asarray(thetas, dtype=float)
        out = np.empty(len(thetas))
        pending = {i: a.evaluate.remote(thetas[s]) for i, (a, s) in enumerate(zip(self.actors, self.slices))}
        for _attempt in range(WORKER_RESTARTS + 1):
            failed = []
            for i, ref in pending.items():
                try:
                    out[self.slices[i]] = self.ray.get(ref)
                except self.ray.exceptions.RayActorError:
                    failed.append(i)
            if not failed:
                return out
            pending = {}
            for i in failed:  # Ray's restarts are used up: a new worker takes the slice
                self._log(f"ray worker {i} died; its slice runs again on a new worker")
                self.actors[i] = self._new_actor(len(self.slices[i]))
                pending[i] = self.actors[i].evaluate.remote(thetas[self.slices[i]])
        raise RuntimeError(
            f"Ray workers kept dying ({WORKER_RESTARTS + 1} attempts in one epoch); "
            f"check the cluster's health (`ray status`)"
        )

    def close(self) -> None:
        for a in self.actors:
            try:
                self.ray.kill(a)
            except Exception:  # noqa: BLE001 - already gone
                pass
        self.actors = []


def make_backend(
    name: str,
    spec: TaskSpec,
    controller_name: str,
    population: int,
    *,
    threads: int = 1,
    workers: int | None = None,
    address: str | None = None,
    log: Callable[[str], None] = lambda s: None,
    physics: str = "mujoco",
):
    if name == "local":
        if address is not None or workers is not None:
            raise ValueError("--address and --workers go with --backend ray")
        return LocalBackend(spec, controller_name, population, threads, physics=physics)
    if name == "ray":
        return RayBackend(spec, controller_name, population, workers=workers, address=address, log=log, physics=physics)
    raise ValueError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")
