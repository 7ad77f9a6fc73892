"""The caterpillar task as a gymnasium environment for the step-based RL baselines.

The dm_control task goes through shimmy's adapter (`DmControlCompatibilityV0`), then
gymnasium's own wrappers keep only the 13 mechanosensors of Eq. (12) as the
observation (the paper's state vector) and rescale the action from [-1, 1] to the
task's [-f_max, f_max], so a policy tanh(W F + b) covers the whole action range.
The reward is the task's: the middle segment's x displacement in each 0.01 s control
step; an episode is one 50 s run (5000 steps), as the paper's "epoch" for DDPG, TRPO
and PPO.
"""

from __future__ import annotations

import warnings
from typing import Any, Mapping

__all__ = ["make_env", "MISSING_EXTRA"]

MISSING_EXTRA = (
    'the RL baselines need the optional extra: pip install -e ".[baselines]" '
    "(stable-baselines3, sb3-contrib, shimmy, gymnasium and the CPU build of torch)"
)


def make_env(task: str = "crawl", seed: int | None = None, task_kwargs: Mapping[str, Any] | None = None):
    """A gymnasium env of a caterpillar task: Box(M) mechanosensors in, Box(-1, 1, 2 n_osc) out."""
    try:
        import gymnasium as gym
        import numpy as np
        from gymnasium.wrappers import FilterObservation, FlattenObservation, RescaleAction
        from shimmy.dm_control_compatibility import DmControlCompatibilityV0
    except ImportError as e:
        raise ImportError(f"{MISSING_EXTRA} ({e})") from None
    from sensecpg_mj import suite

    kwargs = dict(task_kwargs or {})
    if seed is not None:
        kwargs["random"] = seed
    with warnings.catch_warnings():
        # gymnasium's Box compares float64 bounds of +-inf with float32 limits: harmless
        warnings.filterwarnings("ignore", "overflow encountered in cast", RuntimeWarning)
        env = DmControlCompatibilityV0(suite.load("caterpillar", task, task_kwargs=kwargs))
        env = FlattenObservation(FilterObservation(env, ["mechanosensors"]))
        env = RescaleAction(env, np.float32(-1.0), np.float32(1.0))
        env = gym.wrappers.RecordEpisodeStatistics(env)
    return env
