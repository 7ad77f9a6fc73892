"""Faults and bad input: each gets a clear error and a non-zero exit, and nothing that a run
wrote is lost or silently replaced."""

import json
import math
import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest

from sensecpg_mj import cli, engine, suite
from sensecpg_mj.reference.pointmass import PointMassModel, SimulationDiverged
from sensecpg_mj.training.run import RunFolder

TINY = ["--pairs", "1", "--episode-seconds", "0.2", "--quiet", "--threads", "1"]


def _strict(path: pathlib.Path):
    """The file parsed as strict JSON: a bare NaN or Infinity is an error."""

    def refuse(token):
        raise ValueError(f"{path} holds {token}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def _train(tmp_path, *extra, name="r"):
    out = tmp_path / name
    return cli.main(
        ["train", "crawl-sense", "--epochs", "2", "--out", str(out), "--no-evaluate"] + TINY + list(extra)
    ), out


def test_a_run_whose_episodes_all_diverge_stops_with_an_error(tmp_path, capsys):
    rc, out = _train(tmp_path, "--body", "k_seg=1e9")
    assert rc == cli.EXIT_DIVERGED != 0
    err = capsys.readouterr().err
    assert "diverged" in err and "timestep" in err
    rows = RunFolder(out).read_metrics()
    assert rows[-1]["diverged"] == 2 and math.isnan(rows[-1]["mean"])  # counted, not hidden as a reward of 0
    _strict(out / "config.json")


@pytest.mark.slow
def test_a_diverged_evaluation_is_reported_in_valid_json(tmp_path):
    from sensecpg_mj.training.evaluate import evaluate

    rc, out = _train(tmp_path, "--body", "k_seg=1000")  # trains: stiff, not diverging
    assert rc == 0
    run = RunFolder(out)
    cfg = run.read_config()
    cfg["task"]["config"]["body"]["k_seg"] = 1e9  # the same run on a body that blows up
    run.write_config(cfg)
    report = evaluate(run, seconds=1.0, best_sample=False)
    assert report["diverged"] and report["diverged_at_s"] > 0
    saved = _strict(out / "report_1s.json")
    assert saved["displacement_m"] is None and saved["diverged"] is True


def test_a_physically_impossible_state_is_a_divergence_in_every_engine():
    """Segments of 1e-10 kg are flung kilometres high: the engine, the single environment
    and the reference model each stop them as diverged."""
    spec = suite.task_spec("crawl", time_limit=2.0, body={"m_seg": 1e-10})
    r = engine.Engine(spec, 2, threads=1).run(np.zeros((2, 16)))
    assert r.diverged.all() and np.isnan(r.returns).all()
    env = suite.load("caterpillar", "crawl", task_kwargs={"time_limit": 2.0, "body": {"m_seg": 1e-10}})
    env.reset()
    with pytest.raises(suite.SimulationDiverged, match="plausible"):
        for _ in range(200):
            env.step(np.zeros(16))
    with pytest.raises(SimulationDiverged):
        PointMassModel(spec.config, 1).run(np.zeros(16), 200)


@pytest.mark.slow
def test_sigterm_stops_within_the_epoch(tmp_path):
    """An epoch of 1000 s episodes takes minutes; SIGTERM stops it at the next control step
    (exit 130), drops the partial epoch and leaves a run that --resume continues."""
    out = tmp_path / "long"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sensecpg_mj.cli",
            "train",
            "crawl-sense",
            "--epochs",
            "1",
            "--pairs",
            "2",
            "--threads",
            "2",
            "--episode-seconds",
            "1000",
            "--quiet",
            "--no-evaluate",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        for _ in range(600):
            if (out / "config.json").exists():
                break
            try:
                proc.wait(timeout=0.1)
                pytest.fail(f"the run ended before it started: {proc.stderr.read()}")
            except subprocess.TimeoutExpired:
                pass
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "--resume" in err
    assert RunFolder(out).read_metrics() == []  # the partial epoch is dropped


@pytest.mark.parametrize("damage", ["cut", "emptied", "header only"])
def test_resume_refuses_damaged_metrics(tmp_path, capsys, damage):
    rc, out = _train(tmp_path, "--epochs", "3")
    assert rc == 0
    metrics = out / "metrics.csv"
    text = metrics.read_text()
    metrics.write_text(
        {"cut": text[: len(text) - 12], "emptied": "", "header only": text.splitlines()[0] + "\n"}[damage]
    )
    assert (
        cli.main(["train", "crawl-sense", "--epochs", "4", "--out", str(out), "--resume", "--no-evaluate"] + TINY)
        == cli.EXIT_USAGE
    )
    err = capsys.readouterr().err
    assert "metrics.csv" in err and ("--force" in err or "restore" in err)


def test_resume_refuses_a_checkpoint_from_elsewhere(tmp_path, capsys):
    rc, out = _train(tmp_path, "--epochs", "3")
    assert rc == 0
    path = out / "checkpoint.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["epoch"] = np.array(50)
    np.savez(path, **arrays)
    assert (
        cli.main(["train", "crawl-sense", "--epochs", "3", "--out", str(out), "--resume", "--no-evaluate"] + TINY)
        == cli.EXIT_USAGE
    )
    assert "epoch 50" in capsys.readouterr().err


@pytest.mark.slow
def test_a_short_evaluation_or_video_does_not_replace_the_canonical_files(tmp_path):
    rc, out = _train(tmp_path, name="ev")
    assert rc == 0
    assert cli.main(["evaluate", str(out)]) == 0
    canonical = {f: (out / f).read_bytes() for f in ("report.json", "evaluation.npz", "mu.npz")}
    assert cli.main(["evaluate", str(out), "--seconds", "2"]) == 0
    assert (out / "report_2s.json").exists() and (out / "evaluation_2s.npz").exists()
    assert cli.main(["render", str(out), "--seconds", "0.5", "--fps", "10"]) == 0
    assert (out / "video_0.5s.mp4").exists() and not (out / "video.mp4").exists()
    assert {f: (out / f).read_bytes() for f in canonical} == canonical
    assert _strict(out / "report_2s.json")["seconds"] == 2.0


def test_a_sweep_checks_every_name_before_any_work(tmp_path, capsys):
    assert (
        cli.main(["sweep", "crawl-sense", "nope", "--epochs", "1", "--seeds", "0", "--out", str(tmp_path), "--quiet"])
        == cli.EXIT_USAGE
    )
    assert "nope" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_an_out_that_cannot_hold_a_run_is_a_clear_error(tmp_path, capsys):
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    assert _train(tmp_path, name="a-file")[0] == cli.EXIT_USAGE
    assert "is a file" in capsys.readouterr().err
    if pathlib.Path("/proc/self").exists():  # a place no process can write, root included
        assert (
            cli.main(["train", "crawl-sense", "--epochs", "1", "--out", "/proc/self/sensecpg-run"] + TINY)
            == cli.EXIT_USAGE
        )
        assert "cannot write" in capsys.readouterr().err


def test_too_many_pairs_is_refused_up_front_with_the_memory_it_needs(tmp_path, capsys):
    assert (
        cli.main(["train", "crawl-sense", "--pairs", "100000000", "--out", str(tmp_path / "r"), "--quiet"])
        == cli.EXIT_USAGE
    )
    err = capsys.readouterr().err
    assert "GiB" in err and "pairs" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "flag, value",
    [
        ("--mu-lr", "1e9"),
        ("--sigma-lr", "50"),
        ("--sigma-init", "100"),
        ("--episode-seconds", "0.001"),
        ("--eval-seconds", "0.001"),
    ],
)
def test_settings_out_of_range_are_refused_with_the_range(tmp_path, capsys, flag, value):
    assert cli.main(["train", "crawl-sense", flag, value, "--out", str(tmp_path / "r"), "--quiet"]) == cli.EXIT_USAGE
    assert "allowed" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_a_runs_files_have_the_usual_mode(tmp_path):
    rc, out = _train(tmp_path)
    assert rc == 0
    assert cli.main(["evaluate", str(out)]) == 0
    mask = os.umask(0)
    os.umask(mask)
    for name in ("config.json", "metrics.csv", "checkpoint.npz", "best.npz", "mu.npz", "report.json", "evaluation.npz"):
        assert (out / name).stat().st_mode & 0o777 == 0o666 & ~mask, name


def test_sweep_step_takes_fig_7s_heights_by_default(tmp_path, capsys):
    """`sensecpg sweep-step` with no --heights uses the paper's heights (a name that was not
    imported once made it fail); a folder without runs is a clear error."""
    assert cli.main(["sweep-step", str(tmp_path)]) == cli.EXIT_USAGE
    assert "no run folders" in capsys.readouterr().err


def test_help_does_not_import_the_suite_or_torch():
    """`sensecpg --help` answers without importing the dm_control suite, torch or Ray."""
    code = (
        "import sys\nfrom sensecpg_mj import cli\n"
        "try:\n    cli.main(['train', '--help'])\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in sys.modules if m.startswith(('dm_control.suite', 'torch', 'ray', 'sensecpg_mj.suite'))]\n"
        "print('HEAVY', heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "HEAVY []" in out.stdout, out.stdout[-500:] + out.stderr[-500:]
