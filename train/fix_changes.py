"""What the closed-loop fix (sensecpg-mj 0.2) changed: each run of the fixed model beside the
same experiment's seed 0 on 0.1, from their committed report.json files. The table behind
docs/REPRODUCTION.md, "What the closed-loop fix changed".

    python train/fix_changes.py                          # results-v0.2 against results
    python train/fix_changes.py --new results-v0.2 --old results

A run still training (no report.json yet) is listed with its epochs so far and its last
mean reward. The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import pathlib

from sensecpg_mj.training.run import RunFolder, iter_runs
from sensecpg_mj.training.trainer import run_label


def _summary(run: RunFolder) -> dict:
    config = run.read_config()
    rows = run.read_metrics()
    out = {
        "label": run_label(config),
        "epochs": len(rows),
        "planned": config["epochs"],
        "last_mean": rows[-1]["mean"] if rows else None,
    }
    if run.file("report.json").exists():
        r = json.loads(run.file("report.json").read_text())
        out.update(
            {
                k: r.get(k)
                for k in (
                    "displacement_m",
                    "gait_frequency_hz",
                    "body_lengths_per_cycle",
                    "gait_type",
                    "seconds",
                    "fell",
                    "climbed_step",
                )
            }
        )
    return out


def _cell(d: dict | None) -> str:
    if d is None:
        return "-"
    if d.get("displacement_m") is None:
        if d["last_mean"] is None:
            return f"training: epoch 0 of {d['planned']}"
        return f"training: epoch {d['epochs']} of {d['planned']}, mean reward {d['last_mean']:.3f} m"
    freq = d.get("gait_frequency_hz")
    extra = ", fell" if d.get("fell") else ""
    if d.get("climbed_step"):
        extra += ", climbed the step"
    extra += f" ({d['epochs']} epochs)"
    return (
        f"{d['displacement_m']:.3f} m in {d['seconds']:g} s, {d['gait_type']}"
        + (f", {freq:.3f} Hz" if freq else "")
        + extra
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--new", default="results-v0.2")
    p.add_argument("--old", default="results")
    args = p.parse_args(argv)
    rows = []
    print("| experiment | 0.2, seed 0 | 0.1, seed 0 |")
    print("|---|---|---|")
    for run in iter_runs([args.new]):
        new = _summary(run)
        folder = pathlib.Path(args.old) / run.path.parent.name / "seed0"
        old = _summary(RunFolder(folder)) if (folder / "config.json").exists() else None
        rows.append({"experiment": new["label"], "new": new, "old": old})
        print(f"| `{new['label']}` | {_cell(new)} | {_cell(old)} |")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
