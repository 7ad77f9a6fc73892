"""`sensecpg`: train, evaluate, render and plot the paper's experiments.

    sensecpg list                              the experiments (presets)
    sensecpg train crawl-sense --epochs 20     train; writes runs/crawl-sense/seed0/
    sensecpg train crawl-sense --resume        continue a stopped run
    sensecpg train condition-a --body m_seg=0.03 --out results/condition-a-m0.03/seed0   an ablation
    sensecpg evaluate runs/crawl-sense/seed0   report.json of the final mu
    sensecpg render runs/crawl-sense/seed0     video.mp4 of the evaluation episode
    sensecpg plot runs/crawl-sense --out figs  the paper's kinds of figures
    sensecpg baseline ppo --seed 0             Fig. 3's step-based RL baselines (extra: .[baselines])
    sensecpg sweep crawl-sense --seeds 0-9 --backend ray   several runs as one (Ray) job
    sensecpg reproduce --seeds 0-2             train every experiment into results/ (resumable)
    sensecpg sweep-step results/step-sense     Fig. 7: step-trained runs on steps of 7 to 9.5 cm
    sensecpg report results/ --out docs/       every table and figure of the reproduction

`python -m sensecpg_mj` is the same command.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading

__all__ = ["main", "build_parser"]

EXIT_DIVERGED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


def _number(kind: type, minimum: float, strict: bool, what: str):
    """An argparse type: a finite `kind` >= minimum (> minimum if strict), or a clear error."""

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if v != v or v in (float("inf"), float("-inf")) or v < minimum or (strict and v == minimum):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
        return v

    return parse


_positive_int = _number(int, 1, False, "a positive integer")
_nonneg_int = _number(int, 0, False, "a non-negative integer")
_positive_float = _number(float, 0.0, True, "a positive finite number")


def _unit_interval(text: str) -> float:
    v = _number(float, 0.0, False, "a number in [0, 1]")(text)
    if v > 1.0:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1], got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    from sensecpg_mj.training.trainer import TrainSettings

    d = TrainSettings("defaults")

    p = argparse.ArgumentParser(
        prog="sensecpg", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _list_parser(sub, d)
    _train_parser(sub, d)
    _evaluate_parser(sub, d)
    _render_parser(sub, d)
    _plot_parser(sub, d)
    _baseline_parser(sub, d)
    _sweep_parser(sub, d)
    _reproduce_parser(sub, d)
    _sweep_step_parser(sub, d)
    _report_parser(sub, d)
    return p


def _list_parser(sub, d) -> None:
    sub.add_parser("list", help="list the experiments (presets) of the paper")


def _train_parser(sub, d) -> None:
    from sensecpg_mj.training.presets import PRESETS
    from sensecpg_mj.task import EVAL_SECONDS

    t = sub.add_parser(
        "train",
        help="train an experiment with PGPE",
        description="Train one of the paper's experiments with SenseCPG-PGPE (or its baselines). "
        "Each epoch evaluates 2 x PAIRS episodes at once on the population engine; the "
        "run folder gets config.json, metrics.csv, checkpoint.npz (every epoch), best.npz, "
        "and at the end report.json from one evaluation episode of the final mu. "
        "Ctrl-C stops after saving; --resume continues exactly.",
    )
    t.add_argument("experiment", metavar="EXPERIMENT", help=f"one of: {', '.join(PRESETS)}")
    t.add_argument(
        "--epochs",
        type=_positive_int,
        help="epochs in all (default: the paper's, see `sensecpg list`; with --resume, the run's own plan)",
    )
    t.add_argument(
        "--pairs",
        type=_positive_int,
        default=d.pairs,
        help=f"PGPE perturbation pairs K; 2K episodes an epoch (default {d.pairs}, the paper's 20 episodes)",
    )
    t.add_argument("--seed", type=_nonneg_int, default=d.seed, help=f"seed of PGPE's sampling (default {d.seed})")
    t.add_argument("--out", help="run folder (default runs/EXPERIMENT/seedSEED)")
    t.add_argument("--threads", type=_positive_int, help=f"simulation threads (default: all CPUs, {os.cpu_count()})")
    t.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in the folder from its checkpoint, to its planned epochs (or --epochs)",
    )
    t.add_argument("--force", action="store_true", help="overwrite a run that is already in the folder")
    t.add_argument("--video", action="store_true", help="also write video.mp4 of the evaluation episode")
    t.add_argument(
        "--video-seconds",
        type=_positive_float,
        metavar="S",
        help="with --video, render only the first S seconds (video_Ss.mp4; rendering takes about a "
        "second of wall time per simulated second)",
    )
    t.add_argument("--no-evaluate", dest="evaluate", action="store_false", help="skip the final evaluation")
    t.add_argument("--episode-seconds", type=_positive_float, help="training episode length (default: the task's)")
    t.add_argument(
        "--eval-seconds",
        type=_positive_float,
        help=f"length of the final evaluation episode (default: the preset's, {EVAL_SECONDS:g} s)",
    )
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    _ablation_arguments(t)
    _backend_arguments(t, d)
    _pgpe_arguments(t, d)


def _ablation_arguments(t) -> None:
    o = t.add_argument_group(
        "ablations: change the preset's body, terrain, MuJoCo options or fall penalty (the run is labelled with the "
        "change, and the report keeps it out of the paper's tables)"
    )
    o.add_argument(
        "--body",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a body field (Table 1's symbols, see sensecpg_mj.config.BodyConfig), e.g. m_seg=0.03; repeat for more",
    )
    o.add_argument(
        "--terrain",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a terrain field, e.g. step_height=0.09 (the kind cannot change)",
    )
    o.add_argument(
        "--sim",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a MuJoCo option (sensecpg_mj.config.SimOptions), e.g. ts_lever=paper, the paper's lever arm "
        "on the bending hinges; repeat for more",
    )
    o.add_argument(
        "--rtts-reading",
        choices=("force", "torque"),
        default=None,
        help="how the text's k_RTTS of condition A, B and the ground/ceiling body (0.7, 3.0, 5.0) is "
        "read: force, N/rad (the default: times 2 r_seg as a torque constant), or torque, N m/rad "
        "(an ablation; it sets --body k_rtts to the text's number; docs/DECISIONS.md)",
    )
    o.add_argument(
        "--fall-penalty",
        choices=("on", "off"),
        default=None,
        help="on: a fall (no segment on the substrate) ends the episode with the paper's penalty, "
        "-10 (1 - T_on / T_episode); the ceiling has it, the ground not (docs/DECISIONS.md)",
    )


def _backend_arguments(t, d) -> None:
    from sensecpg_mj.engine import PHYSICS
    from sensecpg_mj.training.backends import BACKENDS

    b = t.add_argument_group("where the episodes run (same results on either; docs/CLUSTER.md)")
    b.add_argument(
        "--physics",
        choices=PHYSICS,
        default=d.physics,
        help="the engine: mujoco (the model of record, default) or pointmass, the paper's own point-mass "
        "model compiled with Numba (extra: .[fast]); the final evaluation reports both",
    )
    b.add_argument(
        "--backend",
        choices=BACKENDS,
        default=d.backend,
        help="local: the engine in this process (default); ray: Ray workers (extra: .[ray])",
    )
    b.add_argument(
        "--address",
        help="Ray cluster address, HOST:PORT, ray://HOST:PORT or auto (default: start a local Ray instance)",
    )
    b.add_argument(
        "--workers",
        type=_positive_int,
        help="Ray workers, each with an engine for one slice of the population (default: one per CPU)",
    )


def _pgpe_arguments(t, d) -> None:
    g = t.add_argument_group("PGPE (defaults: the paper's update, Eqs. 9-10)")
    g.add_argument(
        "--sigma-init", type=_positive_float, default=d.sigma_init, help=f"initial sigma (default {d.sigma_init})"
    )
    g.add_argument("--mu-lr", type=_positive_float, default=d.mu_lr, help=f"learning rate of mu (default {d.mu_lr})")
    g.add_argument(
        "--sigma-lr", type=_positive_float, default=d.sigma_lr, help=f"learning rate of sigma (default {d.sigma_lr})"
    )
    g.add_argument(
        "--baseline-gamma",
        type=_unit_interval,
        default=d.baseline_gamma,
        help=f"smoothing factor gamma of the reward baseline, b <- (1 - gamma) b + gamma mean(r) (default "
        f"{d.baseline_gamma}, the paper's; the authors' later code uses 0.99: an ablation)",
    )
    g.add_argument("--ranking", action="store_true", help="centred-rank fitness shaping (not the paper's method)")
    g.add_argument(
        "--optimizer",
        choices=["sgd", "clipup"],
        default=d.optimizer,
        help="step of mu: sgd (the paper's) or clipup (not the paper's)",
    )


def _evaluate_parser(sub, d) -> None:
    from sensecpg_mj.task import EVAL_SECONDS

    e = sub.add_parser("evaluate", help="evaluate a run's final mu: report.json")
    e.add_argument("run", metavar="RUN", help="a run folder")
    e.add_argument(
        "--seconds",
        type=_positive_float,
        help=f"episode length (default: the run's evaluation, {EVAL_SECONDS:g} s); another length writes "
        "report_Ss.json and evaluation_Ss.npz beside the canonical files, which stay as they are",
    )
    e.add_argument("--video", action="store_true", help="also write video.mp4")
    e.add_argument(
        "--params",
        choices=["mu", "best"],
        default="mu",
        help="mu: the final mean of PGPE (default; from checkpoint.npz, else mu.npz); "
        "best: best.npz, the best sample seen in training",
    )


def _render_parser(sub, d) -> None:
    r = sub.add_parser("render", help="render a run's evaluation episode: video.mp4")
    r.add_argument("run", metavar="RUN", help="a run folder (evaluated; evaluates it first if needed)")
    r.add_argument(
        "--out",
        help="the MP4 to write (default RUN/video.mp4 for the whole episode of mu at real "
        "time; otherwise a name beside it that says what it shows: video_10s.mp4, "
        "video_best.mp4, video_x4.mp4)",
    )
    r.add_argument("--fps", type=_positive_float, default=30.0)
    r.add_argument("--seconds", type=_positive_float, help="only the first SECONDS of the episode (default: all)")
    r.add_argument("--speed", type=_positive_float, default=1.0, help="playback speed x real time (default 1)")
    r.add_argument(
        "--params",
        choices=["mu", "best"],
        default="mu",
        help="mu: the recorded evaluation episode of the final mu (default); "
        "best: the episode of best.npz, the best sample seen in training, run afresh",
    )


def _plot_parser(sub, d) -> None:
    pl = sub.add_parser("plot", help="figures of runs: learning curves, phases, weights, PCA")
    pl.add_argument("runs", metavar="RUN", nargs="+", help="run folders, or folders that contain runs")
    pl.add_argument("--out", default="figures", help="folder for the PNG files (default ./figures)")


def _baseline_parser(sub, d) -> None:
    from sensecpg_mj.baselines import sb3 as sb3_lib

    bl = sub.add_parser(
        "baseline",
        help="train a step-based RL baseline (PPO, TRPO, DDPG) as in Fig. 3",
        description="Train DDPG, TRPO or PPO (stable-baselines3 / sb3-contrib through shimmy's "
        "gymnasium adapter) with the paper's linear policy tanh(W F + b) on the 13 "
        "mechanosensors; one epoch is one 50 s episode. Writes the same run folder as "
        "`sensecpg train`, so `sensecpg plot` draws both. Needs the optional extra: "
        'pip install -e ".[baselines]".',
    )
    bl.add_argument("algo", choices=sb3_lib.ALGOS, metavar="ALGO", help=", ".join(sb3_lib.ALGOS))
    bl.add_argument(
        "--epochs",
        type=_positive_int,
        default=sb3_lib.EPISODES,
        help=f"episodes of 50 s (default {sb3_lib.EPISODES}, the paper's)",
    )
    bl.add_argument("--seed", type=_nonneg_int, default=0, help="seed (default 0)")
    bl.add_argument("--out", help="run folder (default runs/crawl-ALGO/seedSEED)")
    bl.add_argument("--resume", action="store_true", help="continue from the last checkpoint in the folder")
    bl.add_argument("--force", action="store_true", help="overwrite a run that is already in the folder")
    bl.add_argument(
        "--checkpoint-every",
        type=_positive_int,
        default=sb3_lib.BaselineSettings.checkpoint_every,
        help=f"episodes between checkpoints (default {sb3_lib.BaselineSettings.checkpoint_every})",
    )
    bl.add_argument("--episode-seconds", type=_positive_float, help="episode length (default: the task's, 50 s)")
    bl.add_argument("--no-evaluate", dest="evaluate", action="store_false", help="skip the final evaluation")
    bl.add_argument("--quiet", action="store_true", help="no progress bar")


def _sweep_parser(sub, d) -> None:
    from sensecpg_mj.training.backends import BACKENDS
    from sensecpg_mj.training.presets import PRESETS

    sp = sub.add_parser(
        "sweep",
        help="several seeds or presets as one job, locally or on Ray",
        description="Train every PRESET x seed into OUT/PRESET/seedSEED, resuming what is there and "
        "skipping what is finished. With --backend ray the runs go side by side, each "
        "spreading its population over its own Ray workers; this process keeps PGPE and "
        "writes every file (docs/CLUSTER.md).",
    )
    sp.add_argument("presets", metavar="PRESET", nargs="+", help=f"one or more of: {', '.join(PRESETS)}")
    sp.add_argument("--seeds", default="0", help="e.g. 0-9 or 0,3,5 (default 0)")
    sp.add_argument("--epochs", type=_positive_int, help="epochs of every run (default: each preset's)")
    sp.add_argument("--out", default="runs", help="folder of the run folders (default runs/)")
    sp.add_argument("--backend", choices=BACKENDS, default=d.backend, help="local (default) or ray")
    sp.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")
    sp.add_argument("--workers", type=_positive_int, default=1, help="Ray workers a run (default 1)")
    sp.add_argument("--parallel", type=_positive_int, help="at most this many runs at a time on Ray")
    sp.add_argument("--threads", type=_positive_int, help="local backend: simulation threads (default: all CPUs)")
    sp.add_argument("--episode-seconds", type=_positive_float, help="training episode length (default: the task's)")
    sp.add_argument("--no-evaluate", dest="evaluate", action="store_false", help="skip the final evaluations")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")


def _reproduce_parser(sub, d) -> None:
    rp = sub.add_parser(
        "reproduce",
        help="train every experiment of the paper into results/, resumably",
        description="Walk the reproduction plan: for each seed, every 5-segment experiment with "
        "its paper budget (the first seed of the RL baselines right after seed 0's "
        "crawl runs), then the 40- and 80-segment runs, then the other baseline seeds; "
        "each run goes to "
        "RESULTS/PRESET/seedSEED and is evaluated at the end. A run already there is "
        "resumed (a finished one is skipped), so the same command continues a "
        "stopped reproduction.",
    )
    rp.add_argument("--seeds", default="0-2", help="seeds of the 5-segment experiments, e.g. 0-2 or 0,3 (default 0-2)")
    rp.add_argument("--only", help="comma-separated presets to run (default: all of them)")
    rp.add_argument(
        "--many-seeds",
        default="0",
        help="seeds of crawl40-sense and crawl80-sense (default 0), trained on the point-mass engine",
    )
    rp.add_argument(
        "--baseline-seeds",
        default="0-2",
        help="seeds of the RL baselines (default 0-2; the first runs early, the rest last)",
    )
    rp.add_argument(
        "--epochs-many",
        type=_positive_int,
        help="cap the epochs of the 40- and 80-segment runs (default: the paper's 2000)",
    )
    rp.add_argument("--results", default="results", help="folder of the run folders (default results/)")
    rp.add_argument("--threads", type=_positive_int, help="simulation threads (default: all CPUs)")
    rp.add_argument(
        "--list",
        action="store_true",
        help="only show the plan, how far each run is and the hours of one core left, projected "
        "from the measured seconds an epoch",
    )
    rp.add_argument("--quiet", action="store_true", help="no progress bars")


def _sweep_step_parser(sub, d) -> None:
    from sensecpg_mj.reproduction.paper import STEP_HEIGHTS_M
    from sensecpg_mj.task import EVAL_SECONDS

    sw = sub.add_parser(
        "sweep-step",
        help="Fig. 7: evaluate step-trained runs on other step heights",
        description="Evaluate the final mu of each step-trained run (step-sense, step-local, "
        "step-kuramoto) for one episode on each step height; writes "
        "step_sweep.json into each run folder.",
    )
    sw.add_argument("runs", metavar="RUN", nargs="+", help="run folders, or folders that contain runs")
    sw.add_argument(
        "--heights",
        default=None,
        help="step heights in metres, START:STOP:STEP or H1,H2,... (default: Fig. 7's, "
        f"{','.join(f'{h:g}' for h in STEP_HEIGHTS_M)})",
    )
    sw.add_argument(
        "--seconds", type=_positive_float, default=EVAL_SECONDS, help=f"episode length (default {EVAL_SECONDS:g} s)"
    )


def _report_parser(sub, d) -> None:
    rr = sub.add_parser(
        "report",
        help="every table and figure of the reproduction, from run folders",
        description="Read the run folders under RESULTS and write OUT/results/README.md (one row "
        "per experiment of the paper: its numbers beside this project's, mean +- std over seeds, "
        "the gaits, and whether it is reproduced, by the rule of sensecpg_mj/reproduction/paper.py), "
        "OUT/results/<preset>.md (each experiment's claims and runs, seed by seed, its ablations "
        "and its runs in training), OUT/results/results.json, OUT/figures/*.png, and refresh the "
        "tables in OUT/REPRODUCTION.md between its <!-- report:KEY --> markers (KEY summary for "
        "the results table).",
    )
    rr.add_argument("results", metavar="RESULTS", help="folder of run folders, e.g. results/")
    rr.add_argument("--out", default="docs", help="output folder (default docs/)")


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM (`kill PID`, a cluster scheduler's stop) stops a command like Ctrl-C does:
    the current epoch is dropped, what was saved is kept, and `--resume` continues.
    A process started in the background of a script ignores SIGINT, so SIGTERM is the
    signal that reaches it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        if old is not None:  # None: a handler not installed from Python; leave ours
            signal.signal(signal.SIGTERM, old)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    with _terminate_as_interrupt():
        return _main(args)


def _main(args) -> int:
    from sensecpg_mj.training.run import RunError, RunFolder, json_safe

    try:
        if args.command == "list":
            return _list()
        if args.command == "train":
            return _train(args)
        if args.command == "evaluate":
            from sensecpg_mj.training.evaluate import evaluate

            report = evaluate(
                RunFolder(args.run), seconds=args.seconds, video=args.video, params=args.params, progress=True
            )
            print(json.dumps(json_safe(report), indent=2, allow_nan=False))
            return 0
        if args.command == "render":
            from sensecpg_mj.training.evaluate import evaluate, render_run

            run = RunFolder(args.run)
            if args.params == "mu" and not run.file("evaluation.npz").exists():
                evaluate(run, progress=True)
            print(
                render_run(
                    run,
                    fps=args.fps,
                    out=args.out,
                    seconds=args.seconds,
                    speed=args.speed,
                    params=args.params,
                    progress=True,
                )
            )
            return 0
        if args.command == "plot":
            from sensecpg_mj.analysis.figures import plot_runs

            for f in plot_runs(args.runs, args.out):
                print(f)
            return 0
        if args.command == "baseline":
            return _baseline(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command == "sweep-step":
            from sensecpg_mj.reproduction.paper import STEP_HEIGHTS_M
            from sensecpg_mj.reproduction.step_sweep import parse_heights, sweep_step
            from sensecpg_mj.training.run import iter_runs

            heights = STEP_HEIGHTS_M if args.heights is None else parse_heights(args.heights)
            runs = iter_runs(args.runs)
            if not runs:
                raise ValueError(f"no run folders (with a config.json) in {', '.join(args.runs)}")
            for run in runs:
                sweep_step(run, heights, seconds=args.seconds, log=print)
            return 0
        if args.command == "report":
            from sensecpg_mj.reproduction.report import write_report

            write_report(args.results, args.out)
            return 0
    except KeyboardInterrupt:
        print(f"sensecpg {args.command}: interrupted; what was saved is kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ValueError, RunError) as e:
        print(f"sensecpg {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_USAGE


def _list() -> int:
    from sensecpg_mj.training.presets import PRESETS

    print(f"{'experiment':<16} {'task':<12} {'controller':<10} {'epochs':>6}  description")
    for p in PRESETS.values():
        print(f"{p.name:<16} {p.task:<12} {p.controller:<10} {p.epochs:>6}  {p.description}")
    print("\nFig. 3's step-based RL baselines: sensecpg baseline ppo|trpo|ddpg (extra: .[baselines])")
    return 0


def _train(args) -> int:
    from sensecpg_mj.config import BodyConfig, SimOptions, Terrain, parse_assignments
    from sensecpg_mj.training.trainer import TrainSettings, train

    body = parse_assignments(BodyConfig, args.body, "--body")
    terrain = parse_assignments(Terrain, args.terrain, "--terrain")
    sim = parse_assignments(SimOptions, args.sim, "--sim")
    if args.rtts_reading is not None:
        body = _rtts_reading(args.experiment, args.rtts_reading, body)
    settings = TrainSettings(
        experiment=args.experiment,
        epochs=args.epochs,
        pairs=args.pairs,
        seed=args.seed,
        out=args.out,
        threads=args.threads,
        resume=args.resume,
        force=args.force,
        video=args.video or args.video_seconds is not None,
        video_seconds=args.video_seconds,
        evaluate=args.evaluate,
        sigma_init=args.sigma_init,
        mu_lr=args.mu_lr,
        sigma_lr=args.sigma_lr,
        baseline_gamma=args.baseline_gamma,
        ranking=args.ranking,
        optimizer=args.optimizer,
        episode_seconds=args.episode_seconds,
        eval_seconds=args.eval_seconds,
        backend=args.backend,
        physics=args.physics,
        address=args.address,
        workers=args.workers,
        body=body or None,
        terrain=terrain or None,
        sim=sim or None,
        fall_penalty=None if args.fall_penalty is None else args.fall_penalty == "on",
    )
    return _run_training("train", train, settings, args.quiet)


def _rtts_reading(experiment: str, reading: str, body: dict) -> dict:
    """The --body overrides with k_rtts under the `reading` of the experiment's body condition."""
    from sensecpg_mj import config as config_lib
    from sensecpg_mj.task import body_variant
    from sensecpg_mj.training.presets import get_preset

    variant = body_variant(get_preset(experiment).task)
    if variant not in config_lib.PAPER_K_RTTS:
        raise ValueError(
            f"--rtts-reading: {experiment}'s body is Table 1's, whose k_RTTS has its own unit; the "
            f"reading applies to {', '.join(sorted(config_lib.PAPER_K_RTTS))}"
        )
    if "k_rtts" in body:
        raise ValueError("--rtts-reading and --body k_rtts=... both set k_RTTS; give one")
    if reading == "force":
        raise ValueError(f"--rtts-reading force is {experiment}'s own reading: nothing would change")
    return {**body, "k_rtts": config_lib.paper_k_rtts(variant, config_lib.BodyConfig().r_seg, reading)}


