"""Evaluation of a trained run: one episode of the final mu, a report and a record.

report.json holds the displacement, the gait frequency (from the RTTS phases), the
body lengths per cycle, the gait type (inching, crawling, leaping or flipping, `sensecpg_mj.gait`), and
where they apply whether the body climbed the step or fell off the ceiling; under
`best_sample`, the same for best.npz. mu.npz keeps the evaluated mu, so that a run
folder without its checkpoint (committed results) can be evaluated again.
evaluation.npz holds the episode (phases, positions, grips, sensors, qpos) for
figures and videos.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from sensecpg_mj import model as model_lib
from sensecpg_mj import gait
from sensecpg_mj.engine import make_engine
from sensecpg_mj.task import TaskSpec
from sensecpg_mj.training.run import RunError, RunFolder

__all__ = ["evaluate", "evaluation_spec", "final_mu", "PARAMS", "render_run", "video_name"]


def evaluation_spec(config: dict, seconds: float | None = None, terrain: dict | None = None) -> TaskSpec:
    """The run's task with the evaluation length (default: the run's) and, optionally,
    other terrain fields (for example {"step_height": 0.09})."""
    d = TaskSpec.from_dict(config["task"]).to_dict()
    if seconds is None:  # the run's own evaluation length (older runs: the preset's)
        seconds = config.get("eval_seconds", config["preset"]["eval_seconds"])
    d["time_limit"] = float(seconds)
    if terrain:
        d["config"]["terrain"] = {**d["config"]["terrain"], **terrain}
    return TaskSpec.from_dict(d)


def final_mu(run: RunFolder) -> tuple[np.ndarray, int | None]:
    """The run's last mu: from the checkpoint, or from mu.npz where the checkpoint is not
    kept (committed results keep mu.npz and best.npz, not the checkpoint)."""
    if run.file("checkpoint.npz").exists():
        state = run.load_checkpoint()
        return np.asarray(state["pgpe"]["mu"]), state["epoch"]
    if run.file("mu.npz").exists():
        return run.load_params("mu.npz")
    raise RunError(f"{run.path} holds neither checkpoint.npz nor mu.npz: there is no trained mu to evaluate")


PARAMS = ("mu", "best")


def evaluate(
    run: RunFolder,
    seconds: float | None = None,
    threads: int = 1,
    video: bool = False,
    theta: np.ndarray | None = None,
    params: str = "mu",
    best_sample: bool = True,
    terrain: dict | None = None,
    write: bool | str = True,
    progress: bool = False,
) -> dict:
    """Run the evaluation episode of the final mu and write report.json, evaluation.npz and
    mu.npz; or of best.npz with params="best", or of a given theta (report_best.json,
    report_given.json). An episode of another length than the run's evaluation writes beside
    those canonical files, with its length in the names (report_2s.json, evaluation_2s.npz),
    and leaves them as they are. `progress` shows a bar over the episode's control steps.

    With best_sample, the report also holds `best_sample`: the same episode for best.npz,
    the best parameter sample seen in training. `terrain` overrides the task's terrain (the
    step sweep); `write=False` returns the report without touching the folder, and
    `write="record"` writes only evaluation.npz (what the figures read).
    """
    config = run.read_config()
    spec = evaluation_spec(config, seconds, terrain)
    suffix = "" if spec.time_limit == evaluation_spec(config).time_limit else f"_{spec.time_limit:g}s"
    controller, theta, epoch, which = _parameters(run, config, spec, params, theta)
    summary, rec, touching = _episode(
        spec, controller, theta, threads, progress=f"evaluating {spec.time_limit:g} s" if progress else None
    )
    report = {
        "run": _portable(run.path),
        "preset": config["preset"]["name"],
        "task": spec.name,
        "controller": config["controller"],
        "seed": config["seed"],
        "epochs_trained": epoch,
        "parameters": which,
        **summary,
    }
    if config.get("physics", "mujoco") != "mujoco":
        # trained on the point-mass engine: the report is MuJoCo's, the model of record, and
        # the same episode on the engine it trained on sits beside it
        report["physics"] = config["physics"]
        report[config["physics"]] = _episode(spec, controller, theta, threads, physics=config["physics"])[0]
    if best_sample and theta is not None and which == "mu" and run.file("best.npz").exists():
        best, best_epoch = run.load_params("best.npz")
        report["best_sample"] = {"epoch": best_epoch, **_episode(spec, controller, best, threads)[0]}
    if not write:
        return report
    if write == "record":  # only evaluation.npz, for figures: the committed report stays as it is
        _save_record(run, rec, touching, theta, suffix)
        return report
    if which != "mu":  # the run's report stays the one of mu
        run.write_json(f"report_{which}{suffix}.json", report)
        return report
    run.write_json(f"report{suffix}.json", report)
    if not suffix:  # mu.npz is the canonical evaluation's
        run.save_params("mu.npz", theta, epoch, controller.unflatten(theta))
    _save_record(run, rec, touching, theta, suffix)
    if video:
        render_run(
            run, seconds=None if video is True else float(video), progress=progress, record=f"evaluation{suffix}.npz"
        )
    return report


def _parameters(run: RunFolder, config: dict, spec: TaskSpec, params: str, theta=None):
    """The controller of the run's task and the parameters to evaluate on it: a given theta,
    the final mu (params="mu") or best.npz (params="best"); (controller, theta, epoch, which)."""
    from sensecpg_mj.controllers import make_controller

    if params not in PARAMS:
        raise ValueError(f"params must be one of {PARAMS}, got {params!r}")
    controller = make_controller(config["controller"], spec)
    if theta is not None:
        epoch, which = None, "given"
    elif params == "mu":
        theta, epoch = final_mu(run)
        which = "mu"
    else:
        theta, epoch = run.load_params("best.npz")
        which = "best"
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (controller.num_params,):
        raise RunError(
            f"{run.path}: the {which} parameters have shape {theta.shape}, but the "
            f"{config['controller']} controller of this task takes ({controller.num_params},)"
        )
    return controller, theta, epoch, which


def _save_record(run: RunFolder, rec: dict, touching: np.ndarray, theta: np.ndarray, suffix: str = "") -> None:
    run.save_arrays(
        f"evaluation{suffix}.npz",
        {
            "time": rec["time"],
            "phases": rec["phases"][:, 0].astype(np.float32),
            "positions": rec["positions"][:, 0].astype(np.float32),
            "gripping": rec["gripping"][:, 0],
            "touching": touching,
            "mechanosensors": rec["mechanosensors"][:, 0].astype(np.float32),
            "middle_x": rec["middle_x"][:, 0],
            "qpos": rec["qpos"][:, 0],
            "theta": theta,
        },
    )


def _portable(path) -> str:
    """The run folder as reports store it: relative to the working folder when inside it,
    so that a committed report names no path of the machine it ran on."""
    path = pathlib.Path(path)
    try:
        return path.resolve().relative_to(pathlib.Path.cwd().resolve()).as_posix()
    except ValueError:
        return path.as_posix() if not path.is_absolute() else "/".join(path.parts[1:][-3:])


def _deepest(depth: np.ndarray) -> float | None:
    """The deepest a centre came into the substrate (>= 0); None if the record is not finite."""
    return max(0.0, float(depth.max())) if np.isfinite(depth).all() else None


def _episode(
    spec: TaskSpec, controller, theta: np.ndarray, threads: int, progress: str | None = None, physics: str = "mujoco"
):
    """One episode of theta on `physics`' engine: (summary dict, record, touching);
    `progress` names a bar."""
    bar = _bar(progress, spec.n_control_steps, "step")
    try:
        rollout = make_engine(spec, 1, threads=threads, physics=physics).run(
            controller.policy(theta), record=True, progress=None if bar is None else lambda k, n: bar.update(1)
        )
    finally:
        if bar is not None:
            bar.close()
    rec = rollout.record
    body, terrain = spec.config.body, spec.config.terrain
    disp = float(rollout.returns[0]) if not spec.fall_penalty else float(rec["middle_x"][-1, 0] - rec["middle_x"][0, 0])
    freq = gait.gait_frequency(rec["phases"][:, 0], rec["time"], body.n_rtts)
    touching = rec["touching"][:, 0]
    out = {
        "seconds": spec.time_limit,
        "displacement_m": disp,
        "episode_reward": float(rollout.returns[0]),
        "diverged": bool(rollout.diverged[0]),
        "diverged_at_s": float((rollout.diverged_at[0] + 1) * spec.config.sim.control_dt)
        if rollout.diverged[0]
        else None,
        "gait_frequency_hz": freq,
        "body_lengths_per_cycle": gait.body_lengths_per_cycle(disp, spec.time_limit, freq, body.body_length),
        "gait_type": gait.gait_type(touching, disp, body.body_length, rec["positions"][:, 0]),
        "omega_fraction": gait.omega_fraction(touching),
        "turned_over_fraction": gait.turned_over_fraction(rec["positions"][:, 0]),
        "flight_fraction": gait.flight_fraction(touching),
        # how far a centre sank into the substrate: MuJoCo's contact at work (docs/DECISIONS.md, "Divergence")
        "deepest_penetration_m": _deepest(model_lib.depth_into_substrate(spec.config, rec["positions"][:, 0])),
        "grip_fraction": float(rec["gripping"][:, 0].mean()),
        "body_length_m": body.body_length,
    }
    if terrain.kind == "step":
        final = rec["positions"][-1, 0]
        out["climbed_step"] = gait.climbed_step(final, terrain.step_x, terrain.step_height)
        out["step_height_m"] = terrain.step_height
        out["segments_past_step"] = int((final[:, 0] >= terrain.step_x).sum())
    if spec.fall_penalty:
        fell = bool(rollout.fell[0])
        out["fell"] = fell
        out["time_on_substrate_s"] = (
            float((rollout.fell_at[0] + 1) * spec.config.sim.control_dt) if fell else spec.time_limit
        )
    if not math.isfinite(out["body_lengths_per_cycle"]):
        out["body_lengths_per_cycle"] = None
    return out, rec, touching


def video_name(params: str = "mu", seconds: float | None = None, speed: float = 1.0) -> str:
    """The file that `render_run` writes into the run folder when no `out` is given:
    video.mp4 for the whole evaluation of mu at real time, and beside it a name that says
    what else it shows (video_best.mp4, video_10s.mp4, video_x4.mp4)."""
    parts = (
        ["video"]
        + ([params] if params != "mu" else [])
        + ([f"{seconds:g}s"] if seconds is not None else [])
        + ([f"x{speed:g}"] if speed != 1.0 else [])
    )
    return "_".join(parts) + ".mp4"


def render_run(
    run: RunFolder,
    fps: float = 30.0,
    width: int = 640,
    height: int = 360,
    out=None,
    seconds: float | None = None,
    speed: float = 1.0,
    params: str = "mu",
    progress: bool = False,
    record: str = "evaluation.npz",
):
    """The evaluation episode as an MP4, or its first `seconds`, at `speed` x real time: into
    `out`, or into the run folder under `video_name` (video.mp4 only for the whole episode at
    real time, so a short preview never replaces it). params="mu" renders the recorded
    evaluation (`record`, evaluation.npz); params="best" runs the episode of best.npz (the
    best sample seen in training) afresh and writes nothing but the video."""
    from sensecpg_mj.render import render_rollout

    if params not in PARAMS:
        raise ValueError(f"params must be one of {PARAMS}, got {params!r}")
    config = run.read_config()
    if params == "mu":
        ev = run.load_arrays(record)
        ev = {"time": ev["time"], "qpos": ev["qpos"], "gripping": ev["gripping"]}
    else:
        spec = evaluation_spec(config, seconds)
        controller, theta, _, _ = _parameters(run, config, spec, params)
        rec = _episode(spec, controller, theta, 1)[1]
        ev = {"time": rec["time"], "qpos": rec["qpos"][:, 0], "gripping": rec["gripping"][:, 0]}
    keep = slice(None) if seconds is None else ev["time"] <= seconds + 1e-9
    spec = evaluation_spec(config, float(ev["time"][keep][-1]))
    record = {"time": ev["time"][keep], "qpos": ev["qpos"][keep][:, None], "gripping": ev["gripping"][keep][:, None]}
    return render_rollout(
        spec,
        record,
        out or run.file(video_name(params, seconds, speed)),
        fps=fps,
        width=width,
        height=height,
        speed=speed,
        progress=progress,
    )


def _bar(desc: str | None, total: int, unit: str):
    if desc is None:
        return None
    import sys

    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        dynamic_ncols=True,
        leave=False,
        mininterval=0.5 if sys.stderr.isatty() else 30.0,
    )
