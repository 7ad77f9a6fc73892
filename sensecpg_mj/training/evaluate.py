"""Evaluation of a trained run: one episode of the final mu, a report and a record.

report.json holds the displacement, the gait frequency (from the RTTS phases), the
body lengths per cycle, the gait type (inching or crawling, `analysis.gait`), and
where they apply whether the body climbed the step or fell off the ceiling.
evaluation.npz holds the episode (phases, positions, grips, sensors, qpos) for
figures and videos.
"""

from __future__ import annotations

import math

import numpy as np

from sensecpg_mj.analysis import gait
from sensecpg_mj.engine import Engine
from sensecpg_mj.suite.caterpillar import TaskSpec
from sensecpg_mj.training.run import RunFolder

__all__ = ["evaluate", "evaluation_spec", "final_mu"]


def evaluation_spec(config: dict, seconds: float | None = None) -> TaskSpec:
    spec = TaskSpec.from_dict(config["task"])
    length = seconds if seconds is not None else config["preset"]["eval_seconds"]
    d = spec.to_dict()
    d["time_limit"] = float(length)
    return TaskSpec.from_dict(d)


def final_mu(run: RunFolder) -> tuple[np.ndarray, int]:
    state = run.load_checkpoint()
    return np.asarray(state["pgpe"]["mu"]), state["epoch"]


def evaluate(run: RunFolder, seconds: float | None = None, threads: int = 1, video: bool = False,
             theta: np.ndarray | None = None) -> dict:
    """Run the evaluation episode of `theta` (default: the final mu) and write the report."""
    from sensecpg_mj.controllers import make_controller

    config = run.read_config()
    spec = evaluation_spec(config, seconds)
    controller = make_controller(config["controller"], spec)
    if theta is None:
        theta, epoch = final_mu(run)
        which = "mu"
    else:
        epoch, which = None, "given"
    rollout = Engine(spec, 1, threads=threads).run(controller.policy(theta), record=True)
    rec = rollout.record
    body, terrain = spec.config.body, spec.config.terrain
    disp = float(rollout.returns[0]) if not spec.fall_penalty else float(rec["middle_x"][-1, 0] - rec["middle_x"][0, 0])
    freq = gait.gait_frequency(rec["phases"][:, 0], rec["time"], body.n_rtts)
    touching = rec["touching"][:, 0]
    report = {
        "run": str(run.path), "preset": config["preset"]["name"], "task": spec.name,
        "controller": config["controller"], "seed": config["seed"], "epochs_trained": epoch, "parameters": which,
        "seconds": spec.time_limit, "displacement_m": disp, "episode_reward": float(rollout.returns[0]),
        "diverged": bool(rollout.diverged[0]),
        "gait_frequency_hz": freq,
        "body_lengths_per_cycle": gait.body_lengths_per_cycle(disp, spec.time_limit, freq, body.body_length),
        "gait_type": gait.gait_type(touching, disp, body.body_length),
        "omega_fraction": gait.omega_fraction(touching),
        "grip_fraction": float(rec["gripping"][:, 0].mean()),
        "body_length_m": body.body_length,
    }
    if terrain.kind == "step":
        final = rec["positions"][-1, 0]
        report["climbed_step"] = gait.climbed_step(final, terrain.step_x, terrain.step_height, body.r_seg)
        report["step_height_m"] = terrain.step_height
        report["segments_past_step"] = int((final[:, 0] >= terrain.step_x).sum())
    if spec.fall_penalty:
        fell = bool(rollout.fell[0])
        report["fell"] = fell
        report["time_on_substrate_s"] = float((rollout.fell_at[0] + 1) * spec.config.sim.control_dt) if fell \
            else spec.time_limit
    if not math.isfinite(report["body_lengths_per_cycle"]):
        report["body_lengths_per_cycle"] = None
    run.write_json("report.json", report)
    run.save_arrays("evaluation.npz", {
        "time": rec["time"], "phases": rec["phases"][:, 0].astype(np.float32),
        "positions": rec["positions"][:, 0].astype(np.float32), "gripping": rec["gripping"][:, 0],
        "touching": touching, "mechanosensors": rec["mechanosensors"][:, 0].astype(np.float32),
        "middle_x": rec["middle_x"][:, 0], "qpos": rec["qpos"][:, 0], "theta": np.asarray(theta, dtype=float)})
    if video:
        render_run(run)
    return report


def render_run(run: RunFolder, fps: float = 30.0, width: int = 640, height: int = 360, out=None):
    """The evaluation episode as an MP4 (video.mp4 in the run folder unless `out`)."""
    from sensecpg_mj.render import render_rollout

    config = run.read_config()
    ev = run.load_arrays("evaluation.npz")
    spec = evaluation_spec(config, float(ev["time"][-1]))
    record = {"time": ev["time"], "qpos": ev["qpos"][:, None], "gripping": ev["gripping"][:, None]}
    return render_rollout(spec, record, out or run.file("video.mp4"), fps=fps, width=width, height=height)
