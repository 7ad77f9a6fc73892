"""What PGPE's baseline smoothing does to sigma when the rewards carry no information:
the measurement behind docs/DECISIONS.md, "The baseline's smoothing factor".

    python train/baseline_gamma.py                  # a second

Rewards that climb over the epochs (as a learning run's do) but do not depend on the
sampled parameters at all: any change of sigma is then the update rule's own drift, not
learning. For the paper's gamma = 0.01 (b <- 0.99 b + 0.01 r-bar) and the authors' later
0.99 (b <- 0.01 b + 0.99 r-bar), the mean sigma after each number of epochs, over seeds.
The last line is JSON.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from sensecpg_mj.pgpe import PGPE


def sigma_after(gamma: float, epochs: int, seed: int, params: int = 50) -> list[float]:
    pgpe = PGPE(params, baseline_gamma=gamma, seed=seed)
    rng = np.random.default_rng(1000 + seed)
    out = []
    for epoch in range(epochs):
        pgpe.ask()
        rewards = 0.02 * epoch + rng.normal(scale=0.05, size=pgpe.population)  # climbing, uninformative
        pgpe.tell(rewards)
        out.append(float(pgpe.sigma.mean()))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--epochs", type=int, default=100)
    p.add_argument("--seeds", type=int, default=5)
    args = p.parse_args(argv)
    rows = {}
    for gamma in (0.01, 0.99):
        runs = np.array([sigma_after(gamma, args.epochs, s) for s in range(args.seeds)])
        rows[str(gamma)] = runs.mean(axis=0).tolist()
        marks = [k for k in (10, 25, 50, 100, 200) if k <= args.epochs]
        print(f"gamma {gamma:<5} mean sigma after " + ", ".join(f"{k}: {runs[:, k - 1].mean():.3f}" for k in marks))
    print(json.dumps({"sigma_mean": rows, "epochs": args.epochs, "seeds": args.seeds}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
