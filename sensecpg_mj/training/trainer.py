"""The training loop: PGPE over a controller, one epoch = one batched rollout.

Each epoch asks PGPE for 2K parameter sets, evaluates all of them at once on the
population engine, tells PGPE the rewards, appends a metrics row and writes the
checkpoint atomically, so a killed run resumes exactly (`--resume` gives the same
metrics as an uninterrupted run with the same seed: tests/test_training.py).
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import threading
import time
from typing import Callable

import numpy as np

from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import PHYSICS
from sensecpg_mj import pgpe as pgpe_lib
from sensecpg_mj.pgpe import PGPE
from sensecpg_mj.task import TASK_LENGTHS, TaskSpec, task_spec
from sensecpg_mj.training.backends import BACKENDS, make_backend
from sensecpg_mj.training.presets import Preset, get_preset
from sensecpg_mj.training.run import RunError, RunFolder, prepare_folder, summary_line, versions

__all__ = [
    "TrainSettings",
    "train",
    "Interrupted",
    "AllDiverged",
    "default_out",
    "build",
    "run_label",
    "resume_command",
    "saved_numerics",
    "check_settings",
    "memory_needed",
    "SETTING_RANGES",
]


class Interrupted(KeyboardInterrupt):
    """Training was stopped with Ctrl-C; the last completed epoch is saved."""

    def __init__(self, run: RunFolder, epoch: int, command: str = "train", resume: str | None = None):
        resume = resume or f"sensecpg {command} ... --out {run.path} --resume"
        super().__init__(
            f"interrupted after epoch {epoch}; the checkpoint in {run.path} is saved: continue with `{resume}`"
        )
        self.run, self.epoch = run, epoch


@dataclasses.dataclass
class TrainSettings:
    """What `sensecpg train` takes; None means the preset's or the paper's default."""

    experiment: str
    epochs: int | None = None
    pairs: int = pgpe_lib.PAIRS
    seed: int = 0
    out: str | None = None
    threads: int | None = None
    resume: bool = False
    force: bool = False
    video: bool = False
    video_seconds: float | None = None
    """With `video`: render only the first this many seconds (video_<S>s.mp4)."""
    evaluate: bool = True
    sigma_init: float = pgpe_lib.SIGMA_INIT
    mu_lr: float = pgpe_lib.MU_LR
    sigma_lr: float = pgpe_lib.SIGMA_LR
    baseline_gamma: float = pgpe_lib.BASELINE_GAMMA
    ranking: bool = False
    optimizer: str = "sgd"
    episode_seconds: float | None = None
    eval_seconds: float | None = None
    backend: str = "local"
    physics: str = "mujoco"
    """The engine the episodes run on (`engine.PHYSICS`): MuJoCo, or the compiled point-mass model."""
    address: str | None = None
    workers: int | None = None
    body: dict | None = None
    """Body fields changed from the preset's (an ablation), e.g. {"m_seg": 0.03}."""
    terrain: dict | None = None
    """Terrain fields changed from the preset's, e.g. {"step_height": 0.09}."""
    sim: dict | None = None
    """MuJoCo's numerics and modelling options changed from today's defaults, e.g.
    {"ts_lever": "paper"} (`sensecpg_mj.config.SimOptions`)."""
    fall_penalty: bool | None = None
    """Whether a fall ends the episode with the paper's penalty (None: the task's own)."""


# The settings' allowed ranges, (low, high, low excluded). PGPE clips mu to [-10, 10] and
# sigma to [1e-5, 10], so a rate or an initial sigma beyond 10 would only saturate them; an
# episode shorter than one control step (0.01 s) has no step at all.
SETTING_RANGES = {
    "mu_lr": (0.0, 10.0, False),  # 0: no update, a control
    "sigma_lr": (0.0, 10.0, False),
    "sigma_init": (1e-5, 10.0, False),
    "baseline_gamma": (0.0, 1.0, False),
    "episode_seconds": (0.01, 1.0e5, False),
    "video_seconds": (0.01, 1.0e5, False),
    "eval_seconds": (0.01, 1.0e5, False),
}


