"""The paper's reported numbers, one home for them, each with where the paper says it.

None means the paper gives no number for that quantity. Distances are per episode of
100 s (the evaluation episode), frequencies in Hz, "bl_per_cycle" body lengths per gait
cycle. Where the paper gives a spread, it is the +- over its 10 trials.
"""

from __future__ import annotations

__all__ = ["PAPER", "PAPER_TRIALS", "METHOD_RANKING", "STEP_HIGHEST_CLIMBED_M", "STEP_HEIGHTS_M"]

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

PAPER: dict[str, dict] = {
    # Results, "Comparison with baselines" and Fig. 3: 500 epochs, 10 trials each.
    "crawl-sense": {
        "gait_frequency_hz": 0.521,
        "gait_frequency_std": 0.082,
        "displacement_m": 4.67,
        "bl_per_cycle": 0.300,
        "gait_type": "inching",
        "source": "Fig. 3 and 'Controlling many segments' (the 5-segment body: 4.67 m in 100 s, "
        "0.446 Hz, 0.300 BL/cycle, inching; the frequency over 10 trials is 0.521 +- 0.082)",
    },
    "crawl-local": {
        "gait_frequency_hz": 0.543,
        "gait_frequency_std": 0.122,
        "displacement_m": None,
        "bl_per_cycle": None,
        "gait_type": None,
        "source": "Fig. 3",
    },
    "crawl-kuramoto": {
        "gait_frequency_hz": 0.627,
        "gait_frequency_std": 0.068,
        "displacement_m": None,
        "bl_per_cycle": None,
        "gait_type": None,
        "source": "Fig. 3",
    },
    # 'Controlling many segments', Figs. 4-5: 2000 epochs.
    "crawl40-sense": {
        "gait_frequency_hz": 0.485,
        "displacement_m": 8.13,
        "bl_per_cycle": 0.0599,
        "gait_type": "crawling",
        "source": "'Controlling many segments'",
    },
    "crawl80-sense": {
        "gait_frequency_hz": None,
        "displacement_m": None,
        "bl_per_cycle": 0.00257,
        "gait_type": None,
        "source": "'Controlling many segments' (training stopped early)",
    },
    # 'Nonsteady motion', Figs. 6-7: 400 epochs on the 8 cm step.
    "step-sense": {
        "gait_frequency_hz": 0.513,
        "gait_frequency_std": 0.055,
        "climbed_step": True,
        "source": "'Nonsteady motion', Fig. 7 (climbs the 8 cm step; highest step on average 8.5 cm)",
    },
    "step-local": {"gait_frequency_hz": 0.476, "gait_frequency_std": 0.143, "source": "Fig. 7"},
    "step-kuramoto": {
        "gait_frequency_hz": 0.622,
        "gait_frequency_std": 0.207,
        "source": "Fig. 7 ('barely managed to climb a step')",
    },
    # 'Different body dynamics', Fig. 8: 200 epochs.
    "condition-a": {
        "gait_frequency_hz": 0.437,
        "displacement_m": 0.298,
        "gait_type": "crawling",
        "source": "'Different body dynamics', Fig. 8a",
    },
    "condition-b": {
        "gait_frequency_hz": 0.503,
        "displacement_m": 7.668,
        "gait_type": "inching",
        "source": "'Different body dynamics', Fig. 8b",
    },
    # 'Different environmental conditions', Fig. 9: 200 epochs.
    "ground": {
        "gait_frequency_hz": 0.714,
        "displacement_m": 5.32,
        "gait_type": "inching",
        "source": "'Different environmental conditions', Fig. 9a",
    },
    "ceiling": {
        "gait_frequency_hz": 0.508,
        "displacement_m": 0.352,
        "fell": False,
        "gait_type": None,
        "source": "Fig. 9b (the end and middle segments hold in turns; stays on)",
    },
}

# Fig. 3: "SenseCPG ~ LocalSenseCPG > Kuramoto >> DDPG, TRPO, PPO" (by the learning curves).
METHOD_RANKING = ["sense", "local", "kuramoto", "ddpg/trpo/ppo"]

# Fig. 7: the step sweep, 7.0 to 9.5 cm; SenseCPG "was able to climb an average highest step of 8.5 cm"
# and was the fastest up to 8.5 cm.
STEP_HEIGHTS_M = tuple(round(0.070 + 0.005 * i, 3) for i in range(6))
STEP_HIGHEST_CLIMBED_M = {"sense": 0.085, "local": None, "kuramoto": None}
