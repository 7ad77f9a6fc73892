"""The reproduction: the plan, re-evaluating saved parameters, the step sweep, the report's
numbers (the report itself: tests/test_report.py)."""

import json
import os
import re
import pathlib
import shutil

import numpy as np
import pytest

from sensecpg_mj import cli
from sensecpg_mj.controllers import TanhLinear
from sensecpg_mj.cpg import Observation
from sensecpg_mj.reproduction import plan as plan_lib
from sensecpg_mj.reproduction.step_sweep import parse_heights, sweep_step
from sensecpg_mj.training.evaluate import evaluate
from sensecpg_mj.training.run import RunError, RunFolder, superseded
from sensecpg_mj.training.trainer import TrainSettings, train

SMALL = dict(episode_seconds=0.5, threads=2, eval_seconds=2.0)  # the paper's PGPE settings: other ones are ablations
REPO = pathlib.Path(__file__).resolve().parents[1]


# -- plan and parsing -------------------------------------------------------------------
def test_seeds_and_heights_parse_and_bad_ones_are_refused():
    assert plan_lib.parse_seeds("0-2") == [0, 1, 2]
    assert plan_lib.parse_seeds("0,3,5,3") == [0, 3, 5]
    assert parse_heights("0.07:0.095:0.005") == (0.07, 0.075, 0.08, 0.085, 0.09, 0.095)
    assert parse_heights("0.08,0.09") == (0.08, 0.09)
    for bad in ("", "a", "3-1", "-1", "1-x"):
        with pytest.raises(ValueError, match="seeds"):
            plan_lib.parse_seeds(bad)
    for bad in ("x", "0.09:0.07:0.005", "0.07:0.09:0", "-0.01"):
        with pytest.raises(ValueError, match="height"):
            parse_heights(bad)


def test_the_plan_is_breadth_first_and_caps_the_many_segment_runs():
    items = plan_lib.plan(seeds=[0, 1], epochs_many=50)
    five = [i for i in items if i.preset in plan_lib.FIVE_SEGMENT]
    assert [i.seed for i in five] == [0] * 10 + [1] * 10
    assert [i.epochs for i in items if i.preset.startswith("crawl-ppo")] == [500, 500, 500]
    assert five[0].preset == "crawl-sense" and five[0].epochs == 500
    many = [i for i in items if i.preset in plan_lib.MANY_SEGMENT]
    assert [(i.preset, i.epochs) for i in many] == [("crawl40-sense", 50), ("crawl80-sense", 50)]
    names = [(i.preset, i.seed) for i in items]
    assert names[3:6] == [("crawl-ppo", 0), ("crawl-trpo", 0), ("crawl-ddpg", 0)]  # Fig. 3 complete early
    assert names.index(("crawl80-sense", 0)) < names.index(("crawl-ppo", 1)) and names[-1] == ("crawl-ddpg", 2)
    assert plan_lib.plan(seeds=[0], presets=["crawl-sense"], baseline_seeds=[0]) == [
        plan_lib.Item("crawl-sense", 0, 500)
    ]
    with pytest.raises(ValueError, match="unknown experiment"):
        plan_lib.plan(presets=["crawl-nope"])


def test_run_plan_resumes_and_skips_what_is_finished(tmp_path, monkeypatch):
    """The plan trains into RESULTS/PRESET/seedK; walked again, it trains nothing."""
    from sensecpg_mj.training import presets
    import sensecpg_mj.training.trainer as trainer

    monkeypatch.setitem(
        presets.PRESETS, "crawl-sense", presets.Preset("crawl-sense", "crawl", "sense", 2, "test", eval_seconds=1.0)
    )
    items = plan_lib.plan(seeds=[0], presets=["crawl-sense"])
    real_train, calls = trainer.train, []

    def small(settings, **kw):
        calls.append(settings.resume)
        settings.episode_seconds, settings.pairs = 0.5, 2
        return real_train(settings, **kw)

    monkeypatch.setattr(trainer, "train", small)
    plan_lib.run_plan(items, results=tmp_path, progress=False, log=lambda s: None)
    st = plan_lib.status(items[0], tmp_path)
    assert st["done"] == 2 and st["evaluated"] and (tmp_path / "crawl-sense" / "seed0" / "mu.npz").exists()
    plan_lib.run_plan(items, results=tmp_path, progress=False, log=lambda s: None)
    assert calls == [False]


