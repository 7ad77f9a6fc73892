"""How training scales: epoch time against workers, population and segments, and what
the paper's full budgets would cost on a cluster.

    python -m sensecpg_mj.scaling                 # everything, about 6 minutes on 2 cores
    python -m sensecpg_mj.scaling --only workers  # one part

An epoch here is what the trainer's backend does in one epoch: the episodes of 2K
parameter sets of SenseCPG (drawn by PGPE from sigma = 2), on the local backend (one
engine, T threads) or the Ray backend (W actors, one engine each). Each time is the
fastest of `--repeat` epochs after one untimed warm-up (Ray's workers start and compile
their model in it), because the machine is shared.

* workers: 1 and 2 worker processes, local and Ray, 20 episodes of 50 s on 5 segments:
  the parallel efficiency t(1) / (W t(W)), and Ray's overhead t_ray(W) / t_local(W) - 1;
* population: 20, 40 and 80 episodes (local, all workers);
* segments: 20 episodes of 10 s at 5, 40 and 80 segments (local, all workers);
* segments / tasks: the cost of a simulated second of every task's body (5, 40 and 80
  segments, and the stiffer bodies with their smaller timesteps), from short episodes
  (on the ceiling, a body that falls stops: only what was simulated counts);
* the projection: the paper's full budgets (`reproduction.plan`, 10 seeds of every
  5-segment experiment, 1 of 40 and of 80 segments at 2000 epochs) on a 64-core
  cluster, from the measured core-seconds per simulated second and the measured
  efficiency at 2 workers, assumed to hold at 64 (marked as a projection).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from sensecpg_mj.controllers import make_controller
from sensecpg_mj.pgpe import PGPE
from sensecpg_mj.task import TASK_NAMES, task_spec
from sensecpg_mj.training.backends import make_backend
from sensecpg_mj.training.presets import PRESETS

__all__ = [
    "epoch_time",
    "workers_scaling",
    "population_scaling",
    "segments_scaling",
    "task_costs",
    "projection",
    "main",
]

PARTS = ("workers", "population", "segments", "tasks", "projection")
# short episodes for the per-simulated-second cost of the big bodies
TASK_SECONDS = {"crawl_40": 2.0, "crawl_80": 1.0}


def _thetas(controller, population: int, seed: int = 0) -> np.ndarray:
    return PGPE(controller.num_params, pairs=population // 2, seed=seed).ask()


def epoch_time(
    backend: str = "local",
    workers: int = 2,
    population: int = 20,
    task: str = "crawl",
    seconds: float | None = None,
    repeat: int = 2,
    address: str | None = None,
) -> dict:
    """The fastest of `repeat` epochs after a warm-up."""
    spec = task_spec(task, time_limit=seconds)
    controller = make_controller("sense", spec)
    thetas = _thetas(controller, population)
    b = make_backend(
        backend,
        spec,
        "sense",
        population,
        threads=workers,
        workers=workers if backend == "ray" else None,
        address=address,
    )
    try:
        b.evaluate(thetas)  # warm-up
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            b.evaluate(thetas)
            times.append(time.perf_counter() - t0)
    finally:
        b.close()
    sim = population * spec.time_limit
    if backend == "local":  # a copy that fell off the ceiling stops early: count what was simulated
        r = b.last_rollout
        steps = np.where(r.fell, r.fell_at + 1, r.n_steps)
        sim = float(steps.sum()) * spec.config.sim.control_dt
    return {
        "backend": backend,
        "workers": workers,
        "population": population,
        "task": task,
        "segments": spec.config.body.n_segments,
        "timestep": spec.config.timestep,
        "episode_s": spec.time_limit,
        "epoch_s": min(times),
        "epoch_s_all": [round(t, 3) for t in times],
        "simulated_s": sim,
        "sim_s_per_wall_s": sim / min(times),
    }


def workers_scaling(counts=(1, 2), repeat: int = 2, log=print) -> dict:
    rows = []
    for backend in ("local", "ray"):
        for w in counts:
            rows.append(epoch_time(backend, w, repeat=repeat))
            log(f"  {backend:<5} {w} worker(s): {rows[-1]['epoch_s']:.3f} s an epoch")
    t = {(r["backend"], r["workers"]): r["epoch_s"] for r in rows}
    eff = {f"{b}_{w}": t[(b, counts[0])] * counts[0] / (w * t[(b, w)]) for b in ("local", "ray") for w in counts}
    overhead = {str(w): t[("ray", w)] / t[("local", w)] - 1.0 for w in counts}
    return {"rows": rows, "efficiency": eff, "ray_overhead": overhead}


def population_scaling(sizes=(20, 40, 80), workers: int = 2, repeat: int = 2, log=print) -> dict:
    rows = []
    for p in sizes:
        rows.append(epoch_time("local", workers, population=p, repeat=repeat))
        log(f"  {p} episodes: {rows[-1]['epoch_s']:.3f} s an epoch")
    return {"rows": rows}


def segments_scaling(sizes=(5, 40, 80), seconds: float = 10.0, workers: int = 2, repeat: int = 2, log=print) -> dict:
    """Measured epochs of 20 episodes of the same length at N = 5, 40, 80 (Table 1 body)."""
    rows = []
    for n in sizes:
        task = {5: "crawl", 40: "crawl_40", 80: "crawl_80"}.get(n)
        if task is None:
            raise ValueError(f"segments must be among 5, 40, 80, got {n}")
        rows.append(epoch_time("local", workers, population=20, task=task, seconds=seconds, repeat=repeat))
        log(f"  N={n:<3}: {rows[-1]['epoch_s']:.3f} s an epoch of 20 x {seconds:g} s")
    return {"rows": rows, "episode_s": seconds}


def task_costs(workers: int = 2, repeat: int = 2, seconds: float = 10.0, log=print) -> dict:
    """Core-seconds per simulated second of each task's body (20 episodes, short)."""
    rows = []
    for task in TASK_NAMES:
        r = epoch_time(
            "local", workers, population=20, task=task, seconds=TASK_SECONDS.get(task, seconds), repeat=repeat
        )
        r["core_s_per_sim_s"] = workers / r["sim_s_per_wall_s"]
        rows.append(r)
        full = 20 * task_spec(task).time_limit * r["core_s_per_sim_s"] / workers
        r["full_epoch_s_projected"] = full
        log(
            f"  {task:<12} N={r['segments']:<3} dt={r['timestep'] * 1e3:g} ms: "
            f"{r['core_s_per_sim_s'] * 1e3:.2f} core-ms per simulated second; an epoch of 20 x "
            f"{task_spec(task).time_limit:g} s on {workers} workers: {full:.1f} s (projected)"
        )
    return {"rows": rows}


