"""Snapshot strips of gaits (sensecpg_mj.analysis.strips): the window each shows, one
drawn from a committed run, and which runs the report's strips come from."""

import pathlib
import shutil
import types

import numpy as np
import pytest

from sensecpg_mj.analysis import strips
from sensecpg_mj.task import task_spec
from sensecpg_mj.training.run import RunError, RunFolder

COMMITTED = pathlib.Path(__file__).resolve().parents[1] / "results-v0.2" / "crawl-sense" / "seed0"


def _steady_record(seconds=10.0, n=5, dt=0.01):
    t = np.arange(0.0, seconds + dt / 2, dt)
    pos = np.zeros((len(t), n, 2))
    pos[:, :, 0] = np.arange(n) * 0.07 + 0.01 * t[:, None]
    pos[:, :, 1] = 0.035
    return {"time": t, "positions": pos}


def _step_record(head_at, tail_at, seconds=10.0, n=5, dt=0.01, step_x=0.35):
    """Every segment creeps forward; the head reaches step_x at head_at s and the tail at
    tail_at s (None: never)."""
    t = np.arange(0.0, seconds + dt / 2, dt)
    pos = np.zeros((len(t), n, 2))
    pos[:, -1, 0] = np.where(t >= head_at, step_x + 0.01, step_x - 0.05)
    pos[:, 0, 0] = step_x - 0.3 if tail_at is None else np.where(t >= tail_at, step_x + 0.001, step_x - 0.3)
    pos[:, 1:-1, 0] = np.minimum(pos[:, -1:, 0], pos[:, :1, 0] + 0.07 * np.arange(1, n - 1))
    return {"time": t, "positions": pos}


def test_a_steady_window_is_the_last_full_cycle_of_the_record():
    spec = task_spec("crawl", time_limit=10.0)
    rec = _steady_record()
    start, end = strips.gait_window(rec, {"gait_frequency_hz": 0.4}, spec, "inching")
    assert end == pytest.approx(rec["time"][-1])
    assert end - start == pytest.approx(1 / 0.4)
    assert rec["time"][0] <= start < end <= rec["time"][-1]


def test_a_steady_window_without_a_frequency_is_two_seconds():
    spec = task_spec("crawl", time_limit=10.0)
    for report in (None, {}, {"gait_frequency_hz": None}, {"gait_frequency_hz": float("nan")}):
        start, end = strips.gait_window(_steady_record(), report, spec, "crawling")
        assert (start, end) == pytest.approx((8.0, 10.0))


def test_a_ceiling_window_ends_when_the_body_fell_off():
    spec = task_spec("ceiling", time_limit=10.0)
    report = {"gait_frequency_hz": 0.5, "fell": True, "time_on_substrate_s": 6.0}
    assert strips.gait_window(_steady_record(), report, spec, "ceiling") == pytest.approx((4.0, 6.0))


def test_a_record_shorter_than_a_cycle_is_refused():
    spec = task_spec("crawl", time_limit=1.0)
    with pytest.raises(ValueError, match="less than one gait cycle"):
        strips.gait_window(_steady_record(seconds=1.0), {"gait_frequency_hz": 0.4}, spec, "inching")


def test_the_step_window_runs_from_the_head_over_the_edge_to_the_tail():
    spec = task_spec("climb_step", time_limit=10.0)
    assert strips.gait_window(_step_record(3.0, 7.5), None, spec, "step") == pytest.approx((3.0, 7.5))


@pytest.mark.parametrize("head_at, tail_at, what", [(3.0, None, "tail never follows"), (99.0, None, "head never")])
def test_a_body_that_never_climbs_has_no_step_window(head_at, tail_at, what):
    spec = task_spec("climb_step", time_limit=10.0)
    with pytest.raises(ValueError, match=f"never climbs the step.*{what}"):
        strips.gait_window(_step_record(head_at, tail_at), None, spec, "step")


