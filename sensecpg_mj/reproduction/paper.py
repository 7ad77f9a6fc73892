"""The paper's reported numbers, one home for them, each with where the paper says it, and
the rule that says whether this project reproduces them.

PAPER: None means the paper gives no number for that quantity. Distances are per episode
of 100 s (the evaluation episode), frequencies in Hz, "bl_per_cycle" body lengths per gait
cycle. Where the paper gives a spread, it is the +- over its 10 trials. "figure" is where
the paper shows the experiment, "quote" the paper's own sentences that give the numbers.

CLAIMS: what the paper claims of each experiment, built from PAPER (and the step sweep's
STEP_HIGHEST_CLIMBED_M) before any result is read, and judged by the rule below. The rule
(fixed here, one place; `sensecpg report` only applies it):

- A claim is made for every number of PAPER that exists (None gives none), of three kinds:
  numeric (distance in 100 s, gait frequency, body lengths per cycle, the highest step
  climbed in the step sweep), categorical (the gait type), boolean (climbed the step,
  fell off the ceiling).
- numeric: holds if |mean - paper| <= max(2 sqrt(s_ours^2 + s_paper^2), 0.25 |paper|), the
  mean and s_ours (the sample standard deviation, n - 1; 0 for one seed) over the seeds
  that have the value, s_paper the paper's +- where it gives one (the frequencies of Figs.
  3 and 7), else 0. The bound is inclusive.
- categorical: holds if the paper's gait type is strictly the most common one over the
  seeds (a tie with another type does not hold).
- boolean: holds if more than half of the seeds that record it give the paper's value
  (half exactly does not hold).
- A claim that no seed has a value for (a step run not yet swept) does not hold: it is
  shown as "no data".
- The verdict of an experiment: no claims -> "—" (the RL baselines: the paper gives them
  no number, only a rank, judged by the ranking row); else no evaluated seed -> "not yet";
  else every claim holds -> "yes", some -> "partly", none -> "no".
- The ranking of Fig. 3 (METHOD_RANKING: "SenseCPG ~ LocalSenseCPG > Kuramoto >> DDPG,
  TRPO, PPO") against the mean over seeds of each method's training reward (the mean of
  its last epochs, the report's FINAL_EPOCHS): "yes" if SenseCPG and LocalSenseCPG are
  both above Kuramoto and Kuramoto above each of the three RL baselines; "partly" if the
  three CPG methods are above each RL baseline but that does not hold; "no" otherwise;
  "not yet" unless all six have at least one evaluated seed. "Above" is strictly greater.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = [
    "PAPER",
    "PAPER_TRIALS",
    "METHOD_RANKING",
    "STEP_HIGHEST_CLIMBED_M",
    "STEP_HEIGHTS_M",
    "EXPERIMENTS",
    "Claim",
    "CLAIMS",
    "RANKING",
    "numeric_tolerance",
    "judge",
    "verdict",
    "ranking_verdict",
]

# How many trained controllers each reported number comes from ("10 training trials" for
# Fig. 3, "10 separately trained controllers" for Fig. 7; the other sections describe one).
PAPER_TRIALS = {
    "crawl-sense": 10,
    "crawl-local": 10,
    "crawl-kuramoto": 10,
    "crawl-ppo": 10,
    "crawl-trpo": 10,
    "crawl-ddpg": 10,
    "step-sense": 10,
    "step-local": 10,
    "step-kuramoto": 10,
}

_FIG3_FREQUENCIES = (
    "The average gait frequencies of SenseCPG-PGPE, LocalSenseCPG, and Kuramoto were 0.521 (± 0.082), "
    "0.543 (± 0.122), and 0.627 (± 0.068) Hz, respectively."
)
_FIG3_RL = (
    "Figure 3 shows the averaged learning curves over 10 trials. PPO, DDPG, and TRPO yielded poor results "
    "compared to PGPE."
)
_FIG7_FREQUENCIES = (
    "All controllers here were trained on the step of 8.0 cm height. SenseCPG-PGPE, LocalSenseCPG-PGPE, and "
    "Kuramoto-PGPE were compared. The averaged gait frequencies were 0.513 (± 0.055), 0.476 (± 0.143), and "
    "0.622 (± 0.207) Hz, respectively."
)

PAPER: dict[str, dict] = {
    # Results, "Comparison with baselines" and Fig. 3: 500 epochs, 10 trials each.
    "crawl-sense": {
        "gait_frequency_hz": 0.521,
        "gait_frequency_std": 0.082,
        "displacement_m": 4.67,
        "bl_per_cycle": 0.300,
        "gait_type": "inching",
        "figure": "Fig. 3",
        "source": "Fig. 3 and 'Controlling many segments' (the 5-segment body: 4.67 m in 100 s, "
        "0.446 Hz, 0.300 BL/cycle, inching; the frequency over 10 trials is 0.521 +- 0.082)",
        "quote": _FIG3_FREQUENCIES + " … The trained five-segment caterpillar showed inching behavior with a gait "
        "frequency of 0.446 Hz, and it moved 4.67 m during one episode (100 s). Thus, its averaged displacement "
        "was 4.67/100 × 1/0.446 ≅ 0.105 m during one cycle, which is 0.105/(5 × 0.07) ≅ 0.300 body length.",
    },
    "crawl-local": {
        "gait_frequency_hz": 0.543,
        "gait_frequency_std": 0.122,
        "displacement_m": None,
        "bl_per_cycle": None,
        "gait_type": None,
        "figure": "Fig. 3",
        "source": "Fig. 3",
        "quote": _FIG3_FREQUENCIES,
    },
    "crawl-kuramoto": {
        "gait_frequency_hz": 0.627,
        "gait_frequency_std": 0.068,
        "displacement_m": None,
        "bl_per_cycle": None,
        "gait_type": None,
        "figure": "Fig. 3",
        "source": "Fig. 3",
        "quote": "Among the three methods trained using PGPE, Kuramoto-PGPE, which does not use any "
        "mechanosensory feedback at all, yielded the poorest performance … " + _FIG3_FREQUENCIES,
    },
    # The step-based RL baselines of Fig. 3: no number, only their rank (RANKING).
    "crawl-ppo": {"figure": "Fig. 3", "source": "Fig. 3 (a learning curve, no number)", "quote": _FIG3_RL},
    "crawl-trpo": {"figure": "Fig. 3", "source": "Fig. 3 (a learning curve, no number)", "quote": _FIG3_RL},
    "crawl-ddpg": {"figure": "Fig. 3", "source": "Fig. 3 (a learning curve, no number)", "quote": _FIG3_RL},
    # 'Controlling many segments', Figs. 4-5: 2000 epochs.
    "crawl40-sense": {
        "gait_frequency_hz": 0.485,
        "displacement_m": 8.13,
        "bl_per_cycle": 0.0599,
        "gait_type": "crawling",
        "figure": "Figs. 4-5",
        "source": "'Controlling many segments'",
        "quote": "The obtained controller drove the 40-segment caterpillar 8.13 m in 100 s. The frequency of an "
        "oscillator was ~ 0.485 Hz. … displacement per body length during a cycle of the 40-segment caterpillar "
        "was 0.0599 … a gait pattern called crawling emerged in the 40-segment caterpillar.",
    },
    "crawl80-sense": {
        "gait_frequency_hz": None,
        "displacement_m": None,
        "bl_per_cycle": 0.00257,
        "gait_type": None,
        "figure": "Figs. 4-5",
        "source": "'Controlling many segments' (training stopped early)",
        "quote": "… and that of the 80-segment caterpillar was 0.00257. … We stopped the training of this "
        "caterpillar before convergence because its simulation was too time consuming.",
    },
    # 'Nonsteady motion', Figs. 6-7: 400 epochs on the 8 cm step.
    "step-sense": {
        "gait_frequency_hz": 0.513,
        "gait_frequency_std": 0.055,
        "climbed_step": True,
        "figure": "Figs. 6-7",
        "source": "'Nonsteady motion', Fig. 7 (climbs the 8 cm step; highest step on average 8.5 cm)",
        "quote": "Figure 6 shows how the caterpillar managed to climb the step. … " + _FIG7_FREQUENCIES + " Until a "
        "height of 8.5 cm, the proposed controller achieved the fastest locomotion. (Fig. 7:) … the robot using "
        "the proposed method was able to climb an average highest step of 8.5 cm.",
    },
    "step-local": {
        "gait_frequency_hz": 0.476,
        "gait_frequency_std": 0.143,
        "figure": "Fig. 7",
        "source": "Fig. 7",
        "quote": _FIG7_FREQUENCIES,
    },
    "step-kuramoto": {
        "gait_frequency_hz": 0.622,
        "gait_frequency_std": 0.207,
        "figure": "Fig. 7",
        "source": "Fig. 7 ('barely managed to climb a step')",
        "quote": _FIG7_FREQUENCIES + " (Fig. 7:) The robot using Kuramoto-PGPE barely managed to climb a step …",
    },
    # 'Different body dynamics', Fig. 8: 200 epochs.
    "condition-a": {
        "gait_frequency_hz": 0.437,
        "displacement_m": 0.298,
        "gait_type": "crawling",
        "figure": "Fig. 8a",
        "source": "'Different body dynamics', Fig. 8a",
        "quote": "In condition A, crawling was observed after optimization, as shown on the left side of Figure 8a. "
        "The gait frequency was 0.437 Hz, and displacement during one episode (100 s) was 0.298 m.",
    },
    "condition-b": {
        "gait_frequency_hz": 0.503,
        "displacement_m": 7.668,
        "gait_type": "inching",
        "figure": "Fig. 8b",
        "source": "'Different body dynamics', Fig. 8b",
        "quote": "In condition B, on the other hand, a distinctive gait pattern called inching was observed, as is "
        "shown in the left side of Figure 8b. The gait frequency was 0.503 Hz, and displacement during one "
        "episode (100 s) was 7.668 m.",
    },
    # 'Different environmental conditions', Fig. 9: 200 epochs.
    "ground": {
        "gait_frequency_hz": 0.714,
        "displacement_m": 5.32,
        "gait_type": "inching",
        "figure": "Fig. 9a",
        "source": "'Different environmental conditions', Fig. 9a",
        "quote": "Figure 9a shows locomotion acquired on the ground, which is inching. The gait frequency was "
        "0.714 Hz, and displacement during one episode (100 s) was 5.32 m.",
    },
    "ceiling": {
        "gait_frequency_hz": 0.508,
        "displacement_m": 0.352,
        "fell": False,
        "gait_type": None,
        "figure": "Fig. 9b",
        "source": "Fig. 9b (the end and middle segments hold in turns; stays on)",
        "quote": "On the ceiling, however, a distinct gait pattern was observed, as shown in Figure 9b. The gait "
        "frequency was 0.508 Hz, and displacement during one episode (100 s) was 0.352 m. The end and middle "
        "segments held the substrate in turns.",
    },
}

# The experiments of the paper, in its order: the rows of the report's results table (the
# Fig. 3 ranking row goes after the six methods).
EXPERIMENTS = list(PAPER)

# Fig. 3: "SenseCPG ~ LocalSenseCPG > Kuramoto >> DDPG, TRPO, PPO" (by the learning curves).
METHOD_RANKING = ["sense", "local", "kuramoto", "ddpg/trpo/ppo"]

# Fig. 7: the step sweep, 7.0 to 9.5 cm; SenseCPG "was able to climb an average highest step of 8.5 cm"
# and was the fastest up to 8.5 cm.
STEP_HEIGHTS_M = tuple(round(0.070 + 0.005 * i, 3) for i in range(6))
STEP_HIGHEST_CLIMBED_M = {"sense": 0.085, "local": None, "kuramoto": None}


@dataclasses.dataclass(frozen=True)
class Claim:
    """One thing the paper says of an experiment. `quantity` is the report's name for the
    value of a seed (a key of report.json, or "highest_step_m" from step_sweep.json)."""

    quantity: str
    kind: str  # "numeric", "categorical" or "boolean"
    label: str
    paper: float | str | bool
    paper_std: float = 0.0  # the paper's +- (0 where it gives none)
    unit: str = ""
    fmt: str = "{:.3f}"
    scale: float = 1.0  # shown as value * scale (the step heights in cm)


# (PAPER key, quantity, kind, label, unit, format, scale)
_CLAIM_KINDS = [
    ("displacement_m", "displacement_m", "numeric", "distance in 100 s", "m", "{:.2f}", 1.0),
    ("gait_frequency_hz", "gait_frequency_hz", "numeric", "gait frequency", "Hz", "{:.3f}", 1.0),
    ("bl_per_cycle", "body_lengths_per_cycle", "numeric", "body lengths per cycle", "BL/cycle", "{:.4f}", 1.0),
    ("highest_step_m", "highest_step_m", "numeric", "highest step climbed in the sweep", "cm", "{:.1f}", 100.0),
    ("gait_type", "gait_type", "categorical", "gait type", "", "{}", 1.0),
    ("climbed_step", "climbed_step", "boolean", "climbed the 8 cm step", "", "{}", 1.0),
    ("fell", "fell", "boolean", "fell off", "", "{}", 1.0),
]


def _claims(preset: str) -> list[Claim]:
    paper = dict(PAPER[preset])
    if preset.startswith("step-"):  # the step sweep's highest step climbed (Fig. 7)
        paper["highest_step_m"] = STEP_HIGHEST_CLIMBED_M.get(preset.removeprefix("step-"))
    out = []
    for pkey, quantity, kind, label, unit, fmt, scale in _CLAIM_KINDS:
        if paper.get(pkey) is None:
            continue
        std = paper.get("gait_frequency_std") if pkey == "gait_frequency_hz" else None
        out.append(Claim(quantity, kind, label, paper[pkey], float(std or 0.0), unit, fmt, scale))
    return out


CLAIMS: dict[str, list[Claim]] = {p: _claims(p) for p in PAPER}

# Fig. 3's ranking as the report checks it (METHOD_RANKING: sense and local tie at the top).
RANKING = {
    "figure": "Fig. 3",
    "paper": "SenseCPG ≈ LocalSenseCPG > Kuramoto ≫ DDPG, TRPO, PPO",
    "top": [f"crawl-{m}" for m in METHOD_RANKING[:2]],
    "middle": f"crawl-{METHOD_RANKING[2]}",
    "rl": [f"crawl-{m}" for m in METHOD_RANKING[3].split("/")],
}


def numeric_tolerance(claim: Claim, std: float) -> float:
    """How far the mean over seeds may lie from the paper's number: max(2 sqrt(s_ours^2 +
    s_paper^2), 0.25 |paper|)."""
    return max(2.0 * math.sqrt(std**2 + claim.paper_std**2), 0.25 * abs(claim.paper))


def _present(values) -> list:
    return [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]


def judge(claim: Claim, values: list) -> dict:
    """The claim against one value per seed (None where a seed has none): {"holds": bool,
    "n": seeds with a value, and "mean", "std", "tolerance" (numeric) or "counts" (the
    others)}. No value at all: holds False, n 0."""
    vals = _present(values)
    if not vals:
        return {"holds": False, "n": 0}
    if claim.kind == "numeric":
        mean = sum(vals) / len(vals)
        std = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else 0.0
        tol = numeric_tolerance(claim, std)
        return {"holds": abs(mean - claim.paper) <= tol, "n": len(vals), "mean": mean, "std": std, "tolerance": tol}
    counts = {k: vals.count(k) for k in sorted(set(vals), key=str)}
    if claim.kind == "categorical":
        mine = counts.get(claim.paper, 0)
        holds = mine > 0 and all(c < mine for k, c in counts.items() if k != claim.paper)
    elif claim.kind == "boolean":
        holds = 2 * sum(bool(v) == claim.paper for v in vals) > len(vals)
    else:
        raise ValueError(f"unknown kind of claim {claim.kind!r}")
    return {"holds": holds, "n": len(vals), "counts": counts}


def verdict(judgements: list[dict], evaluated: int) -> str:
    """An experiment's verdict from its claims' judgements and its evaluated seeds."""
    if not judgements:
        return "—"
    if evaluated == 0:
        return "not yet"
    held = sum(bool(j["holds"]) for j in judgements)
    return "yes" if held == len(judgements) else ("partly" if held else "no")


def ranking_verdict(scores: dict[str, float | None]) -> tuple[str, list[str]]:
    """Fig. 3's ranking against `scores` (preset -> mean training reward over its evaluated
    seeds, None or absent: no evaluated seed): (verdict, the presets missing)."""
    presets = RANKING["top"] + [RANKING["middle"]] + RANKING["rl"]
    missing = [p for p in EXPERIMENTS if p in presets and scores.get(p) is None]  # in the table's order
    if missing:
        return "not yet", missing
    rl = max(scores[p] for p in RANKING["rl"])
    middle = scores[RANKING["middle"]]
    if all(scores[p] > middle for p in RANKING["top"]) and middle > rl:
        return "yes", []
    if all(scores[p] > rl for p in RANKING["top"] + [RANKING["middle"]]):
        return "partly", []
    return "no", []
