"""Videos, the benchmark and the stability command (smoke tests: no timings asserted)."""

import json

import numpy as np
import pytest

from sensecpg_mj import bench, engine, render, stability, waves
from sensecpg_mj.model import GRIPPING_RGBA
from sensecpg_mj.reference import compiled
from sensecpg_mj.suite import task_spec


@pytest.mark.parametrize("task", ["crawl", "climb_step", "ceiling"])
def test_frames_show_the_body_and_the_substrate(task):
    spec = task_spec(task, time_limit=0.5)
    r = engine.Engine(spec, 1, 1).run(
        np.zeros(spec.action_size), phases=waves.travelling_wave(spec.config.body), record=True
    )
    frames = render.render_frames(
        spec, r.record["qpos"][[0, -1], 0], r.record["gripping"][[0, -1], 0], width=160, height=90
    )
    assert frames.shape == (2, 90, 160, 3) and frames.dtype == np.uint8
    for f in frames:
        assert f.std() > 10, "a blank frame"
        px = f.reshape(-1, 3).astype(int)
        brown = (px[:, 0] > px[:, 2] + 30) & (px[:, 0] > px[:, 1])
        green = (px[:, 1] > px[:, 0] + 15) & (px[:, 1] > px[:, 2] + 15)
        assert brown.mean() > 0.01, "no substrate in view"
        assert green.mean() > 0.002, "no segment in view"


def test_gripping_segments_are_dark_green(tmp_path):
    spec = task_spec("ceiling", time_limit=0.1)  # the ceiling body starts gripping
    r = engine.Engine(spec, 1, 1).run(np.zeros(16), record=True)
    assert r.record["gripping"][0, 0].all()
    frame = render.render_frames(spec, r.record["qpos"][:1, 0], r.record["gripping"][:1, 0], width=320, height=180)[0]
    target = np.array(GRIPPING_RGBA[:3]) * 255
    dark_green = np.linalg.norm(frame.reshape(-1, 3) - target, axis=1) < 40
    assert dark_green.mean() > 0.005
    path = render.render_rollout(spec, r.record, tmp_path / "v.mp4", width=160, height=96)
    assert path.exists() and path.stat().st_size > 1000
    video = render.read_video(path)  # this project's reader reads what it writes
    assert video.shape[1:] == (96, 160, 3) and len(video) >= 3


def test_the_substrate_shows_motion_and_the_links_are_drawn():
    """A checkered substrate with distance marks, so that forward motion shows in a camera
    that follows the body, and links visible between the drawn segments."""
    from sensecpg_mj.model import MARK_RGBA, SUBSTRATE_RGB2, SUBSTRATE_RGBA

    spec = task_spec("crawl", time_limit=0.1)
    model = __import__("mujoco").MjModel.from_xml_string(spec.xml())
    assert model.ntex >= 2 and sum(model.geom(i).name.startswith("mark") for i in range(model.ngeom)) > 10
    frame = render.render_frames(spec, np.zeros((1, model.nq)), np.zeros((1, 5), bool), width=320, height=180)[0]
    px = frame.reshape(-1, 3).astype(float)
    near = {
        name: (np.linalg.norm(px - 255 * np.array([float(v) for v in rgba.split()[:3]]), axis=1) < 45).mean()
        for name, rgba in (("light", SUBSTRATE_RGBA), ("dark", SUBSTRATE_RGB2), ("mark", MARK_RGBA))
    }
    assert near["light"] > 0.02 and near["dark"] > 0.02, near  # both checker browns in view
    assert near["mark"] > 0.0005, near
    link = np.array(model.mat_rgba[model.material("link").id][:3]) * 255
    assert (np.linalg.norm(px - link, axis=1) < 40).mean() > 0.0005, "no link in view"


def test_render_rejects_mismatched_inputs():
    spec = task_spec("crawl")
    with pytest.raises(ValueError, match="nq = 10"):
        render.render_frames(spec, np.zeros((2, 7)), np.zeros((2, 5)))
    with pytest.raises(ValueError, match="matching frames"):
        render.render_frames(spec, np.zeros((2, 10)), np.zeros((3, 5)))


