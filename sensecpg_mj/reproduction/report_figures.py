"""The report's figures, drawn from the runs of `runs` with `sensecpg_mj.analysis.figures`.

Learning curves per group of experiments (and per changed preset, for the ablations),
the best runs' phase heatmaps, PCA, weight matrices and phase differences, each run
folder's own figures where missing, the step sweeps (Fig. 7), the snapshot strips of
`sensecpg_mj.analysis.strips` where that module is there, and each experiment's learning
curves for its page. A run without evaluation.npz is evaluated again from its mu
(deterministic) only to draw its figures. `report.figures` draws them all.
"""

from __future__ import annotations

import pathlib

from sensecpg_mj.reproduction.runs import ABLATIONS, RunInfo, _groups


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


def _strip_figures(runs: dict[str, list[RunInfo]], out: pathlib.Path, log) -> list[pathlib.Path]:
    """The snapshot strips, if `sensecpg_mj.analysis.strips` can be imported; else none."""
    try:
        from sensecpg_mj.analysis.strips import draw_strips
    except ModuleNotFoundError as e:
        if e.name != "sensecpg_mj.analysis.strips":  # the module is there, a library it needs is not
            log(f"  snapshot strips skipped: {e}")
        return []
    return list(draw_strips(runs, out, log))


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


def _preset_learning_figure(preset, infos, training, out: pathlib.Path) -> pathlib.Path | None:
    """DOCS/results/figures/<preset>_learning_curves.png: the evaluated runs' learning
    curves (the runs in training's, while none is evaluated); an old one goes without runs."""
    from sensecpg_mj.analysis import figures as F

    path = out / f"{preset}_learning_curves.png"
    rr = [i.run for i in (infos or training) if i.metrics]
    if not rr:
        path.unlink(missing_ok=True)
        return None
    state = "" if infos else " (in training)"
    title = f"{preset}{state}: learning curves\nsmoothed over {F.SMOOTH_EPOCHS} epochs; band: ± std over seeds"
    return F.learning_curves(rr, path, title=title)
