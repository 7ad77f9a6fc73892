"""How the body conditions behave under the two readings of the text's k_RTTS: the
measurement behind `config.PAPER_K_RTTS` (docs/DECISIONS.md, "The units of the body
conditions' k_RTTS").

    python train/rtts_reading.py                 # about 2 minutes on 2 cores
    python train/rtts_reading.py --random 20 --seconds 20

For condition A, condition B and the ground/ceiling body on flat ground, under the force
reading (k_RTTS = 2 r_seg times the text's number, the default) and the torque reading
(the text's number as N m/rad), and for Table 1's body:

* zero feedback with every oscillator in phase (the paper's start) for `--zero-seconds`:
  the highest a segment's centre rises above its resting height r_seg;
* `--random` SenseCPG controllers drawn as PGPE's first epoch draws them (mu = 0,
  sigma = 2) for `--seconds`: how many turn the body over (`analysis.gait`) or diverge.

The last line is JSON.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from sensecpg_mj import config as config_lib
from sensecpg_mj import gait as gait_lib
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import Engine
from sensecpg_mj.pgpe import SIGMA_INIT
from sensecpg_mj.task import task_spec

CASES = [
    ("table1", "crawl", None),
    ("condition_a", "condition_a", "force"),
    ("condition_a", "condition_a", "torque"),
    ("condition_b", "condition_b", "force"),
    ("condition_b", "condition_b", "torque"),
    ("ground_ceiling", "ground", "force"),
    ("ground_ceiling", "ground", "torque"),
]


def measure(
    variant: str,
    task: str,
    reading: str | None,
    zero_seconds: float,
    seconds: float,
    n_random: int,
    seed: int,
    threads: int,
    damping: str | None = None,
) -> dict:
    body = {} if reading is None else {"k_rtts": config_lib.variant(variant, rtts_reading=reading).k_rtts}
    if damping is not None:
        body["seg_damping"] = damping
    zero = task_spec(task, time_limit=zero_seconds, body=body or None)
    rec = Engine(zero, 1, threads=1).run(np.zeros(zero.action_size), record=True).record
    rise = float(rec["positions"][:, 0, :, 1].max() - zero.config.body.r_seg)
    spec = task_spec(task, time_limit=seconds, body=body or None)
    controller = make_controller("sense", spec)
    rng = np.random.default_rng(seed)
    thetas = rng.normal(scale=SIGMA_INIT, size=(n_random, controller.num_params))
    rollout = Engine(spec, n_random, threads=threads).run(controller.policy(thetas), record=True)
    pos = rollout.record["positions"]
    turned = sum(gait_lib.turned_over_fraction(pos[:, i]) > 0 for i in range(n_random))
    return {
        "body": variant,
        "task": task,
        "reading": reading or "Table 1",
        "k_rtts": spec.config.body.k_rtts,
        "seg_damping": spec.config.body.seg_damping,
        "timestep": spec.config.timestep,
        "zero_feedback_highest_rise_m": round(rise, 3),
        "random_turned_over": int(turned),
        "random_diverged": int(rollout.diverged.sum()),
        "random": n_random,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--zero-seconds", type=float, default=10.0)
    p.add_argument("--seconds", type=float, default=20.0, help="length of the random controllers' episodes")
    p.add_argument("--random", type=int, default=20, help="random first-epoch controllers per body (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument(
        "--damping",
        choices=["axial", "full"],
        default=None,
        help="the intersegment damper of every body (default: each body's own, axial)",
    )
    args = p.parse_args(argv)
    rows = []
    print("damper:", args.damping or "each body's own")
    print(f"{'body':<16} {'reading':<8} {'k_RTTS':>7} {'dt':>6}  {'zero-feedback rise':>18}  random turned over")
    for variant, task, reading in CASES:
        r = measure(
            variant, task, reading, args.zero_seconds, args.seconds, args.random, args.seed, args.threads, args.damping
        )
        rows.append(r)
        print(
            f"{variant:<16} {r['reading']:<8} {r['k_rtts']:>7.3f} {r['timestep']:>6.4f}  "
            f"{r['zero_feedback_highest_rise_m']:>16.3f} m  {r['random_turned_over']} of {r['random']}"
            f" ({r['random_diverged']} diverged)",
            flush=True,
        )
    print(json.dumps({"rtts_reading": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
