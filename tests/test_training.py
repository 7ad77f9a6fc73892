"""Training: learning on a small budget, exact resume, Ctrl-C, reports, figures, bad input."""

import csv
import json

import numpy as np
import pytest

from sensecpg_mj import cli
from sensecpg_mj import pgpe as pgpe_lib
from sensecpg_mj.training import trainer
from sensecpg_mj.training.run import RunFolder
from sensecpg_mj.training.trainer import Interrupted, TrainSettings, train

REPO = __import__("pathlib").Path(__file__).resolve().parent.parent
SMALL = dict(episode_seconds=0.5, pairs=2, evaluate=False, threads=2)


def metrics(path, drop=("seconds",)):
    with open(path / "metrics.csv") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def _small_budget(tmp_path, **updates):
    """25 epochs of 5-s episodes of crawl-sense, seed 0: the population's mean reward per epoch."""
    run = train(
        TrainSettings(
            "crawl-sense", epochs=25, episode_seconds=5.0, out=str(tmp_path / "r"), seed=0, evaluate=False, **updates
        ),
        progress=False,
    )
    return run, [float(r["mean"]) for r in metrics(run.path)]


def _grew_severalfold(mean):
    return np.mean(mean[-5:]) > 3 * max(np.mean(mean[:5]), 0.01)


@pytest.mark.slow
def test_learning_on_a_small_budget(tmp_path):
    """25 epochs of 5-s episodes: the population's mean reward grows severalfold."""
    run, mean = _small_budget(tmp_path)
    assert _grew_severalfold(mean)
    assert float(metrics(run.path)[-1]["best"]) > 0.1


@pytest.mark.slow
def test_the_same_budget_without_updates_does_not_learn(tmp_path):
    """The null control of the test above: with Eqs. (9)-(10)'s learning rates at 0, mu and sigma
    stay where they start and the same samples' mean reward must not pass the same criterion
    (measured: 0.002 m in the first 5 epochs, 0.003 m in the last 5)."""
    run, mean = _small_budget(tmp_path, mu_lr=0.0, sigma_lr=0.0)
    assert not _grew_severalfold(mean)
    state = RunFolder(run.path).load_checkpoint()["pgpe"]
    np.testing.assert_array_equal(state["mu"], 0.0)
    np.testing.assert_array_equal(state["sigma"], pgpe_lib.SIGMA_INIT)


def test_resume_gives_the_same_metrics_as_an_uninterrupted_run(tmp_path):
    full = train(TrainSettings("crawl-sense", epochs=4, out=str(tmp_path / "full"), **SMALL), progress=False)
    part = train(TrainSettings("crawl-sense", epochs=2, out=str(tmp_path / "part"), **SMALL), progress=False)
    train(TrainSettings("crawl-sense", epochs=4, out=str(tmp_path / "part"), resume=True, **SMALL), progress=False)
    assert metrics(full.path) == metrics(part.path)
    assert len(metrics(full.path)) == 4
    a, b = RunFolder(full.path).load_checkpoint(), RunFolder(part.path).load_checkpoint()
    np.testing.assert_array_equal(a["pgpe"]["mu"], b["pgpe"]["mu"])
    assert a["epoch"] == b["epoch"] == 4


def test_resume_keeps_the_runs_own_plan_unless_epochs_changes_it(tmp_path):
    """A run planned for 2 epochs resumes to its 2, not to the preset's 500; --epochs
    changes the plan, but never below the epochs trained."""
    out = tmp_path / "run"
    train(TrainSettings("crawl-sense", epochs=2, out=str(out), **SMALL), progress=False)
    train(TrainSettings("crawl-sense", out=str(out), resume=True, **SMALL), progress=False)
    assert len(metrics(out)) == 2
    assert json.loads((out / "config.json").read_text())["epochs"] == 2
    with pytest.raises(trainer.RunError, match=r"has trained 2 epochs already; give --epochs 2 or more"):
        train(TrainSettings("crawl-sense", epochs=1, out=str(out), resume=True, **SMALL), progress=False)
    train(TrainSettings("crawl-sense", epochs=3, out=str(out), resume=True, **SMALL), progress=False)
    assert len(metrics(out)) == 3
    assert json.loads((out / "config.json").read_text())["epochs"] == 3


