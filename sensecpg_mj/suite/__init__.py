"""The caterpillar task suite, in the style of `dm_control.suite`.

    from sensecpg_mj import suite
    env = suite.load("caterpillar", "crawl")

`ALL_TASKS` lists the (domain, task) pairs. `task_kwargs` takes `random` (a seed),
`time_limit`, `initial_phase_noise`, and overrides of the configuration: `body`,
`terrain` and `sim` dicts of field names (see `sensecpg_mj.config`), and
`fall_penalty` (True: a fall ends the episode with the paper's penalty, as on the
ceiling).
`environment_kwargs` go to `dm_control.rl.control.Environment`.
"""

from __future__ import annotations

from typing import Any, Mapping

from sensecpg_mj.suite import caterpillar
from sensecpg_mj.suite.caterpillar import SimulationDiverged, TaskSpec, task_spec

__all__ = ["load", "ALL_TASKS", "TASKS_BY_DOMAIN", "task_spec", "TaskSpec", "SimulationDiverged"]

_DOMAINS = {"caterpillar": caterpillar}

ALL_TASKS = tuple((domain, task) for domain, module in _DOMAINS.items() for task in module.SUITE)
TASKS_BY_DOMAIN = {domain: tuple(module.SUITE) for domain, module in _DOMAINS.items()}


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: Mapping[str, Any] | None = None,
    environment_kwargs: Mapping[str, Any] | None = None,
    visualize_reward: bool = False,
):
    """An environment of the suite; unknown names get a ValueError that lists the tasks.
    The signature is dm_control.suite.load's; `visualize_reward` is accepted and set on the
    task (the caterpillar draws no reward colours)."""
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; the domains are: {', '.join(_DOMAINS)}")
    suite = _DOMAINS[domain_name].SUITE
    if task_name not in suite:
        raise ValueError(f"unknown task {task_name!r} in domain {domain_name!r}; the tasks are: {', '.join(suite)}")
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    env = suite[task_name](**kwargs)
    env.task.visualize_reward = visualize_reward
    return env