def test_the_plan_trains_the_many_segment_runs_on_the_fast_path(tmp_path):
    """A new many-segment run goes to the point-mass engine, a 5-segment one to MuJoCo, and a
    run already in its folder keeps the engine it was started on."""
    import json

    from sensecpg_mj.task import task_spec

    many, five = plan_lib.Item("crawl40-sense", 0, 2000), plan_lib.Item("crawl-sense", 0, 500)
    task = task_spec("crawl_40").to_dict()
    assert plan_lib.physics_of(many, tmp_path / "new40") == plan_lib.MANY_SEGMENT_PHYSICS == "pointmass"
    assert plan_lib.physics_of(five, tmp_path / "new5") == "mujoco"
    old = tmp_path / "old40"
    old.mkdir()
    (old / "config.json").write_text(json.dumps({"task": task, "physics": "mujoco"}))
    assert plan_lib.physics_of(many, old) == "mujoco"
    (old / "config.json").write_text(json.dumps({"task": task}))  # saved before --physics: MuJoCo
    assert plan_lib.physics_of(many, old) == "mujoco"


def _fake_run(folder: pathlib.Path, seconds: list[float], finished: bool) -> None:
    folder.mkdir(parents=True)
    rows = ["epoch,mean,max,best,sigma_mean,seconds,diverged"]
    rows += [f"{i},0,0,0,1,{s},0" for i, s in enumerate(seconds, start=1)]  # as the trainer numbers them
    (folder / "metrics.csv").write_text("\n".join(rows) + "\n")
    if finished:
        (folder / "report.json").write_text("{}")
    else:  # stopped mid-way: its checkpoint continues it (its contents are not read here)
        (folder / "checkpoint.npz").write_bytes(b"")


def test_the_hours_left_project_the_finished_seeds_cost_onto_the_epochs_left(tmp_path, capsys):
    _fake_run(tmp_path / "condition-a" / "seed0", [10.0] * 100 + [30.0] * 100, finished=True)  # mean 20 s
    _fake_run(tmp_path / "condition-a" / "seed1", [99.0] * 50, finished=False)  # its own cost is not used
    item = lambda s: plan_lib.Item("condition-a", s, 200)  # noqa: E731
    assert plan_lib.seconds_left(item(0), tmp_path) == 0.0
    assert plan_lib.seconds_left(item(1), tmp_path) == pytest.approx(150 * 20.0)
    assert plan_lib.seconds_left(item(2), tmp_path) == pytest.approx(200 * 20.0)
    other = tmp_path / "other"  # out of the listing below, which would read its checkpoint's config
    _fake_run(other / "ceiling" / "seed0", [40.0] * 20, finished=False)  # no finished seed: its own cost
    assert plan_lib.seconds_left(plan_lib.Item("ceiling", 0, 200), other) == pytest.approx(180 * 40.0)
    assert plan_lib.seconds_left(plan_lib.Item("ground", 0, 200), tmp_path) is None
    assert (
        cli.main(["reproduce", "--list", "--seeds", "0-2", "--only", "condition-a,ground", "--results", str(tmp_path)])
        == 0
    )
    out = capsys.readouterr().out
    assert "left: 1.9 h of one core" in out and "not measured yet: ground seed 0, ground seed 1, ground seed 2" in out


