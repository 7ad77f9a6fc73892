import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from sensecpg_mj import waves
from sensecpg_mj.suite import task_spec


@pytest.fixture
def wave():
    """Initial phases of the default open-loop travelling wave for a body."""
    return lambda body, **kw: waves.travelling_wave(body, **kw)


@pytest.fixture
def crawl_spec():
    return task_spec("crawl", time_limit=2.0)


@pytest.fixture
def ctrl_c_in_call(monkeypatch):
    """ctrl_c_in_call(n): the n-th Engine.run from now raises KeyboardInterrupt, as Ctrl-C
    would (in training without evaluation, one call an epoch); ctrl_c_in_call(None) undoes it."""
    from sensecpg_mj.engine import Engine

    real_run = Engine.run

    def arm(n):
        if n is None:
            monkeypatch.setattr(Engine, "run", real_run)
            return
        calls = {"n": 0}

        def run(self, *args, **kwargs):
            calls["n"] += 1
            if calls["n"] == n:
                raise KeyboardInterrupt
            return real_run(self, *args, **kwargs)

        monkeypatch.setattr(Engine, "run", run)

    return arm


def pytest_configure(config):
    np.set_printoptions(precision=5, suppress=True)
