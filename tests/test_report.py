"""`sensecpg report`: the results table and its verdict rule (paper.CLAIMS), the ranking of
Fig. 3, the runs in training, the pages of the experiments and their links.

The run folders here are written by hand from a committed run's files (config.json,
metrics.csv, report.json of results-v0.2), their numbers edited; nothing is simulated
but the one test of the whole report on freshly trained runs (slow)."""

import csv
import json
import pathlib
import re
import shutil
import sys
import types

import pytest

from sensecpg_mj import cli
from sensecpg_mj.reproduction import report as R
from sensecpg_mj.reproduction.paper import (
    CLAIMS,
    EXPERIMENTS,
    RANKING,
    Claim,
    judge,
    numeric_tolerance,
    ranking_verdict,
    verdict,
)
from sensecpg_mj.training.run import METRIC_FIELDS, RunFolder

REPO = pathlib.Path(__file__).resolve().parents[1]
SRC = REPO / "results-v0.2"
RL = ("crawl-ppo", "crawl-trpo", "crawl-ddpg")


def make_run(results, preset, seed=0, *, report=None, reward=None, epochs_done=None, evaluated=True, folder=None):
    """A run folder of `preset` from a committed run's files: that preset's own where one is
    committed, else crawl-sense's relabelled. `report` updates report.json's numbers;
    `reward` writes `epochs_done` (default 30) epochs of that population mean reward in
    metrics.csv (else the committed metrics.csv); evaluated=False: no report.json (a run
    in training)."""
    src = SRC / preset / "seed0"
    if not (src / "report.json").exists():
        src = SRC / "crawl-sense" / "seed0"
    run = pathlib.Path(results) / (folder or preset) / f"seed{seed}"
    run.mkdir(parents=True)
    cfg = json.loads((src / "config.json").read_text())
    cfg["seed"] = seed
    cfg["preset"] = {**cfg["preset"], "name": preset}
    (run / "config.json").write_text(json.dumps(cfg))
    if reward is None and epochs_done is None:
        shutil.copy(src / "metrics.csv", run / "metrics.csv")
    else:
        with open(run / "metrics.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
            w.writeheader()
            for e in range(1, (30 if epochs_done is None else epochs_done) + 1):
                r = 1.0 if reward is None else reward
                w.writerow(dict(epoch=e, mean=r, max=r + 0.1, best=r + 0.1, sigma_mean=1.0, seconds=2.0, diverged=0))
    if evaluated:
        rep = json.loads((src / "report.json").read_text())
        rep.update(seed=seed, preset=preset, **(report or {}))
        (run / "report.json").write_text(json.dumps(rep))
    return run


def rows_of(summary):
    return {r["experiment"]: r for r in summary["table"]}


# -- the rule, on known inputs ---------------------------------------------------------------
def test_the_claims_come_from_the_papers_numbers_that_exist():
    """A number the paper gives is a claim, None is none; the frequencies of Figs. 3 and 7
    carry the paper's +-; the step sweep's highest step is a claim of step-sense only."""
    kinds = {p: {c.quantity: c for c in CLAIMS[p]} for p in CLAIMS}
    assert list(kinds["crawl-sense"]) == ["displacement_m", "gait_frequency_hz", "body_lengths_per_cycle", "gait_type"]
    assert kinds["crawl-sense"]["gait_frequency_hz"].paper_std == 0.082
    assert kinds["crawl-sense"]["displacement_m"].paper_std == 0.0
    assert list(kinds["crawl-local"]) == ["gait_frequency_hz"]
    assert list(kinds["crawl80-sense"]) == ["body_lengths_per_cycle"]
    assert kinds["step-sense"]["highest_step_m"].paper == 0.085 and kinds["step-sense"]["climbed_step"].paper is True
    assert "highest_step_m" not in kinds["step-local"] and "highest_step_m" not in kinds["step-kuramoto"]
    assert kinds["ceiling"]["fell"].kind == "boolean" and kinds["ceiling"]["fell"].paper is False
    assert all(CLAIMS[p] == [] for p in RL) and sorted(RANKING["rl"]) == sorted(RL)
    assert EXPERIMENTS[:6] == ["crawl-sense", "crawl-local", "crawl-kuramoto", *RL]


def test_a_number_holds_up_to_a_quarter_of_the_papers_value_and_not_past_it():
    c = Claim("displacement_m", "numeric", "distance", 4.0)
    assert numeric_tolerance(c, 0.0) == 1.0
    assert judge(c, [5.0])["holds"] and judge(c, [3.0])["holds"]  # the edge itself holds
    assert not judge(c, [5.0 + 1e-9])["holds"] and not judge(c, [3.0 - 1e-9])["holds"]
    assert judge(c, [None, 4.5, float("nan")]) == {"holds": True, "n": 1, "mean": 4.5, "std": 0.0, "tolerance": 1.0}
    assert judge(c, [None]) == {"holds": False, "n": 0}  # no data does not hold


def test_a_number_holds_within_twice_the_combined_spread_and_not_past_it():
    """Paper 1.0 +- 0.3, three seeds with sample std 0.4 (population std would be 0.33):
    2 sqrt(0.4^2 + 0.3^2) = 1.0, above a quarter of 1.0."""
    c = Claim("gait_frequency_hz", "numeric", "gait frequency", 1.0, 0.3)
    for mean, holds in ((2.0 - 1e-6, True), (2.0 + 1e-6, False), (1e-6, True), (-1e-6, False)):
        j = judge(c, [mean - 0.4, mean, mean + 0.4])
        assert j["std"] == pytest.approx(0.4) and j["tolerance"] == pytest.approx(1.0)
        assert j["holds"] is holds, mean
    assert numeric_tolerance(Claim("x", "numeric", "x", 1.0, 0.0), 0.4) == pytest.approx(0.8)  # no paper spread


def test_a_gait_holds_only_where_it_is_strictly_the_most_common():
    c = Claim("gait_type", "categorical", "gait type", "inching")
    assert judge(c, ["inching", "inching", "crawling"])["holds"]
    assert not judge(c, ["inching", "crawling"])["holds"]  # a tie
    assert not judge(c, ["inching", "crawling", "flipping", "flipping"])["holds"]
    assert not judge(c, ["crawling"])["holds"]
    assert judge(c, ["inching", None])["counts"] == {"inching": 1}


def test_a_yes_or_no_holds_where_more_than_half_the_seeds_give_the_papers():
    climbs = Claim("climbed_step", "boolean", "climbed", True)
    assert judge(climbs, [True, True, False])["holds"]
    assert not judge(climbs, [True, False])["holds"]  # half is not more than half
    stays = Claim("fell", "boolean", "fell off", False)
    assert judge(stays, [False, False, True])["holds"] and not judge(stays, [True, True, False])["holds"]


def test_the_verdict_of_an_experiment():
    yes, no = {"holds": True}, {"holds": False}
    assert verdict([yes, yes], 3) == "yes"
    assert verdict([yes, no], 3) == "partly"
    assert verdict([no, no], 3) == "no"
    assert verdict([no], 0) == "not yet"
    assert verdict([], 3) == "—" and verdict([], 0) == "—"


def test_the_ranking_of_fig_3():
    good = {"crawl-sense": 2.0, "crawl-local": 2.1, "crawl-kuramoto": 1.0, "crawl-ppo": 0.1, "crawl-trpo": 0.2}
    assert ranking_verdict({**good, "crawl-ddpg": 0.0}) == ("yes", [])
    assert ranking_verdict({**good, "crawl-ddpg": 0.0, "crawl-kuramoto": 2.05})[0] == "partly"  # above sense
    assert ranking_verdict({**good, "crawl-ddpg": 0.0, "crawl-local": 0.9})[0] == "partly"  # local below kuramoto
    assert ranking_verdict({**good, "crawl-ddpg": 0.0, "crawl-kuramoto": 0.15})[0] == "no"  # below trpo, over ppo
    assert ranking_verdict({**good, "crawl-ddpg": 2.5})[0] == "no"  # an RL baseline over the CPGs
    assert ranking_verdict({**good, "crawl-ddpg": 1.0})[0] == "no"  # a tie is not above: kuramoto = ddpg
    assert ranking_verdict({**good, "crawl-ddpg": 0.0, "crawl-local": 1.0})[0] == "partly"  # local = kuramoto
    assert ranking_verdict(good) == ("not yet", ["crawl-ddpg"])
    assert ranking_verdict({**good, "crawl-ddpg": None, "crawl-ppo": None}) == ("not yet", ["crawl-ppo", "crawl-ddpg"])


# -- the results table from run folders ------------------------------------------------------
@pytest.fixture
def results(tmp_path):
    """Runs that give each verdict: ground yes, condition-b partly, condition-a no, the six
    methods of Fig. 3 ranked as the paper, crawl-sense with a seed in training, an
    ablation of crawl-sense, crawl40-sense in training only; crawl80-sense not trained."""
    res = tmp_path / "results"
    ok = {"gait_type": "inching", "gait_frequency_hz": 0.70}
    make_run(res, "ground", 0, report={**ok, "displacement_m": 5.0})
    make_run(res, "ground", 1, report={**ok, "displacement_m": 5.6, "gait_frequency_hz": 0.72})
    make_run(res, "condition-b", report={"displacement_m": 7.668, "gait_frequency_hz": 0.2, "gait_type": "inching"})
    make_run(res, "condition-a", report={"displacement_m": 5.0, "gait_frequency_hz": 0.9, "gait_type": "inching"})
    for preset, reward in zip(EXPERIMENTS[:6], (2.0, 2.1, 1.0, 0.1, 0.2, 0.0)):
        make_run(res, preset, 0, reward=reward)
    make_run(res, "crawl-sense", 1, reward=2.0, report={"gait_type": "crawling"})
    make_run(res, "crawl-sense", 2, epochs_done=7, evaluated=False)
    abl = make_run(res, "crawl-sense", 0, reward=9.0, folder="crawl-sense-heavy")
    cfg = json.loads((abl / "config.json").read_text())
    cfg["overrides"] = {"body": {"m_seg": 0.006}}
    (abl / "config.json").write_text(json.dumps(cfg))
    make_run(res, "crawl40-sense", 0, epochs_done=13, evaluated=False)
    make_run(res, "crawl40-sense", 1, epochs_done=12, evaluated=False)
    return res


def test_the_table_has_a_row_per_experiment_and_each_verdict(results, tmp_path):
    summary = R.write_report(results, tmp_path / "docs", log=lambda s: None, figures=False)
    rows = rows_of(summary)
    assert [r["experiment"] for r in summary["table"]] == EXPERIMENTS[:6] + [R.RANKING_ROW] + EXPERIMENTS[6:]
    assert rows["ground"]["reproduced"] == "yes" and rows["ground"]["n"] == 2
    assert rows["ground"]["gait"] == "inching 2/2 ✓"
    assert rows["ground"]["ours"].startswith("5.30 ± 0.42 m ✓; 0.710 ± 0.014 Hz ✓")
    assert rows["condition-b"]["reproduced"] == "partly"
    assert rows["condition-a"]["reproduced"] == "no"
    assert rows["crawl80-sense"]["reproduced"] == "not yet" and rows["crawl80-sense"]["ours"] == "not trained"
    assert all(rows[p]["reproduced"] == "—" and rows[p]["n"] == 1 for p in RL)
    assert rows[R.RANKING_ROW]["reproduced"] == "yes"
    assert rows[R.RANKING_ROW]["order"] == [
        "crawl-local",
        "crawl-sense",
        "crawl-kuramoto",
        "crawl-trpo",
        "crawl-ppo",
    ] + ["crawl-ddpg"]
    # crawl-sense: the gait a tie over its two evaluated seeds, the third in training
    cs = rows["crawl-sense"]
    assert cs["n"] == 2 and cs["seeds"] == [0, 1] and "inching 1/2" in cs["gait"] and cs["gait"].endswith("✗")
    assert cs["ours"].endswith("also in training: epoch 7 of 500")
    index = (tmp_path / "docs" / "results" / "README.md").read_text()
    assert "| [`ground`](ground.md) | Fig. 9a | 5.32 m, 0.714 Hz, inching | 5.30 ± 0.42 m ✓;" in index
    assert (
        "| Fig. 3 ranking | Fig. 3 | SenseCPG ≈ LocalSenseCPG > Kuramoto ≫ DDPG, TRPO, PPO | local 2.10 > sense"
        in index
    )


def test_the_ranking_is_not_yet_while_a_method_has_no_evaluated_seed(results, tmp_path):
    shutil.rmtree(results / "crawl-ddpg")
    make_run(results, "crawl-ddpg", 0, epochs_done=3, evaluated=False)
    shutil.rmtree(results / "crawl-trpo")
    rows = rows_of(R.write_report(results, tmp_path / "docs", log=lambda s: None, figures=False))
    r = rows[R.RANKING_ROW]
    assert r["reproduced"] == "not yet" and r["missing"] == ["crawl-trpo", "crawl-ddpg"]
    assert "missing: `crawl-trpo`, `crawl-ddpg`" in r["ours"]
    assert rows["crawl-ddpg"]["ours"] == "in training: epoch 3 of 500" and rows["crawl-trpo"]["ours"] == "not trained"


def test_a_preset_only_in_training_shows_its_epochs(results, tmp_path):
    docs = tmp_path / "docs"
    rows = rows_of(R.write_report(results, docs, log=lambda s: None, figures=False))
    r = rows["crawl40-sense"]
    assert r["n"] == 0 and r["reproduced"] == "not yet" and r["status"] == "in training"
    assert r["ours"] == "in training: epoch 13, 12 of 500 (seeds 0, 1)"
    assert [(t["seed"], t["epoch"], t["epochs"]) for t in r["in_training"]] == [(0, 13, 500), (1, 12, 500)]
    page = (docs / "results" / "crawl40-sense.md").read_text()
    assert "| 0 | 13 | 500 | 1.000 | `results/crawl40-sense/seed0` |" in page
    assert str(tmp_path) not in page  # the folder relative to the results, no path of this machine
    shutil.rmtree(results / "crawl40-sense" / "seed1")
    rows = rows_of(R.write_report(results, docs, log=lambda s: None, figures=False))
    assert rows["crawl40-sense"]["ours"] == "in training: epoch 13 of 500"


def test_ablations_are_no_rows_and_go_on_the_page_of_their_preset(results, tmp_path):
    docs = tmp_path / "docs"
    summary = R.write_report(results, docs, log=lambda s: None, figures=False)
    label = "crawl-sense [m_seg=0.006]"
    assert label not in rows_of(summary) and rows_of(summary)["crawl-sense"]["seeds"] == [0, 1]
    assert rows_of(summary)[R.RANKING_ROW]["scores"]["crawl-sense"] == pytest.approx(2.0)  # not the ablation's 9
    table = (docs / "results" / "README.md").read_text().split("## Experiments")[0]
    assert label not in table
    page = (docs / "results" / "crawl-sense.md").read_text()
    assert "## Ablations of `crawl-sense`" in page and f"| `{label}` |" in page
    assert not (docs / "results" / f"{label}.md").exists()


def test_the_pages_and_the_index_are_written_and_every_link_resolves(results, tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text("# Reproduction results (generated)\n\nold\n")  # the single page of before
    (docs / "results.json").write_text(json.dumps({"learning": {}, "evaluation": {}}))
    R.write_report(results, docs, log=lambda s: None, figures=False)
    pages = docs / "results"
    assert sorted(p.stem for p in pages.glob("*.md")) == sorted(["README", *EXPERIMENTS])
    assert not (docs / "results.md").exists() and not (docs / "results.json").exists()
    data = json.loads((pages / "results.json").read_text())
    assert [r["experiment"] for r in data["table"]][:7] == EXPERIMENTS[:6] + [R.RANKING_ROW]
    index = (pages / "README.md").read_text()
    for p in EXPERIMENTS:
        assert f"[`{p}`]({p}.md)" in index, p
    for page in pages.glob("*.md"):
        for target in re.findall(r"\]\(([^)]+)\)", page.read_text()):
            assert (page.parent / target).exists(), (page.name, target)
    ground = (pages / "ground.md").read_text()
    assert "**Reproduced: yes** (3 of 3 claims hold)" in ground
    assert "> Figure 9a shows locomotion acquired on the ground, which is inching." in ground
    assert "| distance in 100 s | 5.32 m | 5.30 ± 0.42 m | 2 | ± 1.33 m | yes |" in ground
    assert "| gait type | inching | inching 2/2 | 2 | strictly the most common | yes |" in ground
    assert "| `ground` | 1 | 5.600 | 0.720 |" in ground  # the evaluation, seed by seed
    assert "| `ground` | 0 | 60 |" in ground  # the learning, seed by seed (the committed run's 60 epochs)
    assert "| `condition-a` |" not in ground  # only its own runs


def test_the_markers_of_reproduction_md_are_refreshed(results, tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "REPRODUCTION.md").write_text(
        "# R\n\n<!-- report:summary -->\nSTALE\n<!-- /report:summary -->\n\nmiddle\n\n"
        "<!-- report:gravity -->\nSTALE\n<!-- /report:gravity -->\nend\n"
    )
    R.write_report(results, docs, log=lambda s: None, figures=False)
    text = (docs / "REPRODUCTION.md").read_text()
    assert "STALE" not in text and text.startswith("# R\n\n") and "middle" in text and text.endswith("end\n")
    summary = text.split("<!-- report:summary -->")[1].split("<!-- /report:summary -->")[0]
    assert "| [`ground`](results/ground.md) | Fig. 9a |" in summary and "**yes**" in summary
    assert "| `ground` | runs (seeds) | 1 (described) | 2 (0, 1)" in text  # the group's table, as before


def test_a_folder_without_runs_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "empty" / "not-a-run").mkdir(parents=True)
    for folder in (tmp_path / "empty", tmp_path / "missing"):
        with pytest.raises(ValueError, match="no run folders"):
            R.write_report(folder, tmp_path / "docs", log=lambda s: None, figures=False)
        assert cli.main(["report", str(folder), "--out", str(tmp_path / "docs")]) == 2
        assert "no run folders" in capsys.readouterr().err
    assert not (tmp_path / "docs").exists()


def test_the_figures_of_the_pages_and_the_strips_hook(tmp_path, monkeypatch):
    """Drawn once: each experiment's learning curves on its page, the group figures as
    before, and the strips of `analysis.strips.draw_strips` where that module imports (the
    best runs' figures, which need episodes, are left out here)."""
    res = tmp_path / "results"
    make_run(res, "ground", 0)
    make_run(res, "ground", 1, reward=1.5, epochs_done=40)
    make_run(res, "ceiling", 0, epochs_done=5, evaluated=False)
    monkeypatch.setattr(R, "_best_run_figures", lambda runs, out, log: [])
    monkeypatch.setattr(R, "_run_folder_figures", lambda runs, log: None)
    calls = []

    def draw_strips(runs, out, log):
        calls.append(sorted(runs))
        (out / "strip_inching.png").write_bytes(b"png")
        return [out / "strip_inching.png"]

    monkeypatch.setitem(sys.modules, "sensecpg_mj.analysis.strips", types.SimpleNamespace(draw_strips=draw_strips))
    docs = tmp_path / "docs"
    R.write_report(res, docs, log=lambda s: None)
    assert calls == [["ground"]]
    for f in ("results/figures/ground_learning_curves.png", "results/figures/ceiling_learning_curves.png"):
        assert (docs / f).stat().st_size > 1000, f  # ceiling: from its run in training
    assert (docs / "figures" / "learning_curves_gravity.png").exists()
    assert not (docs / "results" / "figures" / "crawl-sense_learning_curves.png").exists()
    page = (docs / "results" / "ground.md").read_text()
    assert "](figures/ground_learning_curves.png)" in page and "](../figures/learning_curves_gravity.png)" in page
    assert "](../figures/strip_inching.png)" in (docs / "results" / "README.md").read_text()
    # the hook's files are the figures' too; without the module, none and no complaint
    runs = R.collect(res)
    assert docs / "figures" / "strip_inching.png" in R.figures(runs, docs / "figures", lambda s: None)
    monkeypatch.setitem(sys.modules, "sensecpg_mj.analysis.strips", None)
    logged = []
    files = R.figures(runs, docs / "figures", logged.append)
    assert all("strip" not in f.name for f in files) and not any("strip" in s for s in logged)


# -- the whole report on trained runs (slow: the figures need episodes) ----------------------
SMALL = dict(episode_seconds=0.5, threads=2, eval_seconds=2.0)  # the paper's PGPE settings: other ones are ablations


@pytest.fixture(scope="module")
def step_run(tmp_path_factory):
    from sensecpg_mj.training.trainer import TrainSettings, train

    out = tmp_path_factory.mktemp("step") / "step-sense" / "seed0"
    return train(TrainSettings("step-sense", epochs=2, out=str(out), **SMALL), progress=False)


def _as_paper_setting(run_path):
    """Relabel a small test run (short episodes) as if it had the paper's episode and
    evaluation lengths, which would be too slow here: the report treats runs with other
    lengths as ablations, not as seeds of the paper's experiment."""
    from sensecpg_mj.task import TASK_LENGTHS
    from sensecpg_mj.training.presets import PRESETS

    path = pathlib.Path(run_path) / "config.json"
    cfg = json.loads(path.read_text())
    cfg["task"]["time_limit"] = TASK_LENGTHS[cfg["task"]["name"]]
    cfg["eval_seconds"] = PRESETS[cfg["preset"]["name"]].eval_seconds
    path.write_text(json.dumps(cfg))


@pytest.mark.slow
def test_the_report_puts_the_papers_numbers_beside_the_runs(step_run, tmp_path):
    from sensecpg_mj.reproduction.step_sweep import sweep_step
    from sensecpg_mj.training.trainer import TrainSettings, train

    results = tmp_path / "results"
    for seed in (0, 1):
        train(
            TrainSettings(
                "crawl-sense", epochs=2, seed=seed, out=str(results / "crawl-sense" / f"seed{seed}"), **SMALL
            ),
            progress=False,
        )
    train(
        TrainSettings("crawl-local", epochs=1, out=str(results / "crawl-local" / "seed0"), evaluate=False, **SMALL),
        progress=False,
    )  # still training: no seed of the numbers, shown as in training
    train(
        TrainSettings(
            "crawl-sense", epochs=1, out=str(results / "crawl-sense-heavy" / "seed0"), body={"m_seg": 0.006}, **SMALL
        ),
        progress=False,
    )  # an ablation: on the page of crawl-sense
    shutil.copytree(step_run.path, results / "step-sense" / "seed0")
    for run in ("crawl-sense/seed0", "crawl-sense/seed1", "crawl-local/seed0", "crawl-sense-heavy/seed0"):
        _as_paper_setting(results / run)
    _as_paper_setting(results / "step-sense" / "seed0")
    train(
        TrainSettings("crawl-kuramoto", epochs=1, out=str(results / "crawl-kuramoto-short" / "seed0"), **SMALL),
        progress=False,
    )  # short episodes: an ablation of crawl-kuramoto, not one of its seeds
    for f in ("checkpoint.npz", "evaluation.npz"):  # as committed: the report evaluates mu.npz again for figures
        (results / "step-sense" / "seed0" / f).unlink()
    sweep_step(RunFolder(results / "step-sense" / "seed0"), heights=(0.05, 0.08), seconds=1.0)
    # a swept ablation of the step (the run relabelled with the authors' hamper margin): its own sweep figure
    shutil.copytree(results / "step-sense" / "seed0", results / "step-sense-eps" / "seed0")
    cfg_path = results / "step-sense-eps" / "seed0" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["overrides"] = {"terrain": {"eps_hampered": 0.01}}
    cfg["task"]["config"]["terrain"]["eps_hampered"] = 0.01
    cfg_path.write_text(json.dumps(cfg))
    sweep_step(RunFolder(results / "step-sense-eps" / "seed0"), heights=(0.05, 0.08), seconds=1.0)
    committed_report = (results / "step-sense" / "seed0" / "report.json").read_text()
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "REPRODUCTION.md").write_text(
        "# R\n\nprose\n\n<!-- report:methods -->\nold\n<!-- /report:methods -->\n\nend\n"
    )
    (docs / "figures").mkdir()
    for stale in ("weights_crawl-sense_seed7.png", "weights_crawl-sense-heavy_seed7.png"):  # a seed gone or not best
        (docs / "figures" / stale).write_bytes(b"old")
    logged = []
    summary = R.write_report(results, docs, log=logged.append)
    best = max(
        (0, 1),
        key=lambda k: json.loads((results / "crawl-sense" / f"seed{k}" / "report.json").read_text())["episode_reward"],
    )
    weights = sorted(f.name for f in (docs / "figures").glob("weights_crawl-sense*"))
    assert weights == ["weights_crawl-sense-heavy_seed7.png", f"weights_crawl-sense_seed{best}.png"]
    assert "crawl-local" not in summary["methods"]["presets"]
    assert rows_of(summary)["crawl-local"]["ours"] == "in training: epoch 1 of 1"
    m = summary["methods"]["presets"]["crawl-sense"]
    assert m["seeds"] == [0, 1] and m["rows"]["epochs_done"]["mean"] == 2
    assert m["paper"]["gait_frequency_hz"] == 0.521
    a = summary["ablations"]["presets"]["crawl-sense [m_seg=0.006]"]
    assert a["base"] == "crawl-sense" and a["seeds"] == [0] and a["rows"]["epochs_done"]["mean"] == 1
    assert a["paper"] == m["paper"]  # beside the unchanged experiment's paper values
    assert "crawl-kuramoto" not in summary["methods"]["presets"]
    assert "crawl-kuramoto (episode 0.5 s, evaluation 2 s)" in summary["ablations"]["presets"]
    assert summary["step"]["presets"]["step-sense"]["rows"]["highest_step_m"]["mean"] == 0.0
    assert "step-sense [eps_hampered=0.01]" in summary["ablations"]["presets"]
    assert "step-sense [eps_hampered=0.01]" not in summary["step"]["presets"]  # Fig. 7 keeps the paper's runs
    pages = docs / "results"
    md = "\n".join(p.read_text() for p in sorted(pages.glob("*.md")))
    assert "0.521 ± 0.082" in md and "`crawl-sense` | runs (seeds) | 10 | 2 (0, 1)" in md
    assert "| `step-sense` | highest step climbed in the sweep (cm) | 8.50 | 0.00 |" in md
    rep = json.loads((results / "step-sense" / "seed0" / "report.json").read_text())
    assert (
        f"| `step-sense` | 0 | {rep['displacement_m']:.3f} | {rep['gait_frequency_hz']:.3f} | "
        f"{rep['body_lengths_per_cycle']:.4f} | {rep['gait_type']} | no | — |"
    ) in md  # the run, row by row
    assert "| experiment | seed | 5.0 cm | 8.0 cm |" in (pages / "step-sense.md").read_text()  # the sweep by height
    sweeps = json.loads((pages / "results.json").read_text())["sweeps"]
    assert [r["step_height_m"] for r in sweeps["step-sense seed 0"]] == [0.05, 0.08]
    assert set(sweeps) == {"step-sense seed 0", "step-sense [eps_hampered=0.01] seed 0"}
    repro = (docs / "REPRODUCTION.md").read_text()
    assert "old" not in repro and "0.521 ± 0.082" in repro and repro.startswith("# R\n\nprose") and "end" in repro
    assert json.loads((pages / "results.json").read_text())["methods"]["ranking"]["order"] == ["crawl-sense"]
    assert "| `crawl-sense [m_seg=0.006]` | runs (seeds) | 10 | 1 (0), 1 epochs planned |" in md
    deep = m["rows"]["deepest_penetration_m"]
    assert deep["n"] == 2 and 0.0 <= deep["mean"] < 0.035  # in the contact's give, not through it
    assert "| `crawl-sense` | deepest a segment's centre sank into the substrate" in md
    figs = {p.name.rsplit("_seed", 1)[0] for p in (docs / "figures").iterdir()}
    assert {
        "learning_curves_methods.png",
        "learning_curves_ablations_crawl-sense.png",
        "learning_curves_ablations_crawl-kuramoto.png",
        "learning_curves_step.png",
        "step_sweep.png",
        "step_sweep_ablations_step-sense.png",
        "phases_crawl-sense",
        "pca_crawl-sense",
        "weights_crawl-sense",
        "weights_step-sense",
        "phase_differences_step-sense",
    } <= figs
    for p in ("crawl-sense", "crawl-local", "step-sense"):  # crawl-local: from its run in training
        assert (pages / "figures" / f"{p}_learning_curves.png").exists(), p
    for page in pages.glob("*.md"):
        for target in re.findall(r"\]\(([^)]+)\)", page.read_text()):
            assert (page.parent / target).exists(), (page.name, target)
    for run in ("crawl-sense/seed0", "crawl-sense/seed1", "step-sense/seed0"):
        assert (results / run / "figures" / "learning_curves.png").exists(), run
        # a clean clone lacks later seeds' figures: drawing them takes minutes, so each is logged
        assert any(
            line.startswith(f"  {results / run / 'figures'}/ (") and "run folders without figures" in line
            for line in logged
        ), run
    # figures of the committed run came from a fresh evaluation; its report was not rewritten
    assert (results / "step-sense" / "seed0" / "report.json").read_text() == committed_report