def test_the_plan_skips_a_run_it_cannot_continue_and_projects_it_from_epoch_0(tmp_path, monkeypatch, capsys):
    """A 40- or 80-segment run committed without its checkpoint: `reproduce` leaves its
    trained epochs as they are and says why, and `--list` projects its whole budget."""
    import sensecpg_mj.training.trainer as trainer

    folder = tmp_path / "crawl40-sense" / "seed0"
    _fake_run(folder, [300.0] * 30, finished=True)  # trained 30 epochs, evaluated, no checkpoint
    (folder / "config.json").write_text("{}")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    item = plan_lib.Item("crawl40-sense", 0, 45)
    assert plan_lib.cannot_continue(item, tmp_path)
    assert plan_lib.seconds_left(item, tmp_path) == pytest.approx(45 * 300.0)
    monkeypatch.setattr(trainer, "train", lambda *a, **k: pytest.fail("the plan trained a run it cannot continue"))
    logged = []
    plan_lib.run_plan([item], results=tmp_path, progress=False, log=logged.append)
    assert len(logged) == 1 and "skipped" in logged[0] and "holds 30 trained epochs but no checkpoint.npz" in logged[0]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert (
        cli.main(
            [
                "reproduce",
                "--list",
                "--seeds",
                "0",
                "--only",
                "crawl40-sense",
                "--many-seeds",
                "0",
                "--epochs-many",
                "45",
                "--results",
                str(tmp_path),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "cannot continue (trained epochs, no checkpoint.npz; projected from epoch 0): crawl40-sense seed 0" in out
    assert "left: 3.8 h of one core" in out
    (folder / "checkpoint.npz").write_bytes(b"")  # with its checkpoint it continues from epoch 30
    assert not plan_lib.cannot_continue(item, tmp_path)
    assert plan_lib.seconds_left(item, tmp_path) == pytest.approx(15 * 300.0)


def test_list_shows_a_stopped_ablation_and_its_command_continues_it_exactly(tmp_path, capsys, ctrl_c_in_call):
    """An ablation is outside the plan, so `reproduce` cannot continue it: `--list` names it
    and prints the `sensecpg train` command that does. That command, run as printed, must
    pass --resume's checks (every override and PGPE setting repeated) and end where an
    uninterrupted run of the same settings ends."""
    import shlex
    from sensecpg_mj.training.trainer import Interrupted, TrainSettings, train

    settings = dict(
        epochs=3,
        body={"m_seg": 0.03},
        fall_penalty=True,
        pairs=2,
        mu_lr=0.1,
        ranking=True,
        episode_seconds=0.5,
        eval_seconds=1.0,
        threads=1,
    )
    whole = train(TrainSettings("crawl-sense", out=str(tmp_path / "whole"), evaluate=False, **settings), progress=False)
    stopped = tmp_path / "results" / "crawl-sense-heavy" / "seed0"
    ctrl_c_in_call(3)
    with pytest.raises(Interrupted):
        train(TrainSettings("crawl-sense", out=str(stopped), **settings), progress=False)
    ctrl_c_in_call(None)

    def listed():
        assert (
            cli.main(
                ["reproduce", "--list", "--seeds", "0", "--only", "crawl-sense", "--results", str(tmp_path / "results")]
            )
            == 0
        )
        return capsys.readouterr().out

    out = listed()
    assert (
        "crawl-sense [m_seg=0.03, fall_penalty=True] (mu_lr=0.1, pairs=2, ranking=True, episode 0.5 s, "
        "evaluation 1 s): epoch 2 of 3"
    ) in out
    command = next(line.strip() for line in out.splitlines() if line.strip().startswith("sensecpg train"))
    words = shlex.split(command)
    assert words[:3] == ["sensecpg", "train", "crawl-sense"] and words[-1] == "--resume"
    assert cli.main(words[1:] + ["--quiet", "--threads", "1"]) == 0
    done, ref = RunFolder(stopped).load_checkpoint(), RunFolder(whole.path).load_checkpoint()
    assert done["epoch"] == ref["epoch"] == 3
    np.testing.assert_array_equal(done["pgpe"]["mu"], ref["pgpe"]["mu"])
    assert (stopped / "report.json").exists() and "stopped mid-way" not in listed()


def test_a_baseline_gamma_ablation_resumes_from_its_command(tmp_path):
    """--baseline-gamma is on the command line, so the run's resume command carries it."""
    from sensecpg_mj.training.trainer import TrainSettings, resume_command, run_label, train

    run = train(
        TrainSettings(
            "crawl-sense",
            epochs=1,
            pairs=2,
            episode_seconds=0.5,
            baseline_gamma=0.99,
            evaluate=False,
            out=str(tmp_path / "r"),
        ),
        progress=False,
    )
    config = run.read_config()
    words = resume_command(config, run.path).split()
    assert words[words.index("--baseline-gamma") + 1] == "0.99"
    assert "(baseline_gamma=0.99" in run_label(config)
    assert cli.main(words[1:-1] + ["--epochs", "2", "--resume", "--quiet", "--threads", "1", "--no-evaluate"]) == 0
    assert RunFolder(run.path).load_checkpoint()["epoch"] == 2


# -- the baselines' policy on the engine --------------------------------------------------
def test_tanh_linear_is_f_max_tanh_of_w_f_plus_b(crawl_spec):
    c = TanhLinear(crawl_spec)
    a, m = 2 * crawl_spec.config.body.n_oscillators, crawl_spec.n_mechanosensors
    assert (a, m) == (16, 13) and c.num_params == 16 * 14
    rng = np.random.default_rng(0)
    w, b = rng.normal(size=(a, m)), rng.normal(size=a)
    theta = c.flatten({"W": w, "b": b})
    parts = c.unflatten(theta)
    np.testing.assert_array_equal(parts["W"], w)
    np.testing.assert_array_equal(parts["b"], b)
    f = rng.normal(size=(2, m))
    obs = Observation(
        mechanosensors=f,
        phases=np.zeros((2, 8)),
        positions=np.zeros((2, 5, 2)),
        gripping=np.zeros((2, 5), bool),
        touching=np.zeros((2, 5), bool),
        hampered=np.zeros(2, bool),
        copies=np.arange(2),
        bending_angles=np.zeros((2, 3)),
    )
    out = c.policy(np.stack([theta, 0 * theta]))(obs)
    np.testing.assert_allclose(out[0], crawl_spec.config.body.f_max * np.tanh(w @ f[0] + b))
    np.testing.assert_array_equal(out[1], 0.0)
    with pytest.raises(ValueError, match="parameters"):
        c.policy(np.zeros(5))


# -- evaluation from saved parameters ------------------------------------------------------
@pytest.fixture(scope="module")
def step_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("step") / "step-sense" / "seed0"
    return train(TrainSettings("step-sense", epochs=2, out=str(out), **SMALL), progress=False)


def test_a_run_without_its_checkpoint_evaluates_from_mu_npz_to_the_same_report(step_run, tmp_path):
    copy = RunFolder(tmp_path / "copy")
    shutil.copytree(step_run.path, copy.path)
    copy.file("checkpoint.npz").unlink()
    copy.file("evaluation.npz").unlink()
    first = json.loads(step_run.file("report.json").read_text())
    again = evaluate(copy)
    for k in ("displacement_m", "gait_frequency_hz", "gait_type", "climbed_step", "epochs_trained"):
        assert again[k] == first[k], k
    best = evaluate(copy, params="best")
    assert best["parameters"] == "best"
    assert best["displacement_m"] == first["best_sample"]["displacement_m"]
    assert json.loads(copy.file("report.json").read_text())["parameters"] == "mu"  # the run's report stays mu's
    (tmp_path / "empty").mkdir()
    shutil.copy(step_run.file("config.json"), tmp_path / "empty" / "config.json")
    with pytest.raises(RunError, match="neither checkpoint.npz nor mu.npz"):
        evaluate(RunFolder(tmp_path / "empty"))


def test_the_step_sweep_writes_one_row_per_height(step_run):
    out = sweep_step(step_run, heights=(0.03, 0.09), seconds=1.0)
    assert [r["step_height_m"] for r in out["rows"]] == [0.03, 0.09]
    assert json.loads(step_run.file("step_sweep.json").read_text()) == json.loads(json.dumps(out))
    for r in out["rows"]:
        assert r["climbed_step"] is False  # 1 s is not enough to climb anything
        assert abs(r["displacement_m"]) < 0.35


def test_the_step_sweep_refuses_a_run_that_is_not_on_a_step(tmp_path, capsys):
    run = train(TrainSettings("crawl-sense", epochs=1, out=str(tmp_path / "c"), **SMALL), progress=False)
    with pytest.raises(RunError, match="not on a step"):
        sweep_step(run)
    assert cli.main(["sweep-step", str(run.path)]) == 2
    assert "not on a step" in capsys.readouterr().err
    assert cli.main(["sweep-step", str(tmp_path / "nothing")]) == 2


# -- the report: tests/test_report.py ------------------------------------------------------


# -- the committed results ------------------------------------------------------------------
RESULTS = ("results", "results-v0.2")
"""The folders of committed runs. Runs recorded before `PHYSICS_VERSION` are superseded:
trained on a model since changed, they are not expected to evaluate to their reports."""
ALL_RESULTS = os.environ.get("SENSECPG_CHECK_ALL_RESULTS") == "1"
"""Re-evaluate every committed run, not only one seed a folder (two 100 s episodes a run)."""


def _committed_runs(every: bool = ALL_RESULTS):
    """The committed 5-segment runs (the 40- and 80-segment ones take minutes to evaluate):
    the highest seed of each results folder (a preset or an ablation: the seed a sitting
    added last), or with SENSECPG_CHECK_ALL_RESULTS=1 every seed (about 17 s of one core's
    time a run on this 2-core machine)."""
    runs = sorted(
        (
            p.parent
            for folder in RESULTS
            for p in (REPO / folder).glob("*/seed*/report.json")
            if (p.parent / "best.npz").exists()
            and (p.parent / "mu.npz").exists()
            and not p.parent.parent.name.startswith(("crawl40", "crawl80"))
            and not superseded(json.loads((p.parent / "config.json").read_text()))
        ),
        key=lambda r: (r.parent.parent.name, r.parent.name, int(r.name.removeprefix("seed"))),
    )
    if not every:
        runs = [r for i, r in enumerate(runs) if i == len(runs) - 1 or runs[i + 1].parent != r.parent]
    return [r.relative_to(REPO).as_posix() for r in runs]


@pytest.mark.slow
@pytest.mark.skipif(not _committed_runs(), reason="no committed 5-segment results of today's physics yet")
@pytest.mark.parametrize("committed", _committed_runs() or ["none"])
def test_a_committed_best_npz_evaluates_to_the_number_in_its_report(committed, tmp_path):
    """Re-running the evaluation of committed parameters gives the committed report."""
    src = REPO / committed
    run = RunFolder(tmp_path / "run")
    run.path.mkdir()
    for f in ("config.json", "best.npz", "mu.npz", "report.json"):
        shutil.copy(src / f, run.path / f)
    report = json.loads(run.file("report.json").read_text())
    best = evaluate(run, params="best", write=False)
    assert best["displacement_m"] == pytest.approx(report["best_sample"]["displacement_m"], rel=1e-6, abs=1e-9)
    mu = evaluate(run, write=False, best_sample=False)
    assert mu["displacement_m"] == pytest.approx(report["displacement_m"], rel=1e-6, abs=1e-9)
    assert mu["gait_type"] == report["gait_type"]
    assert mu.get("climbed_step") == report.get("climbed_step")


def _runs_in_training():
    """Committed runs stopped mid-way (a checkpoint, no report yet): the next sitting resumes them."""
    return sorted(
        p.parent.relative_to(REPO).as_posix()
        for p in (REPO / "results").glob("*/seed*/checkpoint.npz")
        if not (p.parent / "report.json").exists()
    )


@pytest.mark.skipif(not _runs_in_training(), reason="no committed run in training")
@pytest.mark.parametrize("folder", _runs_in_training() or ["none"])
def test_a_committed_run_in_training_can_be_resumed(folder):
    """Its checkpoint is readable and at the last epoch of its metrics (or one before: a run
    stopped between the two writes, which `--resume` truncates), so `reproduce` continues it."""
    run = RunFolder(REPO / folder)
    ckpt = run.load_checkpoint()
    assert ckpt["epoch"] > 0
    assert len(run.read_metrics()) in (ckpt["epoch"], ckpt["epoch"] + 1)
    cfg = run.read_config()
    assert ckpt["epoch"] < cfg["epochs"]
    assert ckpt["pgpe"]["mu"].shape == ckpt["pgpe"]["sigma"].shape


def test_git_keeps_every_checkpoint_and_leaves_out_the_large_files():
    """A clean clone (the next sitting) holds a stopped run's checkpoint, at 5 segments and
    at 40 and 80 (about 0.4 and 2 MB: a 2000-epoch run spans many sittings); evaluations and
    videos stay out of git, and so do the figures of seeds past the first three
    (`sensecpg report` draws them again)."""
    import subprocess

    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")

    def ignored(path):
        return subprocess.run(["git", "check-ignore", "-q", path], cwd=REPO).returncode == 0

    for path in (
        "results/ground/seed7/checkpoint.npz",
        "results/ground/seed7/best.npz",
        "results/crawl40-sense/seed7/checkpoint.npz",
        "results/crawl80-sense/seed0/checkpoint.npz",
    ):
        assert not ignored(path), path
    for path in (
        "results/ground/seed7/evaluation.npz",
        "runs/crawl-sense/seed0/checkpoint.npz",
        "results/step-local/seed3/figures/learning_curves.png",
        "results/step-local/seed10/figures/learning_curves.png",
    ):
        assert ignored(path), path
    for seed in (0, 1, 2):
        assert not ignored(f"results/step-local/seed{seed}/figures/learning_curves.png"), seed
    for name in ("best.npz", "mu.npz", "metrics.csv", "report.json", "config.json", "step_sweep.json"):
        assert not ignored(f"results/step-local/seed9/{name}"), name


def test_the_sweep_rows_count_a_height_failed_below_the_highest():
    """A run that climbs 7 and 9 cm and fails 8 cm: highest 9 cm, but 2 of 3 heights."""
    from sensecpg_mj.reproduction.runs import RunInfo, _values

    rows = [{"step_height_m": h, "climbed_step": c} for h, c in ((0.07, True), (0.08, False), (0.09, True))]
    info = RunInfo(None, {}, [], None, {"rows": rows})
    assert _values([info], "highest_step_m") == [0.09]
    assert _values([info], "sweep_climbed_fraction") == [pytest.approx(2 / 3)]
    assert _values([RunInfo(None, {}, [], None, None)], "sweep_climbed_fraction") == []


def test_the_per_run_sweep_table_marks_each_height_climbed_or_not():
    """Fig. 7 run by run: a run swept on fewer heights than another gets a dash there."""
    from sensecpg_mj.reproduction.report import RunInfo, sweep_table

    a = RunInfo(
        None,
        {"seed": 3, "preset": {"name": "step-sense"}},
        [],
        {},
        {
            "rows": [
                {"step_height_m": 0.07, "displacement_m": 3.104, "climbed_step": True},
                {"step_height_m": 0.08, "displacement_m": 0.271, "climbed_step": False},
            ]
        },
    )
    b = RunInfo(
        None,
        {"seed": 0, "preset": {"name": "step-local"}},
        [],
        {},
        {"rows": [{"step_height_m": 0.08, "displacement_m": 2.5, "climbed_step": True}]},
    )
    table, data = sweep_table({"step-sense": [a], "step-local": [b], "crawl-sense": [RunInfo(None, {}, [], {}, None)]})
    assert "| experiment | seed | 7.0 cm | 8.0 cm |" in table
    assert "| `step-sense` | 3 | 3.10 ✓ | 0.27 ✗ |" in table and "| `step-local` | 0 | — | 2.50 ✓ |" in table
    assert data["step-sense seed 3"][1] == {"step_height_m": 0.08, "displacement_m": 0.271, "climbed_step": False}
    assert sweep_table({"crawl-sense": [RunInfo(None, {}, [], {}, None)]}) == ("", {})


def test_learning_summary_of_a_known_curve():
    """The learning table's numbers on a ramp whose milestones are known by hand."""
    from sensecpg_mj.reproduction.report import learning

    metrics = [{"mean": min(e, 100) / 100, "max": min(e, 100) / 100 + 0.1, "seconds": 2.0} for e in range(1, 201)]
    d = learning(metrics)
    assert d["final"] == pytest.approx(1.0) and d["epochs"] == 200
    assert d["epoch_50"] == 50 and d["epoch_95"] == 95
    assert d["first_mean"] == pytest.approx(np.mean(np.arange(1, 51)) / 100)
    assert d["last_mean"] == pytest.approx(1.0)
    assert d["best_reward"] == pytest.approx(1.1) and d["best_epoch"] == 100
    assert d["minutes"] == pytest.approx(200 * 2.0 / 60) and d["median_seconds"] == 2.0
    falling = learning([{"mean": -1.0, "max": 0.0, "seconds": 1.0}] * 30)
    assert falling["epoch_50"] is None and falling["epoch_95"] is None


def test_seed_statistics_use_the_sample_standard_deviation():
    """Three seeds 1, 2, 3: mean 2, sample std 1 (the population one would be 0.816)."""
    from sensecpg_mj.reproduction.runs import _stats

    s = _stats([1.0, 2.0, 3.0])
    assert s["mean"] == pytest.approx(2.0) and s["std"] == pytest.approx(1.0) and s["n"] == 3
    assert _stats([4.0])["std"] == 0.0
    assert _stats([None, float("nan")]) is None
    assert _stats([True, False, True]) == {"count": 2, "n": 3}
    assert _stats(["inching", "crawling", "inching"])["counts"] == {"crawling": 1, "inching": 2}


def test_a_run_outside_the_working_folder_is_named_without_the_root():
    from sensecpg_mj.training.evaluate import _portable

    assert _portable("/somewhere/else/results/crawl-sense/seed0") == "results/crawl-sense/seed0"
    assert _portable("/tmp/run") == "tmp/run"  # not "//tmp/run"


DOCUMENTS = sorted(
    p.relative_to(REPO).as_posix()
    for p in [REPO / "README.md", *(REPO / "docs").glob("*.md"), *(REPO / "docs").glob("results/*.md")]
)


@pytest.mark.parametrize("doc", DOCUMENTS)
def test_every_figure_video_and_page_a_document_names_is_committed(doc):
    """The figures, videos and pages a document names (as a path, or as a link relative to
    the document) are there."""
    path = REPO / doc
    text = path.read_text()
    named = set(re.findall(r"(?:\.\./)*(?:docs/|results/[\w.+-]+/seed\d+/)?figures/[\w.+-]+\.png", text))
    named |= set(re.findall(r"videos/[\w.+-]+\.mp4", text))
    named |= {t for t in re.findall(r"\]\(([^)#\s]+\.(?:md|png|mp4|txt|json))(?:#[^)]*)?\)", text) if "://" not in t}
    places = (path.parent, REPO, REPO / "docs")
    missing = [n for n in sorted(named) if not any((base / n).exists() for base in places)]
    assert not missing, (
        f"{doc} names files that are not there (rerun `sensecpg report results/ --out docs/` "
        f"and point the prose at the figures it wrote): {missing}"
    )


def test_runs_recorded_before_the_physics_version_are_superseded():
    """The runs committed before 0.2.0 were trained with the gripper's z hold fighting the
    contact, and the body conditions' k_RTTS read as torques: they are marked superseded."""
    assert superseded({"versions": {"sensecpg_mj": "0.1.0"}})
    assert superseded({})
    assert not superseded({"versions": {"sensecpg_mj": "0.2.0"}})
    assert not superseded({"versions": {"sensecpg_mj": "0.10.1"}})
    # the superseded runs left results/ (git history keeps them): what is there is today's
    stale = [p for p in (REPO / "results").glob("*/seed*/config.json") if superseded(json.loads(p.read_text()))]
    assert not stale


def test_a_step_run_recorded_before_the_steps_edge_fix_is_superseded_and_a_flat_one_not():
    """0.2.1 changed only the step's edge: a 0.2.0 run on the step is superseded, one on
    flat ground or the ceiling is not."""

    def config(version, kind):
        return {"versions": {"sensecpg_mj": version}, "task": {"config": {"terrain": {"kind": kind}}}}

    assert superseded(config("0.2.0", "step"))
    assert not superseded(config("0.2.1", "step"))
    assert not superseded(config("0.2.0", "flat"))
    assert not superseded(config("0.2.0", "ceiling"))
    assert superseded(config("0.1.0", "flat"))


def test_the_fast_path_projects_the_many_segment_budget_from_the_benchmark(tmp_path):
    """reproduce --list: 2000 epochs of 20 x 100 s at the benchmark's measured rate of each
    engine, over the cores; the 5-segment presets and the RL baselines are not projected."""
    from sensecpg_mj.reproduction import plan as plan_lib

    bench = tmp_path / "bench.json"
    rows = [{"engine": "mujoco", "N": 40, "sim_per_wall": 8.0}, {"engine": "pointmass", "N": 40, "sim_per_wall": 20.0}]
    bench.write_text(json.dumps({"date": "2026-12-22", "engines": rows}))
    items = plan_lib.plan(seeds=[0], many_seeds=[0], baseline_seeds=[0])
    out = plan_lib.fast_path(items, bench, cores=2)
    assert {(r["preset"], r["engine"]) for r in out} == {("crawl40-sense", "mujoco"), ("crawl40-sense", "pointmass")}
    pm = next(r for r in out if r["engine"] == "pointmass")
    assert pm["seconds_per_epoch"] == pytest.approx(20 * 100.0 / 20.0)
    assert pm["hours"] == pytest.approx(2000 * 100.0 / 2 / 3600)
    assert plan_lib.fast_path(items, tmp_path / "missing.json") == []
