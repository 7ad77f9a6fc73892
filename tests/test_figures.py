"""The figures say what they show (sensecpg_mj.analysis.figures)."""

import matplotlib
import numpy as np
import pytest

from sensecpg_mj import cli
from sensecpg_mj.analysis import figures
from sensecpg_mj.training.run import RunFolder


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig") / "run"
    assert (
        cli.main(
            [
                "train",
                "crawl-sense",
                "--epochs",
                "2",
                "--pairs",
                "1",
                "--episode-seconds",
                "0.2",
                "--eval-seconds",
                "3",
                "--quiet",
                "--threads",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    return RunFolder(out)


def _svg_text(path) -> str:
    return path.read_text()


def test_the_learning_curves_title_gives_the_smoothing_applied(short_run, tmp_path):
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # text kept as text
        path = figures.learning_curves([short_run], tmp_path / "lc.svg")
    text = _svg_text(path)
    assert "smoothed over 2 epochs" in text and "20 epochs" not in text


def test_a_wrapping_phase_difference_breaks_instead_of_drawing_a_stroke():
    d = np.array([3.0, 3.1, -3.1, -3.0, 0.0])
    out = figures.break_wraps(d)
    assert np.isnan(out[2]) and np.isfinite(np.delete(out, 2)).all()
    np.testing.assert_array_equal(figures.break_wraps(np.linspace(-1, 1, 5)), np.linspace(-1, 1, 5))


def test_the_pca_plot_labels_its_axes(short_run, tmp_path):
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        path = figures.pca_trajectory(short_run, tmp_path / "pca.svg")
    text = _svg_text(path)
    for axis in ("PC1", "PC2", "PC3"):
        assert axis in text