def _baseline(args) -> int:
    from sensecpg_mj.baselines.sb3 import BaselineSettings, train_baseline

    settings = BaselineSettings(
        args.algo,
        epochs=args.epochs,
        seed=args.seed,
        out=args.out,
        resume=args.resume,
        force=args.force,
        evaluate=args.evaluate,
        checkpoint_every=args.checkpoint_every,
        episode_seconds=args.episode_seconds,
    )
    return _run_training("baseline", train_baseline, settings, args.quiet)


def _run_training(command: str, fn, settings, quiet: bool) -> int:
    """Run a trainer; Ctrl-C (saved) and a missing optional extra get their own exits."""
    from sensecpg_mj.training.trainer import AllDiverged, Interrupted

    try:
        run = fn(settings, progress=not quiet)
    except (ImportError, ConnectionError) as e:
        print(f"sensecpg {command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except AllDiverged as e:
        print(f"sensecpg {command}: error: {e}", file=sys.stderr)
        return EXIT_DIVERGED
    except Interrupted as e:
        print(f"sensecpg {command}: {e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(run.path)
    return 0


def _sweep(args) -> int:
    from sensecpg_mj.reproduction.plan import parse_seeds
    from sensecpg_mj.training.sweep import run_sweep, sweep_items

    items = sweep_items(args.presets, parse_seeds(args.seeds), args.epochs)
    extra = {} if args.episode_seconds is None else {"episode_seconds": args.episode_seconds}
    try:
        runs = run_sweep(
            items,
            args.out,
            backend=args.backend,
            address=args.address,
            workers=args.workers,
            parallel=args.parallel,
            threads=args.threads,
            evaluate=args.evaluate,
            progress=not args.quiet,
            **extra,
        )
    except (ImportError, ConnectionError) as e:
        print(f"sensecpg sweep: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    for run in runs:
        print(run.path)
    return 0


def _reproduce(args) -> int:
    from sensecpg_mj.reproduction import plan as plan_lib

    items = plan_lib.plan(
        seeds=plan_lib.parse_seeds(args.seeds),
        presets=args.only.split(",") if args.only else None,
        many_seeds=plan_lib.parse_seeds(args.many_seeds),
        epochs_many=args.epochs_many,
        baseline_seeds=plan_lib.parse_seeds(args.baseline_seeds),
    )
    if args.list:
        print(f"{'preset':<16} {'seed':>4} {'epochs':>11} {'s/epoch':>8}  evaluated  {'h left':>7}")
        total, unknown = 0.0, []
        for item in items:
            st = plan_lib.status(item, args.results)
            spe = "—" if st["seconds_per_epoch"] is None else f"{st['seconds_per_epoch']:.1f}"
            left = plan_lib.seconds_left(item, args.results)
            if left is None:
                unknown.append(f"{item.preset} seed {item.seed}")
            else:
                total += left
            hours = "—" if left is None else ("" if left == 0 else f"{left / 3600:.2f}")
            print(
                f"{item.preset:<16} {item.seed:>4} {st['done']:>5}/{item.epochs:<5} {spe:>8}  "
                f"{'yes' if st['evaluated'] else 'no':<9}  {hours:>7}"
            )
        print(
            f"left: {total / 3600:.1f} h of one core (epochs left x the mean seconds an epoch of the "
            f"preset's finished seeds, measured beside other jobs)"
            + (f"; not measured yet: {', '.join(unknown)}" if unknown else "")
        )
        stuck = [f"{i.preset} seed {i.seed}" for i in items if plan_lib.cannot_continue(i, args.results)]
        if stuck:
            print(f"cannot continue (trained epochs, no checkpoint.npz; projected from epoch 0): {', '.join(stuck)}")
        fast = plan_lib.fast_path(items)
        if fast:
            print(
                f"\nthe many-segment runs' whole budget on each engine, on {fast[0]['cores']} cores (the population "
                f"split over them, as --backend ray --workers {fast[0]['cores']} does), from "
                f"{plan_lib.BENCH_JSON} ({fast[0]['measured']}): epochs x 2 K episodes / sim s per wall s"
            )
            for r in fast:
                print(
                    f"  {r['preset']} seed {r['seed']}, {r['engine']:<9}: {r['seconds_per_epoch']:7.0f} s an epoch "
                    f"on one core, {r['hours']:7.1f} h for {r['epochs']} epochs"
                )
        stopped = plan_lib.stopped_runs(items, args.results)
        if stopped:
            print("\nstopped mid-way, outside this plan (each continues with its command):")
            for r in stopped:
                print(f"  {r['label']}: epoch {r['done']} of {r['epochs']}\n    {r['command']}")
        return 0
    plan_lib.run_plan(items, results=args.results, threads=args.threads, progress=not args.quiet)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
