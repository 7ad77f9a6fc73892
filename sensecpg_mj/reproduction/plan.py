"""The reproduction plan: which presets, how many seeds, how many epochs, in what order.

`sensecpg reproduce` walks the plan and trains every (preset, seed) into
results/<preset>/seed<k>/, resuming any run that is already there, so the plan
continues across sittings: stop it at any time (Ctrl-C, or the machine going away)
and run the same command again. A finished run is only read.

The RL baselines of Fig. 3 (`crawl-ppo`, `crawl-trpo`, `crawl-ddpg`, 500 episodes)
are items too, run with `sensecpg baseline`'s code when the baselines extra is
installed and skipped with a message when it is not. Their first seed runs right after
seed 0's crawl runs, their other seeds at the very end: one DDPG run costs about as
much as all the PGPE runs of one seed.

The order puts breadth first: seed 0 of every experiment, then seed 1, and so on,
so that a partial reproduction covers every experiment before it adds seeds. The
many-segment runs come last, since one of their epochs costs as much as dozens of
5-segment epochs. They train on the point-mass engine, their fast path
(`MANY_SEGMENT_PHYSICS`; MuJoCo evaluates them beside it). Their epochs can be capped
(`--epochs-many N`) to "the longest run that fits", and the report projects the full
budget from the measured cost.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Callable, Iterable

from sensecpg_mj.baselines.sb3 import EPISODES as BASELINE_EPISODES
from sensecpg_mj.training.presets import PRESETS, get_preset
from sensecpg_mj.training.run import RunFolder
from sensecpg_mj.training.sweep import run_folder_done

__all__ = [
    "Item",
    "plan",
    "status",
    "seconds_left",
    "run_plan",
    "stopped_runs",
    "parse_seeds",
    "FIVE_SEGMENT",
    "MANY_SEGMENT",
    "MANY_SEGMENT_PHYSICS",
    "physics_of",
    "BASELINES",
    "RESULTS",
]

RESULTS = pathlib.Path("results")
FIVE_SEGMENT = (
    "crawl-sense",
    "crawl-local",
    "crawl-kuramoto",
    "step-sense",
    "step-local",
    "step-kuramoto",
    "condition-a",
    "condition-b",
    "ground",
    "ceiling",
)
MANY_SEGMENT = ("crawl40-sense", "crawl80-sense")
MANY_SEGMENT_PHYSICS = "pointmass"
"""The engine the plan trains the many-segment runs on: the point-mass engine, their fast
path (docs/DECISIONS.md, "Speed"); their evaluation reports MuJoCo beside it. A run already
in its folder keeps the engine it was started on."""
BASELINES = ("crawl-ppo", "crawl-trpo", "crawl-ddpg")  # Fig. 3's step-based RL; need the baselines extra


@dataclasses.dataclass(frozen=True)
class Item:
    preset: str
    seed: int
    epochs: int

    def folder(self, results: pathlib.Path = RESULTS) -> pathlib.Path:
        return pathlib.Path(results) / self.preset / f"seed{self.seed}"


def parse_seeds(text: str) -> list[int]:
    """'0-2' -> [0, 1, 2]; '0,3,5' -> [0, 3, 5]; '4' -> [4]."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if b < a:
                    raise ValueError
                seeds.extend(range(a, b + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise ValueError(f"seeds must look like '0-2' or '0,3,5' (non-negative integers), got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f"seeds must be non-negative integers, got {text!r}")
    return list(dict.fromkeys(seeds))


def plan(
    seeds: Iterable[int] = (0, 1, 2),
    presets: Iterable[str] | None = None,
    many_seeds: Iterable[int] = (0,),
    epochs_many: int | None = None,
    baseline_seeds: Iterable[int] = (0, 1, 2),
) -> list[Item]:
    """The (preset, seed, epochs) items in the order they run.

    For each seed, the 5-segment PGPE experiments, with the RL baselines of the first
    baseline seed right after Fig. 3's PGPE runs of the first seed (one seed of every
    method of Fig. 3 comes early); then the many-segment runs; then the other baseline
    seeds (DDPG alone costs about as much as all of one seed's PGPE runs).
    """
    chosen = list(presets) if presets is not None else list(FIVE_SEGMENT + BASELINES + MANY_SEGMENT)
    for name in chosen:
        if name not in BASELINES:
            get_preset(name)  # a clear error for an unknown one
    seeds, baseline_seeds = list(seeds), list(baseline_seeds)
    early = baseline_seeds[:1]

    def block(s: int) -> list[Item]:
        out = [Item(p, s, PRESETS[p].epochs) for p in FIVE_SEGMENT[:3] if p in chosen]
        if s in early:
            out += [Item(p, s, BASELINE_EPISODES) for p in BASELINES if p in chosen]
        return out + [Item(p, s, PRESETS[p].epochs) for p in FIVE_SEGMENT[3:] if p in chosen]

    items = [i for s in seeds for i in block(s)]
    items += [Item(p, s, BASELINE_EPISODES) for s in early if s not in seeds for p in BASELINES if p in chosen]
    for p in (p for p in chosen if p in MANY_SEGMENT):
        e = PRESETS[p].epochs if epochs_many is None else min(epochs_many, PRESETS[p].epochs)
        items += [Item(p, s, e) for s in many_seeds]
    items += [Item(p, s, BASELINE_EPISODES) for s in baseline_seeds[1:] for p in BASELINES if p in chosen]
    return items


def status(item: Item, results: pathlib.Path = RESULTS) -> dict:
    """Epochs done, whether evaluated, and the measured seconds an epoch."""
    run = RunFolder(item.folder(results))
    rows = run.read_metrics() if run.file("metrics.csv").exists() else []
    secs = [float(r["seconds"]) for r in rows]
    return {
        "preset": item.preset,
        "seed": item.seed,
        "epochs": item.epochs,
        "done": len(rows),
        "evaluated": run_folder_done(run.path, item.epochs),
        "seconds_per_epoch": (sum(secs) / len(secs)) if secs else None,
    }


def cannot_continue(item: Item, results: pathlib.Path = RESULTS) -> bool:
    """Whether the item has trained epochs, fewer than planned, and no checkpoint to
    continue them from (a committed 40- or 80-segment run: its checkpoint is not kept):
    the plan skips it, and a longer run of it starts over."""
    st = status(item, results)
    return 0 < st["done"] < item.epochs and not (item.folder(results) / "checkpoint.npz").exists()


def seconds_left(item: Item, results: pathlib.Path = RESULTS) -> float | None:
    """The projected seconds of one core this item still needs: its epochs left times
    the mean seconds an epoch measured on the finished seeds of the same preset in
    `results` (all their epochs pooled), or on the item's own epochs when no seed of it
    has finished; None when nothing of it has been measured. 0 for a finished run; all
    its epochs for one that cannot continue (`cannot_continue`). The measured epochs
    ran beside whatever else the machine was doing, so this projects the same
    conditions, not an idle machine."""
    st = status(item, results)
    if st["evaluated"]:
        return 0.0
    done = 0 if cannot_continue(item, results) else st["done"]
    secs = []
    for folder in sorted(pathlib.Path(results, item.preset).glob("seed*")):
        if folder != item.folder(results) and run_folder_done(folder, item.epochs):
            secs += [float(r["seconds"]) for r in RunFolder(folder).read_metrics()]
    if not secs:
        secs = [float(r["seconds"]) for r in RunFolder(item.folder(results)).read_metrics()]
    if not secs:
        return None
    return max(item.epochs - done, 0) * sum(secs) / len(secs)


def stopped_runs(items: Iterable[Item], results: pathlib.Path = RESULTS) -> list[dict]:
    """The runs in `results` outside the plan `items` (ablations, most often) that were
    stopped mid-way: a checkpoint and no report.json. Each with its label, its epochs done
    and planned, and the `sensecpg train` command that continues it."""
    from sensecpg_mj.training.trainer import resume_command, run_label

    planned = {item.folder(results).resolve() for item in items}
    out = []
    for ckpt in sorted(pathlib.Path(results).glob("*/seed*/checkpoint.npz")):
        folder = ckpt.parent
        if folder.resolve() in planned or (folder / "report.json").exists():
            continue
        run = RunFolder(folder)
        config = run.read_config()
        rows = run.read_metrics() if run.file("metrics.csv").exists() else []
        out.append(
            {
                "folder": folder,
                "label": run_label(config),
                "done": len(rows),
                "epochs": config["epochs"],
                "command": resume_command(config, folder),
            }
        )
    return out


def physics_of(item: Item, folder: pathlib.Path) -> str:
    """The engine an item trains on: its run's own if the folder holds one, else
    MANY_SEGMENT_PHYSICS for the many-segment presets and MuJoCo for the others."""
    if (folder / "config.json").exists():
        return RunFolder(folder).read_config().get("physics", "mujoco")
    return MANY_SEGMENT_PHYSICS if item.preset in MANY_SEGMENT else "mujoco"


def run_plan(
    items: list[Item],
    results: pathlib.Path = RESULTS,
    threads: int | None = None,
    video: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> None:
    """Train every item that is not finished (resuming it), then evaluate it."""
    from sensecpg_mj.training.evaluate import evaluate
    from sensecpg_mj.training.trainer import TrainSettings, no_checkpoint_message, saved_numerics, train

    for i, item in enumerate(items, 1):
        st = status(item, results)
        if st["evaluated"]:
            continue
        folder = item.folder(results)
        if item.preset in BASELINES:
            try:
                from sensecpg_mj.baselines.sb3 import MODEL_FILE, BaselineSettings, train_baseline
            except ImportError as e:
                log(f"[{i}/{len(items)}] {item.preset} seed {item.seed}: skipped ({e})")
                continue
            log(f"[{i}/{len(items)}] {item.preset} seed {item.seed}: episode {st['done']} of {item.epochs}")
            algo = item.preset.split("-", 1)[1]
            try:
                train_baseline(
                    BaselineSettings(
                        algo,
                        epochs=item.epochs,
                        seed=item.seed,
                        out=str(folder),
                        resume=(folder / MODEL_FILE).exists(),
                        force=True,
                    ),
                    progress=progress,
                    log=log,
                )
            except ImportError as e:
                log(f"  skipped: {e}")
            continue
        if cannot_continue(item, results):  # the plan does not overwrite trained epochs
            log(
                f"[{i}/{len(items)}] {item.preset} seed {item.seed}: skipped: "
                f"{no_checkpoint_message(folder, st['done'])}"
            )
            continue
        log(f"[{i}/{len(items)}] {item.preset} seed {item.seed}: epoch {st['done']} of {item.epochs}")
        resume = (folder / "config.json").exists()
        run = train(
            TrainSettings(
                item.preset,
                epochs=item.epochs,
                seed=item.seed,
                out=str(folder),
                resume=resume,
                # a run started before a default changed goes on with the numerics it began with
                sim=(saved_numerics(RunFolder(folder).read_config()) or None) if resume else None,
                threads=threads,
                evaluate=False,
                physics=physics_of(item, folder),
            ),
            progress=progress,
            log=log,
        )
        report = evaluate(run, video=video)
        log(
            f"  {run.path}: {report['displacement_m']:+.3f} m in {report['seconds']:g} s, "
            f"{report['gait_frequency_hz']:.3f} Hz, {report['gait_type']}"
        )


BENCH_JSON = pathlib.Path("docs/measurements/bench.json")
"""The benchmark's JSON that `fast_path` projects from (`python -m sensecpg_mj.bench`)."""


def fast_path(items: Iterable[Item], bench_json: pathlib.Path = BENCH_JSON, cores: int | None = None) -> list[dict]:
    """Each many-segment item's whole budget on each engine, projected from the benchmark's
    measured simulated seconds per wall second on one core (its `engines` entries at the
    item's N): an epoch's 2 K episodes of the task's length, over `cores` cores (default:
    this machine's). [] when the benchmark has no entries at those sizes."""
    import json
    import os

    from sensecpg_mj.pgpe import PAIRS
    from sensecpg_mj.task import task_spec
    from sensecpg_mj.training.presets import PRESETS

    if not pathlib.Path(bench_json).exists():
        return []
    data = json.loads(pathlib.Path(bench_json).read_text())
    rates = {(e["engine"], e["N"]): e for e in data.get("engines", [])}
    cores = cores or os.cpu_count() or 1
    out = []
    for item in items:
        if item.preset not in PRESETS:  # an RL baseline
            continue
        spec = task_spec(PRESETS[item.preset].task)
        n = spec.config.body.n_segments
        if n < 40:
            continue
        for engine in ("mujoco", "pointmass"):
            e = rates.get((engine, n))
            if e is None:
                continue
            epoch_s = 2 * PAIRS * spec.time_limit / e["sim_per_wall"]  # one core
            out.append(
                {
                    "preset": item.preset,
                    "seed": item.seed,
                    "engine": engine,
                    "N": n,
                    "epochs": item.epochs,
                    "seconds_per_epoch": epoch_s,
                    "hours": item.epochs * epoch_s / cores / 3600,
                    "cores": cores,
                    "measured": data.get("date"),
                }
            )
    return out
