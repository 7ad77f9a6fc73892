"""The pages of the report: DOCS/results/<preset>.md, one per experiment of the paper.

`preset_page` writes one: the paper's sentences and numbers, its claims one by one
(paper, ours, holds), its runs seed by seed (the tables of `tables`), its runs in
training, the ablations of the preset (judged by its claims, for comparison only) and
the links to its figures that exist.
"""

from __future__ import annotations

import pathlib

from sensecpg_mj.reproduction.paper import PAPER, PAPER_TRIALS, RANKING
from sensecpg_mj.reproduction.runs import ABLATIONS, FINAL_EPOCHS, GROUPS, RunInfo
from sensecpg_mj.reproduction.tables import _cell, evaluation_table, group_table, learning_table, sweep_table
from sensecpg_mj.reproduction.verdicts import experiment_row

__all__ = ["preset_page"]


# -- the pages: one per experiment of the paper ------------------------------------------------
def _claims_table(row: dict) -> str:
    if not row["claims"]:
        return "The paper gives no number for this experiment" + (
            " (only its rank in Fig. 3: see the ranking row of the [index](README.md))."
            if row["experiment"] in RANKING["rl"]
            else "."
        )
    lines = [
        "| claim | paper | this project | n | allowed | holds |",
        "|---|---|---|---|---|---|",
    ]
    for c in row["claims"]:
        if c["kind"] == "numeric":
            allowed = (
                f"± {c['fmt'].format(c['tolerance'] * c['scale'])} {c['unit']}".strip() if "tolerance" in c else "—"
            )
        elif c["kind"] == "categorical":
            allowed = "strictly the most common"
        else:
            allowed = "more than half the seeds"
        lines.append(
            f"| {c['label']} | {c['paper_text']} | {c['ours_text']} | {c['n']} | {allowed} | "
            f"{'yes' if c['holds'] else 'no'} |"
        )
    return "\n".join(lines)


def _training_table(row: dict) -> str:
    tr = row["in_training"]
    if not tr:
        return "No run of it is in training."
    lines = [
        f"**In training** (no report.json yet; the reward is the population's mean over the last {FINAL_EPOCHS} "
        "epochs so far)",
        "",
        "| seed | epoch | of | recent mean reward (m) | folder |",
        "|---|---|---|---|---|",
    ]
    for t in tr:
        lines.append(
            f"| {t['seed']} | {t['epoch']} | {t['epochs']} | {_cell(t.get('recent_mean_reward'))} | "
            f"`{t.get('folder', '—')}` |"
        )
    return "\n".join(lines)


def _ablation_table(preset: str, ablations: dict[str, list[RunInfo]], training: dict[str, list[RunInfo]]) -> str:
    """The ablations of a preset, each judged by the preset's claims (for comparison only:
    not the paper's setting, so no verdict of the results table)."""
    labels = sorted(set(ablations) | set(training))
    lines = [
        "| ablation | this project (mean ± std over seeds) | n | gait (seeds) | claims of the paper that hold |",
        "|---|---|---|---|---|",
    ]
    for label in labels:
        row = experiment_row(preset, ablations.get(label, []), training.get(label, []))
        held = sum(bool(c["holds"]) for c in row["claims"])
        claims = f"{held} of {len(row['claims'])}" if row["claims"] and row["n"] else "—"
        lines.append(f"| `{label}` | {row['ours']} | {row['n_cell']} | {row['gait']} | {claims} |")
    return "\n".join(lines)


_BEST_RUN_FIGURES = ("phases", "pca", "weights", "phase_differences")


def _figure_links(preset: str, docs: pathlib.Path, group: str | None) -> list[str]:
    """Markdown images of the figures of `preset` that exist, from its page in DOCS/results/."""
    shared = docs / "figures"
    names = [f"learning_curves_{group}.png"] if group else []
    names.append(f"learning_curves_{ABLATIONS[0]}_{preset}.png")
    for kind in _BEST_RUN_FIGURES:
        names += sorted(f.name for f in shared.glob(f"{kind}_{preset}_seed*.png"))
    if preset.startswith("step-"):
        names += ["step_sweep.png", f"step_sweep_ablations_{preset}.png"]
    links = [f"figures/{preset}_learning_curves.png"] + [f"../figures/{n}" for n in names]
    return [f"![{pathlib.PurePosixPath(a).stem}]({a})" for a in links if (docs / "results" / a).exists()]


def preset_page(
    preset: str,
    row: dict,
    infos: list[RunInfo],
    ablations: dict[str, list[RunInfo]],
    ablations_training: dict[str, list[RunInfo]],
    docs: pathlib.Path,
    command: str,
    summary: dict | None = None,
) -> str:
    """The markdown of DOCS/results/<preset>.md; `summary` (`summarize`'s) adds the table of
    every quantity of the preset and of its ablations."""
    paper = PAPER.get(preset, {})
    group = next((k for k, _, presets, _ in GROUPS if preset in presets), None)
    held = sum(bool(c["holds"]) for c in row["claims"])
    count = f" ({held} of {len(row['claims'])} claims hold)" if row["claims"] and row["n"] else ""
    trials = PAPER_TRIALS.get(preset)
    md = [
        f"# `{preset}` (generated)",
        "",
        f"[All experiments](README.md). Written by `{command}`; do not edit by hand.",
        "",
        f"**Reproduced: {row['reproduced']}**{count}. The rule is `sensecpg_mj/reproduction/paper.py` (CLAIMS).",
        "",
        "## The paper",
        "",
        f"{paper.get('source', '—')}; " + (f"{trials} trained controllers." if trials else "one controller described."),
        "",
        f"> {paper.get('quote', '')}",
        "",
        "## Claims",
        "",
        _claims_table(row),
        "",
        "## Runs",
        "",
        f"Evaluated seeds: {', '.join(map(str, row['seeds'])) or 'none'}"
        + (
            f"; {infos[0].config['epochs']} epochs planned (the paper's preset: {infos[0].config['preset']['epochs']})."
            if infos
            else "."
        ),
        "",
        _training_table(row),
        "",
    ]
    shown = {preset: infos, **ablations}
    for key in (group, ABLATIONS[0]):
        g = (summary or {}).get(key, {})
        mine = {k: v for k, v in g.get("presets", {}).items() if k == preset or k in ablations}
        if mine:
            title = "All quantities" + (" of its ablations" if key == ABLATIONS[0] else "") + ", mean ± std over seeds"
            md += [group_table(key, {"title": title, "presets": mine}), ""]
    if any(i.metrics for v in shown.values() for i in v):
        md += [learning_table(shown)[0], ""]
    if any(shown.values()):
        md += [evaluation_table(shown)[0], ""]
    stable = sweep_table(shown)[0]
    if stable:
        md += [stable, ""]
    if ablations or ablations_training:
        md += [
            f"## Ablations of `{preset}`",
            "",
            "Runs of this preset with settings changed: not the paper's experiment, so no row of the results "
            "table; judged here by its claims for comparison only (their runs are in the tables above).",
            "",
            _ablation_table(preset, ablations, ablations_training),
            "",
        ]
    figs = _figure_links(preset, docs, group)
    md += ["## Figures", ""] + (figs or ["None drawn yet."]) + [""]
    return "\n".join(md)
