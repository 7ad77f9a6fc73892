"""Gait measures of an episode: frequency, body lengths per cycle, inching, crawling, leaping or flipping.

Each takes arrays recorded by `Engine.run(..., record=True)` for one copy.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "gait_frequency",
    "body_lengths_per_cycle",
    "omega_fraction",
    "turned_over_fraction",
    "flight_fraction",
    "gait_type",
    "climbed_step",
    "INCHING_FRACTION",
    "LEAPING_FRACTION",
]

INCHING_FRACTION = 0.05
"""A gait is inching when the body is arched off the substrate (see `omega_fraction`)
for at least this fraction of the episode."""

LEAPING_FRACTION = 0.05
"""A gait is leaping when the body is in flight (see `flight_fraction`) for at least this
fraction of the episode: the same bar as inching's, a posture held for a twentieth of the
episode marks the gait. The paper's caterpillars always keep a segment on the substrate."""


def gait_frequency(phases: np.ndarray, time: np.ndarray, n_rtts: int, skip: float = 0.5) -> float:
    """Mean frequency of the RTTS oscillators, Hz, from their unwrapped phases.

    The first `skip` fraction of the episode is left out, so the transient while the
    oscillators entrain does not count.
    """
    phases, time = np.asarray(phases), np.asarray(time)
    k0 = int(skip * (len(time) - 1))
    span = time[-1] - time[k0]
    if span <= 0:
        return math.nan
    turns = (phases[-1, :n_rtts] - phases[k0, :n_rtts]) / (2 * math.pi)
    return float(turns.mean() / span)


def body_lengths_per_cycle(displacement: float, seconds: float, frequency: float, body_length: float) -> float:
    """Displacement per gait cycle in body lengths, as the paper computes it:
    (d / T) / f / L (4.67 m / 100 s / 0.446 Hz / 0.35 m = 0.300)."""
    if not frequency or not math.isfinite(frequency) or frequency <= 0:
        return math.nan
    return float(displacement / seconds / frequency / body_length)


def omega_fraction(touching: np.ndarray) -> float:
    """Fraction of the time the body is arched like an inchworm: every segment of its
    middle half off the substrate while a segment of each end quarter is on it."""
    touching = np.asarray(touching, dtype=bool)
    n = touching.shape[1]
    q = max(1, n // 4)
    ends_a, middle, ends_b = touching[:, :q], touching[:, q : n - q], touching[:, n - q :]
    if middle.shape[1] == 0:
        return 0.0
    arched = ends_a.any(axis=1) & ends_b.any(axis=1) & ~middle.any(axis=1)
    return float(arched.mean())


def turned_over_fraction(positions: np.ndarray) -> float:
    """Fraction of the time the body is turned over: every link points backwards (segment
    i + 1, towards the head, is behind segment i along x), which no inching or crawling
    gait does; the body has flipped end over end. A body that rears up and curls its
    head back over its tail (as at the foot of a step) is not turned over: its links
    near the tail still point forwards. positions: (T, N, 2)."""
    positions = np.asarray(positions)
    return float((np.diff(positions[:, :, 0], axis=1) < 0).all(axis=1).mean())


def flight_fraction(touching: np.ndarray) -> float:
    """Fraction of the time the body is in flight: no segment touches the substrate, in a
    flight that ends with the body landing on it again. A body that leaves the substrate
    for good (falls off a ceiling) is not in flight after its last touch, and neither is
    one still in the air when the episode ends. touching: (T, N)."""
    touching = np.asarray(touching, dtype=bool)
    on = touching.any(axis=1)
    if not on.any():
        return 0.0
    last = int(np.flatnonzero(on)[-1])
    return float((~on[:last]).sum() / len(on))


def gait_type(
    touching: np.ndarray, displacement: float, body_length: float, positions: np.ndarray | None = None
) -> str:
    """'inching' (the paper's inchworm gait: the ends hold in turn while the middle
    arches off the substrate), 'crawling' (lifts travel along a body that keeps
    touching down), 'none' when the body moves less than 1 % of its length, or two
    gaits the paper's caterpillars do not have: given the (T, N, 2) positions,
    'flipping' when the body was turned over at any time of the episode
    (`turned_over_fraction` > 0), and 'leaping' when it lands upright from flights
    that fill at least `LEAPING_FRACTION` of the episode (`flight_fraction`). The
    first that applies, in that order, names the gait."""
    if abs(displacement) < 0.01 * body_length:
        return "none"
    if positions is not None and turned_over_fraction(positions) > 0:
        return "flipping"
    if flight_fraction(touching) >= LEAPING_FRACTION:
        return "leaping"
    return "inching" if omega_fraction(touching) >= INCHING_FRACTION else "crawling"


def climbed_step(positions: np.ndarray, step_x: float, step_height: float) -> bool:
    """Whether every segment ends on top of the step. positions: (N, 2) at the end.

    A segment is on top when its centre is past the step's edge and above its top face.
    A resting segment's centre is r_seg above the face, less the contact's give (a few
    mm, more while it presses down to grip), so the face itself is the bound. A segment
    short of the edge fails the first test; one past it rests on the face or is above it.
    """
    x, z = positions[:, 0], positions[:, 1]
    return bool(np.all((x >= step_x) & (z > step_height)))
