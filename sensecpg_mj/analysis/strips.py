"""Snapshot strips of gaits, like the paper's Figs. 4, 6, 8 and 9, drawn from committed runs.

A strip is a few frames of one window of a run's evaluation episode, side by side
(`sensecpg_mj.render.snapshot_strip`): one gait cycle of a steady gait, or the climb over
the step's edge. `gait_window` picks the window from the run's evaluation record,
`gait_strip` draws one run's strip and `draw_strips` the report's four strips from the
best runs that show each gait:

    strip_inching.png   the best crawl-sense seed whose gait is inching (Fig. 8b, 9a)
    strip_crawling.png  the best crawling run of the first experiment in CRAWLING_PRESETS
                        that has one (Fig. 8a; Fig. 4's many segments come first)
    strip_step.png      the best step-sense seed that climbed the step (Fig. 6)
    strip_ceiling.png   the best ceiling seed that did not fall off (Fig. 9b)
"""

from __future__ import annotations

import math
import pathlib
from typing import TYPE_CHECKING, Callable

import numpy as np

from sensecpg_mj.task import TaskSpec
from sensecpg_mj.training.run import RunError, RunFolder

if TYPE_CHECKING:
    from sensecpg_mj.reproduction.report import RunInfo

__all__ = [
    "KINDS",
    "STEADY_KINDS",
    "DEFAULT_CYCLE_S",
    "CRAWLING_PRESETS",
    "gait_window",
    "gait_strip",
    "draw_strips",
]

STEADY_KINDS = ("inching", "crawling", "ceiling")
"""Strips of a steady gait: one gait cycle."""
KINDS = STEADY_KINDS + ("step",)
"""Every kind of strip; "step" is the climb over the step's edge."""
DEFAULT_CYCLE_S = 2.0
"""The cycle of a steady gait, s, where the report gives no gait frequency."""
CRAWLING_PRESETS = (
    "crawl40-sense",
    "crawl80-sense",
    "condition-a",
    "crawl-sense",
    "condition-b",
    "ground",
)
"""Where the crawling strip comes from, in order of preference: the many-segment bodies
of Fig. 4, condition A of Fig. 8a, then the 5-segment experiments. The first of these with
a crawling run gives its best one (rewards are not compared across experiments: condition
A's body covers several times crawl-sense's distance)."""


def _cycle(report: dict | None) -> float:
    """One gait cycle, s: 1 / the report's gait frequency, or DEFAULT_CYCLE_S without one."""
    f = (report or {}).get("gait_frequency_hz")
    if f is None or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0:
        return DEFAULT_CYCLE_S
    return 1.0 / float(f)


def _last_valid_time(record: dict, report: dict | None) -> float:
    """The last time of the record at which the body is still on the substrate and the
    physics sound: the record's end, or the report's fall or divergence time, or the last
    sample whose positions are all finite, whichever comes first."""
    t = np.asarray(record["time"], dtype=float)
    pos = np.asarray(record["positions"], dtype=float)
    finite = np.isfinite(pos.reshape(len(pos), -1)).all(axis=1)
    if not finite.any():
        raise ValueError("the record holds no finite positions")
    end = float(t[np.flatnonzero(finite)[-1]])
    report = report or {}
    if report.get("fell") and report.get("time_on_substrate_s") is not None:
        end = min(end, float(report["time_on_substrate_s"]))
    if report.get("diverged") and report.get("diverged_at_s") is not None:
        end = min(end, float(report["diverged_at_s"]) - float(t[1] - t[0] if len(t) > 1 else 0.0))
    return end


