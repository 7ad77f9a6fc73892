"""`sensecpg report RESULTS --out DOCS`: every table and figure of the reproduction.

It reads the run folders under RESULTS (config.json, metrics.csv, report.json,
step_sweep.json, and mu.npz / best.npz for the figures) and writes

    DOCS/results.md        one table per experiment: the paper's value beside this project's
                           (mean +- std over seeds), the ranking of the methods; then tables
                           run by run (how each learned, its evaluation, its step sweep);
                           the figures
    DOCS/results.json      the same numbers, machine-readable
    DOCS/figures/*.png     Figs. 3, 5, 7, 10, 11-15 in this project's version
    RUN/figures/*.png      each run's own figures (`sensecpg plot RUN`), where missing

and refreshes the tables inside DOCS/REPRODUCTION.md between the markers
`<!-- report:GROUP -->` and `<!-- /report:GROUP -->`, so the hand-written account there
always sits beside the current numbers. Nothing is trained; a run without evaluation.npz
is evaluated again from its mu (deterministic) only to draw its figures.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import re
from typing import Callable

import numpy as np

from sensecpg_mj.reproduction.paper import PAPER, PAPER_TRIALS
from sensecpg_mj.reproduction.step_sweep import SWEEP_FILE
from sensecpg_mj.training.run import RunFolder, iter_runs, json_safe
from sensecpg_mj.training.trainer import run_label

__all__ = ["GROUPS", "collect", "summarize", "write_report", "FINAL_EPOCHS"]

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


def collect(results, log: Callable[[str], None] = lambda s: None) -> dict[str, list[RunInfo]]:
    """experiment (`run_label`: the preset, and an ablation's changes) -> its evaluated runs
    (sorted by seed). A run still in training (no report.json yet) is left out, so the
    report shows what the committed results hold."""
    out: dict[str, list[RunInfo]] = {}
    for run in iter_runs([results]):
        if not run.file("report.json").exists():
            log(f"  {run.path}: not evaluated yet (still training?), left out")
            continue
        cfg = run.read_config()
        rep = json.loads(run.file("report.json").read_text())
        sw = json.loads(run.file(SWEEP_FILE).read_text()) if run.file(SWEEP_FILE).exists() else None
        out.setdefault(run_label(cfg), []).append(RunInfo(run, cfg, run.read_metrics(), rep, sw))
    for v in out.values():
        v.sort(key=lambda r: r.config["seed"])
    return out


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


# (key in the summary, label, paper key, format)
_ROWS = [
    ("epochs_done", "epochs trained", None, "{:.0f}"),
    (
        "train_reward",
        f"training reward, mean of the last {FINAL_EPOCHS} epochs (m per training episode)",
        None,
        "{:.3f}",
    ),
    ("displacement_m", "distance in the 100 s evaluation episode (m)", "displacement_m", "{:.3f}"),
    ("gait_frequency_hz", "gait frequency (Hz)", "gait_frequency_hz", "{:.3f}"),
    ("body_lengths_per_cycle", "body lengths per cycle", "bl_per_cycle", "{:.4f}"),
    ("gait_type", "gait type", "gait_type", None),
    (
        "deepest_penetration_m",
        "deepest a segment's centre sank into the substrate in that episode (mm; the contact's "
        "give, the paper's point masses have none)",
        None,
        "{:.1f}",
    ),
    (
        "seconds_per_epoch",
        "mean seconds an epoch on this 2-core machine (shared at times: see the status)",
        None,
        "{:.1f}",
    ),
    ("training_hours", "training wall time, all seeds together (h)", None, "{:.2f}"),
]
_EXTRA_ROWS = {
    "step": [
        ("climbed_step", "climbed the 8 cm step", "climbed_step", None),
        ("highest_step_m", "highest step climbed in the sweep (cm)", "highest_step_m", "{:.2f}"),
        (
            "sweep_climbed_fraction",
            "share of the sweep's heights climbed (a run may fail one below its highest)",
            None,
            "{:.2f}",
        ),
    ],
    "gravity": [
        ("fell", "fell off", "fell", None),
        ("time_on_substrate_s", "time on the substrate (s)", None, "{:.1f}"),
    ],
    "many": [
        ("projected_hours", "projected hours for the paper's 2000 epochs (from the measured cost)", None, "{:.1f}")
    ],
}


def _rows(key: str, base: str) -> list:
    """The rows of a preset's table: the common ones and its group's (an ablation takes
    the rows of the group of the preset it changes)."""
    if key == ABLATIONS[0]:
        key = next((k for k, _, presets, _ in GROUPS if base in presets), key)
    return _ROWS + _EXTRA_ROWS.get(key, [])


def summarize(runs: dict[str, list[RunInfo]]) -> dict:
    """The numbers of every group: {group: {"presets": {preset: {row: stats}}, "ranking": ...}}."""
    from sensecpg_mj.reproduction.paper import STEP_HIGHEST_CLIMBED_M

    out = {}
    for key, title, presets, rank_by in _groups(runs):
        g = {"title": title, "presets": {}}
        for p in presets:
            infos = runs.get(p, [])
            if not infos:
                continue
            rows = {}
            base = infos[0].base
            for rkey, *_ in _rows(key, base):
                if rkey == "training_hours":
                    total = sum(m["seconds"] for r in infos for m in r.metrics) / 3600.0
                    rows[rkey] = {"mean": total, "std": 0.0, "n": 1, "total": True}
                elif rkey == "projected_hours":
                    sec = _stats(_values(infos, "seconds_per_epoch"))
                    rows[rkey] = (
                        None
                        if sec is None
                        else {
                            "mean": sec["mean"] * infos[0].config["preset"]["epochs"] / 3600.0,
                            "std": 0.0,
                            "n": sec["n"],
                            "projection": True,
                        }
                    )
                else:
                    rows[rkey] = _stats(_values(infos, rkey))
            paper = dict(PAPER.get(base, {}))
            ctrl = infos[0].config.get("controller")
            if any(r[0] == "highest_step_m" for r in _rows(key, base)) and STEP_HIGHEST_CLIMBED_M.get(ctrl) is not None:
                paper["highest_step_m"] = STEP_HIGHEST_CLIMBED_M[ctrl] * 100
            g["presets"][p] = {
                "base": base,
                "rows": rows,
                "paper": paper,
                "paper_trials": PAPER_TRIALS.get(base),
                "seeds": [r.config["seed"] for r in infos],
                "epochs_planned": infos[0].config.get("epochs"),
            }
        if rank_by:
            scored = [(p, v["rows"][rank_by]["mean"]) for p, v in g["presets"].items() if v["rows"].get(rank_by)]
            g["ranking"] = {
                "by": rank_by,
                "order": [p for p, _ in sorted(scored, key=lambda t: -t[1])],
                "values": dict(scored),
            }
        out[key] = g
    return out


def _fmt(stats: dict | None, fmt: str | None, scale: float = 1.0) -> str:
    if stats is None:
        return "—"
    if "count" in stats:
        return f"{stats['count']}/{stats['n']}"
    if "counts" in stats:
        return ", ".join(f"{k} {v}/{stats['n']}" for k, v in stats["counts"].items())
    m, s = stats["mean"] * scale, stats["std"] * scale
    if stats["n"] == 1:
        return fmt.format(m) + (" (projection)" if stats.get("projection") else "")
    return f"{fmt.format(m)} ± {fmt.format(s)}" + (" (projection)" if stats.get("projection") else "")


def _fmt_paper(paper: dict, pkey: str | None, fmt: str | None) -> str:
    if pkey is None or paper.get(pkey) is None:
        return "—"
    v = paper[pkey]
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    std = paper.get(pkey.replace("_hz", "") + "_std") if pkey == "gait_frequency_hz" else None
    return fmt.format(v) + (f" ± {fmt.format(std)}" if std is not None else "")


def group_table(key: str, g: dict) -> str:
    """The markdown of one group: a table per preset (paper | this project) and the ranking."""
    lines = [f"**{g['title']}**", ""]
    if not g["presets"]:
        return "\n".join(lines + ["No runs of these experiments are in the results yet.", ""])
    lines += ["| experiment | quantity | paper | this project (mean ± std over seeds) |", "|---|---|---|---|"]
    for p, v in g["presets"].items():
        seeds = v["seeds"]
        trials = v["paper_trials"]
        lines.append(
            f"| `{p}` | runs (seeds) | {trials if trials else '1 (described)'} | "
            f"{len(seeds)} ({', '.join(map(str, seeds))}), {v['epochs_planned']} epochs planned |"
        )
        for rkey, label, pkey, fmt in _rows(key, v["base"]):
            scale = {"highest_step_m": 100.0, "deepest_penetration_m": 1000.0}.get(rkey, 1.0)
            ours = _fmt(v["rows"].get(rkey), fmt, scale)
            paper = _fmt_paper(v["paper"], pkey, fmt or "{}")
            if rkey in ("fell", "climbed_step") and v["rows"].get(rkey):
                ours = f"{v['rows'][rkey]['count']} of {v['rows'][rkey]['n']} runs"
            lines.append(f"| `{p}` | {label} | {paper} | {ours} |")
    if g.get("ranking"):
        r = g["ranking"]
        by = "the training reward" if r["by"] == "train_reward" else "the evaluation distance"
        lines += ["", f"Ranking by {by}: " + " > ".join(f"`{p}` ({r['values'][p]:.3f})" for p in r["order"]) + "."]
        if key == "methods":
            lines.append("The paper's (Fig. 3): SenseCPG ≈ LocalSenseCPG > Kuramoto ≫ DDPG, TRPO, PPO.")
        if key == "step":
            lines.append("The paper's (Fig. 7): SenseCPG fastest up to 8.5 cm; Kuramoto barely climbs.")
    lines.append("")
    return "\n".join(lines)


def _best(infos: list[RunInfo], k: int = 1) -> list[RunInfo]:
    """The k runs with the largest evaluation reward (the ones the paper's figures show)."""
    scored = [r for r in infos if r.report is not None]
    return sorted(scored, key=lambda r: -r.report["episode_reward"])[:k]


def _ensure_record(info: RunInfo) -> bool:
    if info.run.file("evaluation.npz").exists():
        return True
    from sensecpg_mj.training.evaluate import evaluate

    try:
        evaluate(info.run, write="record", best_sample=False)
    except Exception:  # noqa: BLE001 - a run without parameters simply gets no figures
        return False
    return True


def figures(runs: dict[str, list[RunInfo]], out: pathlib.Path, log: Callable[[str], None]) -> list[pathlib.Path]:
    """Every figure of the report: learning curves, the best runs' figures, the step sweeps."""
    out.mkdir(parents=True, exist_ok=True)
    files = _learning_figures(runs, out)
    files += _best_run_figures(runs, out, log)
    _run_folder_figures(runs, log)
    return files + _sweep_figures(runs, out)


def _learning_figures(runs: dict[str, list[RunInfo]], out: pathlib.Path) -> list[pathlib.Path]:
    """One learning-curve figure per group of experiments, and one per changed preset for the
    ablations, each beside the experiment it changes (on one axis the crawl curves, about
    2.5 m an episode, vanish under condition A's 30 m)."""
    from sensecpg_mj.analysis import figures as F

    def runs_of(*presets):
        return [i.run for p in presets for i in runs.get(p, []) if i.metrics]

    files: list[pathlib.Path] = []
    note = f"smoothed over {F.SMOOTH_EPOCHS} epochs; band: ± std over seeds"
    for key, title, presets, _ in _groups(runs):
        if key != ABLATIONS[0]:
            rr = runs_of(*presets)
            if rr:
                files.append(F.learning_curves(rr, out / f"learning_curves_{key}.png", title=f"{title}\n{note}"))
            continue
        for base in sorted({runs[p][0].base for p in presets}):
            rr = runs_of(*([base] if base in runs else []), *(p for p in presets if runs[p][0].base == base))
            if rr:
                title = f"Ablations of {base} (not the paper's experiments)\n{note}"
                files.append(F.learning_curves(rr, out / f"learning_curves_{key}_{base}.png", title=title))
    return files


def _best_run_figures(runs: dict[str, list[RunInfo]], out: pathlib.Path, log) -> list[pathlib.Path]:
    """Phase heatmaps, PCA, weight matrices and phase differences of each preset's best seeds."""
    from sensecpg_mj.analysis import figures as F

    weights = ["crawl-sense", "crawl-local", "condition-a", "condition-b", "ground", "ceiling"]
    single = [
        ("phases", F.phase_heatmap, ["crawl-sense", "crawl40-sense", "crawl80-sense"], 1),
        ("pca", F.pca_trajectory, ["crawl-sense"], 1),
        ("weights", F.weight_heatmap, weights, 1),
        ("weights", F.weight_heatmap, ["step-sense"], 3),
        ("phase_differences", F.phase_differences, ["step-sense", "step-kuramoto"], 1),
    ]
    files: list[pathlib.Path] = []
    for kind, fn, presets, k in single:
        for p in presets:
            drawn = []
            for info in _best(runs.get(p, []), k):
                if _ensure_record(info):
                    drawn.append(fn(info.run, out / f"{kind}_{p}_seed{info.config['seed']}.png"))
                    log(f"  {drawn[-1]}")
            for old in out.glob(f"{kind}_{p}_seed*.png"):  # another seed is now the best: its old figure goes
                if old.name not in {f.name for f in drawn}:
                    old.unlink()
                    log(f"  removed {old} (no longer among the best {k} of {p})")
            files += drawn
    return files


def _run_folder_figures(runs: dict[str, list[RunInfo]], log) -> None:
    """Each run folder's own figures (seeds 0 to 2 commit theirs; later seeds' are drawn here
    on a clean clone, a fresh evaluation each: minutes, so each one is logged)."""
    from sensecpg_mj.analysis import figures as F

    missing = [i for infos in runs.values() for i in infos if not i.run.file("figures").exists()]
    for n, info in enumerate(missing, 1):
        if _ensure_record(info):
            F.plot_runs([info.run.path], info.run.file("figures"))
            log(f"  {info.run.file('figures')}/ ({n} of {len(missing)} run folders without figures)")


def _sweep_figures(runs: dict[str, list[RunInfo]], out: pathlib.Path) -> list[pathlib.Path]:
    """Fig. 7, the paper's three methods on the step sweep; and each swept ablation of a step
    experiment beside the experiment it changes."""
    from sensecpg_mj.analysis import figures as F
    from sensecpg_mj.config import Terrain

    t = Terrain(kind="step")
    step_presets = ("step-sense", "step-local", "step-kuramoto")

    def sweeps_of(labels):
        found = {p: [i.sweep for i in runs.get(p, []) if i.sweep] for p in labels}
        return {p: sw for p, sw in found.items() if sw}

    files: list[pathlib.Path] = []
    sweeps = sweeps_of(step_presets)
    if sweeps:
        files.append(F.step_sweep(sweeps, out / "step_sweep.png", trained_height=t.step_height, step_x=t.step_x))
    for base in step_presets:
        changed = sweeps_of(sorted(p for p, infos in runs.items() if p != base and infos[0].base == base))
        if changed:
            path = out / f"step_sweep_ablations_{base}.png"
            sw = {**sweeps_of([base]), **changed}
            files.append(F.step_sweep(sw, path, trained_height=t.step_height, step_x=t.step_x))
    return files


EARLY_EPOCHS = 50  # the learning table compares the first and the last 50 epochs


def learning(metrics: list[dict]) -> dict:
    """How one run learned, from its metrics.csv: the population's mean reward over the
    first and the last EARLY_EPOCHS epochs, the first epoch (1-based) whose mean reaches
    50 % and 95 % of the final value (the mean of the last FINAL_EPOCHS), the best
    sample's reward and epoch, and the epochs' summed and median seconds."""
    mean = np.array([m["mean"] for m in metrics], dtype=float)
    best = np.array([m["max"] for m in metrics], dtype=float)
    secs = np.array([m["seconds"] for m in metrics], dtype=float)
    final = float(mean[-FINAL_EPOCHS:].mean())

    def first(frac):
        hit = np.nonzero(mean >= frac * final)[0] if final > 0 else []
        return int(hit[0]) + 1 if len(hit) else None

    return {
        "epochs": len(mean),
        "first_mean": float(mean[:EARLY_EPOCHS].mean()),
        "last_mean": float(mean[-EARLY_EPOCHS:].mean()),
        "final": final,
        "epoch_50": first(0.5),
        "epoch_95": first(0.95),
        "best_reward": float(best.max()),
        "best_epoch": int(best.argmax()) + 1,
        "minutes": float(secs.sum() / 60),
        "median_seconds": float(np.median(secs)),
    }


def _cell(v, fmt: str = "{:.3f}") -> str:
    """A table cell: the value formatted, or a dash where there is none."""
    return "—" if v is None else fmt.format(v)


def learning_table(runs: dict[str, list[RunInfo]]) -> tuple[str, dict]:
    rows, data = [], {}
    for infos in runs.values():
        for i in infos:
            if not i.metrics:
                continue
            d = learning(i.metrics)
            name = f"{i.preset} seed {i.config['seed']}"
            data[name] = d
            rows.append(
                f"| `{i.preset}` | {i.config['seed']} | {d['epochs']} | {_cell(d['first_mean'])} | "
                f"{_cell(d['last_mean'])} | {_cell(d['final'])} | {_cell(d['epoch_50'], '{}')} | "
                f"{_cell(d['epoch_95'], '{}')} | {_cell(d['best_reward'])} ({d['best_epoch']}) | "
                f"{d['minutes']:.1f} | {d['median_seconds']:.2f} |"
            )
    head = [
        "**Learning, per run** (from each metrics.csv; reward = the population's mean reward of an epoch, "
        f"m per training episode; final = mean of the last {FINAL_EPOCHS} epochs; an RL baseline's epoch "
        "is one episode)",
        "",
        f"| experiment | seed | epochs | mean, first {EARLY_EPOCHS} | mean, last {EARLY_EPOCHS} | final | "
        "first epoch at 50 % of final | at 95 % | best sample (epoch) | minutes of epochs | median s an epoch |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    return "\n".join(head + rows) + "\n", data


def _yes_no(v) -> str:
    return "—" if v is None else ("yes" if v else "no")


def evaluation_table(runs: dict[str, list[RunInfo]]) -> tuple[str, dict]:
    """Each run's evaluation episode (its report.json, the final mu) and its best training
    sample, one row a run, so that a seed's numbers can be read beside the others'."""
    rows, data = [], {}
    for infos in runs.values():
        for i in infos:
            r, b = i.report, (i.report.get("best_sample") or {})
            d = {
                k: r.get(k)
                for k in (
                    "displacement_m",
                    "gait_frequency_hz",
                    "body_lengths_per_cycle",
                    "gait_type",
                    "climbed_step",
                    "fell",
                )
            }
            d["best_sample_displacement_m"] = b.get("displacement_m")
            data[f"{i.preset} seed {i.config['seed']}"] = d
            rows.append(
                f"| `{i.preset}` | {i.config['seed']} | {_cell(d['displacement_m'])} | "
                f"{_cell(d['gait_frequency_hz'])} | {_cell(d['body_lengths_per_cycle'], '{:.4f}')} | "
                f"{d['gait_type'] or '—'} | {_yes_no(d['climbed_step'])} | {_yes_no(d['fell'])} | "
                f"{_cell(d['best_sample_displacement_m'])} |"
            )
    head = [
        "**Evaluation, per run** (each run's report.json: one evaluation episode of its final mu; the best "
        "sample is the best training episode's parameters evaluated the same way)",
        "",
        "| experiment | seed | distance (m) | gait frequency (Hz) | body lengths per cycle | gait type | "
        "climbed the step | fell off | best sample's distance (m) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    return "\n".join(head + rows) + "\n", data


def sweep_table(runs: dict[str, list[RunInfo]]) -> tuple[str, dict]:
    """Fig. 7 run by run: the distance at each height of each run's step_sweep.json, and
    whether it climbed (every segment past the step's edge); empty without sweeps."""
    swept = [i for infos in runs.values() for i in infos if i.sweep and i.sweep.get("rows")]
    if not swept:
        return "", {}
    heights = sorted({row["step_height_m"] for i in swept for row in i.sweep["rows"]})
    rows, data = [], {}
    for i in swept:
        by_h = {row["step_height_m"]: row for row in i.sweep["rows"]}
        data[f"{i.preset} seed {i.config['seed']}"] = [
            {
                "step_height_m": h,
                "displacement_m": by_h[h]["displacement_m"],
                "climbed_step": bool(by_h[h]["climbed_step"]),
            }
            for h in heights
            if h in by_h
        ]
        cells = [
            ("—" if h not in by_h else f"{by_h[h]['displacement_m']:.2f} {'✓' if by_h[h]['climbed_step'] else '✗'}")
            for h in heights
        ]
        rows.append(f"| `{i.preset}` | {i.config['seed']} | " + " | ".join(cells) + " |")
    head = [
        "**Step sweep, per run** (Fig. 7; each run's step_sweep.json: the distance in m of one evaluation "
        "episode of its final mu on each step height; ✓ climbed, every segment past the step's edge; ✗ not)",
        "",
        "| experiment | seed | " + " | ".join(f"{100 * h:.1f} cm" for h in heights) + " |",
        "|---|---|" + "---|" * len(heights),
    ]
    return "\n".join(head + rows) + "\n", data


def write_report(results, out, log: Callable[[str], None] = print) -> dict:
    """Tables and figures from the runs under `results`, into `out`; returns the summary."""
    results, out = pathlib.Path(results), pathlib.Path(out)
    runs = collect(results, log)
    if not runs:
        raise ValueError(
            f"no run folders (with a config.json) under {results}; train some with "
            f"`sensecpg reproduce` or `sensecpg train`"
        )
    summary = summarize(runs)
    out.mkdir(parents=True, exist_ok=True)
    figs = figures(runs, out / "figures", log)
    tables = {key: group_table(key, g) for key, g in summary.items()}
    md = [
        "# Reproduction results (generated)",
        "",
        f"Written by `sensecpg report {results.as_posix()} --out {out.as_posix()}` from the run folders in "
        f"`{results.as_posix()}/`; do not edit by hand. The account of what these numbers mean, and of every "
        f"difference from the paper, is in REPRODUCTION.md.",
        "",
    ]
    for key in summary:
        md += [tables[key], ""]
    ltable, ldata = learning_table(runs)
    etable, edata = evaluation_table(runs)
    stable, sdata = sweep_table(runs)
    md += [ltable, "", etable, ""] + ([stable, ""] if stable else [])
    md += ["## Figures", ""]
    md += [f"![{f.stem}](figures/{f.name})" for f in figs]
    (out / "results.md").write_text("\n".join(md) + "\n")
    data = {**summary, "learning": ldata, "evaluation": edata, "sweeps": sdata}
    (out / "results.json").write_text(json.dumps(json_safe(data), indent=2, sort_keys=True, allow_nan=False) + "\n")
    repro = out / "REPRODUCTION.md"
    if repro.exists():
        text = repro.read_text()
        for key, table in tables.items():
            text = re.sub(
                rf"(<!-- report:{key} -->\n).*?(<!-- /report:{key} -->)",
                lambda m, table=table: m.group(1) + table + "\n" + m.group(2),
                text,
                flags=re.S,
            )
        repro.write_text(text)
    log(
        f"{out / 'results.md'}: {sum(len(v) for v in runs.values())} runs of {len(runs)} experiments, "
        f"{len(figs)} figures"
    )
    return summary
