"""`sensecpg report RESULTS --out DOCS`: every table and figure of the reproduction.

It reads the run folders under RESULTS (config.json, metrics.csv, report.json,
step_sweep.json, and mu.npz / best.npz for the figures) and writes

    DOCS/results/README.md        the index: the results table (one row per experiment of
                                  the paper, and Fig. 3's ranking: the paper's figure and
                                  numbers, this project's mean +- std over n seeds, the
                                  gaits, reproduced yes / partly / no by the rule of
                                  `paper.py`), links to every page and figure
    DOCS/results/<preset>.md      one page per experiment of the paper: the paper's
                                  sentences and numbers, its claims one by one (paper,
                                  ours, holds), its runs seed by seed (learning,
                                  evaluation, step sweep), its runs in training, and the
                                  ablations of the preset (runs of it with settings
                                  changed: they are listed on the page of the preset they
                                  change, never as rows of the results table)
    DOCS/results/results.json     the same numbers, machine-readable
    DOCS/results/figures/<preset>_learning_curves.png   each experiment's learning curves
    DOCS/figures/*.png            Figs. 3, 5, 7, 10, 11-15 in this project's version (and the
                                  snapshot strips, where `sensecpg_mj.analysis.strips` is there)
    RUN/figures/*.png             each run's own figures (`sensecpg plot RUN`), where missing

and refreshes the tables inside DOCS/REPRODUCTION.md between the markers
`<!-- report:GROUP -->` and `<!-- /report:GROUP -->` (GROUP a key of GROUPS, "ablations",
or "summary" for the results table), so the hand-written account there always sits
beside the current numbers. A run folder with no report.json yet is in training: it is
no seed of the table, which shows it as "in training: epoch K of E". Nothing is trained;
a run without evaluation.npz is evaluated again from its mu (deterministic) only to draw
its figures (`write_report(..., figures=False)` draws none). The DOCS/results.md and
DOCS/results.json of earlier versions are removed.

The parts, each its own module of `sensecpg_mj.reproduction`, data flowing one way:
`runs` reads the run folders (`scan`, `collect`, `RunInfo`) and their numbers; `tables`
writes the tables of numbers (`summarize`, `group_table`, the per-run tables);
`verdicts` the results table and its verdicts (`experiment_row`, `ranking_row`,
`results_table`); `pages` the page of each experiment (`preset_page`); `report_figures`
draws the figures. This module ties them together (`figures`, `write_report`) and
re-exports their public names.
"""

from __future__ import annotations

import json
import pathlib
import re
from typing import Callable

from sensecpg_mj.reproduction.paper import EXPERIMENTS, PAPER
from sensecpg_mj.reproduction.pages import preset_page
from sensecpg_mj.reproduction.report_figures import (
    _best_run_figures,
    _learning_figures,
    _preset_learning_figure,
    _run_folder_figures,
    _strip_figures,
    _sweep_figures,
)
from sensecpg_mj.reproduction.runs import (
    ABLATIONS as ABLATIONS,
    FINAL_EPOCHS,
    GROUPS,
    RunInfo,
    _shown,
    collect,
    scan,
)
from sensecpg_mj.reproduction.tables import (
    EARLY_EPOCHS as EARLY_EPOCHS,
    evaluation_table,
    group_table,
    learning as learning,
    learning_table,
    summarize,
    sweep_table,
)
from sensecpg_mj.reproduction.verdicts import (
    RANKING_ROW,
    SUMMARY,
    experiment_row,
    ours_value as ours_value,
    paper_value as paper_value,
    ranking_row,
    results_rows,
    results_table,
    training_note as training_note,
)
from sensecpg_mj.training.run import iter_runs, json_safe

__all__ = [
    "GROUPS",
    "FINAL_EPOCHS",
    "RANKING_ROW",
    "SUMMARY",
    "scan",
    "collect",
    "summarize",
    "figures",
    "experiment_row",
    "ranking_row",
    "results_rows",
    "results_table",
    "preset_page",
    "write_report",
]


def figures(runs: dict[str, list[RunInfo]], out: pathlib.Path, log: Callable[[str], None]) -> list[pathlib.Path]:
    """Every figure of the report: learning curves, the best runs' figures, the step sweeps,
    and the snapshot strips of `sensecpg_mj.analysis.strips.draw_strips` where that module
    is there (without it, none)."""
    out.mkdir(parents=True, exist_ok=True)
    files = _learning_figures(runs, out)
    files += _best_run_figures(runs, out, log)
    _run_folder_figures(runs, log)
    files += _sweep_figures(runs, out)
    return files + _strip_figures(runs, out, log)


_figures = figures  # write_report's `figures` argument hides the function's name there


def _remove_old_report(out: pathlib.Path, log) -> None:
    """DOCS/results.md and DOCS/results.json of earlier versions (now DOCS/results/)."""
    md, js = out / "results.md", out / "results.json"
    if md.exists() and md.read_text().startswith("# Reproduction results (generated)"):
        md.unlink()
        log(f"  removed {md} (now {out / 'results' / 'README.md'})")
    if js.exists():
        try:
            old = json.loads(js.read_text())
        except json.JSONDecodeError:
            return
        if isinstance(old, dict) and "learning" in old and "evaluation" in old:
            js.unlink()
            log(f"  removed {js} (now {out / 'results' / 'results.json'})")


