"""The report's tables of numbers: per group of experiments and per run.

`summarize` gives the numbers of every group (each preset's quantities, mean +- std over
its seeds, beside the paper's, and the group's ranking) and `group_table` writes one group
as markdown; `learning_table`, `evaluation_table` and `sweep_table` give one row a run
(from its metrics.csv, report.json and step_sweep.json), each with its data for
results.json. They read the runs of `runs`; the results table and the pages
(`verdicts`, `pages`) and `report.write_report` use them.
"""

from __future__ import annotations

import numpy as np

from sensecpg_mj.reproduction.paper import PAPER, PAPER_TRIALS
from sensecpg_mj.reproduction.runs import (
    ABLATIONS,
    FINAL_EPOCHS,
    GROUPS,
    RunInfo,
    _groups,
    _stats,
    _values,
)

__all__ = [
    "EARLY_EPOCHS",
    "summarize",
    "group_table",
    "learning",
    "learning_table",
    "evaluation_table",
    "sweep_table",
]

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


EVALUATION_KEYS = ("displacement_m", "gait_frequency_hz", "body_lengths_per_cycle", "gait_type", "climbed_step", "fell")
"""The numbers of a run's report.json that its evaluation row shows."""


def evaluation_table(runs: dict[str, list[RunInfo]]) -> tuple[str, dict]:
    """Each run's evaluation episode (its report.json, the final mu) and its best training
    sample, one row a run, so that a seed's numbers can be read beside the others'."""
    rows, data = [], {}
    for infos in runs.values():
        for i in infos:
            r, b = i.report, (i.report.get("best_sample") or {})
            d = {k: r.get(k) for k in EVALUATION_KEYS}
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
