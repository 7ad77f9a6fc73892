"""The results table: one row per experiment of the paper, and Fig. 3's ranking.

`experiment_row` judges a preset's claims (`paper.CLAIMS`) on its evaluated runs and
gives its verdict (reproduced yes / partly / no by the rule of `paper.py`) and its runs
in training; `ranking_row` the ranking of Fig. 3 (`paper.ranking_verdict`);
`results_rows` all rows in the paper's order and `results_table` their markdown.
`paper_value` and `ours_value` write the two sides of a claim.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Callable

import numpy as np

from sensecpg_mj.reproduction.paper import (
    CLAIMS,
    EXPERIMENTS,
    PAPER,
    RANKING,
    Claim,
    judge,
    ranking_verdict,
    verdict,
)
from sensecpg_mj.reproduction.runs import FINAL_EPOCHS, RunInfo, _shown, _stats, _values
from sensecpg_mj.reproduction.tables import _yes_no

__all__ = [
    "RANKING_ROW",
    "SUMMARY",
    "paper_value",
    "ours_value",
    "training_note",
    "experiment_row",
    "ranking_row",
    "results_rows",
    "results_table",
]

# -- the results table: one row per experiment of the paper, and Fig. 3's ranking ----------------
RANKING_ROW = "Fig. 3 ranking"
SUMMARY = "summary"  # <!-- report:summary --> in REPRODUCTION.md: the results table
_OK = {True: "✓", False: "✗"}


def _mean(vals: list) -> float | None:
    vals = [v for v in vals if v is not None and not math.isnan(v)]
    return float(np.mean(vals)) if vals else None


def _number(mean: float, std: float, n: int, claim: Claim) -> str:
    m = claim.fmt.format(mean * claim.scale)
    s = m if n <= 1 else f"{m} ± {claim.fmt.format(std * claim.scale)}"
    return f"{s} {claim.unit}".strip()


_BOOL_PAPER = {
    ("climbed_step", True): "climbs the step",
    ("climbed_step", False): "does not climb the step",
    ("fell", False): "stays on",
    ("fell", True): "falls off",
}
_BOOL_OURS = {"climbed_step": "climbed", "fell": "fell"}
# the distance shown where the paper gives none (no claim: only its format)
_DISTANCE = Claim("displacement_m", "numeric", "distance in 100 s", 0.0, unit="m", fmt="{:.2f}")


def paper_value(claim: Claim) -> str:
    """The paper's side of a claim, as the tables write it ("0.521 ± 0.082 Hz")."""
    if claim.kind == "numeric":
        v = f"{claim.paper * claim.scale:g}" + (f" ± {claim.paper_std * claim.scale:g}" if claim.paper_std else "")
        v = f"{v} {claim.unit}".strip()
        return f"highest step {v}" if claim.quantity == "highest_step_m" else v
    if claim.kind == "boolean":
        return _BOOL_PAPER.get((claim.quantity, claim.paper), f"{claim.label}: {_yes_no(claim.paper)}")
    return str(claim.paper)


def ours_value(claim: Claim, j: dict) -> str:
    """This project's side of a claim from its judgement (`paper.judge`)."""
    if not j["n"]:
        return f"{'highest step' if claim.quantity == 'highest_step_m' else claim.label}: no data"
    if claim.kind == "numeric":
        v = _number(j["mean"], j["std"], j["n"], claim)
        return f"highest step {v}" if claim.quantity == "highest_step_m" else v
    if claim.kind == "boolean":
        return f"{_BOOL_OURS.get(claim.quantity, claim.label)} {j['counts'].get(True, 0)}/{j['n']}"
    return _gait_counts(j["counts"], j["n"])


def _gait_counts(counts: dict, n: int) -> str:
    return ", ".join(f"{k} {c}/{n}" for k, c in sorted(counts.items(), key=lambda kc: (-kc[1], str(kc[0]))))


def _in_training(training: list[RunInfo], results: pathlib.Path | None = None) -> list[dict]:
    out = []
    for r in training:
        d = {"seed": r.config.get("seed"), "epoch": len(r.metrics), "epochs": r.config.get("epochs")}
        if r.metrics:
            d["recent_mean_reward"] = float(np.mean([m["mean"] for m in r.metrics[-FINAL_EPOCHS:]]))
        if results is not None and r.run is not None:
            try:
                d["folder"] = f"{_shown(results)}/{r.run.path.relative_to(results).as_posix()}"
            except ValueError:
                d["folder"] = _shown(r.run.path)
        out.append(d)
    return out


def training_note(in_training: list[dict]) -> str:
    """ "in training: epoch K of E" (several seeds: "epoch K1, K2 of E (seeds 0, 1)")."""
    if not in_training:
        return ""
    if len(in_training) == 1:
        t = in_training[0]
        return f"in training: epoch {t['epoch']} of {t['epochs']}"
    if len({t["epochs"] for t in in_training}) == 1:
        epochs = ", ".join(str(t["epoch"]) for t in in_training)
        seeds = ", ".join(str(t["seed"]) for t in in_training)
        return f"in training: epoch {epochs} of {in_training[0]['epochs']} (seeds {seeds})"
    return "in training: " + ", ".join(f"epoch {t['epoch']} of {t['epochs']} (seed {t['seed']})" for t in in_training)