def check_settings(s: "TrainSettings") -> None:
    """ValueError, naming the allowed range, for a setting out of it."""
    for name, (lo, hi, lo_open) in SETTING_RANGES.items():
        v = getattr(s, name)
        if v is None:
            continue
        bad = (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not math.isfinite(v)
            or (v <= lo if lo_open else v < lo)
            or v > hi
        )
        if bad:
            flag = "--" + name.replace("_", "-")
            raise ValueError(f"{flag} {v!r} is out of range: allowed {'(' if lo_open else '['}{lo:g}, {hi:g}]")


def memory_needed(spec: TaskSpec, population: int, num_params: int) -> int:
    """Bytes that an epoch of `population` episodes holds at once: one MjData per copy (its
    arena and buffer) and PGPE's samples (the perturbations and the population's parameters)."""
    import mujoco as mj

    model = mj.MjModel.from_xml_string(spec.xml())
    per_copy = int(model.narena) + int(model.nbuffer)
    return population * per_copy + 3 * population * num_params * 8


def _physical_memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def default_out(experiment: str, seed: int) -> pathlib.Path:
    return pathlib.Path("runs") / experiment / f"seed{seed}"


def _config(s: TrainSettings, preset: Preset, spec: TaskSpec, epochs: int) -> dict:
    return {
        "preset": preset.to_dict(),
        "task": spec.to_dict(),
        "controller": preset.controller,
        "epochs": epochs,
        "seed": s.seed,
        "physics": s.physics,
        "eval_seconds": float(s.eval_seconds if s.eval_seconds is not None else preset.eval_seconds),
        "pgpe": {
            "pairs": s.pairs,
            "sigma_init": s.sigma_init,
            "mu_lr": s.mu_lr,
            "sigma_lr": s.sigma_lr,
            "baseline_gamma": s.baseline_gamma,
            "ranking": s.ranking,
            "optimizer": s.optimizer,
        },
        **({"overrides": overrides(s)} if overrides(s) else {}),
        "versions": versions(),
    }


def overrides(s: TrainSettings) -> dict:
    """The body, terrain and sim fields, and the task's fall penalty, that a run changes
    from its preset's ({} for none)."""
    task = {"fall_penalty": s.fall_penalty} if s.fall_penalty is not None else None
    parts = (("body", s.body), ("terrain", s.terrain), ("sim", s.sim), ("task", task))
    return {k: dict(v) for k, v in parts if v}


def _check_overrides(s: TrainSettings, spec: TaskSpec, base: TaskSpec) -> None:
    """An override must change something the task uses."""
    for part, changes in (("body", s.body), ("terrain", s.terrain), ("sim", s.sim)):
        for key, value in (changes or {}).items():
            if getattr(getattr(base.config, part), key) == value:
                raise ValueError(f"--{part} {key}={value} is {s.experiment}'s own value: nothing would change")
            if part == "terrain" and key.startswith("step_") and spec.config.terrain.kind != "step":
                raise ValueError(
                    f"--terrain {key}: {s.experiment} has no step (its terrain is {spec.config.terrain.kind!r})"
                )
    if s.fall_penalty is not None and s.fall_penalty == base.fall_penalty:
        raise ValueError(
            f"--fall-penalty {'on' if s.fall_penalty else 'off'} is {s.experiment}'s own setting: nothing would change"
        )


def _changes(config: dict) -> tuple[dict, dict, float | None, float | None]:
    """What a run's config changes from its preset and the paper's settings: the
    overrides ({"body": {...}, "terrain": {...}, "task": {...}}), PGPE's settings that
    differ from the defaults, and the training and evaluation episodes' lengths where
    they differ from the preset's (else None)."""
    from sensecpg_mj.training.presets import PRESETS

    defaults = TrainSettings("x")
    pgpe = {k: v for k, v in sorted(config.get("pgpe", {}).items()) if getattr(defaults, k, v) != v}
    task = config.get("task", {})
    episode = task.get("time_limit")
    if task.get("name") not in TASK_LENGTHS or episode == TASK_LENGTHS[task["name"]]:
        episode = None
    preset = PRESETS.get(config["preset"]["name"])
    evaluation = config.get("eval_seconds")
    if preset is None or evaluation == preset.eval_seconds:
        evaluation = None
    return config.get("overrides", {}), pgpe, episode, evaluation