def gait_window(record: dict, report: dict | None, spec: TaskSpec, kind: str) -> tuple[float, float]:
    """(start_s, end_s): the window of a run's evaluation episode that its strip shows.

    `record` is the run's evaluation record (evaluation.npz, one copy: "time" (T,) and
    "positions" (T, N, 2), x and z of each segment's centre, segment 0 the tail and N - 1
    the head); `report` its report.json (or None); `spec` the run's task.

    Steady gaits (kind "inching", "crawling" or "ceiling"): the last full gait cycle of
    the episode, [end - 1 / f, end], with f the report's `gait_frequency_hz`
    (DEFAULT_CYCLE_S, 2 s, where it has none) and end the record's last time, or earlier
    where the body fell off (the report's `time_on_substrate_s`), the physics diverged
    (`diverged_at_s`) or the positions stop being finite. The end of the episode is past
    the transient while the oscillators entrain (the report's frequency itself is measured
    over the second half). ValueError if the record is shorter than that cycle.

    The step (kind "step"): the climb over the step's edge, from the first sample at which
    the head's centre is at or past the terrain's step_x to the first sample, from then
    on, at which the tail's (segment 0's) is. ValueError if the body never climbs (the
    head never reaches the edge, or the tail never follows it), or if the task has no step.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown strip kind {kind!r}; the kinds are {', '.join(KINDS)}")
    terrain = spec.config.terrain
    if kind == "step" and terrain.kind != "step":
        raise ValueError(f"a step strip needs a task with a step, but {spec.name}'s terrain is {terrain.kind!r}")
    if kind == "ceiling" and terrain.kind != "ceiling":
        raise ValueError(f"a ceiling strip needs the ceiling task, but {spec.name}'s terrain is {terrain.kind!r}")
    t = np.asarray(record["time"], dtype=float)
    pos = np.asarray(record["positions"], dtype=float)
    if t.ndim != 1 or len(t) < 2 or pos.ndim != 3 or pos.shape[0] != len(t) or pos.shape[2] != 2:
        raise ValueError(
            f"the record needs time (T,) and positions (T, N, 2) with T >= 2, got {t.shape} and {pos.shape}"
        )
    if kind == "step":
        head, tail = pos[:, -1, 0], pos[:, 0, 0]
        up = np.flatnonzero(head >= terrain.step_x)
        if not len(up):
            raise ValueError(
                f"the body never climbs the step: its head never reaches the edge at x = {terrain.step_x:g} m "
                f"(it gets to {np.nanmax(head):.3f} m)"
            )
        k0 = int(up[0])
        over = np.flatnonzero(tail[k0:] >= terrain.step_x)
        if not len(over):
            raise ValueError(
                f"the body never climbs the step: its head passes the edge at x = {terrain.step_x:g} m "
                f"at {t[k0]:g} s, but its tail never follows (it gets to {np.nanmax(tail):.3f} m)"
            )
        k1 = k0 + int(over[0])
        if k1 == k0:  # the whole body is past the edge at once: show the next sample too
            k1 = min(k0 + 1, len(t) - 1)
        return float(t[k0]), float(t[k1])
    cycle = _cycle(report)
    end = _last_valid_time(record, report)
    start = end - cycle
    if start < t[0] - 1e-9:
        raise ValueError(
            f"the record covers {t[0]:g}-{end:g} s, less than one gait cycle ({cycle:.3f} s); evaluate a longer episode"
        )
    return max(float(start), float(t[0])), float(end)


def _record_name(config: dict, seconds: float | None) -> str:
    """The record `evaluate(..., seconds, write="record")` writes: evaluation.npz for the
    run's own evaluation length, evaluation_<s>s.npz for another."""
    from sensecpg_mj.training.evaluate import evaluation_spec

    spec = evaluation_spec(config, seconds)
    own = evaluation_spec(config).time_limit
    return "evaluation.npz" if spec.time_limit == own else f"evaluation_{spec.time_limit:g}s.npz"