def experiment_row(preset: str, infos: list[RunInfo], training: list[RunInfo], results=None) -> dict:
    """One row of the results table: the preset's claims (`paper.CLAIMS`) judged on its
    evaluated runs, its verdict, and the runs in training."""
    judged = [(c, judge(c, _values(infos, c.quantity))) for c in CLAIMS.get(preset, [])]
    tr = _in_training(training, results)
    paper = PAPER.get(preset, {})
    n = len(infos)
    numbers = [c for c, _ in judged if c.kind != "categorical"]
    paper_cell = ", ".join(paper_value(c) for c, _ in judged) or (
        "no number (ranked below the CPGs: the ranking row)" if preset in RANKING["rl"] else "no number"
    )
    if n:
        cells = [f"{ours_value(c, j)} {_OK[j['holds']]}" for c, j in judged if c in numbers]
        if not any(c.quantity == "displacement_m" for c in numbers):
            d = _stats(_values(infos, "displacement_m"))
            if d:
                cells.insert(0, _number(d["mean"], d["std"], d["n"], _DISTANCE))
        ours = "; ".join(cells) or "—"
        if tr:
            ours += f"; also {training_note(tr)}"
    else:
        ours = training_note(tr) or "not trained"
    gaits = _stats(_values(infos, "gait_type"))
    gait = _gait_counts(gaits["counts"], n) if gaits else "—"
    gait_claim = next((j for c, j in judged if c.kind == "categorical"), None)
    if gaits and gait_claim is not None:
        gait += f" {_OK[gait_claim['holds']]}"
    done = [len(r.metrics) for r in infos]
    planned = infos[0].config["preset"].get("epochs") if infos else None
    n_cell = str(n)
    if done and planned and min(done) < planned:
        span = f"{min(done)}" if min(done) == max(done) else f"{min(done)}–{max(done)}"
        n_cell += f" ({span} of {planned} epochs)"
    return {
        "experiment": preset,
        "figure": paper.get("figure", "—"),
        "paper": paper_cell,
        "ours": ours,
        "n": n,
        "n_cell": n_cell,
        "gait": gait,
        "reproduced": verdict([j for _, j in judged], n),
        "claims": [
            {**dataclasses.asdict(c), **j, "paper_text": paper_value(c), "ours_text": ours_value(c, j)}
            for c, j in judged
        ],
        "seeds": [r.config["seed"] for r in infos],
        "in_training": tr,
        "status": "evaluated" if n else ("in training" if tr else "not trained"),
    }


def ranking_row(runs: dict[str, list[RunInfo]]) -> dict:
    """The row of Fig. 3's ranking: the mean training reward of each method (over its
    evaluated seeds) against `paper.RANKING`, by `paper.ranking_verdict`."""
    presets = RANKING["top"] + [RANKING["middle"]] + RANKING["rl"]
    scores = {p: _mean(_values(runs.get(p, []), "train_reward")) for p in presets}
    result, missing = ranking_verdict(scores)
    order = sorted((p for p in presets if scores[p] is not None), key=lambda p: -scores[p])
    parts = []
    for k, p in enumerate(order):
        sep = "" if k == 0 else (" = " if scores[p] == scores[order[k - 1]] else " > ")
        parts.append(f"{sep}{p.removeprefix('crawl-')} {scores[p]:.2f}")
    ours = "".join(parts) + (" (training reward, m)" if order else "")
    if missing:
        ours = (ours + "; " if ours else "") + "missing: " + ", ".join(f"`{p}`" for p in missing)
    return {
        "experiment": RANKING_ROW,
        "figure": RANKING["figure"],
        "paper": RANKING["paper"],
        "ours": ours,
        "n": sum(len(runs.get(p, [])) for p in presets),
        "n_cell": "/".join(str(len(runs.get(p, []))) for p in order) or "0",
        "gait": "—",
        "reproduced": result,
        "scores": scores,
        "order": order,
        "missing": missing,
    }


def results_rows(runs: dict[str, list[RunInfo]], training: dict[str, list[RunInfo]], results=None) -> list[dict]:
    """The rows of the results table, in the paper's order (`paper.EXPERIMENTS`), the
    ranking after Fig. 3's six methods. Ablations (a label other than a preset's name) are
    no rows."""
    ranked = RANKING["top"] + [RANKING["middle"]] + RANKING["rl"]
    last = max(EXPERIMENTS.index(p) for p in ranked)
    rows = []
    for k, p in enumerate(EXPERIMENTS):
        rows.append(experiment_row(p, runs.get(p, []), training.get(p, []), results))
        if k == last:
            rows.append(ranking_row(runs))
    return rows


def results_table(rows: list[dict], link: Callable[[str], str] | None = None) -> str:
    """The markdown of the results table; `link(preset)` the address of a preset's page."""
    head = [
        "| experiment | figure | paper | this project (mean ± std over seeds) | n | gait (seeds) | reproduced |",
        "|---|---|---|---|---|---|---|",
    ]
    lines = []
    for r in rows:
        name = r["experiment"]
        cell = f"[`{name}`]({link(name)})" if link and name in PAPER else (f"`{name}`" if name in PAPER else name)
        lines.append(
            f"| {cell} | {r['figure']} | {r['paper']} | {r['ours']} | {r['n_cell']} | {r['gait']} | "
            f"**{r['reproduced']}** |"
        )
    note = (
        "\nn: evaluated seeds (and their epochs, where fewer than the paper's). Reproduced: the rule of "
        "`sensecpg_mj/reproduction/paper.py` (CLAIMS), fixed before the results: a number holds if the mean is "
        "within max(2√(s² + s_paper²), 25 % of the paper's) of it, s the sample std over seeds and s_paper the "
        "paper's ±; a gait if it is strictly the most common over the seeds; a yes/no if more than half the seeds "
        "give the paper's; ✓/✗ mark each claim. yes: every claim holds, partly: some, no: none, —: the paper "
        "gives no number, not yet: no evaluated seed. The ranking row: the mean training reward (last "
        f"{FINAL_EPOCHS} epochs) of each method.\n"
    )
    return "\n".join(head + lines) + "\n" + note
