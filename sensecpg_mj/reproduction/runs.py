"""The run folders of a results folder, and the numbers drawn from them.

`scan` and `collect` read the run folders under RESULTS (config.json, metrics.csv,
report.json, step_sweep.json) into `RunInfo`s, one list per experiment (`run_label`: the
preset, and an ablation's changes); `_values` takes one quantity of each run and `_stats`
the mean +- std (or the counts) over the seeds. GROUPS are the experiments of the paper,
in its order; ABLATIONS the group of every other experiment (a preset with settings
changed). `_shown` names a folder as the report does. The tables, the results table and
the pages (`tables`, `verdicts`, `pages`) and `report.write_report` build on these.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
from typing import Callable

import numpy as np

from sensecpg_mj.reproduction.step_sweep import SWEEP_FILE
from sensecpg_mj.training.run import RunError, RunFolder, iter_runs
from sensecpg_mj.training.trainer import run_label

__all__ = ["FINAL_EPOCHS", "GROUPS", "ABLATIONS", "RunInfo", "scan", "collect"]

FINAL_EPOCHS = 20  # the training reward is the mean over the last 20 epochs (Fig. 3 smooths over 20)

# (key, title, presets, ranked by): the experiments of the paper, in its order.
GROUPS = [
    (
        "methods",
        "Fig. 3: the methods on 5 segments, flat ground (crawl)",
        ["crawl-sense", "crawl-local", "crawl-kuramoto", "crawl-ppo", "crawl-trpo", "crawl-ddpg"],
        "train_reward",
    ),
    ("many", "Figs. 4-5: 40 and 80 segments", ["crawl40-sense", "crawl80-sense"], None),
    ("step", "Figs. 6-7: the 8 cm step", ["step-sense", "step-local", "step-kuramoto"], "displacement_m"),
    ("bodies", "Fig. 8: body conditions A (weak) and B (strong)", ["condition-a", "condition-b"], None),
    ("gravity", "Fig. 9: ground and ceiling", ["ground", "ceiling"], None),
]
# Runs that change a preset (`sensecpg train --body/--terrain`, or PGPE settings) are not
# the paper's experiments: they get their own table, each beside the preset it changes.
ABLATIONS = (
    "ablations",
    "Ablations: a preset with some settings changed (not the paper's experiments); "
    "the paper's column is the unchanged experiment's",
)


def _groups(runs: dict) -> list:
    """GROUPS, then the ablations group of every experiment in `runs` outside them."""
    known = {p for _, _, presets, _ in GROUPS for p in presets}
    extra = sorted(p for p in runs if p not in known)
    return GROUPS + ([(ABLATIONS[0], ABLATIONS[1], extra, None)] if extra else [])


@dataclasses.dataclass
class RunInfo:
    run: RunFolder
    config: dict
    metrics: list[dict]
    report: dict | None
    sweep: dict | None

    @property
    def preset(self) -> str:
        """The experiment: the preset's name, with any ablation's changes (`run_label`)."""
        return run_label(self.config)

    @property
    def base(self) -> str:
        """The paper's preset the run belongs to, without the changes."""
        return self.config["preset"]["name"]


def scan(results, log: Callable[[str], None] = lambda s: None) -> tuple[dict, dict]:
    """(evaluated, in training): each experiment (`run_label`: the preset, and an
    ablation's changes) -> its run folders (sorted by seed), those with a report.json and
    those without one yet (a run still training, or stopped before its evaluation: its
    report and sweep are None, its metrics what metrics.csv holds so far)."""
    done: dict[str, list[RunInfo]] = {}
    training: dict[str, list[RunInfo]] = {}
    for run in iter_runs([results]):
        cfg = run.read_config()
        if not run.file("report.json").exists():
            try:
                metrics = run.read_metrics()
            except RunError as e:  # read while the trainer writes it, or cut: the epochs are unknown
                log(f"  {run.path}: in training, its metrics.csv unreadable ({e})")
                metrics = []
            log(f"  {run.path}: not evaluated yet (in training, epoch {len(metrics)} of {cfg.get('epochs')})")
            training.setdefault(run_label(cfg), []).append(RunInfo(run, cfg, metrics, None, None))
            continue
        rep = json.loads(run.file("report.json").read_text())
        sw = json.loads(run.file(SWEEP_FILE).read_text()) if run.file(SWEEP_FILE).exists() else None
        done.setdefault(run_label(cfg), []).append(RunInfo(run, cfg, run.read_metrics(), rep, sw))
    for v in (*done.values(), *training.values()):
        v.sort(key=lambda r: r.config["seed"])
    return done, training


def collect(results, log: Callable[[str], None] = lambda s: None) -> dict[str, list[RunInfo]]:
    """experiment (`run_label`: the preset, and an ablation's changes) -> its evaluated runs
    (sorted by seed). A run still in training (no report.json yet) is left out of the
    numbers, so the report shows what the results hold (`scan` gives those too)."""
    return scan(results, log)[0]


def _values(infos: list[RunInfo], key: str) -> list:
    vals = []
    for r in infos:
        if key == "train_reward":
            if r.metrics:
                vals.append(float(np.mean([m["mean"] for m in r.metrics[-FINAL_EPOCHS:]])))
        elif key == "epochs_done":
            vals.append(len(r.metrics))
        elif key == "seconds_per_epoch":
            if r.metrics:
                vals.append(float(np.mean([m["seconds"] for m in r.metrics])))
        elif key == "highest_step_m":
            if r.sweep:
                climbed = [row["step_height_m"] for row in r.sweep["rows"] if row["climbed_step"]]
                vals.append(max(climbed) if climbed else 0.0)
        elif key == "sweep_climbed_fraction":
            if r.sweep and r.sweep["rows"]:
                vals.append(sum(bool(row["climbed_step"]) for row in r.sweep["rows"]) / len(r.sweep["rows"]))
        elif r.report is not None and r.report.get(key) is not None:
            vals.append(r.report[key])
    return vals


def _stats(vals: list) -> dict | None:
    vals = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return None
    if isinstance(vals[0], bool):
        return {"count": int(sum(vals)), "n": len(vals)}
    if isinstance(vals[0], str):
        return {"counts": {k: vals.count(k) for k in sorted(set(vals))}, "n": len(vals)}
    a = np.asarray(vals, dtype=float)
    # Sample standard deviation (n - 1): with 3 seeds the population one understates the spread.
    std = float(a.std(ddof=1)) if len(a) > 1 else 0.0
    return {"mean": float(a.mean()), "std": std, "n": len(a), "values": [float(x) for x in a]}


def _shown(path) -> str:
    """A folder as the report names it: relative to the working folder when inside it, as
    given when relative, else by its name (no path of the machine the report ran on)."""
    path = pathlib.Path(path)
    try:
        return path.resolve().relative_to(pathlib.Path.cwd().resolve()).as_posix() or "."
    except ValueError:
        return path.as_posix() if not path.is_absolute() else path.name