def run_label(config: dict) -> str:
    """A run's experiment as the figures and the report name it: the preset, then any
    body or terrain override in [brackets], then what else differs from the paper's
    setting in (parentheses): PGPE's settings, the training episode's length and the
    evaluation's. Runs with the same label are seeds of one experiment."""
    overrides, pgpe, episode, evaluation = _changes(config)
    changed = [
        f"{k}={v if isinstance(v, str) else repr(v)}"  # seg_damping=full, m_seg=0.03
        for part in overrides.values()
        for k, v in sorted(part.items())
    ]
    label = config["preset"]["name"] + (f" [{', '.join(changed)}]" if changed else "")
    other = [f"{k}={v}" for k, v in pgpe.items()]
    if episode is not None:
        other.append(f"episode {episode:g} s")
    if evaluation is not None:
        other.append(f"evaluation {evaluation:g} s")
    return label + (f" ({', '.join(other)})" if other else "")


def saved_numerics(config: dict) -> dict:
    """The MuJoCo options (`SimOptions` fields) of a run's saved task that today's defaults,
    with the run's own overrides, would not give it: what a resume must name to continue the
    run on the numerics it was trained with, after a default changed (0.2.7's lever, Coulomb
    friction and timestep). {} for a run on today's defaults, or a config without a task."""
    from sensecpg_mj.training.presets import PRESETS

    preset = PRESETS.get(config.get("preset", {}).get("name"))
    try:
        saved = TaskSpec.from_dict(config["task"]).to_dict()["config"]["sim"]
    except (KeyError, TypeError, ValueError):
        return {}
    if preset is None:
        return {}
    overrides, _, episode, _ = _changes(config)
    sim = dict(overrides.get("sim", {}))

    def today(extra: dict) -> dict | None:
        try:
            spec = task_spec(
                preset.task,
                time_limit=episode,
                body=overrides.get("body"),
                terrain=overrides.get("terrain"),
                sim={**sim, **extra} or None,
                fall_penalty=overrides.get("task", {}).get("fall_penalty"),
            )
        except ValueError:  # a partial set of options that do not fit together
            return None
        return spec.to_dict()["config"]["sim"]

    base = today({})
    if base is None:
        return {}
    out = {k: v for k, v in saved.items() if k not in sim and base.get(k) != v}
    # drop what follows from the rest (the contacts' and the hold's time constants follow the
    # timestep), so that the command names only what was chosen
    for name in sorted(out, key=lambda k: k != "contact_timeconst"):
        fewer = {k: v for k, v in out.items() if k != name}
        if today(fewer) == saved:
            out = fewer
    return out


def resume_command(config: dict, folder: str | os.PathLike) -> str:
    """The `sensecpg train` command that continues the run of `config` in `folder`: the
    preset, seed and planned epochs, every change of `_changes`, and the numerics of
    `saved_numerics` (--resume requires them to agree). Raises ValueError for a setting the
    command line cannot give."""

    def value(v):
        return str(v).lower() if isinstance(v, bool) else (v if isinstance(v, str) else repr(v))

    overrides, pgpe, episode, evaluation = _changes(config)
    words = [
        "sensecpg",
        "train",
        config["preset"]["name"],
        "--seed",
        str(config["seed"]),
        "--epochs",
        str(config["epochs"]),
    ]
    parts = {**overrides, "sim": {**overrides.get("sim", {}), **saved_numerics(config)}}
    for part in ("body", "terrain", "sim"):
        words += [w for k, v in sorted(parts.get(part, {}).items()) for w in (f"--{part}", f"{k}={value(v)}")]
    if "fall_penalty" in overrides.get("task", {}):
        words += ["--fall-penalty", "on" if overrides["task"]["fall_penalty"] else "off"]
    for k, v in pgpe.items():
        flag = "--" + k.replace("_", "-")
        words += [flag] if isinstance(v, bool) else [flag, value(v)]
    if episode is not None:
        words += ["--episode-seconds", value(episode)]
    if evaluation is not None:
        words += ["--eval-seconds", value(evaluation)]
    if config.get("physics", "mujoco") != "mujoco":
        words += ["--physics", config["physics"]]
    return " ".join(words + ["--out", pathlib.Path(folder).as_posix(), "--resume"])


