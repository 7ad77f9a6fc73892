"""Speed benchmark: physics cost against N, and the CPG's overhead over a fair floor.

For each N it measures, on this machine, in one run:

* `steps_per_s`, `sim_per_wall`: physics steps, and simulated seconds, per wall
  second on one core, while the body moves in a gait with grips and contacts: the
  inputs of a recorded travelling-wave episode (ctrl, eq_active, anchors at every
  physics step) are replayed by `mujoco.batch.Batch.rollout` in C, so no Python
  runs between steps. `sim_per_wall_feedback` is the same for the gait of the batch
  runs below (the wave plus random feedback, which grips more);
* `batch_s`: wall seconds for a population of `population` episodes on
  `threads` threads with the CPG, the sensors and a linear feedback policy
  running in the loop (the `Engine`);
* `floor_s`: the same batch replaying the very same recorded inputs through
  `mujoco.batch`, one control step at a time, with no controller work. The ratio
  batch_s / floor_s is the controller's overhead.

Each timed part runs `--repeat` times, interleaved, and the fastest is kept,
because the machine is shared and noisy. The last line of the output is JSON.

    python -m sensecpg_mj.bench                    # the README's table, a few minutes
    python -m sensecpg_mj.bench --segments 5 --repeat 1 --batch-seconds 5
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import pathlib
import platform
import sys
import time

import mujoco
import mujoco.batch
import numpy as np

from sensecpg_mj import waves
from sensecpg_mj.engine import Engine
from sensecpg_mj.reference import compiled
from sensecpg_mj.task import task_spec

__all__ = ["measure", "main", "DEFAULT_SEGMENTS"]

DEFAULT_SEGMENTS = (5, 10, 20, 40, 80)
FEEDBACK_SCALE = 0.2  # small random feedback on top of the wave: a gait that keeps gripping


def _default_batch_seconds(n: int) -> float:
    # N = 5 is the paper's epoch (20 x 50 s); bigger bodies get shorter episodes so the
    # whole benchmark stays within minutes. The JSON records what was run.
    return 50.0 if n <= 10 else 10.0 if n <= 20 else 4.0


def _policy(spec, population: int, seed: int):
    rng = np.random.default_rng(seed)
    w = rng.normal(scale=FEEDBACK_SCALE, size=(population, spec.action_size, spec.n_mechanosensors))

    def policy(obs):  # the engine's groups are contiguous runs of copies: slice, do not copy
        rows = slice(obs.copies[0], obs.copies[-1] + 1)
        return np.einsum("pam,pm->pa", w[rows], obs.mechanosensors)

    return policy


def physics_speed(
    n: int, seconds: float, seed: int = 0, repeat: int = 1, feedback: bool = False, sim: dict | None = None
) -> dict:
    """Physics steps per second on one core, replaying a recorded gait in C (the
    fastest of `repeat` replays). The gait is the open-loop travelling wave, or with
    `feedback` the wave plus the batch runs' random feedback."""
    spec = task_spec("crawl", n_segments=n, time_limit=seconds, sim=sim)
    eng = Engine(spec, 1, threads=1)
    phases = waves.travelling_wave(spec.config.body)
    policy = _policy(spec, 1, seed) if feedback else np.zeros(spec.action_size)
    rec = eng.run(policy, phases=phases, record_inputs=True)
    inputs = rec.inputs
    n_sub = spec.config.n_substeps
    m = eng.model
    # per physics step, in mjtState's order: ctrl, qfrc_applied (the paper's lever),
    # eq_active, mocap_pos (each held over its control step)
    S = mujoco.mjtState
    spec_bits = S.mjSTATE_CTRL | S.mjSTATE_QFRC_APPLIED | S.mjSTATE_EQ_ACTIVE | S.mjSTATE_MOCAP_POS
    t = len(inputs["ctrl"])
    ctrl = np.concatenate(
        [inputs[k][:, 0].reshape(t, -1) for k in ("ctrl", "qfrc_applied", "eq_active", "mocap_pos")], axis=1
    )
    assert ctrl.shape[1] == mujoco.mj_stateSize(m, int(spec_bits))
    control = np.repeat(ctrl, n_sub, axis=0)[None]
    batch = mujoco.batch.Batch(m, 1, 1)
    flags = batch.expand("opt.disableflags")
    flags[:] = flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)  # as the engine's substeps run
    if "tendon_frictionloss" in inputs:
        # SimOptions.coulomb "tendon": a rollout cannot change a model field as it goes, so the
        # dry frictions keep their mean limits over the episode (the same constraints, each
        # held at one limit: the gait differs a little, the cost per step does not)
        batch.expand("tendon_frictionloss")[:] = inputs["tendon_frictionloss"][:, 0].mean(axis=0)
    wall = math.inf
    for _ in range(repeat):
        batch.reset()
        t0 = time.perf_counter()
        out = batch.rollout(control.shape[1], control=control, control_spec=int(spec_bits), record=("qpos",))
        wall = min(wall, time.perf_counter() - t0)
    if not np.all(np.isfinite(out["qpos"])):
        raise RuntimeError(f"N={n}: the replayed gait diverged")
    steps = control.shape[1]
    grip_fraction = float(inputs["eq_active"].mean())
    return {"steps_per_s": steps / wall, "sim_per_wall": steps * m.opt.timestep / wall, "grip_fraction": grip_fraction}


