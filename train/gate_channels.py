"""A closed-loop gate row channel by channel: each sensor's mean and 10th/90th percentiles in
MuJoCo and in the point-mass model over the gate's starts, each difference as a fraction of
its group's RMS in the reference (the gate's measure, `validate.closed_loop_compare`), and the
displacement and grip duty of every start. MuJoCo runs with today's numerics, as the gate
does (`validate.today_numerics`); `--timestep` runs it at another physics step, to tell a
discretization error from a model difference.

    python train/gate_channels.py results-v0.2/ground/seed0
    python train/gate_channels.py results-v0.2/ground/seed0 --timestep 0.00025
    python train/gate_channels.py results-v0.2/condition-a/seed0 --landing-tolerance 0.0006
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from sensecpg_mj import validate
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.engine import Engine
from sensecpg_mj.pointmass_engine import PointMassEngine
from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
from sensecpg_mj.training.run import RunFolder


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run")
    p.add_argument("--seconds", type=float, default=validate.CLOSED_LOOP_SECONDS)
    p.add_argument("--timestep", type=float, default=None, help="MuJoCo's physics step, s (default: today's)")
    p.add_argument("--touch-tolerance", type=float, default=None, help="MuJoCo's touch tolerance, m (default: today's)")
    p.add_argument(
        "--landing-tolerance",
        type=float,
        default=None,
        help="MuJoCo's landing tolerance, m (default: today's 0; the touch tolerance gives the band of before 0.2.3)",
    )
    p.add_argument(
        "--settle-steps",
        type=int,
        default=None,
        help=f"control steps left out after each touch-down and grip onset (default: the gate's "
        f"{validate.SENSOR_SETTLE_STEPS})",
    )
    args = p.parse_args(argv)
    if args.settle_steps is not None:
        if args.settle_steps < 0:
            p.error("--settle-steps must be 0 or more")
        validate.SENSOR_SETTLE_STEPS = args.settle_steps  # read by start_percentiles at call time
    starts = validate.CLOSED_LOOP_STARTS
    run = RunFolder(args.run)
    config = run.read_config()
    spec = validate.today_numerics(evaluation_spec(config, args.seconds))
    policy = make_controller(config["controller"], spec).policy(np.repeat(final_mu(run)[0][None], starts, axis=0))
    phases = validate._starts(spec, starts)
    sim = {
        "timestep": args.timestep,
        "touch_tolerance": args.touch_tolerance,
        "landing_tolerance": args.landing_tolerance,
    }
    sim = {k: v for k, v in sim.items() if v is not None}
    mj_spec = dataclasses.replace(spec, config=spec.config.with_overrides(sim=sim)) if sim else spec
    mj = Engine(mj_spec, starts, threads=1).run(policy, record=True, phases=phases).record
    ref = PointMassEngine(spec, starts, integrator="verlet").run(policy, record=True, phases=phases).record
    names = spec.sensor_names
    a, b = (r["mechanosensors"].reshape(-1, len(names)) for r in (mj, ref))
    sa, sb = validate.closed_loop_samples(mj, names), validate.closed_loop_samples(ref, names)
    qa, qb = validate.start_percentiles(mj, names), validate.start_percentiles(ref, names)
    print(
        f"{args.run}: MuJoCo at {mj_spec.config.timestep:g} s, touch tolerance "
        f"{mj_spec.config.sim.touch_tolerance:g} m, against the point-mass model, {starts} starts"
    )
    head = f"{'channel':<8} {'mean mj':>8} {'mean ref':>8} {'diff':>6}   "
    print(
        head + f"{'p10, p90 mj':>18} {'p10, p90 ref':>18} {'pooled':>6}   "
        f"{'over the starts: p10, p90 mj':>28} {'p10, p90 ref':>18} {'diff':>6} {'in se':>5}"
    )
    for idx in validate._sensor_groups(names).values():
        scale = max(float(np.sqrt(np.mean(b[:, idx] ** 2))), 1e-12)
        for i in idx:
            pa, pb = np.percentile(sa[i], [10, 90]), np.percentile(sb[i], [10, 90])
            spread = validate._spread_difference(sa[i], sb[i]) / scale
            ma, mb = a[:, i].mean(), b[:, i].mean()
            (ra, rb), (d, in_se) = (
                (np.nanmean(q[:, i], axis=0) for q in (qa, qb)),
                validate._start_spread_difference(qa[:, i], qb[:, i]),
            )
            print(
                f"{names[i]:<8} {ma:+8.3f} {mb:+8.3f} {abs(ma - mb) / scale:6.3f}"
                f"   {pa[0]:+8.3f} {pa[1]:+8.3f} {pb[0]:+8.3f} {pb[1]:+8.3f} {spread:6.3f}"
                f"   {ra[0]:+19.3f} {ra[1]:+8.3f} {rb[0]:+8.3f} {rb[1]:+8.3f} {d / scale:6.3f} {min(in_se, 99.9):5.1f}"
            )
    np.set_printoptions(precision=3, suppress=True, linewidth=160)
    print("displacement per start, MuJoCo:   ", mj["middle_x"][-1] - mj["middle_x"][0])
    print("displacement per start, reference:", ref["middle_x"][-1] - ref["middle_x"][0])
    landings = [(r["touching"][1:] & ~r["touching"][:-1]).sum(axis=(0, 1)) / starts for r in (mj, ref)]
    print("touch-downs per start and segment, MuJoCo / reference:", *landings)
    print(
        "grip duty per segment, MuJoCo / reference:",
        mj["gripping"].mean(axis=(0, 1)),
        ref["gripping"].mean(axis=(0, 1)),
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
