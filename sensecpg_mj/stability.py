"""How large a physics timestep the caterpillar bodies tolerate, and how accurate
it is: the measurements behind `config.default_timestep`.

For each body (Table 1, condition A, condition B, the ground/ceiling body) and each
candidate timestep, a population runs for 100 s: four open-loop travelling waves
(sensecpg_mj.waves) with grips, and random SenseCPG feedback policies whose
weights are drawn like PGPE's first epoch (normal, sigma 2), which drive the
oscillators hard and switch the grips often. A timestep passes when no copy
diverges.

With `--accuracy`, each body instead runs the four open-loop waves for 10 s at each
timestep, and the displacement is compared with the finest timestep's. (Some
waves of the stiff bodies are chaotic: their displacement does not converge as the
timestep shrinks. The table shows which.)

    python -m sensecpg_mj.stability                 # N = 5, about 3 minutes on 2 cores
    python -m sensecpg_mj.stability --accuracy      # about 2 minutes
    python -m sensecpg_mj.stability --segments 80 --timesteps 0.002 --random 4
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sensecpg_mj import config as config_lib
from sensecpg_mj import waves
from sensecpg_mj import model as model_lib
from sensecpg_mj.engine import Engine
from sensecpg_mj.task import task_spec

__all__ = ["BODIES", "check", "main"]

# body label -> suite task with that body on flat ground
BODIES = {"table1": "crawl", "condition_a": "condition_a", "condition_b": "condition_b", "ground": "ground"}
WAVE_LAGS = (0.3, 0.5, 1.0, 1.57)


def check(
    task: str,
    timestep: float,
    *,
    n_segments: int | None = None,
    seconds: float = 100.0,
    n_random: int = 12,
    seed: int = 0,
    threads: int = 2,
    sim: dict | None = None,
) -> dict:
    """Run the population once; returns a summary dict. `sim` overrides other SimOptions."""
    spec = task_spec(task, time_limit=seconds, sim={**(sim or {}), "timestep": timestep}, n_segments=n_segments)
    body = spec.config.body
    p = len(WAVE_LAGS) + n_random
    phases = np.tile(waves.travelling_wave(body), (p, 1))
    for k, lag in enumerate(WAVE_LAGS):
        phases[k] = waves.travelling_wave(body, lag=lag)
    rng = np.random.default_rng(seed)
    w = rng.normal(scale=2.0, size=(p, spec.action_size, spec.n_mechanosensors))
    b = rng.normal(scale=2.0, size=(p, spec.action_size))
    w[: len(WAVE_LAGS)] = 0.0
    b[: len(WAVE_LAGS)] = 0.0

    shortest = np.full(p, np.inf)
    deepest = np.zeros(p)  # how far a centre came past its rest height r_seg, into the substrate

    def policy(obs):
        c = obs.copies
        links = np.linalg.norm(np.diff(obs.positions, axis=1), axis=2)
        shortest[c] = np.minimum(shortest[c], links.min(axis=1))
        deepest[c] = np.maximum(deepest[c], model_lib.depth_into_substrate(spec.config, obs.positions).max(axis=1))
        return np.einsum("pam,pm->pa", w[c], obs.mechanosensors) + b[c]

    t0 = time.perf_counter()
    rollout = Engine(spec, p, threads=threads).run(policy, phases=phases)
    wall = time.perf_counter() - t0
    div = rollout.diverged_at
    ok = div < 0
    return {
        "task": task,
        "segments": body.n_segments,
        "timestep": timestep,
        "contact_timeconst": spec.config.contact_timeconst,
        "seconds": seconds,
        "copies": p,
        "diverged": int((div >= 0).sum()),
        "first_divergence_s": float((div[div >= 0].min() + 1) * spec.config.sim.control_dt)
        if (div >= 0).any()
        else None,
        "wave_returns": [round(float(x), 4) for x in rollout.returns[: len(WAVE_LAGS)]],
        "shortest_link_m": round(float(shortest[ok].min()), 4) if ok.any() else None,
        "link_limit_m": round(2 * body.r_seg * spec.config.sim.min_link_fraction, 4),
        "deepest_penetration_m": round(float(deepest[ok].max()), 4) if ok.any() else None,
        "wall_s": round(wall, 1),
    }


def accuracy(
    task: str,
    timesteps,
    *,
    seconds: float = 10.0,
    threads: int = 2,
    n_segments: int | None = None,
    sim: dict | None = None,
) -> dict:
    """Displacement of the four waves at each timestep, and the relative error against
    the finest timestep (the error is divided by max(|reference|, 5 cm)), with the
    body's default contacts throughout. `sim` overrides other SimOptions."""
    timesteps = sorted(timesteps, reverse=True)
    # the contacts stay the body's default (at its default timestep) at every timestep, so
    # the error is the integrator's alone
    tc = task_spec(task, n_segments=n_segments, sim=sim).config.contact_timeconst
    out = {}
    for dt in timesteps:
        sim_dt = {**(sim or {}), "timestep": dt, "contact_timeconst": tc}
        spec = task_spec(task, time_limit=seconds, sim=sim_dt, n_segments=n_segments)
        phases = np.stack([waves.travelling_wave(spec.config.body, lag=lag) for lag in WAVE_LAGS])
        r = Engine(spec, len(WAVE_LAGS), threads=threads).run(np.zeros(spec.action_size), phases=phases)
        out[dt] = r.returns
    ref = out[timesteps[-1]]
    rows = []
    for dt in timesteps:
        err = np.abs(out[dt] - ref) / np.maximum(np.abs(ref), 0.05)
        rows.append(
            {
                "task": task,
                "timestep": dt,
                "returns": [round(float(x), 4) for x in out[dt]],
                "rel_error": [round(float(x), 3) for x in err],
            }
        )
    return {"task": task, "segments": spec.config.body.n_segments, "lags": list(WAVE_LAGS), "rows": rows}


