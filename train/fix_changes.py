"""What the closed-loop fix (sensecpg-mj 0.2) changed: each run of the fixed model beside the
same experiment's seed 0 on 0.1, from their committed report.json files. The table behind
docs/REPRODUCTION.md, "What the closed-loop fix changed".

    python train/fix_changes.py                  # results-v0.2 against 0.1's runs, from git
    python train/fix_changes.py --old OLD_FOLDER # against a folder of 0.1's runs instead

The 0.1 runs left results/ when the reproduction was retrained on the fixed model; git keeps
them, and by default they are read from `OLD_REV`, the last commit that held them.

A run still training (no report.json yet) is listed with its epochs so far and its last
mean reward. The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import tempfile

from sensecpg_mj.reproduction.tables import EVALUATION_KEYS
from sensecpg_mj.training.run import RunFolder, iter_runs
from sensecpg_mj.training.trainer import run_label


OLD_REV = "cbfb9cc"
"""The last commit whose results/ held the runs of sensecpg-mj 0.1."""


def _old_runs(rev: str, into: pathlib.Path) -> pathlib.Path:
    """Unpack results/ as it was at `rev` (its small files: what the table reads) into `into`."""
    repo = pathlib.Path(__file__).resolve().parent.parent
    names = subprocess.run(
        ["git", "ls-tree", "-r", "--name-only", rev, "results"], cwd=repo, check=True, capture_output=True, text=True
    ).stdout.split()
    names = [n for n in names if n.endswith(("config.json", "metrics.csv", "report.json"))]
    archive = subprocess.run(["git", "archive", rev, *names], cwd=repo, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into / "results"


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
        out.update({k: r.get(k) for k in (*EVALUATION_KEYS, "seconds")})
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
    p.add_argument("--new", default="results-v0.2", help="the fixed model's runs (default results-v0.2)")
    p.add_argument("--old", help="a folder of 0.1's runs (default: results/ at --old-rev, from git)")
    p.add_argument("--old-rev", default=OLD_REV, help=f"the commit to read 0.1's runs from (default {OLD_REV})")
    args = p.parse_args(argv)
    if args.old is None:
        with tempfile.TemporaryDirectory() as tmp:
            args.old = str(_old_runs(args.old_rev, pathlib.Path(tmp)))
            return _table(args)
    return _table(args)


def _table(args) -> int:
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