def test_bad_kinds_are_refused():
    with pytest.raises(ValueError, match="unknown strip kind 'leaping'"):
        strips.gait_window(_steady_record(), None, task_spec("crawl"), "leaping")
    with pytest.raises(ValueError, match="needs a task with a step"):
        strips.gait_window(_steady_record(), None, task_spec("crawl"), "step")
    with pytest.raises(ValueError, match="needs the ceiling task"):
        strips.gait_window(_steady_record(), None, task_spec("crawl"), "ceiling")


@pytest.fixture
def committed_run(tmp_path):
    if not (COMMITTED / "config.json").exists():
        pytest.skip("results-v0.2/crawl-sense/seed0 is not in this checkout")
    dst = tmp_path / "run"
    shutil.copytree(COMMITTED, dst)
    return RunFolder(dst)


def test_a_strip_of_a_committed_run_has_its_panels_side_by_side(committed_run, tmp_path):
    from PIL import Image

    path = strips.gait_strip(
        committed_run, tmp_path / "out" / "strip.png", "inching", frames=4, seconds=5.0, width=96, height=64
    )
    assert committed_run.file("evaluation_5s.npz").exists()  # the record made for it, in the copy
    with Image.open(path) as im:
        assert im.size == (4 * 96 + 3 * 4, 64)  # four panels, three 4-pixel gaps
        pixels = np.asarray(im.convert("RGB"))
    assert pixels.std() > 0  # something was drawn
    # drawn again, from the record now in the folder
    again = strips.gait_strip(
        committed_run, tmp_path / "again.png", "inching", frames=2, seconds=5.0, width=96, height=64
    )
    with Image.open(again) as im:
        assert im.size == (2 * 96 + 4, 64)


def test_gait_strip_refuses_bad_input(committed_run, tmp_path):
    with pytest.raises(ValueError, match="unknown strip kind"):
        strips.gait_strip(committed_run, tmp_path / "x.png", "galloping")
    with pytest.raises(ValueError, match="frames"):
        strips.gait_strip(committed_run, tmp_path / "x.png", "inching", frames=0)
    with pytest.raises(RunError, match="no run"):
        strips.gait_strip(RunFolder(tmp_path / "nothing"), tmp_path / "x.png", "inching")
    for name in ("checkpoint.npz", "mu.npz"):
        committed_run.file(name).unlink(missing_ok=True)
    for record in committed_run.path.glob("evaluation*.npz"):  # one a local render left
        record.unlink()
    with pytest.raises(RunError, match="no parameters"):
        strips.gait_strip(committed_run, tmp_path / "x.png", "inching")
    assert not (tmp_path / "x.png").exists()


def _info(preset, seed, reward, **report):
    cfg = {"seed": seed, "preset": {"name": preset}}
    return types.SimpleNamespace(
        run=f"{preset}/seed{seed}",
        config=cfg,
        preset=preset,
        base=preset,
        metrics=[],
        sweep=None,
        report={"episode_reward": reward, **report},
    )


@pytest.fixture
def drawn(monkeypatch):
    calls = []

    def fake(run, path, kind, frames=6, **kw):
        calls.append((run, pathlib.Path(path).name, kind))
        return pathlib.Path(path)

    monkeypatch.setattr(strips, "gait_strip", fake)
    return calls


