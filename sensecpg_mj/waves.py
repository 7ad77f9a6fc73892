"""Open-loop gaits: a fixed travelling wave of the CPG.

With zero feedback (f_cos = f_sin = 0) every oscillator turns at omega, so the
initial phases fix the gait for the whole episode. `travelling_wave` lags each
oscillator behind its tail-side neighbour, so bending flows from the tail to the
head as in the paper's Fig. 5, and offsets each gripper from the RTTS wave so
that a segment holds while it is flat or warped and lets go while it bends up.
The demo, the renderer, the benchmark and the validation against the reference
model all use it.
"""

from __future__ import annotations

import math

import numpy as np

from sensecpg_mj.config import BodyConfig

__all__ = ["travelling_wave", "DEFAULT_LAG", "DEFAULT_GRIP_OFFSET"]

DEFAULT_LAG = 0.5
"""Phase lag between neighbouring segments, rad."""
DEFAULT_GRIP_OFFSET = 1.5 * math.pi
"""Gripper phase minus the wave phase at the same segment, rad: sin(phi + 3 pi / 2)
= -cos(phi) <= 0 exactly while the RTTS target (Eq. 11) is in its warping half."""


def travelling_wave(body: BodyConfig, lag: float = DEFAULT_LAG, grip_offset: float = DEFAULT_GRIP_OFFSET) -> np.ndarray:
    """(n_osc,) initial phases: RTTS i at -i lag, gripper j at -j lag + grip_offset."""
    if not (math.isfinite(lag) and math.isfinite(grip_offset)):
        raise ValueError("lag and grip_offset must be finite")
    n = body.n_segments
    rtts = -lag * np.arange(1, n - 1)
    grippers = -lag * np.arange(n) + grip_offset
    return np.concatenate([rtts, grippers])