def test_ctrl_c_saves_and_resume_finishes_identically(tmp_path, ctrl_c_in_call):
    out = tmp_path / "run"
    ctrl_c_in_call(3)
    with pytest.raises(Interrupted, match="interrupted after epoch 2") as stopped:
        train(TrainSettings("crawl-sense", epochs=4, out=str(out), **SMALL), progress=False)
    assert (
        f"`sensecpg train crawl-sense --seed 0 --epochs 4 --pairs 2 --episode-seconds 0.5 --out "
        f"{out.as_posix()} --resume`"
    ) in str(stopped.value)
    assert RunFolder(out).load_checkpoint()["epoch"] == 2 and len(metrics(out)) == 2
    ctrl_c_in_call(None)
    train(TrainSettings("crawl-sense", epochs=4, out=str(out), resume=True, **SMALL), progress=False)
    ref = train(TrainSettings("crawl-sense", epochs=4, out=str(tmp_path / "ref"), **SMALL), progress=False)
    assert metrics(out) == metrics(ref.path)


def test_a_killed_run_with_an_extra_metrics_row_resumes_cleanly(tmp_path):
    out = tmp_path / "run"
    train(TrainSettings("crawl-sense", epochs=2, out=str(out), **SMALL), progress=False)
    run = RunFolder(out)
    run.append_metrics({"epoch": 3, "mean": 9, "max": 9, "best": 9, "sigma_mean": 9, "seconds": 0, "diverged": 0})
    train(TrainSettings("crawl-sense", epochs=3, out=str(out), resume=True, **SMALL), progress=False)
    rows = metrics(out)
    assert [r["epoch"] for r in rows] == ["1", "2", "3"] and rows[-1]["mean"] != "9"


def test_resume_without_a_checkpoint_refuses_and_keeps_the_trained_epochs(tmp_path, capsys):
    """A folder with trained epochs but no checkpoint.npz (a committed 40- or 80-segment
    run: its checkpoint is not kept) cannot continue them; --resume says so and writes
    nothing, where it once started over and replaced them. A folder stopped before its
    first epoch (no metrics yet) still starts over."""
    out = tmp_path / "run"
    args = [
        "train",
        "crawl-sense",
        "--epochs",
        "3",
        "--pairs",
        "2",
        "--episode-seconds",
        "0.5",
        "--out",
        str(out),
        "--quiet",
        "--no-evaluate",
        "--threads",
        "2",
    ]
    assert cli.main(args[:3] + ["2"] + args[4:]) == 0
    (out / "checkpoint.npz").unlink()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert cli.main(args + ["--resume"]) == 2
    err = capsys.readouterr().err
    assert "holds 2 trained epochs but no checkpoint.npz, so they cannot be continued" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    (out / "metrics.csv").write_text("epoch,mean,max,best,sigma_mean,seconds,diverged\n")
    assert cli.main(args + ["--resume"]) == 0
    assert [r["epoch"] for r in metrics(out)] == ["1", "2", "3"]