def gait_strip(
    run: RunFolder,
    path: str | pathlib.Path,
    kind: str,
    frames: int = 6,
    *,
    seconds: float | None = None,
    width: int = 320,
    height: int = 200,
) -> pathlib.Path:
    """Draw the strip of one run: `frames` snapshots of `gait_window`'s window, side by side,
    `width` x `height` pixels each, into the PNG `path`; returns it.

    The record is the run's evaluation.npz where it has one; otherwise it is made, like the
    report does, with `evaluate(run, write="record", best_sample=False)`, which writes
    evaluation.npz into the run folder. `seconds` takes an episode of another length
    (evaluation_<s>s.npz, made the same way where missing). The gait frequency comes from
    the episode just evaluated, or from report.json where the record was already there.
    RunError for a run folder without a run, or without a record and parameters to make one;
    ValueError for an unknown kind or a window the record does not hold.
    """
    from sensecpg_mj.render import snapshot_strip
    from sensecpg_mj.training.evaluate import evaluate, evaluation_spec

    if kind not in KINDS:
        raise ValueError(f"unknown strip kind {kind!r}; the kinds are {', '.join(KINDS)}")
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
        raise ValueError(f"frames must be a positive whole number, got {frames!r}")
    run = run if isinstance(run, RunFolder) else RunFolder(run)
    config = run.read_config()  # RunError where the folder holds no run
    name = _record_name(config, seconds)
    if run.file(name).exists():
        report = None
        if run.file("report.json").exists():
            import json

            report = json.loads(run.file("report.json").read_text())
    else:
        if not (run.file("checkpoint.npz").exists() or run.file("mu.npz").exists()):
            raise RunError(
                f"{run.path} holds no {name} and no parameters (checkpoint.npz or mu.npz) to evaluate: "
                f"there is no episode to draw"
            )
        report = evaluate(run, seconds=seconds, write="record", best_sample=False)
    record = run.load_arrays(name)
    spec = evaluation_spec(config, float(record["time"][-1]))
    start, end = gait_window(record, report, spec, kind)
    return snapshot_strip(
        spec,
        {"time": record["time"], "qpos": record["qpos"][:, None], "gripping": record["gripping"][:, None]},
        path,
        start=start,
        end=end,
        frames=int(frames),
        width=width,
        height=height,
    )


def _qualifying(runs: dict[str, list[RunInfo]], presets, test) -> list[RunInfo]:
    """The runs of `presets` whose report passes `test`, best (largest episode_reward) first."""
    found = [
        i
        for p in presets
        for i in runs.get(p, [])
        if i.report is not None and i.report.get("episode_reward") is not None and test(i.report)
    ]
    return sorted(found, key=lambda i: -float(i.report["episode_reward"]))


def _choices(runs: dict[str, list[RunInfo]]) -> list[tuple[str, str, list[RunInfo], str]]:
    """(file, kind, candidates best first, why none) of each strip of the report."""
    crawling: list[RunInfo] = []
    for p in CRAWLING_PRESETS:
        crawling = _qualifying(runs, [p], lambda r: r.get("gait_type") == "crawling")
        if crawling:
            break
    return [
        (
            "strip_inching.png",
            "inching",
            _qualifying(runs, ["crawl-sense"], lambda r: r.get("gait_type") == "inching"),
            "no evaluated crawl-sense run inches",
        ),
        (
            "strip_crawling.png",
            "crawling",
            crawling,
            f"no evaluated run of {', '.join(CRAWLING_PRESETS)} crawls",
        ),
        (
            "strip_step.png",
            "step",
            _qualifying(runs, ["step-sense"], lambda r: r.get("climbed_step") is True),
            "no evaluated step-sense run climbed the step",
        ),
        (
            "strip_ceiling.png",
            "ceiling",
            _qualifying(runs, ["ceiling"], lambda r: r.get("fell") is False),
            "no evaluated ceiling run stayed on the ceiling",
        ),
    ]


def draw_strips(
    runs: dict[str, list[RunInfo]], out: pathlib.Path, log: Callable[[str], None] = lambda s: None
) -> list[pathlib.Path]:
    """The report's snapshot strips, into `out` (see the module's docstring for which run
    each shows; "best" is the largest report["episode_reward"]). A strip no run qualifies
    for is skipped and the reason logged; where the best run cannot be drawn (no record
    nor parameters, or a window its record does not hold) the next best is tried. Nothing
    in `out` is removed. Returns the strips drawn."""
    out = pathlib.Path(out)
    drawn: list[pathlib.Path] = []
    for file, kind, candidates, why in _choices(runs):
        if not candidates:
            log(f"  {out / file}: skipped, {why}")
            continue
        for info in candidates:
            label = f"{info.preset} seed {info.config['seed']}"
            try:
                path = gait_strip(info.run, out / file, kind)
            except (RunError, ValueError) as e:
                log(f"  {out / file}: {label} cannot be drawn ({e})")
                continue
            log(f"  {path} ({label})")
            drawn.append(path)
            break
        else:
            log(f"  {out / file}: skipped, none of the {len(candidates)} qualifying runs could be drawn")
    return drawn
