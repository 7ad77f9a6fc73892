"""The open-loop sensor check's onset statistic (docs/DECISIONS.md, "The gripper's onset is
compared as an impulse")."""

import numpy as np
import pytest

from sensecpg_mj import validate


def test_the_onset_impulse_is_the_largest_window_sum_of_any_channel():
    """validate._largest_window_impulse: each run of True steps is one window; a channel's sum
    over it times dt, the largest in absolute value, not the largest sample."""
    f = np.array([[9.0, 0.0], [1.0, -2.0], [1.0, -2.0], [9.0, 0.0], [-3.0, 0.5], [0.0, 0.0]])
    windows = np.array([False, True, True, False, True, True])
    assert validate._largest_window_impulse(f, windows, 0.01) == pytest.approx(0.04)  # -2 - 2
    spike = np.array([[0.0], [5.0], [-5.0], [0.0]])  # a large sample that passes no impulse
    assert validate._largest_window_impulse(spike, np.array([False, True, True, False]), 0.01) == 0.0
    assert validate._largest_window_impulse(f, np.zeros(6, dtype=bool), 0.01) == 0.0