@pytest.mark.slow
def test_run_folder_contents_report_and_figures(tmp_path):
    out = tmp_path / "run"
    assert (
        cli.main(
            [
                "train",
                "step-sense",
                "--epochs",
                "2",
                "--pairs",
                "2",
                "--episode-seconds",
                "0.5",
                "--eval-seconds",
                "3",
                "--out",
                str(out),
                "--quiet",
                "--video",
            ]
        )
        == 0
    )
    for name in (
        "config.json",
        "metrics.csv",
        "checkpoint.npz",
        "best.npz",
        "report.json",
        "evaluation.npz",
        "video.mp4",
    ):
        assert (out / name).exists(), name
    config = json.loads((out / "config.json").read_text())
    assert config["preset"]["name"] == "step-sense" and config["seed"] == 0 and config["pgpe"]["pairs"] == 2
    report = json.loads((out / "report.json").read_text())
    for key in ("displacement_m", "gait_frequency_hz", "body_lengths_per_cycle", "gait_type", "climbed_step"):
        assert key in report
    assert report["seconds"] == 3.0
    # the report describes the recorded episode (evaluation.npz), measured the same way
    from sensecpg_mj import gait

    with np.load(out / "evaluation.npz") as ev:
        assert report["displacement_m"] == pytest.approx(ev["middle_x"][-1] - ev["middle_x"][0], abs=1e-9)
        assert report["gait_type"] == gait.gait_type(
            ev["touching"], report["displacement_m"], report["body_length_m"], ev["positions"]
        )
        terrain = config["task"]["config"]["terrain"]
        assert report["climbed_step"] == gait.climbed_step(
            ev["positions"][-1], terrain["step_x"], terrain["step_height"]
        )
        assert report["grip_fraction"] == pytest.approx(ev["gripping"].mean())
    with np.load(out / "best.npz") as z:
        assert z["theta"].shape == (240,) and "part_W_cos" in z.files
    assert "best_sample" in report and (out / "mu.npz").exists() and config["eval_seconds"] == 3.0
    clip = tmp_path / "clip.mp4"
    assert cli.main(["render", str(out), "--seconds", "1", "--speed", "2", "--fps", "10", "--out", str(clip)]) == 0
    import imageio_ffmpeg

    assert imageio_ffmpeg.count_frames_and_secs(str(clip))[0] == 6  # 1 s at 2 x real time, 10 frames a second
    before = sorted(p.name for p in out.iterdir())
    best_clip = tmp_path / "best.mp4"
    assert (
        cli.main(["render", str(out), "--params", "best", "--seconds", "1", "--fps", "10", "--out", str(best_clip)])
        == 0
    )
    assert imageio_ffmpeg.count_frames_and_secs(str(best_clip))[0] == 11  # 1 s at 10 frames a second
    assert sorted(p.name for p in out.iterdir()) == before  # the run folder is left as it was
    figs = tmp_path / "figs"
    assert cli.main(["plot", str(tmp_path), "--out", str(figs)]) == 0
    names = sorted(p.name for p in figs.iterdir())
    assert "learning_curves.png" in names and len(names) == 5
    assert all((figs / n).stat().st_size > 5000 for n in names)
    from PIL import Image

    assert all(Image.open(figs / n).mode == "P" for n in names)  # written as palette PNGs (compact_png)


def test_compact_png_keeps_the_picture_and_halves_it(tmp_path):
    """The palette PNG the figures are written as looks like matplotlib's RGBA render of
    the same figure (a heatmap with a colorbar, a line, text) and takes fewer bytes."""
    import io
    import matplotlib.pyplot as plt
    from PIL import Image
    from sensecpg_mj.analysis.figures import compact_png

    fig, ax = plt.subplots(figsize=(6, 3))
    fig.colorbar(ax.imshow(np.random.default_rng(0).uniform(0, 1, (8, 13)), cmap="viridis"))
    ax.plot(3 * np.sin(np.linspace(0, 10, 200)) + 4, "r")
    ax.set_title("weights")
    rgba = io.BytesIO()
    fig.savefig(rgba, dpi=120, format="png")
    plt.close(fig)
    out = compact_png(io.BytesIO(rgba.getvalue()), tmp_path / "fig.png")
    original = np.asarray(Image.open(io.BytesIO(rgba.getvalue())).convert("RGB"), float)
    palette = Image.open(out)
    assert palette.mode == "P" and palette.size == (original.shape[1], original.shape[0])
    error = np.abs(np.asarray(palette.convert("RGB"), float) - original)  # 0-255 a channel
    assert error.mean() < 1.0 and np.percentile(error.max(axis=-1), 99) < 16
    assert out.stat().st_size < 0.6 * len(rgba.getvalue())
    with pytest.raises(OSError):  # not an image: Pillow's error, not a silent empty file
        compact_png(io.BytesIO(b"not a png"), tmp_path / "bad.png")


