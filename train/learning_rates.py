"""Measure PGPE's learning rates on crawl-sense: the study behind the trainer's defaults.

    python train/learning_rates.py                      # 4 mu rates x 2 sigma rates x 2 seeds, 60 epochs
    python train/learning_rates.py --epochs 30 --seeds 1

Each setting trains crawl-sense (the paper's 20 episodes of 50 s an epoch) from the
same seeds; the table gives the mean reward of the last 10 epochs, averaged over the
seeds, and the best reward seen. Runs go to runs/lr-study/; a setting whose folder already
holds a run is resumed (a finished one is only read), so a killed study continues where it
stopped. The last line is JSON.
"""

from __future__ import annotations

import argparse
import itertools
import json
import pathlib

import numpy as np

from sensecpg_mj.training.trainer import TrainSettings, train


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--mu-lrs", default="0.05,0.1,0.2,0.4")
    p.add_argument("--sigma-lrs", default="0.07,0.2")
    p.add_argument("--out", default="runs/lr-study")
    p.add_argument(
        "--quadratic",
        action="store_true",
        help="instead, the same update on the 5-D quadratic of tests/test_pgpe.py, 300 epochs, "
        "for mu_lr 0.1 and 0.2: how far mu ends from the optimum, and sigma",
    )
    args = p.parse_args(argv)
    if args.quadratic:
        return quadratic()
    rows = []
    print(f"{'mu_lr':>6} {'sigma_lr':>8}  last-10 mean (m)  best (m)")
    for mu_lr, sigma_lr in itertools.product(
        [float(x) for x in args.mu_lrs.split(",")], [float(x) for x in args.sigma_lrs.split(",")]
    ):
        last, best = [], []
        for seed in range(args.seeds):
            out = pathlib.Path(f"{args.out}/mu{mu_lr}_sigma{sigma_lr}/seed{seed}")
            run = train(
                TrainSettings(
                    "crawl-sense",
                    epochs=args.epochs,
                    seed=seed,
                    mu_lr=mu_lr,
                    sigma_lr=sigma_lr,
                    out=str(out),
                    resume=(out / "config.json").exists(),
                    evaluate=False,
                ),
                progress=False,
                log=lambda s: None,
            )
            m = run.read_metrics()
            last.append(np.mean([r["mean"] for r in m[-10:]]))
            best.append(m[-1]["best"])
        rows.append(
            {
                "mu_lr": mu_lr,
                "sigma_lr": sigma_lr,
                "last10_mean": float(np.mean(last)),
                "last10_mean_per_seed": [float(x) for x in last],
                "best": float(np.mean(best)),
            }
        )
        print(f"{mu_lr:>6g} {sigma_lr:>8g}  {rows[-1]['last10_mean']:>16.3f}  {rows[-1]['best']:>8.3f}", flush=True)
    print(json.dumps({"epochs": args.epochs, "seeds": args.seeds, "rows": rows}))
    return 0


def quadratic(epochs: int = 300) -> int:
    from sensecpg_mj.pgpe import PGPE

    c = np.array([1.5, -2.0, 0.5, 3.0, -1.0])
    for mu_lr in (0.1, 0.2):
        pg = PGPE(5, pairs=10, seed=1, mu_lr=mu_lr)
        for _ in range(epochs):
            th = pg.ask()
            pg.tell(-np.sum((th - c) ** 2, axis=1))
        print(f"mu_lr {mu_lr:g}: max |mu - optimum| {np.abs(pg.mu - c).max():.4f}, mean sigma {pg.sigma.mean():.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
