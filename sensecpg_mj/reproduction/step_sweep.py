"""The step-height sweep of Fig. 7: step-trained controllers on steps of other heights.

Each run's final mu (trained on the 8 cm step) drives one evaluation episode on each step
height; the distance, whether the body climbed, and the gait frequency go to the run's
step_sweep.json. `sensecpg report` plots distance against height per controller.
"""

from __future__ import annotations

from typing import Callable, Iterable

from sensecpg_mj.reproduction.paper import STEP_HEIGHTS_M
from sensecpg_mj.task import EVAL_SECONDS
from sensecpg_mj.training.evaluate import evaluate
from sensecpg_mj.training.run import RunError, RunFolder

__all__ = ["sweep_step", "parse_heights", "SWEEP_FILE"]

SWEEP_FILE = "step_sweep.json"


def parse_heights(text: str) -> tuple[float, ...]:
    """'0.07:0.095:0.005' (start:stop:step, stop included) or '0.07,0.08' -> heights in metres."""
    try:
        if ":" in text:
            a, b, d = (float(x) for x in text.split(":"))
            if d <= 0 or b < a:
                raise ValueError
            n = int(round((b - a) / d))
            heights = tuple(round(a + d * i, 6) for i in range(n + 1))
        else:
            heights = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"heights must be 'START:STOP:STEP' or 'H1,H2,...' in metres, got {text!r}") from None
    if not heights or min(heights) <= 0:
        raise ValueError(f"step heights must be positive (metres), got {text!r}")
    return heights


def sweep_step(
    run: RunFolder,
    heights: Iterable[float] = STEP_HEIGHTS_M,
    seconds: float = EVAL_SECONDS,
    log: Callable[[str], None] = lambda s: None,
) -> dict:
    """Evaluate the run's final mu on each step height; writes and returns step_sweep.json."""
    config = run.read_config()
    if config["task"]["config"]["terrain"]["kind"] != "step":
        raise RunError(
            f"{run.path} was trained on {config['task']['name']!r}, not on a step: "
            f"the step sweep takes climb_step runs (step-sense, step-local, step-kuramoto)"
        )
    rows = []
    for h in heights:
        r = evaluate(run, seconds=seconds, terrain={"step_height": float(h)}, best_sample=False, write=False)
        rows.append(
            {
                "step_height_m": float(h),
                "displacement_m": r["displacement_m"],
                "climbed_step": r["climbed_step"],
                "segments_past_step": r["segments_past_step"],
                "gait_frequency_hz": r["gait_frequency_hz"],
                "diverged": r["diverged"],
            }
        )
        log(f"{run.path}: {h * 100:.1f} cm: {r['displacement_m']:+.3f} m, climbed={r['climbed_step']}")
    out = {
        "preset": config["preset"]["name"],
        "controller": config["controller"],
        "seed": config["seed"],
        "epochs_trained": r["epochs_trained"],
        "seconds": seconds,
        "rows": rows,
    }
    run.write_json(SWEEP_FILE, out)
    return out
