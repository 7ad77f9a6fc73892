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

__all__ = ["RunFolder", "RunError", "METRIC_FIELDS", "RUN_FILES"]

METRIC_FIELDS = ["epoch", "mean", "max", "best", "sigma_mean", "seconds", "diverged"]
RUN_FILES = ["config.json", "metrics.csv", "checkpoint.npz", "best.npz", "mu.npz", "report.json",
             "step_sweep.json", "evaluation.npz", "video.mp4"]


class RunError(RuntimeError):
    """A run folder is missing, corrupt, or belongs to another run."""


def _atomic_write(path: pathlib.Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class RunFolder:
    def __init__(self, path: str | os.PathLike):
        self.path = pathlib.Path(path)

    def file(self, name: str) -> pathlib.Path:
        return self.path / name

    # -- config --------------------------------------------------------------------
    def exists(self) -> bool:
        return self.file("config.json").exists()

    def write_config(self, config: dict) -> None:
        text = json.dumps(config, indent=2, sort_keys=True)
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
        from sensecpg_mj.suite.caterpillar import TaskSpec
        try:
            TaskSpec.from_dict(config["task"])
        except (ValueError, TypeError, KeyError) as e:
            raise RunError(f"{self.file('config.json')} does not describe a task this version can build ({e}); "
                           f"restore it (for a committed run: `git checkout` the file) or train the run again") from None
        return config

    def clear(self) -> None:
        """Delete the run's own files (only those: nothing else in the folder is touched)."""
        for name in RUN_FILES:
            p = self.file(name)
            if p.exists():
                p.unlink()

    # -- metrics -------------------------------------------------------------------
    def append_metrics(self, row: dict) -> None:
        path = self.file("metrics.csv")
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
            if new:
                w.writeheader()
            w.writerow({k: row[k] for k in METRIC_FIELDS})

    def read_metrics(self) -> list[dict]:
        path = self.file("metrics.csv")
        if not path.exists():
            return []
        with open(path, newline="") as f:
            return [{k: (int(v) if k in ("epoch", "diverged") else float(v)) for k, v in row.items()}
                    for row in csv.DictReader(f)]

    def truncate_metrics(self, epochs: int) -> None:
        """Keep the rows of epochs 1..`epochs` (a run killed between its metrics and its
        checkpoint has one row too many)."""
        rows = [r for r in self.read_metrics() if r["epoch"] <= epochs]
        path = self.file("metrics.csv")

        def write(tmp):
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
                w.writeheader()
                for r in rows:
                    w.writerow(r)
        _atomic_write(path, write)

    # -- checkpoints -------------------------------------------------------------------
    def save_checkpoint(self, pgpe_state: dict, epoch: int, best_theta: np.ndarray | None,
                        best_reward: float) -> None:
        arrays = {k: v for k, v in pgpe_state.items() if isinstance(v, np.ndarray)}
        scalars = {k: v for k, v in pgpe_state.items() if not isinstance(v, np.ndarray) and k != "eps"}
        arrays["eps"] = np.zeros(0) if pgpe_state.get("eps") is None else pgpe_state["eps"]
        payload = {**{f"pgpe_{k}": v for k, v in arrays.items()},
                   "pgpe_scalars": np.array(json.dumps(scalars)), "pgpe_has_eps": np.array(pgpe_state.get("eps") is not None),
                   "epoch": np.array(epoch), "best_reward": np.array(best_reward),
                   "best_theta": np.zeros(0) if best_theta is None else best_theta}
        _atomic_write(self.file("checkpoint.npz"), lambda tmp: _savez(tmp, payload))

    def load_checkpoint(self) -> dict[str, Any]:
        path = self.file("checkpoint.npz")
        if not path.exists():
            raise RunError(f"{path} does not exist: there is nothing to resume")
        try:
            with np.load(path, allow_pickle=False) as z:
                scalars = json.loads(str(z["pgpe_scalars"]))
                state = {k[5:]: z[k].copy() for k in z.files if k.startswith("pgpe_") and k not in
                         ("pgpe_scalars", "pgpe_has_eps")}
                state.update(scalars)
                if not bool(z["pgpe_has_eps"]):
                    state["eps"] = None
                best = z["best_theta"].copy()
                return {"pgpe": state, "epoch": int(z["epoch"]), "best_reward": float(z["best_reward"]),
                        "best_theta": best if best.size else None}
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as e:
            raise RunError(f"{path} is corrupt ({type(e).__name__}: {e}); start again with --force") from None

    def save_best(self, theta: np.ndarray, reward: float, epoch: int, parts: dict[str, np.ndarray]) -> None:
        """best.npz: the best parameter sample seen in training, with its reward and epoch."""
        self.save_params("best.npz", theta, epoch, parts, reward=reward)

    def save_params(self, name: str, theta: np.ndarray, epoch: int | None, parts: dict[str, np.ndarray],
                    **scalars: float) -> None:
        payload = {"theta": np.asarray(theta, dtype=float), "epoch": np.array(-1 if epoch is None else epoch),
                   **{k: np.array(v) for k, v in scalars.items()}, **{f"part_{k}": v for k, v in parts.items()}}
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
        text = json.dumps(data, indent=2, sort_keys=True, default=_json_default)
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
    with open(tmp, "wb") as f:
        np.savez(f, **payload)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serializable")


def iter_runs(paths: Iterable[str | os.PathLike]) -> list[RunFolder]:
    """Run folders named directly, or found below the given folders."""
    out = []
    for p in map(pathlib.Path, paths):
        if (p / "config.json").exists():
            out.append(RunFolder(p))
        else:
            out.extend(RunFolder(c.parent) for c in sorted(p.rglob("config.json")))
    return out