def test_draw_strips_picks_the_best_run_of_each_gait(drawn, tmp_path):
    runs = {
        "crawl-sense": [
            _info("crawl-sense", 0, 4.9, gait_type="inching"),
            _info("crawl-sense", 1, 5.2, gait_type="inching"),
            _info("crawl-sense", 2, 9.0, gait_type="crawling"),  # the best, but it crawls
        ],
        "condition-a": [
            _info("condition-a", 0, 3.0, gait_type="crawling"),
            _info("condition-a", 1, 30.0, gait_type="inching"),
        ],
        "step-sense": [
            _info("step-sense", 0, 2.2, climbed_step=True),
            _info("step-sense", 1, 2.9, climbed_step=False),
            _info("step-sense", 2, 2.5, climbed_step=True),
        ],
        "ceiling": [
            _info("ceiling", 0, 0.5, fell=True),
            _info("ceiling", 1, -0.01, fell=False),
        ],
        "crawl-sense-gamma0.99": [_info("crawl-sense-gamma0.99", 0, 99.0, gait_type="inching")],  # an ablation
    }
    log = []
    files = strips.draw_strips(runs, tmp_path, log.append)
    assert [(run, name, kind) for run, name, kind in drawn] == [
        ("crawl-sense/seed1", "strip_inching.png", "inching"),
        ("condition-a/seed0", "strip_crawling.png", "crawling"),  # crawl40/80-sense have no runs here
        ("step-sense/seed2", "strip_step.png", "step"),
        ("ceiling/seed1", "strip_ceiling.png", "ceiling"),
    ]
    assert [f.name for f in files] == ["strip_inching.png", "strip_crawling.png", "strip_step.png", "strip_ceiling.png"]
    assert len(log) == 4


def test_crawling_comes_from_the_first_experiment_in_the_order_that_crawls(drawn, tmp_path):
    runs = {
        "crawl-sense": [_info("crawl-sense", 0, 9.0, gait_type="crawling")],
        "condition-a": [_info("condition-a", 0, 30.0, gait_type="crawling")],
        "crawl40-sense": [
            _info("crawl40-sense", 0, 1.0, gait_type="crawling"),
            _info("crawl40-sense", 1, 2.0, gait_type="inching"),
        ],
    }
    strips.draw_strips(runs, tmp_path)
    assert [(run, name) for run, name, _ in drawn if name == "strip_crawling.png"] == [
        ("crawl40-sense/seed0", "strip_crawling.png")
    ]


def test_draw_strips_skips_a_strip_no_run_qualifies_for_and_removes_nothing(drawn, tmp_path):
    (tmp_path / "strip_step.png").write_bytes(b"an older strip")
    (tmp_path / "other.png").write_bytes(b"another figure")
    runs = {
        "crawl-sense": [_info("crawl-sense", 0, 4.9, gait_type="crawling")],
        "step-sense": [_info("step-sense", 0, 2.9, climbed_step=False)],
        "ceiling": [_info("ceiling", 0, 0.5, fell=True)],
        "crawl40-sense": [_info("crawl40-sense", 0, 1.0, gait_type="crawling")],
    }
    runs["crawl40-sense"][0].report = None  # not evaluated
    log = []
    files = strips.draw_strips(runs, tmp_path, log.append)
    assert [name for _, name, _ in drawn] == ["strip_crawling.png"]
    assert [f.name for f in files] == ["strip_crawling.png"]
    skipped = [line for line in log if "skipped" in line]
    assert len(skipped) == 3
    assert any("inches" in s for s in skipped) and any("climbed" in s for s in skipped)
    assert any("ceiling" in s for s in skipped)
    assert (tmp_path / "strip_step.png").read_bytes() == b"an older strip"
    assert (tmp_path / "other.png").exists()


def test_draw_strips_falls_back_to_the_next_best_run_it_can_draw(monkeypatch, tmp_path):
    calls = []

    def fake(run, path, kind, frames=6, **kw):
        calls.append(run)
        if run == "step-sense/seed1":
            raise ValueError("the body never climbs the step")
        return pathlib.Path(path)

    monkeypatch.setattr(strips, "gait_strip", fake)
    runs = {
        "step-sense": [
            _info("step-sense", 0, 2.2, climbed_step=True),
            _info("step-sense", 1, 2.9, climbed_step=True),
        ]
    }
    log = []
    files = strips.draw_strips(runs, tmp_path, log.append)
    assert calls == ["step-sense/seed1", "step-sense/seed0"]
    assert [f.name for f in files] == ["strip_step.png"]
    assert any("cannot be drawn" in line for line in log)
