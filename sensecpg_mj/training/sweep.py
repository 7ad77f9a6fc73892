"""Several training runs as one job: `sensecpg sweep PRESET ... --seeds 0-9`.

Every (preset, seed) trains into OUT/PRESET/seedK, resuming what is already there and
skipping what is finished, so a stopped sweep continues with the same command.

* `--backend local` (default): the runs one after another, each on all local cores.
* `--backend ray`: the runs side by side in this process, each spreading its
  population over its own Ray workers (`RayBackend`). The driver keeps PGPE and writes
  every file, so the run folders need no shared filesystem; only parameters and
  rewards cross the network. As many runs go at once as the cluster has CPUs for
  their workers (`--parallel` caps it), so that no run waits for a worker held by
  another.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import pathlib
import threading
from typing import Callable, Iterable

from sensecpg_mj.training.presets import get_preset
from sensecpg_mj.training.run import RunFolder
from sensecpg_mj.training.trainer import TrainSettings

__all__ = ["SweepItem", "sweep_items", "run_sweep", "run_folder_done"]


@dataclasses.dataclass(frozen=True)
class SweepItem:
    preset: str
    seed: int
    epochs: int

    def folder(self, out) -> pathlib.Path:
        return pathlib.Path(out) / self.preset / f"seed{self.seed}"


def sweep_items(presets: Iterable[str], seeds: Iterable[int], epochs: int | None = None) -> list[SweepItem]:
    """The (preset, seed) runs of a sweep. Every preset name is checked first, so a typo is
    an error before any run starts."""
    presets, seeds = list(presets), list(seeds)
    known = [get_preset(p) for p in presets]  # ValueError naming the presets
    return [SweepItem(p.name, s, p.epochs if epochs is None else epochs) for p in known for s in seeds]


def run_folder_done(folder, epochs: int, evaluated: bool = True) -> bool:
    """Whether the run in `folder` has trained `epochs` epochs (and, if `evaluated`, has
    its report): the one rule by which sweeps and the reproduction plan skip a run."""
    run = RunFolder(folder)
    done = len(run.read_metrics()) >= epochs if run.file("metrics.csv").exists() else False
    return done and (run.file("report.json").exists() or not evaluated)


def run_sweep(
    items: list[SweepItem],
    out,
    *,
    backend: str = "local",
    address: str | None = None,
    workers: int = 1,
    parallel: int | None = None,
    threads: int | None = None,
    evaluate: bool = True,
    progress: bool = True,
    log: Callable[[str], None] = print,
    **settings,
) -> list[RunFolder]:
    """Train every item (resuming, skipping the finished); returns the run folders."""
    from sensecpg_mj.training import trainer
    from sensecpg_mj.training.evaluate import evaluate as evaluate_run

    todo = [i for i in items if not run_folder_done(i.folder(out), i.epochs, evaluate)]
    log(f"sweep: {len(items)} runs, {len(items) - len(todo)} already finished")

    stop = threading.Event()

    def one(item: SweepItem, quiet: bool) -> RunFolder:
        folder = item.folder(out)
        run = trainer.train(
            TrainSettings(
                item.preset,
                epochs=item.epochs,
                seed=item.seed,
                out=str(folder),
                resume=(folder / "config.json").exists(),
                threads=threads,
                evaluate=False,
                backend=backend,
                address=address,
                workers=workers if backend == "ray" else None,
                **settings,
            ),
            progress=progress and not quiet,
            log=log,
            stop=stop,
        )
        if evaluate:
            r = evaluate_run(run)
            log(
                f"{run.path}: {r['displacement_m']:+.3f} m in {r['seconds']:g} s, "
                f"{r['gait_frequency_hz']:.3f} Hz, {r['gait_type']}"
            )
        return run

    if backend == "local":
        for i in todo:
            one(i, quiet=False)
        return [RunFolder(i.folder(out)) for i in items]
    if backend != "ray":
        raise ValueError(f"unknown backend {backend!r}; choose local or ray")
    from sensecpg_mj.training.backends import ray_init

    ray = ray_init(address)
    cpus = int(ray.cluster_resources().get("CPU", 1))
    at_once = max(1, min(len(todo) or 1, cpus // max(1, workers), parallel or len(todo) or 1))
    log(f"sweep on Ray: {cpus} CPUs, {workers} worker(s) a run, {at_once} run(s) at a time")
    with concurrent.futures.ThreadPoolExecutor(at_once, thread_name_prefix="sensecpg-sweep") as pool:
        try:
            for f in concurrent.futures.as_completed([pool.submit(one, i, True) for i in todo]):
                f.result()  # an error in one run stops the sweep with that run's message
        except BaseException:
            # Ctrl-C, SIGTERM or a failed run: the queued runs never start, the running
            # ones stop before their next epoch (their finished epochs are saved).
            stop.set()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
    return [RunFolder(i.folder(out)) for i in items]
