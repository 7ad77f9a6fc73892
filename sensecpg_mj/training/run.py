"""A run folder: what a training run writes, and how it is read back.

config.json       everything needed to repeat the run
metrics.csv       one row per epoch
checkpoint.npz    the PGPE state (RNG included) and the epoch, written atomically every epoch
best.npz          the best parameters sampled so far, and their reward
mu.npz            the evaluated final mu (kept where the checkpoint is not: committed results)
report.json       the evaluation of the final mu (sensecpg evaluate), and of best.npz
step_sweep.json   step-trained runs: the step-height sweep of Fig. 7 (sensecpg sweep-step)
evaluation.npz    the evaluation episode, for figures and videos
video.mp4         the evaluation episode as a video (--video, sensecpg render)
"""

from __future__ import annotations

import csv
import json
import os
import pathlib
import tempfile
from typing import Any, Iterable

import numpy as np

__all__ = [
    "RunFolder",
    "RunError",
    "METRIC_FIELDS",
    "RUN_FILES",
    "json_safe",
    "check_writable",
    "superseded",
    "iter_runs",
]

METRIC_FIELDS = ["epoch", "mean", "max", "best", "sigma_mean", "seconds", "diverged"]
RUN_FILES = [
    "config.json",
    "metrics.csv",
    "checkpoint.npz",
    "best.npz",
    "mu.npz",
    "report.json",
    "step_sweep.json",
    "evaluation.npz",
    "video.mp4",
]


class RunError(RuntimeError):
    """A run folder is missing, corrupt, or belongs to another run."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Files get the usual mode (0644 under the usual umask), not mkstemp's private 0600.
_FILE_MODE = 0o666 & ~_umask()


def _atomic_write(path: pathlib.Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def json_safe(x):
    """`x` with every non-finite float (NaN, inf) replaced by None, numpy scalars and arrays
    as Python values: what strict JSON can hold. A diverged episode's displacement is NaN."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def check_writable(path: pathlib.Path) -> None:
    """Raise RunError, saying what to do, unless `path` is a folder, or can be made one,
    in which this process can write files. Nothing is created: the nearest folder that
    exists is tried with a temporary file."""
    path = pathlib.Path(path)
    if path.exists() and not path.is_dir():
        raise RunError(f"{path} is a file, not a folder: give --out a folder (it is created if missing)")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise RunError(f"{probe} is a file, so {path} cannot be a folder: give --out another place")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".write-test.", dir=probe)
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise RunError(f"cannot write in {probe} ({e.strerror or e}): give --out a folder you can write to") from None