def projection(tasks: dict, efficiency: float, cores: int = 64, seeds: int = 10) -> dict:
    """Wall hours of the paper's full budgets on `cores` cores (a projection)."""
    cost = {r["task"]: r["core_s_per_sim_s"] for r in tasks["rows"]}
    rows, total = [], 0.0
    for p in PRESETS.values():
        spec = task_spec(p.task)
        n_seeds = 1 if spec.config.body.n_segments > 5 else seeds
        core_s = p.epochs * 20 * spec.time_limit * cost[p.task] * n_seeds
        rows.append({"preset": p.name, "seeds": n_seeds, "epochs": p.epochs, "core_hours": core_s / 3600.0})
        total += core_s
    return {
        "cores": cores,
        "efficiency_assumed": efficiency,
        "rows": rows,
        "core_hours": total / 3600.0,
        "wall_hours": total / 3600.0 / (cores * efficiency),
        "projection": True,
        "note": "a projection: the measured cost per simulated second of each body, times the paper's "
        "budgets, over 64 cores at the efficiency measured with 2 workers",
    }


def _strict_json(x) -> str:
    """One strict JSON line (NaN and inf as null)."""
    from sensecpg_mj.training.run import json_safe

    return json.dumps(json_safe(x), allow_nan=False)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m sensecpg_mj.scaling", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--only", choices=PARTS, action="append", help="run only these parts (repeatable)")
    p.add_argument("--repeat", type=int, default=2, help="timed epochs per point, fastest kept (default 2)")
    p.add_argument("--cores", type=int, default=64, help="cluster size of the projection (default 64)")
    args = p.parse_args(argv)
    if args.repeat < 1 or args.cores < 1:
        p.error("--repeat and --cores must be at least 1")
    parts = args.only or list(PARTS)
    out: dict = {"cpus": os.cpu_count()}
    if "workers" in parts or "projection" in parts:
        print("epoch time against worker processes (20 episodes of 50 s, 5 segments):")
        out["workers"] = workers_scaling(repeat=args.repeat)
        for k, v in out["workers"]["efficiency"].items():
            print(f"  parallel efficiency {k}: {v:.3f}")
        for k, v in out["workers"]["ray_overhead"].items():
            print(f"  Ray overhead at {k} worker(s): {100 * v:+.1f} %")
    if "population" in parts:
        print("epoch time against population (local, 2 workers, 50 s, 5 segments):")
        out["population"] = population_scaling(repeat=args.repeat)
    if "segments" in parts:
        print("epoch time against segments (local, 2 workers, 20 episodes of 10 s):")
        out["segments"] = segments_scaling(repeat=args.repeat)
    if "tasks" in parts or "projection" in parts:
        print("cost of a simulated second, by task (local, 2 workers, 20 short episodes):")
        out["tasks"] = task_costs(repeat=args.repeat)
    if "projection" in parts:
        eff = out["workers"]["efficiency"]["ray_2"]
        out["projection"] = projection(out["tasks"], eff, cores=args.cores)
        pr = out["projection"]
        print(
            f"PROJECTION: the paper's full budgets ({pr['core_hours']:.0f} core-hours) on {args.cores} cores at "
            f"efficiency {eff:.2f}: {pr['wall_hours']:.1f} h"
        )
    print(_strict_json(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