def _strict_json(x) -> str:
    """One strict JSON line (NaN and inf as null)."""
    from sensecpg_mj.training.run import json_safe

    return json.dumps(json_safe(x), allow_nan=False)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m sensecpg_mj.stability",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--timesteps",
        default="0.0005,0.001,0.002,0.0025,0.005",
        help="comma-separated candidate timesteps, s; each must divide 0.01",
    )
    parser.add_argument("--bodies", default=",".join(BODIES), help=f"comma-separated, from {list(BODIES)}")
    parser.add_argument("--segments", type=int, default=None, help="N (default: 5)")
    parser.add_argument("--seconds", type=float, default=100.0)
    parser.add_argument("--random", type=int, default=12, help="random feedback policies per run (default 12)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--contact-timeconst",
        type=float,
        default=None,
        metavar="S",
        help="the contacts' solref time constant, s (default: the body's, config.default_contact_timeconst)",
    )
    parser.add_argument(
        "--sim",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change one of MuJoCo's SimOptions from today's, e.g. ts_lever=link (0.2.6's lever); repeat for more",
    )
    parser.add_argument(
        "--accuracy",
        action="store_true",
        help="measure accuracy against the finest timestep instead (default timesteps 0.002,0.001,0.0005,0.00025)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.accuracy and args.timesteps == parser.get_default("timesteps"):
        args.timesteps = "0.002,0.001,0.0005,0.00025"
    try:
        timesteps = [float(x) for x in args.timesteps.split(",")]
        bodies = args.bodies.split(",")
        unknown = [b for b in bodies if b not in BODIES]
        if unknown:
            raise ValueError(f"unknown bodies {unknown}; choose from {list(BODIES)}")
        args.sim = config_lib.parse_assignments(config_lib.SimOptions, args.sim, "--sim")
        if "timestep" in args.sim:
            raise ValueError("--sim timestep=...: give the candidate timesteps with --timesteps")
        if args.contact_timeconst is not None:
            args.sim["contact_timeconst"] = args.contact_timeconst
    except ValueError as e:
        parser.error(str(e))
    if args.accuracy:
        return _main_accuracy(args, bodies, timesteps)
    return _main_stability(parser, args, bodies, timesteps)


def _main_accuracy(args, bodies: list[str], timesteps: list[float]) -> int:
    """--accuracy: each body's wave returns at each timestep, against the finest."""
    out = []
    print(
        f"{'body':<12} {'timestep':>9}  displacement in 10 s (m) of the waves with lags {list(WAVE_LAGS)}"
        f"  | relative error"
    )
    for name in bodies:
        acc = accuracy(BODIES[name], timesteps, threads=args.threads, n_segments=args.segments, sim=args.sim)
        acc["body"] = name
        out.append(acc)
        for row in acc["rows"]:
            print(f"{name:<12} {row['timestep']:>9.5f}  {row['returns']}  | {row['rel_error']}", flush=True)
    print(_strict_json({"accuracy": out}))
    return 0


def _main_stability(parser, args, bodies: list[str], timesteps: list[float]) -> int:
    """The stability table: divergence, shortest link and deepest contact per body and timestep."""
    results = []
    print(
        f"{'body':<12} {'N':>3} {'timestep':>9} {'contact':>8} {'diverged':>9} {'first (s)':>9} "
        f"{'shortest link (m)':>17} {'deepest (m)':>11} {'wall (s)':>8}  wave returns (m)"
    )
    for name in bodies:
        for dt in timesteps:
            try:
                r = check(
                    BODIES[name],
                    dt,
                    n_segments=args.segments,
                    seconds=args.seconds,
                    n_random=args.random,
                    seed=args.seed,
                    threads=args.threads,
                    sim=args.sim,
                )
            except ValueError as e:
                parser.error(str(e))
            r["body"] = name
            results.append(r)
            first = "-" if r["first_divergence_s"] is None else f"{r['first_divergence_s']:.2f}"
            short = "-" if r["shortest_link_m"] is None else f"{r['shortest_link_m']:.4f}"
            deep = "-" if r["deepest_penetration_m"] is None else f"{r['deepest_penetration_m']:.4f}"
            print(
                f"{name:<12} {r['segments']:>3} {dt:>9.5f} {r['contact_timeconst']:>8.4f} "
                f"{r['diverged']:>4}/{r['copies']:<4} {first:>9} {short:>17} {deep:>11} {r['wall_s']:>8.1f}  "
                f"{r['wave_returns']}",
                flush=True,
            )
    print(_strict_json({"stability": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