def test_ceiling_report_says_whether_it_fell(tmp_path):
    """With no feedback (theta = 0) every gripper lets go at 0.75 s and the body falls:
    the report gives the engine's fall time and the paper's penalty; a controller
    trained on the ceiling (the committed run, where present) stays on."""
    out = tmp_path / "run"
    train(TrainSettings("ceiling", epochs=1, out=str(out), **SMALL), progress=False)
    from sensecpg_mj.engine import Engine
    from sensecpg_mj.suite import task_spec
    from sensecpg_mj.training.evaluate import evaluate

    zero = np.zeros_like(RunFolder(out).load_params("best.npz")[0])
    report = evaluate(RunFolder(out), seconds=3.0, theta=zero, write=False)
    alone = Engine(task_spec("ceiling", time_limit=3.0), 1, threads=1).run(np.zeros(16))
    t_on = (alone.fell_at[0] + 1) * 0.01
    assert report["fell"] is True and report["time_on_substrate_s"] == pytest.approx(t_on) and 0.75 < t_on < 3.0
    assert report["episode_reward"] == pytest.approx(-10 * (1 - t_on / 3.0))
    trained = RunFolder(REPO / "results-v0.2" / "ceiling" / "seed0")  # the fixed model's committed run
    if trained.file("mu.npz").exists():
        on = evaluate(trained, seconds=3.0, write=False, best_sample=False)
        assert on["fell"] is False and on["time_on_substrate_s"] == 3.0


def test_bad_input_is_refused_and_nothing_is_lost(tmp_path, capsys):
    assert cli.main(["train", "crawl-fast"]) == 2
    assert "unknown experiment 'crawl-fast'; the presets are: crawl-sense" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        cli.main(["train", "crawl-sense", "--epochs", "-3"])
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        cli.main(["train", "crawl-sense", "--pairs", "0"])
    with pytest.raises(SystemExit):  # no epoch, no mu to evaluate: refused, not a folder holding only config.json
        cli.main(["train", "crawl-sense", "--epochs", "0", "--out", str(tmp_path / "never")])
    with pytest.raises(ValueError, match="--epochs must be a positive integer"):
        train(TrainSettings("crawl-sense", epochs=0, out=str(tmp_path / "never")), progress=False)
    out = tmp_path / "run"
    assert cli.main(["train", "crawl-sense", "--resume", "--out", str(out), "--quiet"]) == 2
    assert "holds no run to resume" in capsys.readouterr().err
    args = [
        "train",
        "crawl-sense",
        "--epochs",
        "1",
        "--pairs",
        "2",
        "--episode-seconds",
        "0.5",
        "--out",
        str(out),
        "--quiet",
        "--no-evaluate",
    ]
    assert cli.main(args) == 0
    before = (out / "metrics.csv").read_text()
    assert cli.main(args) == 2  # the folder already holds a run
    assert "already holds a run; continue it with --resume, or overwrite it with --force" in capsys.readouterr().err
    assert (out / "metrics.csv").read_text() == before
    assert cli.main(args + ["--resume", "--seed", "7"]) == 2  # a mismatched checkpoint
    assert "seed differ" in capsys.readouterr().err
    (out / "checkpoint.npz").write_bytes(b"not a checkpoint")
    assert cli.main(args[:3] + ["2"] + args[4:] + ["--resume"]) == 2
    assert "is corrupt" in capsys.readouterr().err
    assert (out / "metrics.csv").read_text() == before
    assert cli.main(args + ["--force"]) == 0  # --force starts over
    assert cli.main(["evaluate", str(tmp_path / "nothing")]) == 2
    assert "holds no run" in capsys.readouterr().err
    for flag, value in (("--episode-seconds", "nan"), ("--mu-lr", "inf"), ("--episode-seconds", "abc")):
        with pytest.raises(SystemExit) as e:
            cli.main(["train", "crawl-sense", flag, value, "--out", str(tmp_path / "never")])
        assert e.value.code == 2 and "a positive finite number" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["sweep", "crawl-fast", "--seeds", "0-1"], "unknown experiment 'crawl-fast'"),
        (["sweep", "crawl-sense", "--seeds", "3-1"], "seeds must look like '0-2'"),
        (["reproduce", "--only", "nope", "--seeds", "0"], "unknown experiment 'nope'"),
        (["reproduce", "--seeds", "-1"], "seeds must look like"),
    ],
)
def test_bad_sweeps_are_refused_before_anything_is_written(tmp_path, capsys, args, message):
    out = tmp_path / "sweep"
    assert cli.main(args + ["--results" if args[0] == "reproduce" else "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda c: c["task"]["config"]["body"].update(k_sg=1.0), r"unknown body field\(s\) \['k_sg'\]"),
        (lambda c: c["task"]["config"].update(motors={}), r"unknown config section\(s\) \['motors'\]"),
        (lambda c: c["task"].pop("config"), "'config'"),
        (lambda c: c["task"]["config"]["sim"].update(solver="Euler"), "solver"),
        (lambda c: c.pop("task"), "holds no task"),
    ],
)
def test_a_hand_edited_config_is_a_clear_error(tmp_path, capsys, damage, message):
    """A config.json this version cannot build a task from: `evaluate` exits 2 with a
    message naming the file and the bad field, not a traceback; nothing is written."""
    import re

    out = tmp_path / "run"
    train(TrainSettings("crawl-sense", epochs=1, out=str(out), **SMALL), progress=False)
    config = json.loads((out / "config.json").read_text())
    damage(config)
    (out / "config.json").write_text(json.dumps(config))
    before = sorted(p.name for p in out.iterdir())
    assert cli.main(["evaluate", str(out), "--seconds", "0.5"]) == 2
    err = capsys.readouterr().err
    assert "config.json" in err and re.search(message, err), err
    assert sorted(p.name for p in out.iterdir()) == before