class RunFolder:
    def __init__(self, path: str | os.PathLike):
        self.path = pathlib.Path(path)

    def file(self, name: str) -> pathlib.Path:
        return self.path / name

    # -- config --------------------------------------------------------------------
    def exists(self) -> bool:
        return self.file("config.json").exists()

    def write_config(self, config: dict) -> None:
        text = json.dumps(json_safe(config), indent=2, sort_keys=True, allow_nan=False)
        _atomic_write(self.file("config.json"), lambda tmp: pathlib.Path(tmp).write_text(text + "\n"))

    def read_config(self) -> dict:
        """config.json, checked: its task must be one this version can build."""
        try:
            config = json.loads(self.file("config.json").read_text())
        except FileNotFoundError:
            raise RunError(f"{self.path} holds no run (no config.json); train one with `sensecpg train`") from None
        except json.JSONDecodeError as e:
            raise RunError(f"{self.file('config.json')} is corrupt: {e}") from None
        if not isinstance(config, dict) or "task" not in config:
            raise RunError(f"{self.file('config.json')} holds no task; it was not written by `sensecpg train`")
        from sensecpg_mj.task import TaskSpec

        try:
            TaskSpec.from_dict(config["task"])
        except (ValueError, TypeError, KeyError) as e:
            raise RunError(
                f"{self.file('config.json')} does not describe a task this version can build ({e}); "
                f"restore it (for a committed run: `git checkout` the file) or train the run again"
            ) from None
        return config

    def clear(self) -> None:
        """Delete the run's own files (only those: nothing else in the folder is touched)."""
        for name in RUN_FILES:
            p = self.file(name)
            if p.exists():
                p.unlink()

    # -- metrics -------------------------------------------------------------------
    def append_metrics(self, row: dict) -> None:
        """Add an epoch's row. The file is written whole and replaced atomically, so a run
        killed at any moment leaves the rows of the epochs before, complete."""
        self._write_metrics(self.read_metrics() + [{k: row[k] for k in METRIC_FIELDS}])

    def _write_metrics(self, rows: list[dict]) -> None:
        def write(tmp):
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
                w.writeheader()
                for r in rows:
                    w.writerow(r)

        _atomic_write(self.file("metrics.csv"), write)

    def read_metrics(self) -> list[dict]:
        """The rows of metrics.csv; a file that is not the trainer's (a cut or edited line,
        epochs out of order) is a RunError that names the line, never a silent loss."""
        path = self.file("metrics.csv")
        if not path.exists():
            return []
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None:
                raise RunError(
                    f"{path} is empty (not even its header): restore it (for a committed run: `git "
                    f"checkout` the file) or start the run over with --force"
                )
            if list(reader.fieldnames) != METRIC_FIELDS:
                raise RunError(f"{path} has the columns {reader.fieldnames}, not the trainer's {METRIC_FIELDS}")
            rows = []
            for line, row in enumerate(reader, start=2):
                try:
                    if None in row or any(row[k] in (None, "") for k in METRIC_FIELDS):
                        raise ValueError("a cut or incomplete line")
                    rows.append({k: (int(v) if k in ("epoch", "diverged") else float(v)) for k, v in row.items()})
                except ValueError as e:
                    raise RunError(
                        f"{path}, line {line}, is corrupt ({e}): restore the file (for a committed run: "
                        f"`git checkout` it) or start the run over with --force"
                    ) from None
                if rows[-1]["epoch"] != len(rows):
                    raise RunError(
                        f"{path}, line {line}, holds epoch {rows[-1]['epoch']} where epoch {len(rows)} "
                        f"belongs: the file is not the trainer's"
                    )
        return rows

    def truncate_metrics(self, epochs: int) -> None:
        """Keep the rows of epochs 1..`epochs` (a run killed between its metrics and its
        checkpoint has one row too many)."""
        self._write_metrics([r for r in self.read_metrics() if r["epoch"] <= epochs])

    # -- checkpoints -------------------------------------------------------------------
    def save_checkpoint(self, pgpe_state: dict, epoch: int, best_theta: np.ndarray | None, best_reward: float) -> None:
        arrays = {k: v for k, v in pgpe_state.items() if isinstance(v, np.ndarray)}
        scalars = {k: v for k, v in pgpe_state.items() if not isinstance(v, np.ndarray) and k != "eps"}
        arrays["eps"] = np.zeros(0) if pgpe_state.get("eps") is None else pgpe_state["eps"]
        payload = {
            **{f"pgpe_{k}": v for k, v in arrays.items()},
            "pgpe_scalars": np.array(json.dumps(scalars)),
            "pgpe_has_eps": np.array(pgpe_state.get("eps") is not None),
            "epoch": np.array(epoch),
            "best_reward": np.array(best_reward),
            "best_theta": np.zeros(0) if best_theta is None else best_theta,
        }
        _atomic_write(self.file("checkpoint.npz"), lambda tmp: _savez(tmp, payload))

    def load_checkpoint(self) -> dict[str, Any]:
        path = self.file("checkpoint.npz")
        if not path.exists():
            raise RunError(f"{path} does not exist: there is nothing to resume")
        try:
            with np.load(path, allow_pickle=False) as z:
                scalars = json.loads(str(z["pgpe_scalars"]))
                state = {
                    k[5:]: z[k].copy()
                    for k in z.files
                    if k.startswith("pgpe_") and k not in ("pgpe_scalars", "pgpe_has_eps")
                }
                state.update(scalars)
                if not bool(z["pgpe_has_eps"]):
                    state["eps"] = None
                best = z["best_theta"].copy()
                return {
                    "pgpe": state,
                    "epoch": int(z["epoch"]),
                    "best_reward": float(z["best_reward"]),
                    "best_theta": best if best.size else None,
                }
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
            raise RunError(f"{path} is corrupt ({type(e).__name__}: {e}); start again with --force") from None

    def save_best(self, theta: np.ndarray, reward: float, epoch: int, parts: dict[str, np.ndarray]) -> None:
        """best.npz: the best parameter sample seen in training, with its reward and epoch."""
        self.save_params("best.npz", theta, epoch, parts, reward=reward)

    def save_params(
        self, name: str, theta: np.ndarray, epoch: int | None, parts: dict[str, np.ndarray], **scalars: float
    ) -> None:
        payload = {
            "theta": np.asarray(theta, dtype=float),
            "epoch": np.array(-1 if epoch is None else epoch),
            **{k: np.array(v) for k, v in scalars.items()},
            **{f"part_{k}": v for k, v in parts.items()},
        }
        _atomic_write(self.file(name), lambda tmp: _savez(tmp, payload))

    def load_params(self, name: str) -> tuple[np.ndarray, int | None]:
        """(theta, epoch) from best.npz or mu.npz."""
        path = self.file(name)
        if not path.exists():
            raise RunError(f"{path} does not exist: the run has not saved these parameters yet")
        try:
            with np.load(path, allow_pickle=False) as z:
                epoch = int(z["epoch"])
                return z["theta"].copy(), (None if epoch < 0 else epoch)
        except (OSError, ValueError, KeyError) as e:
            raise RunError(f"{path} is corrupt ({type(e).__name__}: {e})") from None

    def write_json(self, name: str, data: dict) -> None:
        """Strict JSON: a non-finite number (a diverged episode's displacement) is null."""
        text = json.dumps(json_safe(data), indent=2, sort_keys=True, default=_json_default, allow_nan=False)
        _atomic_write(self.file(name), lambda tmp: pathlib.Path(tmp).write_text(text + "\n"))

    def save_arrays(self, name: str, arrays: dict[str, np.ndarray]) -> None:
        _atomic_write(self.file(name), lambda tmp: _savez(tmp, arrays))

    def load_arrays(self, name: str) -> dict[str, np.ndarray]:
        path = self.file(name)
        if not path.exists():
            raise RunError(f"{path} does not exist; run `sensecpg evaluate {self.path}` first")
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}