def batch_overhead(
    n: int, population: int, threads: int, seconds: float, repeat: int, seed: int = 0, sim: dict | None = None
) -> dict:
    spec = task_spec("crawl", n_segments=n, time_limit=seconds, sim=sim)
    eng = Engine(spec, population, threads=threads)
    phases = np.stack([waves.travelling_wave(spec.config.body, lag=lag) for lag in np.linspace(0.3, 1.5, population)])
    policy = _policy(spec, population, seed)
    inputs = eng.run(policy, phases=phases, record_inputs=True).inputs
    batch_s, floor_s = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        eng.run(policy, phases=phases)
        batch_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        eng.replay(inputs)
        floor_s.append(time.perf_counter() - t0)
    return {
        "batch_s": min(batch_s),
        "floor_s": min(floor_s),
        "ratio": min(batch_s) / min(floor_s),
        "batch_s_all": [round(x, 3) for x in batch_s],
        "floor_s_all": [round(x, 3) for x in floor_s],
    }


def training_epochs(epochs: int = 3, threads: int = 2, seed: int = 0, log=print, seconds: float | None = None) -> dict:
    """Time whole crawl-sense epochs as the trainer runs them (ask, the batched rollout of
    20 episodes of 50 s, tell, the metrics row and the atomic checkpoint), against the
    replay floor of the same epoch's inputs."""
    import tempfile

    from sensecpg_mj.controllers import SenseCPG
    from sensecpg_mj.pgpe import PGPE
    from sensecpg_mj.training.run import RunFolder

    spec = task_spec("crawl", time_limit=seconds)
    ctrl = SenseCPG(spec)
    pgpe = PGPE(ctrl.num_params, pairs=10, seed=seed)
    engine = Engine(spec, pgpe.population, threads=threads)
    rows = []
    log(f"{'epoch':>5} {'epoch_s':>8} {'rollout_s':>9} {'pgpe_s':>8} {'bookkeeping_s':>13} {'floor_s':>8} {'ratio':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        run = RunFolder(tmp)
        for e in range(1, epochs + 1):
            t0 = time.perf_counter()
            thetas = pgpe.ask()
            policy = ctrl.policy(thetas)
            t1 = time.perf_counter()
            rollout = engine.run(policy)
            t2 = time.perf_counter()
            summary = pgpe.tell(rollout.returns)
            t3 = time.perf_counter()
            k = int(np.argmax(rollout.returns))
            run.save_best(thetas[k], float(rollout.returns[k]), e, ctrl.unflatten(thetas[k]))
            run.append_metrics(
                {
                    "epoch": e,
                    "mean": summary["mean"],
                    "max": summary["max"],
                    "best": summary["best"],
                    "sigma_mean": summary["sigma_mean"],
                    "seconds": t3 - t0,
                    "diverged": 0,
                }
            )
            run.save_checkpoint(pgpe.state_dict(), e, thetas[k], float(rollout.returns[k]))
            t4 = time.perf_counter()
            inputs = engine.run(policy, record_inputs=True).inputs  # the same episodes, recorded
            t5 = time.perf_counter()
            engine.replay(inputs)
            floor = time.perf_counter() - t5
            row = {
                "epoch": e,
                "epoch_s": t4 - t0,
                "rollout_s": t2 - t1,
                "pgpe_s": (t1 - t0) + (t3 - t2),
                "bookkeeping_s": t4 - t3,
                "floor_s": floor,
                "ratio": (t4 - t0) / floor,
            }
            rows.append(row)
            log(
                f"{e:>5} {row['epoch_s']:>8.3f} {row['rollout_s']:>9.3f} {row['pgpe_s']:>8.4f} "
                f"{row['bookkeeping_s']:>13.4f} {row['floor_s']:>8.3f} {row['ratio']:>6.3f}"
            )
    engine.close()
    ratios = np.array([r["ratio"] for r in rows])
    share = {k: float(np.mean([r[k] / r["epoch_s"] for r in rows])) for k in ("pgpe_s", "bookkeeping_s")}
    log(
        f"epoch / floor: median {np.median(ratios):.3f} x (min {ratios.min():.3f}, max {ratios.max():.3f}) over "
        f"{len(rows)} epochs, each against the floor measured right after it; PGPE "
        f"{100 * share['pgpe_s']:.2f} % and bookkeeping {100 * share['bookkeeping_s']:.2f} % of an epoch"
    )
    return {
        "training": rows,
        "pgpe_share": share["pgpe_s"],
        "bookkeeping_share": share["bookkeeping_s"],
        "median_ratio": float(np.median(ratios)),
        "min_ratio": float(ratios.min()),
        "max_ratio": float(ratios.max()),
    }


def pointmass_speed(n: int, seconds: float, population: int, repeat: int, seed: int = 0) -> dict:
    """Simulated seconds per wall second on one core of the compiled point-mass engine, in
    the batch runs' feedback gait (the waves with random linear feedback), the fastest of
    `repeat` episodes of the whole population."""
    from sensecpg_mj.pointmass_engine import PointMassEngine

    spec = task_spec("crawl", n_segments=n, time_limit=seconds)
    eng = PointMassEngine(spec, population)
    phases = np.stack([waves.travelling_wave(spec.config.body, lag=lag) for lag in np.linspace(0.3, 1.5, population)])
    policy = _policy(spec, population, seed)
    eng.run(policy, phases=phases, n_steps=2)  # compiles the kernel (or loads it from Numba's cache)
    wall = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        rollout = eng.run(policy, phases=phases)
        wall = min(wall, time.perf_counter() - t0)
    return {
        "engine": "pointmass",
        "N": n,
        "timestep": eng.model.dt_sub,
        "integrator": eng.model.integrator,
        "sim_per_wall": population * seconds / wall,
        "population": population,
        "episode_seconds": seconds,
        "diverged": int(rollout.diverged.sum()),
    }


def _exponent(rows: list[dict], key: str = "sim_per_wall", n_key: str = "N") -> dict | None:
    """Cost per simulated second ~ N^p between the smallest and the largest N of `rows`."""
    if len(rows) < 2:
        return None
    ns = [r[n_key] for r in rows]
    lo, hi = rows[int(np.argmin(ns))], rows[int(np.argmax(ns))]
    return {"from": lo[n_key], "to": hi[n_key], "p": math.log(lo[key] / hi[key]) / math.log(hi[n_key] / lo[n_key])}


def measure(
    segments=DEFAULT_SEGMENTS,
    population: int = 20,
    threads: int = 2,
    repeat: int = 3,
    physics_seconds: float | None = None,
    batch_seconds: float | None = None,
    seed: int = 0,
    log=print,
    sim: dict | None = None,
    pointmass: bool = True,
) -> dict:
    rows, engines = [], []
    log(
        f"{'N':>3} {'timestep':>8} {'steps/s':>9} {'sim/wall':>9} {'(feedback)':>10} {'episodes':>8} "
        f"{'batch_s':>8} {'floor_s':>8} {'ratio':>6}"
    )
    for n in segments:
        spec = task_spec("crawl", n_segments=n, sim=sim)
        ps = physics_seconds or (20.0 if n <= 20 else 10.0)
        bs = batch_seconds or _default_batch_seconds(n)
        speed = physics_speed(n, ps, seed, repeat, sim=sim)
        fb = physics_speed(n, ps, seed, repeat, feedback=True, sim=sim)
        speed["sim_per_wall_feedback"] = fb["sim_per_wall"]
        speed["grip_fraction_feedback"] = fb["grip_fraction"]
        over = batch_overhead(n, population, threads, bs, repeat, seed, sim=sim)
        row = {
            "segments": n,
            "timestep": spec.config.timestep,
            **speed,
            "physics_seconds": ps,
            "population": population,
            "threads": threads,
            "episode_seconds": bs,
            **over,
        }
        rows.append(row)
        engines.append(
            {
                "engine": "mujoco",
                "N": n,
                "timestep": row["timestep"],
                # the engine's batch with its CPG and policy, per core (its threads share the work)
                "sim_per_wall": population * bs / (row["batch_s"] * min(threads, population)),
                "sim_per_wall_physics": row["sim_per_wall_feedback"],
                "batch_s": row["batch_s"],
                "floor_s": row["floor_s"],
            }
        )
        if pointmass:
            engines.append(pointmass_speed(n, bs, population, repeat, seed))
        log(
            f"{n:>3} {row['timestep']:>8.4f} {row['steps_per_s']:>9.0f} {row['sim_per_wall']:>9.2f} "
            f"{row['sim_per_wall_feedback']:>10.2f} {population:>3}x{bs:<4g} {row['batch_s']:>8.2f} "
            f"{row['floor_s']:>8.2f} {row['ratio']:>6.3f}"
        )
    result = {
        "bench": rows,
        "engines": engines,
        "sim": sim or {},
        "machine": _machine_facts(),
    }
    result["engine_cost_exponents"] = {
        name: _exponent([e for e in engines if e["engine"] == name]) for name in ("mujoco", "pointmass")
    }
    for e in engines:
        rate = f"{e['sim_per_wall']:8.2f} sim s / wall s on one core"
        log(f"{e['engine']:>9} N={e['N']:<3} timestep {e['timestep']:.6f} s: {rate}")
    ns = [r["segments"] for r in rows]
    if len(ns) >= 2:
        lo, hi = rows[int(np.argmin(ns))], rows[int(np.argmax(ns))]
        # cost per simulated second ~ N^p
        span = math.log(hi["segments"] / lo["segments"])
        p = math.log(lo["sim_per_wall"] / hi["sim_per_wall"]) / span
        p_fb = math.log(lo["sim_per_wall_feedback"] / hi["sim_per_wall_feedback"]) / span
        result["cost_exponent"] = {"from": lo["segments"], "to": hi["segments"], "p": p, "p_feedback": p_fb}
        log(
            f"cost per simulated second grows as N^{p:.2f} between N = {lo['segments']} and {hi['segments']} "
            f"(N^{p_fb:.2f} in the feedback gait)"
        )
    return result


def _strict_json(x) -> str:
    """One strict JSON line (NaN and inf as null)."""
    from sensecpg_mj.training.run import json_safe

    return json.dumps(json_safe(x), allow_nan=False)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m sensecpg_mj.bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--segments", default=",".join(map(str, DEFAULT_SEGMENTS)), help="comma-separated N (default 5,10,20,40,80)"
    )
    parser.add_argument("--population", type=int, default=20, help="episodes per batch (default 20)")
    parser.add_argument("--threads", type=int, default=2, help="batch threads (default 2)")
    parser.add_argument("--repeat", type=int, default=3, help="timed repetitions, fastest kept (default 3)")
    parser.add_argument(
        "--batch-seconds",
        type=float,
        default=None,
        help="episode length of the batch runs (default 50 s for N <= 10, 10 s to N = 20, 4 s above)",
    )
    parser.add_argument(
        "--physics-seconds",
        type=float,
        default=None,
        help="simulated seconds of the one-core physics measurement (default 20, 10 above N = 20)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--json-out",
        metavar="PATH",
        help="also write the JSON result to PATH "
        "(docs/measurements/bench.json feeds docs/performance.md: python -m sensecpg_mj.performance)",
    )
    parser.add_argument(
        "--training",
        type=int,
        metavar="EPOCHS",
        default=0,
        help="instead, time EPOCHS whole crawl-sense training epochs against their replay floor",
    )
    parser.add_argument(
        "--sim",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a SimOptions field, e.g. --sim solver=CG (repeatable)",
    )
    return parser


