"""Timestep convergence of the implicit sub-step: does it give the explicit model's gaits?

The point-mass model's definition is velocity Verlet with every force explicit
(`PointMassModel(integrator="verlet")`), whose link and TS dampers limit the sub-step
to about 1.3e-4 s. The "implicit" scheme solves for the velocity change with the
velocity-linear forces implicit (semi-implicit Euler, as MuJoCo's `implicitfast`) and
is stable far beyond that. This study runs both on the same gaits and compares the
implicit scheme, at each sub-step of `DT_SUBS`, with the explicit one at its default
`DEFAULT_DT_SUB`:

* every body of the paper at 5 segments (the Table 1 crawl, conditions A and B, the
  ground and the ceiling bodies, the step), under open-loop travelling waves;
* the many-segment body (Table 1, flat) at 5, 20, 40 and 80 segments, under the
  waves and under the benchmark's random linear feedback from the sensors
  (`FEEDBACK_COPIES` copies; a chaotic closed loop, so their mean is compared);
* per case: the middle segment's displacement (their ratio), the grip duty, and the
  sensors, as the largest relative change of any sensor group's p95 of |reading|
  (the RTTS tensions, F_gx and F_gz of Eq. 12).

The explicit scheme at half its default sub-step is the first row of each case: how
far the definition itself moves with its sub-step, the floor of what can be asked.

    python -m sensecpg_mj.reference.convergence        # docs/measurements/implicit_convergence.txt
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from sensecpg_mj import waves
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.reference.pointmass import DEFAULT_DT_SUB, IMPLICIT_DT_SUB
from sensecpg_mj.task import task_spec

__all__ = ["DT_SUBS", "TOLERANCE", "cases", "compare", "main"]

DT_SUBS = (2.5e-4, 5e-4, 1e-3, 2e-3, 2.5e-3, 5e-3, 1e-2)
"""The implicit sub-steps of the study, s: each divides the 10 ms control step."""

TOLERANCE = 0.05
"""Largest relative change of a displacement or a sensor group's p95 that a sub-step may
make against the explicit scheme; the MuJoCo model's many-segment timestep is held to the
same 5 % (docs/DECISIONS.md, "Many segments stay at 2 ms"). A grip duty may change by
at most 0.01."""

DUTY_TOLERANCE = 0.01
FEEDBACK_COPIES = 32
"""Copies of the random-feedback closed loop (waves of lags 0.3 to 1.5 rad). Its copies
part chaotically, so the means of the two schemes may also differ by twice the standard
error of their paired differences."""
SIZES = (5, 20, 40, 80)


def cases():
    """(label, task, n_segments or None, lags, feedback) of the study."""
    out = [
        ("Table 1 crawl, wave 0.5", "crawl", None, (0.5,), False),
        ("Table 1 crawl, wave 1.0", "crawl", None, (1.0,), False),
        ("condition A, wave 0.5", "condition_a", None, (0.5,), False),
        ("condition A, wave 1.0", "condition_a", None, (1.0,), False),
        ("condition B, wave 1.57", "condition_b", None, (1.57,), False),
        ("ground body, wave 1.0", "ground", None, (1.0,), False),
        ("ceiling, wave 1.0", "ceiling", None, (1.0,), False),
        ("step, wave 1.0", "climb_step", None, (1.0,), False),
    ]
    feedback_lags = tuple(np.linspace(0.3, 1.5, FEEDBACK_COPIES))
    for n in SIZES:
        if n != 5:
            out += [(f"N={n} crawl, wave {lag}", "crawl", n, (lag,), False) for lag in (0.5, 1.0)]
        out.append((f"N={n} crawl, random feedback", "crawl", n, feedback_lags, True))
    return out


def _run(spec, lags, feedback: bool, integrator: str, dt_sub: float) -> dict:
    from sensecpg_mj import bench

    p = len(lags)
    phases = np.stack([waves.travelling_wave(spec.config.body, lag=lag) for lag in lags])
    policy = bench._policy(spec, p, 0) if feedback else np.zeros(spec.action_size)
    eng = PointMassEngine(spec, p, integrator=integrator, dt_sub=dt_sub)
    roll = eng.run(policy, phases=phases, record=True)
    rec = roll.record
    sens = rec["mechanosensors"]
    groups = _groups(spec)
    grip = rec["gripping"]
    return {
        "returns": roll.returns,
        "d": float(np.mean(roll.returns)),
        "finite": bool(np.isfinite(roll.returns).all()),
        "duty": float(grip.mean()),
        "p95": {g: float(np.percentile(np.abs(sens[..., cols]), 95)) for g, cols in groups.items()},
    }


def _groups(spec) -> dict:
    """The sensor groups of Eq. (12): the RTTS tensions, F_gx and F_gz."""
    b = spec.config.body
    r, n = b.n_rtts, b.n_segments
    return {"RTTS": slice(0, r), "F_gx": slice(r, r + n), "F_gz": slice(r + n, r + 2 * n)}


def compare(label: str, task: str, n: int | None, lags, feedback: bool, seconds: float, log=print) -> list[dict]:
    """One case: the explicit scheme at DEFAULT_DT_SUB / 2 and the implicit one at every
    DT_SUBS, each against the explicit scheme at DEFAULT_DT_SUB."""
    spec = task_spec(task, time_limit=seconds, **({"n_segments": n} if n else {}))
    ref = _run(spec, lags, feedback, "verlet", DEFAULT_DT_SUB)
    rows = []
    log(f"{label}: explicit at {DEFAULT_DT_SUB:.3g} s moves {ref['d']:+.4f} m, grip duty {ref['duty']:.3f}")
    for integrator, dt in [("verlet", DEFAULT_DT_SUB / 2)] + [("implicit", dt) for dt in DT_SUBS]:
        r = _run(spec, lags, feedback, integrator, dt)
        ratio = r["d"] / ref["d"] if ref["d"] else math.nan
        sensor = max(abs(r["p95"][g] / ref["p95"][g] - 1.0) if ref["p95"][g] else 0.0 for g in ref["p95"])
        # a chaotic closed loop's copies part: its mean may differ by its sampling noise too
        noise = 2.0 * float(np.std(r["returns"] - ref["returns"], ddof=1) / np.sqrt(len(lags))) if feedback else 0.0
        ok = (
            r["finite"]
            and abs(r["d"] - ref["d"]) <= max(TOLERANCE * abs(ref["d"]), noise)
            and sensor <= TOLERANCE
            and abs(r["duty"] - ref["duty"]) <= DUTY_TOLERANCE
        )
        row = {
            "case": label,
            "integrator": integrator,
            "dt_sub": dt,
            "displacement_m": r["d"],
            "explicit_m": ref["d"],
            "ratio": ratio,
            "noise_m": noise,
            "duty_difference": r["duty"] - ref["duty"],
            "sensor_p95_change": sensor,
            "ok": bool(ok),
        }
        rows.append(row)
        log(
            f"  {integrator:<8} {dt:8.3g} s  {r['d']:+.4f} m  ratio {ratio:6.3f}"
            + (f" (2 SE {noise / abs(ref['d']):.3f})" if feedback else "")
            + f"  duty {row['duty_difference']:+.3f}  "
            f"sensor p95 {sensor:6.3f}  {'ok' if ok else 'OUT'}"
        )
    return rows


def largest_within(rows: list[dict]) -> float | None:
    """The largest implicit sub-step within the tolerances in every case (and every
    smaller one too)."""
    best = None
    for dt in DT_SUBS:
        at = [r for r in rows if r["integrator"] == "implicit" and r["dt_sub"] == dt]
        if at and all(r["ok"] for r in at):
            best = dt
        else:
            break
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="episode length, s (default 10)")
    args = parser.parse_args(argv)
    rows = []
    for case in cases():
        rows += compare(*case, seconds=args.seconds)
    best = largest_within(rows)
    print(
        f"largest implicit sub-step within {TOLERANCE:.0%} (and duty {DUTY_TOLERANCE}) in every case: "
        f"{best if best is not None else 'none'} s; IMPLICIT_DT_SUB = {IMPLICIT_DT_SUB} s"
    )
    return 0 if best is not None and IMPLICIT_DT_SUB <= best else 1


if __name__ == "__main__":
    raise SystemExit(main())
