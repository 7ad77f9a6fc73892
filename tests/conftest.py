import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from sensecpg_mj import gaits
from sensecpg_mj.suite import task_spec


@pytest.fixture
def wave():
    """Initial phases of the default open-loop travelling wave for a body."""
    return lambda body, **kw: gaits.travelling_wave(body, **kw)


@pytest.fixture
def crawl_spec():
    return task_spec("crawl", time_limit=2.0)


def pytest_configure(config):
    np.set_printoptions(precision=5, suppress=True)