# Fields that must agree for --resume to continue a run; `epochs` follows --epochs if given.
_IDENTITY = ("preset", "task", "controller", "seed", "pgpe", "physics")


def build(config: dict):
    """(spec, controller, pgpe) from a run's config."""
    spec = TaskSpec.from_dict(config["task"])
    controller = make_controller(config["controller"], spec)
    p = config["pgpe"]
    pgpe = PGPE(
        controller.num_params,
        pairs=p["pairs"],
        sigma_init=p["sigma_init"],
        mu_lr=p["mu_lr"],
        sigma_lr=p["sigma_lr"],
        baseline_gamma=p["baseline_gamma"],
        seed=config["seed"],
        ranking=p["ranking"],
        optimizer=p["optimizer"],
    )
    return spec, controller, pgpe


def no_checkpoint_message(path, done: int) -> str:
    """Why a run with `done` trained epochs and no checkpoint.npz cannot be resumed, and what to do."""
    return (
        f"{path} holds {done} trained epochs but no checkpoint.npz, so they cannot be continued "
        f"(PGPE's sigma and random state are kept only there); train a new run into another --out, or "
        f"start this one over with --force, which replaces its metrics, best sample and report"
    )


def train(
    s: TrainSettings, progress: bool = True, log: Callable[[str], None] = print, stop: threading.Event | None = None
) -> RunFolder:
    """Train one run; returns its folder. Raises ValueError or RunError on bad input
    (before anything is written), and Interrupted on Ctrl-C, or before the next epoch
    once `stop` is set (a sweep's way to stop the runs in its threads), after saving."""
    preset, spec, run, config = _checked(s)
    config, state = _open(s, run, config)
    spec, controller, pgpe = build(config)
    # the backend starts before anything is written, so a missing extra or an unreachable
    # cluster leaves the folder as it was
    backend = make_backend(
        s.backend,
        spec,
        config["controller"],
        pgpe.population,
        threads=s.threads or os.cpu_count() or 1,
        workers=s.workers,
        address=s.address,
        log=log,
        physics=config["physics"],
    )
    if s.force and not s.resume:
        run.clear()
    start, best = 0, (None, -math.inf)
    if state is not None:
        pgpe.load_state_dict(state["pgpe"])
        start, best = state["epoch"], (state["best_theta"], state["best_reward"])
        log(f"resuming {run.path} at epoch {start} of {config['epochs']}")
    if s.resume:
        run.truncate_metrics(start)
    run.write_config(config)
    try:
        _epochs(run, config, spec, controller, pgpe, backend, start, best, progress, stop)
    finally:
        backend.close()
    if s.evaluate:
        from sensecpg_mj.training.evaluate import evaluate

        video = (s.video_seconds if s.video_seconds is not None else True) if s.video else False
        report = evaluate(run, seconds=s.eval_seconds, threads=1, video=video, progress=progress)
        log(summary_line(run, report))
    return run