def write_report(results, out, log: Callable[[str], None] = print, figures: bool = True) -> dict:
    """Tables, pages and figures from the runs under `results`, into `out` (see the module's
    docstring); returns the summary, with the results table's rows under "table".
    figures=False draws no figure (and evaluates nothing): the pages link the ones there."""
    results, out = pathlib.Path(results), pathlib.Path(out)
    if not results.is_dir() or not iter_runs([results]):
        raise ValueError(
            f"no run folders (with a config.json) under {results}; train some with "
            f"`sensecpg reproduce` or `sensecpg train`"
        )
    runs, training = scan(results, log)
    summary = summarize(runs)
    pages_dir = out / "results"
    pages_dir.mkdir(parents=True, exist_ok=True)
    figs = _figures(runs, out / "figures", log) if figures and runs else []
    preset_figs = []
    if figures:
        for p in EXPERIMENTS:
            f = _preset_learning_figure(p, runs.get(p, []), training.get(p, []), pages_dir / "figures")
            preset_figs += [f] if f else []
    rows = results_rows(runs, training, results)
    command = f"sensecpg report {_shown(results)} --out {_shown(out)}"

    # the pages: one per experiment, its ablations on it
    def ablations_of(found: dict[str, list[RunInfo]], base: str) -> dict[str, list[RunInfo]]:
        return {k: v for k, v in sorted(found.items()) if k != base and v[0].base == base}

    pages = {}
    for row in rows:
        p = row["experiment"]
        if p in PAPER:
            pages[p] = pages_dir / f"{p}.md"
            abl, abl_tr = ablations_of(runs, p), ablations_of(training, p)
            pages[p].write_text(preset_page(p, row, runs.get(p, []), abl, abl_tr, out, command, summary))
    others = sorted({k for found in (runs, training) for k, v in found.items() if v[0].base not in PAPER})

    # the index
    table = results_table(rows, link=lambda p: f"{p}.md")
    idx = [
        "# Reproduction results (generated)",
        "",
        f"Written by `{command}` from the run folders in `{_shown(results)}/`; do not edit by hand. The account "
        "of what these numbers mean, and of every difference from the paper, is in "
        + ("[REPRODUCTION.md](../REPRODUCTION.md)." if (out / "REPRODUCTION.md").exists() else "REPRODUCTION.md."),
        "",
        table,
        "## Experiments",
        "",
    ]
    for p, page in pages.items():
        abl = sorted(set(ablations_of(runs, p)) | set(ablations_of(training, p)))
        extra = f" (and its ablations: {', '.join(f'`{a}`' for a in abl)})" if abl else ""
        idx.append(f"- [`{p}`]({page.name}): {PAPER[p].get('figure', '')}{extra}")
    if others:
        idx += ["", "Other runs (no experiment of the paper): " + ", ".join(f"`{o}`" for o in others)]
    shared = sorted((out / "figures").glob("*.png")) if (out / "figures").is_dir() else []
    if shared:
        idx += [
            "",
            "## Figures",
            "",
            "All experiments' figures (Figs. 3, 5, 7, 10, 11-15 in this project's version):",
            "",
        ]
        idx += [f"- [{f.stem}](../figures/{f.name})" for f in shared]
    idx += ["", "The numbers of these pages, machine-readable: [results.json](results.json).", ""]
    (pages_dir / "README.md").write_text("\n".join(idx))

    ltable, ldata = learning_table(runs)
    etable, edata = evaluation_table(runs)
    stable, sdata = sweep_table(runs)
    data = {**summary, "learning": ldata, "evaluation": edata, "sweeps": sdata, "table": rows}
    (pages_dir / "results.json").write_text(
        json.dumps(json_safe(data), indent=2, sort_keys=True, allow_nan=False) + "\n"
    )
    _remove_old_report(out, log)

    tables = {key: group_table(key, g) for key, g in summary.items()}
    tables[SUMMARY] = results_table(rows, link=lambda p: f"results/{p}.md")
    repro = out / "REPRODUCTION.md"
    if repro.exists():
        text = repro.read_text()
        for key, tbl in tables.items():
            text = re.sub(
                rf"(<!-- report:{re.escape(key)} -->\n).*?(<!-- /report:{re.escape(key)} -->)",
                lambda m, tbl=tbl: m.group(1) + tbl + "\n" + m.group(2),
                text,
                flags=re.S,
            )
        repro.write_text(text)
    n_training = sum(len(v) for v in training.values())
    log(
        f"{pages_dir / 'README.md'}: {sum(len(v) for v in runs.values())} evaluated runs of {len(runs)} "
        f"experiments, {n_training} in training; {len(pages)} pages, {len(figs) + len(preset_figs)} figures"
    )
    summary["table"] = rows
    return summary
