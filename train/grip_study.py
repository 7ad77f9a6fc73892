"""The gripper's z tension and contact, measured as the closed-loop issue measured them: the
numbers behind docs/DECISIONS.md, "The gripper".

    python train/grip_study.py                                   # about 4 minutes on 2 cores
    python train/grip_study.py --run results/crawl-sense/seed1 --clearances 0.0005

A run's final mu (default: the committed crawl-sense seed 0, trained on sensecpg-mj 0.1)
runs closed loop for `--seconds` in one MjData, with the suite's CPG and sensors, once per
`hold_clearance` (the height off the substrate at which a gripping segment is held; "none"
anchors the hold where the segment is, as 0.1 did), and once in the reference model. Over
the control steps of gripping segments it reports F_gz (mean, 5th and 95th percentiles),
the contact normal force and friction that the substrate puts on them, and in how many
gripping control steps a contact exists; and the middle segment's displacement. The last
line is JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import mujoco
import numpy as np

from sensecpg_mj import cpg as cpg_lib
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.layout import Layout
from sensecpg_mj.reference.pointmass import PointMassModel
from sensecpg_mj.runtime import IO
from sensecpg_mj.training.evaluate import evaluation_spec, final_mu
from sensecpg_mj.training.run import RunFolder


def _stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    if not v.size:
        return {"mean": 0.0, "p5": 0.0, "p95": 0.0}
    return {"mean": float(v.mean()), "p5": float(np.percentile(v, 5)), "p95": float(np.percentile(v, 95))}


def mujoco_run(spec, policy) -> dict:
    cfg = spec.config
    m = mujoco.MjModel.from_xml_string(spec.xml())
    d = mujoco.MjData(m)
    lay = Layout.from_model(m, cfg)
    cpg = cpg_lib.CPG(cfg, lay, 1, spec.hamper_sensor)
    io = IO.from_data(d)
    mujoco.mj_forward(m, d)
    cpg.reset(io)
    mujoco.mj_forward(m, d)
    n, nr = cfg.body.n_segments, cfg.body.n_rtts
    body_of = {int(b): i for i, b in enumerate(lay.segment_body)}
    f6 = np.zeros(6)
    fgz, normal, friction, touched, held = [], [], [], 0, 0
    x0 = float(d.qpos[lay.root_x])
    for _ in range(spec.n_control_steps):
        obs = cpg.observe(io)
        g = obs.gripping[0]
        push, rub = np.zeros(n), np.zeros(n)
        for c in range(d.ncon):
            con = d.contact[c]
            for geom in (con.geom1, con.geom2):
                i = body_of.get(int(m.geom_bodyid[geom]))
                if i is not None:
                    mujoco.mj_contactForce(m, d, c, f6)
                    push[i] += f6[0]
                    rub[i] += float(np.hypot(f6[1], f6[2]))
        if g.any():
            fgz.extend(obs.mechanosensors[0, nr + n : nr + 2 * n][g])
            normal.extend(push[g])
            friction.extend(rub[g])
            touched += int((push[g] > 0).sum())
            held += int(g.sum())
        cpg.apply(io, policy(obs))
        mujoco.mj_step(m, d, cfg.n_substeps)
        mujoco.mj_forward(m, d)
    return {
        "displacement_m": float(d.qpos[lay.root_x]) - x0,
        "F_gz": _stats(fgz),
        "contact_normal_N": _stats(normal),
        "friction_N": _stats(friction),
        "gripping_steps": held,
        "gripping_steps_in_contact": touched,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", default="results/crawl-sense/seed0")
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument(
        "--clearances",
        default="none,0,0.00005,0.0001,0.0002,0.0005,0.001",
        help="comma-separated hold_clearance values in m, or none",
    )
    args = p.parse_args(argv)
    run = RunFolder(args.run)
    config = run.read_config()
    theta = final_mu(run)[0]
    base = evaluation_spec(config, args.seconds)
    rows = []
    for text in args.clearances.split(","):
        clearance = None if text.strip() == "none" else float(text)
        spec = dataclasses.replace(base, config=base.config.with_overrides(sim={"hold_clearance": clearance}))
        r = {
            "model": "mujoco",
            "hold_clearance": clearance,
            **mujoco_run(spec, make_controller(config["controller"], spec).policy(theta)),
        }
        rows.append(r)
        print(
            f"mujoco, hold_clearance {text:>8}: {r['displacement_m']:+.3f} m; F_gz mean {r['F_gz']['mean']:+.4f} N "
            f"(p5 {r['F_gz']['p5']:+.3f}, p95 {r['F_gz']['p95']:+.3f}); contact normal mean "
            f"{r['contact_normal_N']['mean']:.4f} N, friction mean {r['friction_N']['mean']:.4f} N; in contact "
            f"{r['gripping_steps_in_contact']} of {r['gripping_steps']} gripping steps",
            flush=True,
        )
    policy = make_controller(config["controller"], base).policy(theta)
    rec = PointMassModel(base.config, 1, hamper_sensor=base.hamper_sensor).run(
        lambda obs: policy(cpg_lib.Observation(**obs, copies=np.array([0]))), base.n_control_steps
    )
    nr, n = base.config.body.n_rtts, base.config.body.n_segments
    g = rec["gripping"][:, 0]
    ref = {
        "model": "reference",
        "displacement_m": float(rec["middle_x"][-1, 0] - rec["middle_x"][0, 0]),
        "F_gz": _stats(rec["mechanosensors"][:, 0, nr + n : nr + 2 * n][g]),
    }
    rows.append(ref)
    print(
        f"reference: {ref['displacement_m']:+.3f} m; F_gz mean {ref['F_gz']['mean']:+.4f} N "
        f"(p5 {ref['F_gz']['p5']:+.3f}, p95 {ref['F_gz']['p95']:+.3f}); no contact while gripping"
    )
    print(json.dumps({"run": args.run, "seconds": args.seconds, "rows": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