def test_bench_runs_and_ends_with_json(capsys):
    assert (
        bench.main(
            [
                "--segments",
                "5,6",
                "--population",
                "2",
                "--threads",
                "1",
                "--repeat",
                "1",
                "--batch-seconds",
                "0.3",
                "--physics-seconds",
                "0.3",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out.strip().splitlines()
    result = json.loads(out[-1])
    rows = result["bench"]
    assert [r["segments"] for r in rows] == [5, 6]
    for r in rows:
        assert r["steps_per_s"] > 0 and r["floor_s"] > 0 and r["batch_s"] > 0 and r["timestep"] == 0.0005
        assert 0 < r["grip_fraction"] < 1, "the benchmark must measure a gait with grips"
    assert "p" in result["cost_exponent"]
    # one entry per engine and N, with the fields the performance page and the budget read
    engines = {(e["engine"], e["N"]): e for e in result["engines"]}
    kinds = ("mujoco", "pointmass") if compiled.available() else ("mujoco",)
    assert set(engines) == {(k, n) for k in kinds for n in (5, 6)}
    for e in engines.values():
        assert e["sim_per_wall"] > 0 and e["timestep"] > 0
    assert all("batch_s" in engines["mujoco", n] and "floor_s" in engines["mujoco", n] for n in (5, 6))
    with pytest.raises(SystemExit):
        bench.main(["--segments", "2"])
    with pytest.raises(SystemExit):
        bench.main(["--sim", "solver=Euler"])
    with pytest.raises(SystemExit):
        bench.main(["--sim", "tolerance"])


def test_stability_check_separates_stable_from_unstable():
    ok = stability.check("crawl", 0.002, seconds=1.0, n_random=2, threads=1)
    assert ok["diverged"] == 0 and ok["copies"] == 6
    bad = stability.check("ground", 0.01, seconds=1.0, n_random=2, threads=1)
    assert bad["diverged"] > 0 and bad["first_divergence_s"] is not None


def test_stability_takes_mujocos_options_and_refuses_bad_ones(capsys):
    """--sim runs the table on other numerics (0.2.6's, to remeasure its files); the
    timestep is --timesteps' alone."""
    args = ["--bodies", "table1", "--timesteps", "0.002", "--seconds", "0.2", "--random", "1", "--threads", "1"]
    assert stability.main(args + ["--sim", "ts_lever=link", "--sim", "coulomb=contact"]) == 0
    assert '"diverged": 0' in capsys.readouterr().out
    for bad, why in ((["--sim", "timestep=0.001"], "--timesteps"), (["--sim", "lever=1"], "unknown field 'lever'")):
        with pytest.raises(SystemExit):
            stability.main(args + bad)
        assert why in capsys.readouterr().err
    acc = stability.accuracy("crawl", [0.002, 0.001], seconds=0.2, threads=1, sim={"coulomb": "contact"})
    assert len(acc["rows"]) == 2 and acc["rows"][-1]["rel_error"] == [0.0] * 4


def test_training_benchmark_times_whole_epochs():
    out = bench.training_epochs(epochs=2, threads=1, seconds=0.3, log=lambda s: None)
    assert len(out["training"]) == 2
    for row in out["training"]:
        assert row["epoch_s"] >= row["rollout_s"] > 0 and row["floor_s"] > 0
    assert 0 <= out["pgpe_share"] < 1 and 0 <= out["bookkeeping_share"] < 1


def test_the_performance_page_is_generated_from_the_benchmarks_json(tmp_path, capsys):
    from sensecpg_mj import performance

    out = tmp_path / "docs" / "measurements" / "bench.json"
    args = ["--segments", "5,6", "--population", "2", "--threads", "1", "--repeat", "1"]
    args += ["--batch-seconds", "0.3", "--physics-seconds", "0.3", "--json-out", str(out)]
    assert bench.main(args) == 0
    data = json.loads(out.read_text())
    assert data["date"] and data["command"].startswith("python -m sensecpg_mj.bench") and data["machine"]["cpus"]
    assert performance.main(["--root", str(tmp_path)]) == 0
    page = (tmp_path / "docs" / "performance.md").read_text()
    assert data["date"] in page and "| 5 |" in page and "| 6 |" in page and "N^" in page
    if compiled.available():
        assert "## The two engines" in page and "pointmass N^" in page
    with pytest.raises(SystemExit):  # nothing measured yet: a clear error
        performance.main(["--root", str(tmp_path / "empty")])