def _checked(s: TrainSettings):
    """(preset, spec, run folder, config) of the settings, every one checked before
    anything is written."""
    preset = get_preset(s.experiment)
    if isinstance(s.pairs, bool) or not isinstance(s.pairs, int) or s.pairs < 1:
        raise ValueError(f"--pairs must be a positive integer, got {s.pairs!r}")
    if s.epochs is not None and (isinstance(s.epochs, bool) or not isinstance(s.epochs, int) or s.epochs < 1):
        raise ValueError(f"--epochs must be a positive integer, got {s.epochs!r}")
    if s.threads is not None and s.threads < 1:
        raise ValueError(f"--threads must be a positive integer, got {s.threads!r}")
    if s.backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {', '.join(BACKENDS)}, got {s.backend!r}")
    if s.physics not in PHYSICS:
        raise ValueError(f"--physics must be one of {', '.join(PHYSICS)}, got {s.physics!r}")
    check_settings(s)
    epochs = preset.epochs if s.epochs is None else s.epochs
    spec = task_spec(
        preset.task,
        time_limit=s.episode_seconds,
        body=s.body,
        terrain=s.terrain,
        sim=s.sim,
        fall_penalty=s.fall_penalty,
    )
    _check_overrides(s, spec, task_spec(preset.task))
    run = RunFolder(s.out or default_out(s.experiment, s.seed))
    config = _config(s, preset, spec, epochs)
    controller = make_controller(preset.controller, spec)  # validates the controller before anything is written
    need, have = memory_needed(spec, 2 * s.pairs, controller.num_params), _physical_memory()
    if have is not None and need > have:
        raise ValueError(
            f"--pairs {s.pairs}: an epoch of {2 * s.pairs} episodes would need about {need / 2**30:,.1f} GiB "
            f"of memory, and this machine has {have / 2**30:,.1f} GiB; use fewer pairs (the paper's 10 "
            f"need {memory_needed(spec, 20, controller.num_params) / 2**30:.2f} GiB)"
        )
    return preset, spec, run, config


def _open(s: TrainSettings, run: RunFolder, config: dict) -> tuple[dict, dict | None]:
    """(config, checkpoint state or None) of the run to train: a new one, or with --resume
    the one in the folder, whose settings, metrics and checkpoint must agree."""
    prepare_folder(run, resume=s.resume, force=s.force, extra=("checkpoint.npz",))
    if not s.resume:
        return config, None
    old = run.read_config()
    mismatch = [k for k in _IDENTITY if _jsonish(_resolved(k, old.get(k))) != _jsonish(config[k])]
    if mismatch:
        raise RunError(
            f"--resume: the run in {run.path} was trained with other settings ({', '.join(mismatch)} "
            f"differ); resume it with the same ones, or start a new run with --force"
        )
    # a run stopped before its first epoch finished has no checkpoint yet: start it over;
    # one with trained epochs and no checkpoint cannot continue them (PGPE's sigma and
    # random state are only in the checkpoint), and starting over would overwrite them
    state = run.load_checkpoint() if run.file("checkpoint.npz").exists() else None
    done = len(run.read_metrics())
    if state is None and done:
        raise RunError(f"--resume: {no_checkpoint_message(run.path, done)}")
    if state is not None:
        _check_resumable(run, state["epoch"], done, old["epochs"])
    # the run keeps its own plan; --epochs changes it, down to the epochs already trained
    if s.epochs is not None:
        trained = state["epoch"] if state is not None else 0
        if s.epochs < trained:
            raise RunError(
                f"--resume --epochs {s.epochs}: {run.path} has trained {trained} epochs already; "
                f"give --epochs {trained} or more ({trained} ends the run now, with its evaluation)"
            )
        old["epochs"] = s.epochs
    old.setdefault("physics", config["physics"])  # a run saved before --physics ran on MuJoCo
    old["task"] = config["task"]  # the same physics, now with its numerics written out
    return old, state


