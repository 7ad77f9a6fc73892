"""The paper's experiments as training presets: task, controller, epochs.

Episode lengths come from the tasks (50 s for `crawl`, 100 s for the rest), as
the paper trains; every run ends with one evaluation episode of mu, `task.EVAL_SECONDS`
long unless the preset says otherwise.
"""

from __future__ import annotations

import dataclasses

from sensecpg_mj.task import EVAL_SECONDS

__all__ = ["Preset", "PRESETS", "get_preset"]


@dataclasses.dataclass(frozen=True)
class Preset:
    name: str
    task: str
    controller: str
    epochs: int
    description: str
    eval_seconds: float = EVAL_SECONDS

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


_TABLE = [
    ("crawl-sense", "crawl", "sense", 500, "Fig. 3: SenseCPG-PGPE on 5 segments, flat ground, 50 s episodes"),
    ("crawl-local", "crawl", "local", 500, "Fig. 3: LocalSenseCPG-PGPE"),
    ("crawl-kuramoto", "crawl", "kuramoto", 500, "Fig. 3: Kuramoto-PGPE"),
    ("crawl40-sense", "crawl_40", "sense", 2000, "Figs. 4-5: 40 segments"),
    ("crawl80-sense", "crawl_80", "sense", 2000, "Figs. 4-5: 80 segments"),
    ("step-sense", "climb_step", "sense", 400, "Figs. 6-7, 15: climbing the 8 cm step, SenseCPG-PGPE"),
    ("step-local", "climb_step", "local", 400, "Fig. 7: LocalSenseCPG-PGPE on the step"),
    ("step-kuramoto", "climb_step", "kuramoto", 400, "Figs. 7, 15: Kuramoto-PGPE on the step"),
    ("condition-a", "condition_a", "sense", 200, "Fig. 8a: weak RTTS and links"),
    ("condition-b", "condition_b", "sense", 200, "Fig. 8b: strong RTTS and links"),
    ("ground", "ground", "sense", 200, "Fig. 9a: the ground/ceiling body on the ground"),
    ("ceiling", "ceiling", "sense", 200, "Fig. 9b: the same body on the ceiling, with the fall penalty"),
]

PRESETS = {
    name: Preset(name, task, controller, epochs, description) for name, task, controller, epochs, description in _TABLE
}


def get_preset(name: str) -> Preset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown experiment {name!r}; the presets are: {', '.join(PRESETS)} (`sensecpg list` describes them)"
        ) from None