def _savez(tmp: str, payload: dict) -> None:
    # compressed: a many-segment checkpoint is committed, and its SGD velocity is zeros
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **payload)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serializable")


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in text.split(".")[:3] if part.isdigit())


def superseded(config: dict) -> bool:
    """Whether a run's config was written by a sensecpg_mj older than `PHYSICS_VERSION`: it
    was trained on physics or sensors that have changed since, so its committed numbers
    are not those that today's model gives its parameters."""
    from sensecpg_mj import PHYSICS_VERSION, TERRAIN_PHYSICS_VERSION

    recorded = config.get("versions", {}).get("sensecpg_mj", "0")
    task = config.get("task") if isinstance(config.get("task"), dict) else {}
    terrain = ((task.get("config") or {}).get("terrain") or {}).get("kind")
    return _version(recorded) < _version(TERRAIN_PHYSICS_VERSION.get(terrain, PHYSICS_VERSION))


def iter_runs(paths: Iterable[str | os.PathLike]) -> list[RunFolder]:
    """Run folders named directly, or found below the given folders."""
    out = []
    for p in map(pathlib.Path, paths):
        if (p / "config.json").exists():
            out.append(RunFolder(p))
        else:
            out.extend(RunFolder(c.parent) for c in sorted(p.rglob("config.json")))
    return out


def prepare_folder(run: RunFolder, *, resume: bool, force: bool, extra: tuple[str, ...] = ()) -> None:
    """The checks every trainer makes of its folder before it writes anything: it can be
    written; with `resume` it holds a run; without, it holds none (a run's files, or the
    trainer's `extra` ones), unless `force`, which the trainer then clears."""
    check_writable(run.path)
    if resume:
        if not run.exists():
            raise RunError(f"--resume: {run.path} holds no run to resume")
        return
    if (run.exists() or any(run.file(f).exists() for f in extra)) and not force:
        raise RunError(f"{run.path} already holds a run; continue it with --resume, or overwrite it with --force")


def versions(**extra: str) -> dict[str, str]:
    """The versions a run records: this package's (whose physics it ran, `superseded`),
    MuJoCo's, NumPy's and Python's, and a trainer's `extra` libraries."""
    import platform

    import mujoco

    from sensecpg_mj import __version__

    return {
        "sensecpg_mj": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        **extra,
    }


def summary_line(run: RunFolder, report: dict) -> str:
    """One line on an evaluation: what the body did, or when its physics diverged."""
    import math

    if report.get("diverged"):
        return (
            f"{run.path}: the evaluation episode diverged at t = {report['diverged_at_s']:g} s of "
            f"{report['seconds']:g} s (report.json says so; its displacement is null)"
        )
    freq = report["gait_frequency_hz"]
    return (
        f"{run.path}: {report['displacement_m']:+.3f} m in {report['seconds']:g} s, "
        + (f"{freq:.3f} Hz, " if freq is not None and math.isfinite(freq) else "")
        + f"{report['gait_type']}"
    )
