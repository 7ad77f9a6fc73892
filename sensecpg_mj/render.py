"""Offscreen videos of caterpillar episodes.

A recorded rollout (`Engine.run(..., record=True)`) is replayed kinematically:
each frame sets qpos, runs MuJoCo's kinematics and renders from the `side`
camera, which follows the body. Gripping segments are drawn dark green and the
substrate brown, as in the paper's figures. Rendering uses EGL unless MUJOCO_GL
says otherwise, so it works on machines with no display.

    python -m sensecpg_mj.render crawl --seconds 10 --out videos/crawl.mp4
"""

from __future__ import annotations

import argparse
import os
import pathlib

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from sensecpg_mj import waves  # noqa: E402
from sensecpg_mj.layout import Layout  # noqa: E402
from sensecpg_mj.model import GRIPPING_RGBA, SEGMENT_RGBA  # noqa: E402
from sensecpg_mj.task import TaskSpec, task_spec, TASK_NAMES  # noqa: E402

__all__ = ["FrameRenderer", "render_frames", "read_video", "write_video", "render_rollout", "snapshot_strip", "main"]


def _ffmpeg() -> None:
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


class FrameRenderer:
    """Frames of one model's states from its `side` camera, gripping segments dark green."""

    def __init__(
        self, model: mujoco.MjModel, layout: Layout, width: int = 640, height: int = 360, camera: str = "side"
    ):
        self.model, self.layout, self.camera = model, layout, camera
        self.renderer = mujoco.Renderer(model, height=height, width=width)

    def render(self, data: mujoco.MjData, gripping: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8: `data` as it stands (its kinematics computed)."""
        self.model.geom_rgba[self.layout.visual_geom] = np.where(
            np.asarray(gripping, bool)[:, None], GRIPPING_RGBA, SEGMENT_RGBA
        )
        self.renderer.update_scene(data, camera=self.camera)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


def render_frames(
    spec: TaskSpec,
    qpos: np.ndarray,
    gripping: np.ndarray,
    *,
    width: int = 640,
    height: int = 360,
    camera: str = "side",
    progress: bool = False,
) -> np.ndarray:
    """(F, H, W, 3) uint8 frames for a sequence of states qpos (F, nq) and grips (F, N);
    `progress` shows a bar over the frames."""
    qpos = np.asarray(qpos, dtype=float)
    gripping = np.asarray(gripping, dtype=bool)
    if qpos.ndim != 2 or gripping.ndim != 2 or len(qpos) != len(gripping):
        raise ValueError(
            f"qpos (F, nq) and gripping (F, N) must have matching frames, got {qpos.shape} and {gripping.shape}"
        )
    model = mujoco.MjModel.from_xml_string(spec.xml())
    if qpos.shape[1] != model.nq:
        raise ValueError(f"qpos has {qpos.shape[1]} columns but the {spec.name} model has nq = {model.nq}")
    layout = Layout.from_model(model, spec.config)
    data = mujoco.MjData(model)
    frames = np.zeros((len(qpos), height, width, 3), dtype=np.uint8)
    bar = None
    if progress:
        import sys

        from tqdm import tqdm

        bar = tqdm(
            total=len(qpos),
            desc="rendering",
            unit="frame",
            dynamic_ncols=True,
            leave=False,
            mininterval=0.5 if sys.stderr.isatty() else 30.0,
        )
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for f in range(len(qpos)):
            if bar is not None:
                bar.update(1)
            data.qpos[:] = qpos[f]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)  # subtree centre of mass, which `trackcom` follows
            mujoco.mj_camlight(model, data)
            model.geom_rgba[layout.visual_geom] = np.where(gripping[f][:, None], GRIPPING_RGBA, SEGMENT_RGBA)
            renderer.update_scene(data, camera=camera)
            frames[f] = renderer.render()
    if bar is not None:
        bar.close()
    return frames


def read_video(path: str | pathlib.Path) -> np.ndarray:
    """(F, H, W, 3) uint8 frames of an MP4, decoded by imageio-ffmpeg's ffmpeg: the reader for
    this project's videos. (mediapy.read_video passes ffmpeg an option, -vsync, that the
    ffmpeg bundled with imageio-ffmpeg no longer has.)"""
    import imageio_ffmpeg

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} is not a video file")
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3) for f in reader]
    return np.stack(frames) if frames else np.zeros((0, height, width, 3), np.uint8)


def write_video(path: str | pathlib.Path, frames: np.ndarray, fps: float) -> pathlib.Path:
    """Write frames as an H.264 MP4 with the ffmpeg binary of imageio-ffmpeg."""
    import mediapy

    _ffmpeg()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(str(path), frames, fps=fps)
    return path


def render_rollout(
    spec: TaskSpec,
    record: dict,
    path: str | pathlib.Path,
    *,
    copy: int = 0,
    fps: float = 30.0,
    speed: float = 1.0,
    width: int = 640,
    height: int = 360,
    camera: str = "side",
    progress: bool = False,
) -> pathlib.Path:
    """Render copy `copy` of a recorded rollout as an MP4 at `speed` x real time."""
    t = np.asarray(record["time"])
    want = np.arange(0.0, t[-1] + 1e-9, speed / fps)
    idx = np.clip(np.searchsorted(t, want), 0, len(t) - 1)
    frames = render_frames(
        spec,
        record["qpos"][idx, copy],
        record["gripping"][idx, copy],
        width=width,
        height=height,
        camera=camera,
        progress=progress,
    )
    return write_video(path, frames, fps)


def main(argv: list[str] | None = None) -> int:
    from sensecpg_mj.engine import Engine

    parser = argparse.ArgumentParser(
        prog="python -m sensecpg_mj.render",
        description="Simulate a caterpillar task under the open-loop travelling-wave CPG "
        "(sensecpg_mj.waves) and write an offscreen MP4.",
    )
    parser.add_argument("task", nargs="?", default="crawl", choices=TASK_NAMES)
    parser.add_argument("--seconds", type=float, default=10.0, help="episode length (default 10)")
    parser.add_argument(
        "--lag",
        type=float,
        default=waves.DEFAULT_LAG,
        help=f"phase lag between neighbouring oscillators, rad (default {waves.DEFAULT_LAG})",
    )
    parser.add_argument("--out", default=None, help="output MP4 (default videos/<task>_wave.mp4)")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=360)
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error("--seconds must be positive")
    if args.width < 16 or args.height < 16:
        parser.error("--width and --height must be at least 16 pixels")
    spec = task_spec(args.task, time_limit=args.seconds)
    engine = Engine(spec, population=1, threads=1)
    rollout = engine.run(
        np.zeros(spec.action_size), phases=waves.travelling_wave(spec.config.body, args.lag), record=True
    )
    out = args.out or f"videos/{args.task}_wave.mp4"
    path = render_rollout(spec, rollout.record, out, fps=args.fps, width=args.width, height=args.height)
    if rollout.fell[0]:
        what = f"the body fell off at t = {(rollout.fell_at[0] + 1) * spec.config.sim.control_dt:.2f} s"
    elif rollout.diverged[0]:
        what = f"the physics diverged at t = {(rollout.diverged_at[0] + 1) * spec.config.sim.control_dt:.2f} s"
    else:
        what = f"middle segment moved {rollout.returns[0]:+.3f} m"
    print(f"{path}: {args.seconds:g} s of {args.task}, {what}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def snapshot_strip(
    spec: TaskSpec,
    record: dict,
    path: str | pathlib.Path,
    *,
    start: float,
    end: float,
    frames: int = 6,
    copy: int = 0,
    width: int = 320,
    height: int = 200,
) -> pathlib.Path:
    """A strip of `frames` snapshots between `start` and `end` s of a recorded episode,
    side by side, like the paper's Figs. 4, 6, 8 and 9 (one gait cycle, say): a PNG."""
    from PIL import Image

    t = np.asarray(record["time"])
    if not (t[0] <= start < end <= t[-1] + 1e-9):
        raise ValueError(f"the window {start:g}-{end:g} s is not inside the record's {t[0]:g}-{t[-1]:g} s")
    want = np.linspace(start, end, frames)
    idx = np.clip(np.searchsorted(t, want), 0, len(t) - 1)
    shots = render_frames(
        spec,
        np.asarray(record["qpos"])[idx, copy],
        np.asarray(record["gripping"])[idx, copy],
        width=width,
        height=height,
    )
    gap = np.full((height, 4, 3), 255, np.uint8)
    strip = np.concatenate([x for s in shots for x in (s, gap)][:-1], axis=1)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(strip).save(path, optimize=True)
    return path