def _parse(argv: list[str] | None):
    """(args, the SimOptions overrides, the N list), each checked; bad input exits 2."""
    parser = _parser()
    args = parser.parse_args(argv)
    sim = {}
    for item in args.sim:
        key, sep, value = item.partition("=")
        if not sep:
            parser.error(f"--sim takes FIELD=VALUE, got {item!r}")
        try:
            sim[key] = json.loads(value)
        except json.JSONDecodeError:
            sim[key] = value
    try:
        task_spec("crawl", sim=sim)
    except (ValueError, TypeError) as e:
        parser.error(f"--sim: {e}")
    try:
        segments = [int(x) for x in args.segments.split(",")]
        if any(n < 3 for n in segments):
            raise ValueError("every N must be at least 3")
    except ValueError as e:
        parser.error(f"--segments: {e}")
    for name in ("population", "threads", "repeat"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1")
    for name in ("batch_seconds", "physics_seconds"):
        v = getattr(args, name)
        if v is not None and not v > 0:
            parser.error(f"--{name.replace('_', '-')} must be positive")
    return args, sim, segments


def main(argv: list[str] | None = None) -> int:
    args, sim, segments = _parse(argv)
    if args.training:
        result = training_epochs(args.training, args.threads, args.seed)
        result["machine"] = _machine_facts()
    else:
        result = measure(
            segments,
            args.population,
            args.threads,
            args.repeat,
            args.physics_seconds,
            args.batch_seconds,
            args.seed,
            sim=sim,
            pointmass=compiled.available(),
        )
    result["date"] = datetime.date.today().isoformat()
    result["command"] = " ".join(["python -m sensecpg_mj.bench", *(argv if argv is not None else sys.argv[1:])])
    line = _strict_json(result)
    print(line)
    if args.json_out:
        pathlib.Path(args.json_out).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(args.json_out).write_text(line + "\n")
    return 0


def _machine_facts() -> dict:
    return {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "platform": platform.platform(),
    }


if __name__ == "__main__":
    raise SystemExit(main())
