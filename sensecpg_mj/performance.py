"""docs/performance.md, generated from the benchmarks' JSON: one table per benchmark, with
the machine and the date of the measurement. A new measurement replaces the old one (git
keeps the history); nothing here is typed by hand.

    python -m sensecpg_mj.bench --json-out docs/measurements/bench.json    # a few minutes
    python -m sensecpg_mj.performance                                     # the page

`bench` (`sensecpg_mj.bench`): physics speed against N on one core, and the engine's batch
against the replay floor measured in the same run. `training` (`bench --training`): whole
PGPE epochs against their floor.
"""

from __future__ import annotations

import argparse
import json
import pathlib

__all__ = ["render_page", "main", "SOURCES"]

SOURCES = {
    "bench": "docs/measurements/bench.json",
    "training": "docs/measurements/bench_training.json",
}


def _machine(m: dict) -> str:
    return (
        f"{m.get('cpus', '?')} CPUs, {m.get('platform', '?')}, Python {m.get('python', '?')}, "
        f"MuJoCo {m.get('mujoco', '?')}"
    )


def _bench(d: dict) -> list[str]:
    out = [
        "## Physics speed and the engine's overhead",
        "",
        f"Measured {d.get('date', '?')} on {_machine(d.get('machine', {}))}, with nothing else running: "
        f"`{d.get('command', 'python -m sensecpg_mj.bench')}`.",
        "",
        "Simulated seconds per wall second on one core, replaying a travelling wave in C (and the wave "
        "with random feedback, which grips more), and a population's batch on the engine with its "
        "controller against the floor that replays the same inputs, measured in the same run.",
        "",
        "| N | timestep (s) | sim s / wall s, wave | sim s / wall s, feedback | batch | batch_s | floor_s "
        "| batch / floor |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in d["bench"]:
        out.append(
            f"| {r['segments']} | {r['timestep']:g} | {r['sim_per_wall']:.2f} | {r['sim_per_wall_feedback']:.2f} | "
            f"{r['population']} x {r['episode_seconds']:g} s on {r['threads']} threads | {r['batch_s']:.2f} | "
            f"{r['floor_s']:.2f} | {r['ratio']:.3f} |"
        )
    if "cost_exponent" in d:
        c = d["cost_exponent"]
        out += [
            "",
            f"The cost of a simulated second grows as N^{c['p']:.2f} between N = {c['from']} and {c['to']} "
            f"(N^{c['p_feedback']:.2f} in the feedback gait).",
        ]
    return out


def _pointmass_scheme(rows: list[dict]) -> str:
    schemes = {r.get("integrator", "verlet") for r in rows if r["engine"] == "pointmass"}
    return " and ".join(sorted("explicit" if x == "verlet" else x for x in schemes)) or "explicit"


def _engines(d: dict) -> list[str]:
    """The two engines side by side: MuJoCo's batch and the compiled point-mass model, each
    with its CPG and policy in the loop, per core."""
    rows = d.get("engines") or []
    if not rows:
        return []
    out = [
        "## The two engines",
        "",
        "Simulated seconds per wall second on one core, in the feedback gait of the batch runs above, with the "
        "CPG and the policy in the loop: MuJoCo's population engine (its batch's rate over its threads) and the "
        "point-mass engine (`--physics pointmass`, the paper's own model compiled with Numba, in the "
        f"{_pointmass_scheme(rows)} sub-steps of the last columns; `python -m sensecpg_mj.reference.convergence` "
        "checks them against the explicit definition).",
        "",
        "| N | MuJoCo timestep (s) | MuJoCo | point-mass sub-step (s) | point-mass | point-mass / MuJoCo |",
        "|---|---|---|---|---|---|",
    ]
    by = {(r["engine"], r["N"]): r for r in rows}
    for n in sorted({r["N"] for r in rows}):
        mj, pm = by.get(("mujoco", n)), by.get(("pointmass", n))
        cells = [
            f"{mj['timestep']:g}" if mj else "-",
            f"{mj['sim_per_wall']:.2f}" if mj else "-",
            f"{pm['timestep']:g}" if pm else "-",
            f"{pm['sim_per_wall']:.2f}" if pm else "-",
            f"{pm['sim_per_wall'] / mj['sim_per_wall']:.2f}" if mj and pm else "-",
        ]
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    exps = {k: v for k, v in (d.get("engine_cost_exponents") or {}).items() if v}
    if exps:
        parts = [f"{k} N^{v['p']:.2f}" for k, v in exps.items()]
        lo, hi = next(iter(exps.values()))["from"], next(iter(exps.values()))["to"]
        out += ["", f"Cost of a simulated second between N = {lo} and {hi}: " + ", ".join(parts) + "."]
    return out


def _training(d: dict) -> list[str]:
    out = [
        "## Training epochs against their floor",
        "",
        f"Measured {d.get('date', '?')} on {_machine(d.get('machine', {}))}: "
        f"`{d.get('command', 'python -m sensecpg_mj.bench --training EPOCHS')}`.",
        "",
        "| epoch | epoch_s | rollout_s | pgpe_s | bookkeeping_s | floor_s | epoch / floor |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in d["training"]:
        out.append(
            f"| {r['epoch']} | {r['epoch_s']:.3f} | {r['rollout_s']:.3f} | {r['pgpe_s']:.4f} | "
            f"{r['bookkeeping_s']:.4f} | {r['floor_s']:.3f} | {r['ratio']:.3f} |"
        )
    out += ["", f"Median epoch / floor {d['median_ratio']:.3f} (min {d['min_ratio']:.3f}, max {d['max_ratio']:.3f})."]
    return out


RENDERERS = {"bench": _bench, "training": _training}


def render_page(root: pathlib.Path) -> str:
    """The page's Markdown, from the JSON files of `SOURCES` that exist under `root`."""
    lines = [
        "# Performance",
        "",
        "Generated by `python -m sensecpg_mj.performance` from the benchmarks' JSON; rerun the commands named "
        "below to remeasure. The machine is shared and its speed varies from one occasion to the next, so each "
        "table compares within one run (a batch against the floor measured beside it), and its absolute "
        "figures hold for its date only.",
    ]
    found = False
    for key, rel in SOURCES.items():
        path = root / rel
        if not path.exists():
            continue
        found = True
        data = json.loads(path.read_text())
        lines += ["", *RENDERERS[key](data)]
        if key == "bench" and data.get("engines"):
            lines += ["", *_engines(data)]
    if not found:
        raise FileNotFoundError(
            f"no benchmark JSON under {root}: run `python -m sensecpg_mj.bench --json-out {SOURCES['bench']}` first"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m sensecpg_mj.performance",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--root", default=".", help="the repository (default: here)")
    p.add_argument("--out", default="docs/performance.md")
    args = p.parse_args(argv)
    root = pathlib.Path(args.root)
    try:
        text = render_page(root)
    except FileNotFoundError as e:
        p.error(str(e))
    (root / args.out).write_text(text)
    print(root / args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
