"""The paper's kinds of figures from run folders, as PNG files (matplotlib).

* learning curves, mean +- std over the runs of each experiment (Fig. 3);
* the phase heatmap 1 - cos(phi) of the RTTS oscillators over time and segment (Fig. 5);
* feedback-weight magnitudes sqrt(W_cos^2 + W_sin^2), sensors labelled (Figs. 11-14);
* the phase differences of neighbouring RTTS oscillators over time (Fig. 15);
* the PCA trajectory of the body state, link lengths and bending angles (Fig. 10).
"""

from __future__ import annotations

import collections
import io
import pathlib
import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from sensecpg_mj.controllers import make_controller  # noqa: E402
from sensecpg_mj.task import TaskSpec  # noqa: E402
from sensecpg_mj.training.run import RunFolder  # noqa: E402

__all__ = [
    "break_wraps",
    "learning_curves",
    "phase_heatmap",
    "heatmap_window",
    "HEATMAP_CYCLES",
    "weight_heatmap",
    "phase_differences",
    "pca_trajectory",
    "body_state",
    "step_sweep",
    "plot_runs",
    "compact_png",
    "fit_title",
    "SMOOTH_EPOCHS",
]

SMOOTH_EPOCHS = 20  # "Curves are smoothed over every 20 epochs" (Fig. 3)