def _epochs(run, config, spec, controller, pgpe, backend, start, best, progress, stop) -> None:
    """PGPE's epochs from `start` to the planned ones: each epoch's metrics row, best
    sample and checkpoint."""
    epochs = config["epochs"]
    best_theta, best_reward = best
    bar = _progress(progress, start, epochs, config["preset"]["name"])
    epoch = start
    try:
        for epoch in range(start + 1, epochs + 1):
            if stop is not None and stop.is_set():
                raise KeyboardInterrupt
            t0 = time.perf_counter()
            thetas = pgpe.ask()
            rewards, diverged = _finite(backend.evaluate(thetas))
            if diverged == len(rewards):
                nan = float("nan")  # the epoch is counted in the metrics; PGPE is not told
                run.append_metrics(
                    {
                        "epoch": epoch,
                        "mean": nan,
                        "max": nan,
                        "best": best_reward,
                        "sigma_mean": nan,
                        "seconds": time.perf_counter() - t0,
                        "diverged": diverged,
                    }
                )
                raise AllDiverged(
                    f"every one of epoch {epoch}'s {diverged} episodes diverged (the physics blew up, or a body left "
                    f"any plausible state), so PGPE has nothing to learn from: the body is too stiff or too light for "
                    f"its timestep ({spec.config.timestep} s); change the --body override, or train it with a smaller "
                    f"timestep. {run.path} keeps the epochs before, and this one's row in metrics.csv."
                )
            summary = pgpe.tell(rewards)
            k = int(np.argmax(rewards))
            if rewards[k] > best_reward:
                best_reward, best_theta = float(rewards[k]), thetas[k].copy()
                run.save_best(best_theta, best_reward, epoch, controller.unflatten(best_theta))
            run.append_metrics(
                {
                    "epoch": epoch,
                    "mean": summary["mean"],
                    "max": summary["max"],
                    "best": best_reward,
                    "sigma_mean": summary["sigma_mean"],
                    "seconds": time.perf_counter() - t0,
                    "diverged": diverged,
                }
            )
            run.save_checkpoint(pgpe.state_dict(), epoch, best_theta, best_reward)
            if bar is not None:
                bar.set_postfix(
                    mean=f"{summary['mean']:.3f}",
                    max=f"{summary['max']:.3f}",
                    best=f"{best_reward:.3f}",
                    sigma=f"{summary['sigma_mean']:.3f}",
                    refresh=False,
                )
                bar.update(1)
    except KeyboardInterrupt:
        try:
            command = resume_command(config, run.path)
        except ValueError:  # a setting the command line cannot give
            command = None
        raise Interrupted(run, epoch - 1 if epoch > start else start, resume=command) from None
    finally:
        if bar is not None:
            bar.close()


def _check_resumable(run: RunFolder, epoch: int, rows: int, planned: int) -> None:
    """The checkpoint, the metrics and the config must tell the same story: the checkpoint
    at epoch E of the E or E + 1 rows of metrics.csv (a run killed between writing its row
    and its checkpoint has one row more, whose epoch is dropped and trained again), E at
    most the planned epochs. Anything else is refused, so no history is dropped silently."""
    if not 0 <= epoch <= planned:
        raise RunError(
            f"--resume: {run.file('checkpoint.npz')} is at epoch {epoch}, outside the run's planned "
            f"1..{planned}: the checkpoint was not written by this run; restore it or start over with --force"
        )
    if rows not in (epoch, epoch + 1):
        raise RunError(
            f"--resume: {run.file('metrics.csv')} holds {rows} epochs but the checkpoint is at epoch "
            f"{epoch}: they disagree, and resuming would lose or repeat history; restore metrics.csv (for "
            f"a committed run: `git checkout` it) or start the run over with --force"
        )


class AllDiverged(RunError):
    """Every episode of an epoch diverged: the physics of this body fails at this timestep."""


def _finite(returns: np.ndarray) -> tuple[np.ndarray, int]:
    """A diverged episode (NaN) gets the epoch's worst finite reward (0 if none), so
    PGPE treats it as the worst of the population; the count goes to the metrics."""
    bad = ~np.isfinite(returns)
    if not bad.any():
        return returns, 0
    r = returns.copy()
    r[bad] = r[~bad].min() if (~bad).any() else 0.0
    return r, int(bad.sum())


def _resolved(key: str, value):
    """A saved config's task with today's resolution of its None numerics (a run saved
    before they were written out), so that it compares with a new one."""
    if key == "physics" and value is None:  # a run saved before the point-mass engine: MuJoCo
        return "mujoco"
    if key == "task" and isinstance(value, dict):
        try:
            return TaskSpec.from_dict(value).to_dict()
        except (KeyError, TypeError, ValueError):  # not a task: compared as it is, and refused
            return value
    return value


def _jsonish(x):
    import json

    return json.loads(json.dumps(x, sort_keys=True))


def _progress(enabled: bool, start: int, total: int, name: str):
    if not enabled:
        return None
    import sys

    from tqdm import tqdm

    # in a log file (a background run) a line every 30 s, on a terminal a live bar
    return tqdm(
        total=total,
        initial=start,
        desc=name,
        unit="epoch",
        dynamic_ncols=True,
        mininterval=0.5 if sys.stderr.isatty() else 30.0,
    )
