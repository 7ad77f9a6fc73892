"""`sensecpg`: train, evaluate, render and plot the paper's experiments.

    sensecpg list                              the experiments (presets)
    sensecpg train crawl-sense --epochs 20     train; writes runs/crawl-sense/seed0/
    sensecpg train crawl-sense --resume        continue a stopped run
    sensecpg evaluate runs/crawl-sense/seed0   report.json of the final mu
    sensecpg render runs/crawl-sense/seed0     video.mp4 of the evaluation episode
    sensecpg plot runs/crawl-sense --out figs  the paper's kinds of figures

`python -m sensecpg_mj` is the same command.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

__all__ = ["main", "build_parser"]

EXIT_USAGE, EXIT_INTERRUPTED = 2, 130


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {v}")
    return v


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {v}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    from sensecpg_mj.training.presets import PRESETS
    from sensecpg_mj.training.trainer import TrainSettings

    d = TrainSettings("defaults")

    p = argparse.ArgumentParser(prog="sensecpg", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sub.add_parser("list", help="list the experiments (presets) of the paper")

    t = sub.add_parser("train", help="train an experiment with PGPE",
                       description="Train one of the paper's experiments with SenseCPG-PGPE (or its baselines). "
                                   "Each epoch evaluates 2 x PAIRS episodes at once on the population engine; the "
                                   "run folder gets config.json, metrics.csv, checkpoint.npz (every epoch), best.npz, "
                                   "and at the end report.json from one evaluation episode of the final mu. "
                                   "Ctrl-C stops after saving; --resume continues exactly.")
    t.add_argument("experiment", metavar="EXPERIMENT", help=f"one of: {', '.join(PRESETS)}")
    t.add_argument("--epochs", type=_nonneg_int, help="epochs in all (default: the paper's, see `sensecpg list`)")
    t.add_argument("--pairs", type=_positive_int, default=d.pairs,
                   help=f"PGPE perturbation pairs K; 2K episodes an epoch (default {d.pairs}, the paper's 20 episodes)")
    t.add_argument("--seed", type=_nonneg_int, default=d.seed, help=f"seed of PGPE's sampling (default {d.seed})")
    t.add_argument("--out", help="run folder (default runs/EXPERIMENT/seedSEED)")
    t.add_argument("--threads", type=_positive_int, help=f"simulation threads (default: all CPUs, {os.cpu_count()})")
    t.add_argument("--resume", action="store_true", help="continue the run in the folder from its checkpoint")
    t.add_argument("--force", action="store_true", help="overwrite a run that is already in the folder")
    t.add_argument("--video", action="store_true", help="also write video.mp4 of the evaluation episode")
    t.add_argument("--no-evaluate", dest="evaluate", action="store_false", help="skip the final evaluation")
    t.add_argument("--episode-seconds", type=_positive_float, help="training episode length (default: the task's)")
    t.add_argument("--eval-seconds", type=_positive_float,
                   help="length of the final evaluation episode (default: the preset's, 100 s)")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    g = t.add_argument_group("PGPE (defaults: the paper's update, Eqs. 9-10)")
    g.add_argument("--sigma-init", type=_positive_float, default=d.sigma_init, help=f"initial sigma (default {d.sigma_init})")
    g.add_argument("--mu-lr", type=_positive_float, default=d.mu_lr, help=f"learning rate of mu (default {d.mu_lr})")
    g.add_argument("--sigma-lr", type=_positive_float, default=d.sigma_lr,
                   help=f"learning rate of sigma (default {d.sigma_lr})")
    g.add_argument("--ranking", action="store_true", help="centred-rank fitness shaping (not the paper's method)")
    g.add_argument("--optimizer", choices=["sgd", "clipup"], default=d.optimizer,
                   help="step of mu: sgd (the paper's) or clipup (not the paper's)")

    e = sub.add_parser("evaluate", help="evaluate a run's final mu: report.json")
    e.add_argument("run", metavar="RUN", help="a run folder")
    e.add_argument("--seconds", type=_positive_float, help="episode length (default: the preset's, 100 s)")
    e.add_argument("--video", action="store_true", help="also write video.mp4")

    r = sub.add_parser("render", help="render a run's evaluation episode: video.mp4")
    r.add_argument("run", metavar="RUN", help="a run folder (evaluated; evaluates it first if needed)")
    r.add_argument("--out", help="the MP4 to write (default RUN/video.mp4)")
    r.add_argument("--fps", type=_positive_float, default=30.0)

    pl = sub.add_parser("plot", help="figures of runs: learning curves, phases, weights, PCA")
    pl.add_argument("runs", metavar="RUN", nargs="+", help="run folders, or folders that contain runs")
    pl.add_argument("--out", default="figures", help="folder for the PNG files (default ./figures)")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from sensecpg_mj.training.run import RunError, RunFolder

    try:
        if args.command == "list":
            return _list()
        if args.command == "train":
            return _train(args)
        if args.command == "evaluate":
            from sensecpg_mj.training.evaluate import evaluate
            report = evaluate(RunFolder(args.run), seconds=args.seconds, video=args.video)
            print(json.dumps(report, indent=2))
            return 0
        if args.command == "render":
            from sensecpg_mj.training.evaluate import evaluate, render_run
            run = RunFolder(args.run)
            if not run.file("evaluation.npz").exists():
                evaluate(run)
            print(render_run(run, fps=args.fps, out=args.out))
            return 0
        if args.command == "plot":
            from sensecpg_mj.analysis.figures import plot_runs
            for f in plot_runs(args.runs, args.out):
                print(f)
            return 0
    except (ValueError, RunError) as e:
        print(f"sensecpg {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_USAGE


def _list() -> int:
    from sensecpg_mj.training.presets import PRESETS
    print(f"{'experiment':<16} {'task':<12} {'controller':<10} {'epochs':>6}  description")
    for p in PRESETS.values():
        print(f"{p.name:<16} {p.task:<12} {p.controller:<10} {p.epochs:>6}  {p.description}")
    return 0


def _train(args) -> int:
    from sensecpg_mj.training.trainer import Interrupted, TrainSettings, train
    settings = TrainSettings(experiment=args.experiment, epochs=args.epochs, pairs=args.pairs, seed=args.seed,
                             out=args.out, threads=args.threads, resume=args.resume, force=args.force,
                             video=args.video, evaluate=args.evaluate, sigma_init=args.sigma_init,
                             mu_lr=args.mu_lr, sigma_lr=args.sigma_lr, ranking=args.ranking,
                             optimizer=args.optimizer, episode_seconds=args.episode_seconds,
                             eval_seconds=args.eval_seconds)
    try:
        run = train(settings, progress=not args.quiet)
    except Interrupted as e:
        print(f"sensecpg train: {e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(run.path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