def _smooth(y: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or len(y) < 2:
        return y
    k = min(k, len(y))
    c = np.cumsum(np.insert(y, 0, 0.0))
    out = np.empty_like(y, dtype=float)
    for i in range(len(y)):  # trailing mean over up to k epochs
        lo = max(0, i + 1 - k)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def learning_curves(
    runs: list[RunFolder], path, smooth: int = SMOOTH_EPOCHS, key: str = "mean", title: str | None = None
) -> pathlib.Path:
    """Mean +- std over runs of each experiment of the per-epoch `key` reward."""
    groups = collections.defaultdict(list)
    for run in runs:
        rows = run.read_metrics()
        if rows:
            groups[_label(run.read_config())].append(np.array([r[key] for r in rows]))
    if not groups:
        raise ValueError("no run has any metrics yet")
    fig, ax = plt.subplots(figsize=(7, 4.2))
    longest = max(min(len(c) for c in curves) for curves in groups.values())
    window = min(smooth, longest)  # the smoothing that the curves actually got
    for name, curves in sorted(groups.items()):
        n = min(len(c) for c in curves)
        y = np.stack([_smooth(c[:n], smooth) for c in curves])
        m = y.mean(axis=0)
        s = y.std(axis=0, ddof=1) if len(y) > 1 else np.zeros_like(m)  # sample std, as the tables
        x = np.arange(1, n + 1)
        (line,) = ax.plot(x, m, label=f"{name} ({len(curves)} run{'s' if len(curves) > 1 else ''})")
        ax.fill_between(x, m - s, m + s, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_xlabel("epoch")
    ax.set_ylabel(f"{key} episodic reward (m)")
    smoothed = f"smoothed over {window} epochs" if window > 1 else "not smoothed"
    ax.set_title(
        fit_title(title or f"learning curves, {smoothed}; band = +- std over runs", fig, fontsize=10), fontsize=10
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fit_title(title: str, fig, fontsize: float) -> str:
    """`title` with each of its lines wrapped at word boundaries so that it fits the
    width of `fig` (a long table caption would otherwise be cut off at both sides)."""
    per_line = max(20, int(fig.get_figwidth() * 72 / (0.6 * fontsize)))  # a character is ~0.6 em wide
    return "\n".join(textwrap.fill(line, per_line) or line for line in title.splitlines())


def _label(config: dict) -> str:
    from sensecpg_mj.training.trainer import run_label

    return run_label(config)


HEATMAP_CYCLES = 80
"""The phase heatmap shows at most this many gait cycles: at 120 dpi that leaves about nine
pixels a cycle. A 100 s record of a 2 Hz gait (200 cycles) would be a grey blur."""


def heatmap_window(phases: np.ndarray, n_rtts: int, cycles: int = HEATMAP_CYCLES) -> int:
    """How many leading samples of the record the phase heatmap draws: all of them, or, when
    the RTTS oscillators turn more than `cycles` times on average, those up to the time they
    have turned `cycles` times. The window starts at the episode's start, so it keeps what
    the paper's Fig. 5 reads off: the oscillators start in phase and the diagonal bands of
    bending form as time goes on."""
    phases = np.asarray(phases, dtype=float)
    turns = (phases[:, :n_rtts] - phases[:1, :n_rtts]).mean(axis=1) / (2 * np.pi)
    over = np.flatnonzero(turns > cycles)
    return int(over[0]) if over.size else len(phases)


def phase_heatmap(run: RunFolder, path) -> pathlib.Path:
    ev, spec = run.load_arrays("evaluation.npz"), _spec(run)
    nr = spec.config.body.n_rtts
    k = max(2, heatmap_window(ev["phases"], nr))
    time = ev["time"][:k]
    v = 1.0 - np.cos(ev["phases"][:k, :nr].astype(float))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    im = ax.imshow(
        v.T, aspect="auto", origin="lower", cmap="Greens", vmin=0, vmax=2, extent=[time[0], time[-1], 0.5, nr + 0.5]
    )
    if nr <= 20:
        ax.set_yticks(range(1, nr + 1))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("RTTS of segment")
    title = r"$1 - \cos\phi_{seg,i}$ (dark: bending, white: warping)"
    if k < len(ev["time"]):
        title += f"\nthe first {HEATMAP_CYCLES} gait cycles ({time[-1] - time[0]:.1f} s of {ev['time'][-1]:.0f} s)"
    ax.set_title(title)
    fig.colorbar(im, ax=ax)
    return _save(fig, path)


def weight_heatmap(run: RunFolder, path, theta: np.ndarray | None = None) -> pathlib.Path:
    """sqrt(W_cos^2 + W_sin^2) of the final mu (or `theta`); |kappa| for Kuramoto."""
    config, spec = run.read_config(), _spec(run)
    ctrl = make_controller(config["controller"], spec)
    if theta is None:
        from sensecpg_mj.training.evaluate import final_mu

        theta = run.load_arrays("evaluation.npz")["theta"] if run.file("evaluation.npz").exists() else final_mu(run)[0]
    parts = ctrl.unflatten(theta)
    b = spec.config.body
    rows = [f"seg{i}" for i in range(1, b.n_segments - 1)] + [f"grip{j}" for j in range(b.n_segments)]
    if "W_cos" in parts:
        mag = np.hypot(parts["W_cos"], parts["W_sin"])
        cols, title = spec.sensor_names, r"$\sqrt{W_{cos}^2 + W_{sin}^2}$"
    elif "W" in parts:  # the RL baselines' tanh(W F + b): rows f_cos of every oscillator, then f_sin
        n = len(rows)
        mag = np.hypot(parts["W"][:n], parts["W"][n:])
        cols, title = spec.sensor_names, r"$\sqrt{W_{cos}^2 + W_{sin}^2}$ (inside tanh)"
    else:
        mag, cols, title = np.abs(parts["kappa"]), rows, r"$|\kappa_{ij}|$"
    big = len(rows) > 20
    fig, ax = plt.subplots(
        figsize=(max(6, 0.35 * len(cols)) if not big else 10, max(3, 0.3 * len(rows)) if not big else 8)
    )
    im = ax.imshow(mag, aspect="auto", cmap="viridis")
    if not big:
        ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=7)
        ax.set_yticks(range(len(rows)), [rf"$\phi_{{{r}}}$" for r in rows], fontsize=7)
    ax.set_xlabel("oscillator j" if "kappa" in parts else "sensor")
    ax.set_ylabel("oscillator")
    ax.set_title(f"{title}: {config['preset']['name']}")
    fig.colorbar(im, ax=ax)
    return _save(fig, path)


def break_wraps(d: np.ndarray) -> np.ndarray:
    """A wrapped angle in (-pi, pi] with NaN where it jumps by more than pi from one sample
    to the next (a wrap), so that a plotted line breaks there instead of drawing a
    full-height stroke."""
    d = np.asarray(d, dtype=float).copy()
    d[1:][np.abs(np.diff(d)) > np.pi] = np.nan
    return d


def phase_differences(run: RunFolder, path) -> pathlib.Path:
    ev, spec = run.load_arrays("evaluation.npz"), _spec(run)
    nr = spec.config.body.n_rtts
    ph = ev["phases"][:, :nr].astype(float)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for i in range(nr - 1):
        d = break_wraps(np.angle(np.exp(1j * (ph[:, i + 1] - ph[:, i]))))
        ax.plot(ev["time"], d, lw=0.8, label=rf"$\phi_{{seg,{i + 2}}} - \phi_{{seg,{i + 1}}}$")
    if spec.config.terrain.kind == "step":
        x = ev["positions"][:, -1, 0]
        hit = np.flatnonzero(x >= spec.config.terrain.step_x - 0.002)
        if hit.size:
            ax.axvline(ev["time"][hit[0]], color="g", ls="--", lw=1, label="head at the step")
    ax.set_ylim(-np.pi, np.pi)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("phase difference (rad)")
    ax.legend(fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def step_sweep(sweeps: dict[str, list[dict]], path, trained_height: float, step_x: float) -> pathlib.Path:
    """Fig. 7: distance in 100 s against step height, mean +- std over runs, per method.
    sweeps: method label -> the step_sweep.json contents of its runs."""
    fig, ax = plt.subplots(figsize=(7, 4))
    labels = sorted(sweeps)
    heights = sorted({r["step_height_m"] for v in sweeps.values() for s in v for r in s["rows"]})
    width = 0.8 / max(1, len(labels))
    for k, label in enumerate(labels):
        d = np.array(
            [
                [next((r["displacement_m"] for r in s["rows"] if r["step_height_m"] == h), np.nan) for h in heights]
                for s in sweeps[label]
            ]
        )
        x = np.arange(len(heights)) + (k - (len(labels) - 1) / 2) * width
        ax.bar(
            x,
            np.nanmean(d, axis=0),
            width,
            yerr=np.nanstd(d, axis=0, ddof=1) if len(d) > 1 else None,
            capsize=2,
            label=f"{label} ({len(d)} run{'s' if len(d) > 1 else ''})",
        )
    ax.set_xticks(range(len(heights)), [f"{h * 100:.1f}" for h in heights])
    ax.axhline(step_x, color="k", ls="--", lw=1, label=f"position of the step ({step_x:g} m)")
    ax.set_xlabel(f"step height (cm); trained on {trained_height * 100:g} cm")
    ax.set_ylabel("distance in 100 s (m)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)


def body_state(positions: np.ndarray) -> np.ndarray:
    """(T, 2N-3): the N-1 link lengths and N-2 bending angles (Fig. 10's seven values)."""
    d = np.diff(positions, axis=1)
    lengths = np.linalg.norm(d, axis=2)
    ang = np.arctan2(d[..., 1], d[..., 0])
    bend = np.angle(np.exp(1j * (ang[:, :-1] - ang[:, 1:])))
    return np.concatenate([lengths, bend], axis=1)


def pca_trajectory(run: RunFolder, path) -> pathlib.Path:
    ev = run.load_arrays("evaluation.npz")
    x = body_state(ev["positions"].astype(float))
    x = (x - x.mean(axis=0)) / np.maximum(x.std(axis=0), 1e-12)
    _, _, vt = np.linalg.svd(x, full_matrices=False)
    y = x @ vt[:3].T
    fig = plt.figure(figsize=(5.5, 5))
    ax = fig.add_subplot(projection="3d")
    t = np.linspace(0, 1, len(y))
    colors = plt.cm.coolwarm_r(t)
    for k in range(len(y) - 1):
        ax.plot(y[k : k + 2, 0], y[k : k + 2, 1], y[k : k + 2, 2], color=colors[k], lw=0.6)
    ax.scatter(*y[0], marker="*", s=120, color="g")
    explained = np.linalg.svd(x, compute_uv=False) ** 2
    explained = explained / explained.sum()
    for k, setter in enumerate((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel)):
        setter(f"PC{k + 1} ({100 * explained[k]:.0f} % of the variance)", fontsize=8)
    ax.set_title(
        "body state (link lengths, bending angles), standardized\n(green star: start; red to blue: time)", fontsize=9
    )
    return _save(fig, path)


def plot_runs(paths, out) -> list[pathlib.Path]:
    """Every figure for the given runs: learning curves of all, the rest of each."""
    from sensecpg_mj.training.run import iter_runs

    runs = iter_runs(paths)
    if not runs:
        raise ValueError(f"no run folders (with a config.json) in {', '.join(map(str, paths))}")
    out = pathlib.Path(out)
    files = [learning_curves(runs, out / "learning_curves.png")]
    for run in runs:
        if not run.file("evaluation.npz").exists():
            continue
        name = f"{run.read_config()['preset']['name']}_seed{run.read_config()['seed']}"
        files += [
            phase_heatmap(run, out / f"{name}_phases.png"),
            weight_heatmap(run, out / f"{name}_weights.png"),
            phase_differences(run, out / f"{name}_phase_differences.png"),
            pca_trajectory(run, out / f"{name}_pca.png"),
        ]
    return files


def _spec(run: RunFolder) -> TaskSpec:
    return TaskSpec.from_dict(run.read_config()["task"])


PNG_COLOURS = 256  # a palette PNG: half the bytes of matplotlib's RGBA one (docs/DECISIONS.md)


def compact_png(source, path) -> pathlib.Path:
    """Write the image in `source` (a path or a file object) to `path` as a PNG of
    PNG_COLOURS colours. The committed run folders hold five figures each, and the
    reproduction must stay under about 30 MB: on these plots (white background, one
    colormap, text) the palette costs no visible detail and halves the size."""
    with Image.open(source) as image:
        palette = image.convert("RGB").quantize(PNG_COLOURS, method=Image.Quantize.MEDIANCUT)
    palette.save(path, format="PNG", optimize=True)
    return pathlib.Path(path)


def _save(fig, path) -> pathlib.Path:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    if path.suffix.lower() == ".png":
        buffer = io.BytesIO()
        fig.savefig(buffer, dpi=120, format="png")
        buffer.seek(0)
        compact_png(buffer, path)
    else:  # another format matplotlib knows (pdf, svg, ...), as it writes it
        fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