def test_list_and_module_entry_point(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("crawl-sense", "crawl80-sense", "step-kuramoto", "condition-b", "ceiling"):
        assert name in out
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "sensecpg_mj", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "train" in r.stdout


def test_diverged_episodes_get_the_worst_reward():
    r, n = trainer._finite(np.array([0.5, np.nan, -0.2, np.nan]))
    assert n == 2 and list(r) == [0.5, -0.2, -0.2, -0.2]
    assert list(trainer._finite(np.array([np.nan, np.nan]))[0]) == [0.0, 0.0]


def test_a_body_override_is_trained_recorded_labelled_and_kept_on_resume(tmp_path, capsys):
    import mujoco

    from sensecpg_mj.suite import TaskSpec

    out = tmp_path / "heavy"
    args = [
        "train",
        "condition-a",
        "--epochs",
        "1",
        "--pairs",
        "2",
        "--episode-seconds",
        "0.2",
        "--out",
        str(out),
        "--quiet",
        "--no-evaluate",
        "--threads",
        "1",
    ]
    assert cli.main(args + ["--body", "m_seg=0.03", "--body", "k_seg=25"]) == 0
    cfg = RunFolder(out).read_config()
    assert cfg["overrides"] == {"body": {"m_seg": 0.03, "k_seg": 25.0}}
    assert trainer.run_label(cfg) == "condition-a [k_seg=25.0, m_seg=0.03] (pairs=2, episode 0.2 s)"
    spec = TaskSpec.from_dict(cfg["task"])
    assert spec.config.body.m_seg == 0.03 and spec.config.body.k_rtts == 0.049  # the rest is condition A's
    model = mujoco.MjModel.from_xml_string(spec.xml())
    seg = [i for i in range(model.nbody) if model.body(i).name.startswith("seg")]
    assert len(seg) == 5 and all(model.body_mass[i] == pytest.approx(0.03) for i in seg)
    # resuming without the same change is refused, with it continues
    assert cli.main(args[:3] + ["2"] + args[4:] + ["--resume"]) == 2
    assert "task differ" in capsys.readouterr().err
    assert cli.main(args[:3] + ["2"] + args[4:] + ["--resume", "--body", "m_seg=0.03", "--body", "k_seg=25"]) == 0
    assert len(RunFolder(out).read_metrics()) == 2
    # a bad override writes nothing
    bad = tmp_path / "bad"
    assert cli.main(["train", "condition-a", "--out", str(bad), "--quiet", "--body", "mass=1"]) == 2
    assert "unknown field 'mass'" in capsys.readouterr().err and not bad.exists()
    for change, why in (
        (["--body", "m_seg=0.003"], "condition-a's own value"),
        (["--terrain", "step_height=0.09"], "has no step"),
        (["--terrain", "kind=flat"], "own value"),
    ):
        assert cli.main(["train", "condition-a", "--out", str(bad), "--quiet"] + change) == 2
        assert why in capsys.readouterr().err and not bad.exists()
    assert (
        trainer.run_label({"preset": {"name": "crawl-sense"}, "pgpe": {"ranking": True}})
        == "crawl-sense (ranking=True)"
    )


def test_a_sim_override_is_trained_recorded_labelled_and_resumed(tmp_path, capsys):
    """--sim ts_lever=link: the hinges' own lever (0.2.5's) as an ablation run."""
    from sensecpg_mj.suite import TaskSpec

    out = tmp_path / "lever"
    args = ["train", "crawl-sense", "--pairs", "2", "--episode-seconds", "0.2", "--out", str(out)]
    args += ["--quiet", "--no-evaluate", "--threads", "1"]
    assert cli.main(args + ["--epochs", "1", "--sim", "ts_lever=link"]) == 0
    cfg = RunFolder(out).read_config()
    assert cfg["overrides"] == {"sim": {"ts_lever": "link"}}
    assert trainer.run_label(cfg) == "crawl-sense [ts_lever=link] (pairs=2, episode 0.2 s)"
    assert TaskSpec.from_dict(cfg["task"]).config.sim.ts_lever == "link"
    command = trainer.resume_command(cfg, out)
    assert "--sim ts_lever=link" in command
    assert cli.main(args + ["--epochs", "2", "--resume"]) == 2  # without the change: refused
    assert "task differ" in capsys.readouterr().err
    assert cli.main(args + ["--epochs", "2", "--resume", "--sim", "ts_lever=link"]) == 0
    assert len(RunFolder(out).read_metrics()) == 2
    bad = tmp_path / "bad"
    for change, why in ((["--sim", "ts_lever=paper"], "own value"), (["--sim", "lever=1"], "unknown field 'lever'")):
        assert cli.main(["train", "crawl-sense", "--out", str(bad), "--quiet"] + change) == 2
        assert why in capsys.readouterr().err and not bad.exists()


def test_the_fall_penalty_switch_is_trained_recorded_labelled_and_refused_where_it_changes_nothing(tmp_path, capsys):
    out = tmp_path / "ground-fall"
    args = [
        "train",
        "ground",
        "--epochs",
        "1",
        "--pairs",
        "2",
        "--episode-seconds",
        "2",
        "--out",
        str(out),
        "--quiet",
        "--no-evaluate",
        "--threads",
        "1",
    ]
    assert cli.main(args + ["--fall-penalty", "on"]) == 0
    cfg = RunFolder(out).read_config()
    assert cfg["overrides"] == {"task": {"fall_penalty": True}} and cfg["task"]["fall_penalty"] is True
    assert trainer.run_label(cfg) == "ground [fall_penalty=True] (pairs=2, episode 2 s)"
    # the first epoch's bodies jump clear as the open-loop wave does: a mean reward of
    # penalties (no 2 s episode that stays on moves a metre backwards)
    (row,) = RunFolder(out).read_metrics()
    assert -10 < float(row["mean"]) < -1
    assert cli.main(args[:3] + ["2"] + args[4:] + ["--resume"]) == 2  # the switch must come again
    assert "task differ" in capsys.readouterr().err
    bad = tmp_path / "bad"
    for experiment, flag in (("ground", "off"), ("ceiling", "on")):
        assert cli.main(["train", experiment, "--out", str(bad), "--quiet", "--fall-penalty", flag]) == 2
        assert "own setting: nothing would change" in capsys.readouterr().err and not bad.exists()


def test_a_config_saved_before_the_numerics_were_written_out_keeps_its_old_physics(tmp_path, capsys):
    def make_old(out):  # as saved before 6c72e43: the timestep left to the body's rule
        cfg = json.loads((out / "config.json").read_text())
        cfg["task"]["config"]["sim"]["timestep"] = None
        (out / "config.json").write_text(json.dumps(cfg))

    args = ["--pairs", "2", "--episode-seconds", "0.2", "--quiet", "--no-evaluate", "--threads", "1"]
    soft = tmp_path / "crawl"
    assert cli.main(["train", "crawl-sense", "--epochs", "1", "--out", str(soft)] + args) == 0
    make_old(soft)  # it ran at the 2 ms of then; today's rule runs Table 1's body at 1 ms
    assert cli.main(["train", "crawl-sense", "--epochs", "2", "--out", str(soft), "--resume"] + args) == 2
    assert "task differ" in capsys.readouterr().err
    stiff = tmp_path / "condition-b"
    torque = ["--rtts-reading", "torque"]  # k_RTTS 3 N m/rad
    assert cli.main(["train", "condition-b", "--epochs", "1", "--out", str(stiff)] + torque + args) == 0
    make_old(stiff)  # it ran at the 1 ms of then; today's rule runs that body at 0.5 ms
    assert cli.main(["train", "condition-b", "--epochs", "2", "--out", str(stiff), "--resume"] + torque + args) == 2
    assert "task differ" in capsys.readouterr().err
    assert trainer._resolved("task", {"not": "a task"}) == {"not": "a task"}


@pytest.mark.slow
def test_sigterm_stops_a_training_like_ctrl_c_and_resume_continues(tmp_path):
    """`kill PID` (SIGTERM, what a scheduler sends) on a real process: exit code 130, the
    epochs done are kept, and --resume finishes the run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "sensecpg_mj",
        "train",
        "crawl-sense",
        "--epochs",
        "200",
        "--pairs",
        "2",
        "--episode-seconds",
        "0.5",
        "--threads",
        "1",
        "--no-evaluate",
        "--quiet",
        "--out",
        str(out),
    ]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 600  # generous: only a loaded machine (parallel tests) takes long
        while not (out / "checkpoint.npz").exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "interrupted" in err
    done = RunFolder(out).load_checkpoint()["epoch"]
    # a signal between the metrics row and the checkpoint leaves one extra row, which resume drops
    assert 1 <= done < 200 and done <= len(metrics(out)) <= done + 1
    assert (
        cli.main(
            [
                "train",
                "crawl-sense",
                "--epochs",
                "200",
                "--pairs",
                "2",
                "--episode-seconds",
                "0.5",
                "--threads",
                "1",
                "--no-evaluate",
                "--quiet",
                "--out",
                str(out),
                "--resume",
            ]
        )
        == 0
    )
    assert [int(r["epoch"]) for r in metrics(out)] == list(range(1, 201))


def test_a_stop_event_ends_a_training_before_the_next_epoch(tmp_path, monkeypatch):
    """How a sweep stops the runs in its threads: `stop` set during epoch 2 ends the run
    after it, saved, as Ctrl-C does."""
    import threading

    stop = threading.Event()
    real_save = RunFolder.save_checkpoint

    def save(self, state, epoch, *a, **kw):
        real_save(self, state, epoch, *a, **kw)
        if epoch == 2:
            stop.set()

    monkeypatch.setattr(RunFolder, "save_checkpoint", save)
    with pytest.raises(Interrupted, match="interrupted after epoch 2"):
        train(TrainSettings("crawl-sense", epochs=5, out=str(tmp_path / "r"), **SMALL), progress=False, stop=stop)
    assert len(metrics(tmp_path / "r")) == 2


def test_a_run_saved_before_seg_damping_existed_resumes(tmp_path):
    out = tmp_path / "r"
    train(TrainSettings("crawl-sense", epochs=1, out=str(out), **SMALL), progress=False)
    path = out / "config.json"
    config = json.loads(path.read_text())
    del config["task"]["config"]["body"]["seg_damping"]
    path.write_text(json.dumps(config))
    train(TrainSettings("crawl-sense", epochs=2, out=str(out), resume=True, **SMALL), progress=False)
    assert len(metrics(out)) == 2


def test_a_long_figure_title_is_wrapped_to_fit_the_figure():
    """The report titles the ablations' learning curves with the table's long caption;
    drawn, every line of it must lie inside the figure, and no word may be lost."""
    import matplotlib.pyplot as plt

    from sensecpg_mj.analysis.figures import fit_title

    caption = (
        "Ablations: a preset with some settings changed (not the paper's experiments); the paper's "
        "column is the unchanged experiment's\nsmoothed over 20 epochs; band: ± std over seeds"
    )
    fig, ax = plt.subplots(figsize=(7, 4.2))
    wrapped = fit_title(caption, fig, fontsize=10)
    title = ax.set_title(wrapped, fontsize=10)
    fig.tight_layout()
    fig.canvas.draw()
    box, frame = title.get_window_extent(), fig.bbox
    plt.close(fig)
    assert box.x0 >= frame.x0 and box.x1 <= frame.x1
    assert wrapped.split() == caption.split() and wrapped.count("\n") > caption.count("\n")
    assert fit_title("short\ntitle", fig, fontsize=10) == "short\ntitle"


def test_the_phase_heatmap_window_holds_at_most_its_cycles_from_the_start():
    """A slow gait is drawn whole; a fast one from the start up to its HEATMAP_CYCLES-th
    cycle (a 2 Hz gait's 200 cycles in 100 s would be an unreadable blur)."""
    from sensecpg_mj.analysis.figures import HEATMAP_CYCLES, heatmap_window

    t = np.linspace(0.0, 100.0, 5001)
    for hz, whole in ((0.5, True), (2.0, False)):
        phases = 2 * np.pi * hz * t[:, None] + np.array([0.0, 0.3, 0.6, 5.0])  # the 4th is no RTTS
        k = heatmap_window(phases, n_rtts=3)
        if whole:
            assert k == len(t)
        else:
            assert t[k] == pytest.approx(HEATMAP_CYCLES / hz, abs=0.05)
            assert (phases[k - 1, 0] - phases[0, 0]) / (2 * np.pi) <= HEATMAP_CYCLES
    assert heatmap_window(np.zeros((1, 3)), n_rtts=3) == 1


def test_a_run_saved_before_a_default_changed_resumes_on_its_own_numerics(tmp_path, capsys):
    """A run whose config.json was written by 0.2.6 (no ts_lever, no coulomb, 1 ms) has the
    hinges' lever, the contact's friction and 1 ms: its resume command names them, so that
    --resume continues it on them, and the reproduction's runner does the same."""
    import json

    from sensecpg_mj.suite import TaskSpec

    out = tmp_path / "old"
    args = ["train", "crawl-sense", "--pairs", "2", "--episode-seconds", "0.2", "--out", str(out)]
    args += ["--quiet", "--no-evaluate", "--threads", "1"]
    assert cli.main(args + ["--epochs", "1"]) == 0
    path = out / "config.json"
    cfg = json.loads(path.read_text())
    sim = cfg["task"]["config"]["sim"]
    del sim["ts_lever"], sim["coulomb"]
    sim.update(timestep=0.001, contact_timeconst=0.002)
    path.write_text(json.dumps(cfg))
    assert trainer.saved_numerics(cfg) == {"timestep": 0.001, "ts_lever": "link", "coulomb": "contact"}
    words = trainer.resume_command(cfg, out).split()
    assert {words[k + 1] for k, w in enumerate(words) if w == "--sim"} == {
        "coulomb=contact",
        "timestep=0.001",
        "ts_lever=link",
    }
    assert cli.main(args + ["--epochs", "2", "--resume"]) == 2  # on today's defaults: refused
    assert "task differ" in capsys.readouterr().err
    assert cli.main(words[1:-1] + ["--epochs", "2", "--resume", "--quiet", "--threads", "1", "--no-evaluate"]) == 0
    kept = TaskSpec.from_dict(RunFolder(out).read_config()["task"]).config
    assert (kept.sim.ts_lever, kept.sim.coulomb, kept.timestep) == ("link", "contact", 0.001)
    assert len(RunFolder(out).read_metrics()) == 2
    assert trainer.saved_numerics(RunFolder(out).read_config()) == trainer.saved_numerics(cfg)


def test_the_reproduction_resumes_a_run_on_the_numerics_it_began_with(tmp_path, monkeypatch):
    """`sensecpg reproduce` hands the trainer a resumed run's saved numerics (as --sim), and
    nothing for a new run."""
    import json

    from sensecpg_mj.reproduction import plan
    from sensecpg_mj.task import task_spec
    from sensecpg_mj.training import evaluate

    seen = []
    monkeypatch.setattr(trainer, "train", lambda s, **kw: seen.append(s) or RunFolder(s.out))
    monkeypatch.setattr(evaluate, "evaluate", lambda run, video=False: {"displacement_m": 0.0, "seconds": 1.0,
                        "gait_frequency_hz": 0.0, "gait_type": "none"})  # fmt: skip
    old = task_spec("crawl").to_dict()
    del old["config"]["sim"]["ts_lever"], old["config"]["sim"]["coulomb"]
    folder = tmp_path / "crawl-sense" / "seed0"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"preset": {"name": "crawl-sense"}, "task": old}))
    plan.run_plan([plan.Item("crawl-sense", 0, 3), plan.Item("crawl-sense", 1, 3)], tmp_path, progress=False,
                  log=lambda s: None)  # fmt: skip
    assert [(s.seed, s.resume, s.sim) for s in seen] == [
        (0, True, {"ts_lever": "link", "coulomb": "contact"}),
        (1, False, None),
    ]
