"""Gait measures (sensecpg_mj.gait) on synthetic and simulated episodes."""

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from sensecpg_mj import waves
from sensecpg_mj import gait
from sensecpg_mj.engine import Engine
from sensecpg_mj.suite import task_spec


def test_frequency_from_phases():
    t = np.arange(0, 100.01, 0.01)
    phases = np.stack([3.14 * t, 3.14 * t + 0.3, 2 * 3.14 * t], axis=1)  # two RTTS, one gripper
    assert gait.gait_frequency(phases, t, n_rtts=2) == pytest.approx(3.14 / (2 * math.pi))
    # a transient in the first half does not count
    phases[:2000, 0] += 5.0
    assert gait.gait_frequency(phases, t, n_rtts=2) == pytest.approx(3.14 / (2 * math.pi))


def test_body_lengths_per_cycle_as_the_paper_computes():
    assert gait.body_lengths_per_cycle(4.67, 100.0, 0.446, 0.35) == pytest.approx(0.300, abs=1e-3)  # the paper rounds
    assert gait.body_lengths_per_cycle(8.13, 100.0, 0.485, 2.8) == pytest.approx(0.0599, abs=1e-4)
    assert math.isnan(gait.body_lengths_per_cycle(1.0, 100.0, 0.0, 0.35))


def test_inching_and_crawling_patterns():
    t = np.arange(200)
    n = 5
    inch = np.ones((200, n), bool)
    inch[t % 40 < 15, 1:4] = False  # the middle arches off the ground while both ends touch
    crawl = np.ones((200, n), bool)
    for i in range(n):  # one segment at a time lifts: a wave
        crawl[(t - 8 * i) % 40 < 8, i] = False
    assert gait.gait_type(inch, 1.0, 0.35) == "inching"
    assert gait.gait_type(crawl, 1.0, 0.35) == "crawling"
    assert gait.gait_type(inch, 0.001, 0.35) == "none"
    assert gait.omega_fraction(crawl) == 0.0


def test_a_body_that_turns_over_is_flipping():
    """Every link pointing backwards at any time is a flip, whatever the contacts say."""
    t = np.arange(200)
    n = 5
    x = np.tile(0.07 * np.arange(n), (200, 1)) + 0.001 * t[:, None]  # in order, moving forward
    positions = np.stack([x, np.full_like(x, 0.035)], axis=-1)
    crawl = np.ones((200, n), bool)
    assert gait.turned_over_fraction(positions) == 0.0
    assert gait.gait_type(crawl, 1.0, 0.35, positions) == "crawling"
    flipped = positions.copy()
    flipped[100:150, :, 0] = flipped[100:150, ::-1, 0]  # end over end for 50 of 200 steps
    assert gait.turned_over_fraction(flipped) == pytest.approx(0.25)
    assert gait.gait_type(crawl, 1.0, 0.35, flipped) == "flipping"
    assert gait.gait_type(crawl, 0.001, 0.35, flipped) == "none"  # too little displacement to be a gait
    reared = positions.copy()  # at the foot of a step: the head curls back over the tail
    reared[100:150, :, 0] = [0.296, 0.35, 0.359, 0.327, 0.295]
    assert gait.turned_over_fraction(reared) == 0.0
    assert gait.gait_type(crawl, 1.0, 0.35, reared) == "crawling"


def test_a_body_that_lands_from_flights_is_leaping():
    """No segment on the substrate for a twentieth of the episode or more, landing each
    time, is a leap; a body that leaves for good (off a ceiling) is not in flight."""
    t = np.arange(200)
    n = 5
    x = np.tile(0.07 * np.arange(n), (200, 1)) + 0.001 * t[:, None]
    positions = np.stack([x, np.full_like(x, 0.035)], axis=-1)
    leap = np.ones((200, n), bool)
    leap[t % 40 < 4] = False  # 4 of every 40 steps in the air, landing after each
    leap[:4] = True  # it starts on the ground
    assert gait.flight_fraction(leap) == pytest.approx(16 / 200)
    assert gait.gait_type(leap, 1.0, 0.35, positions) == "leaping"
    short = np.ones((200, n), bool)
    short[50:59] = False  # one hop of 9 steps: under a twentieth of the episode
    assert gait.flight_fraction(short) == pytest.approx(9 / 200)
    assert gait.gait_type(short, 1.0, 0.35, positions) == "crawling"
    fell = np.ones((200, n), bool)
    fell[100:] = False  # off the substrate for good, half the episode
    assert gait.flight_fraction(fell) == 0.0
    assert gait.gait_type(fell, 1.0, 0.35, positions) == "crawling"
    assert gait.flight_fraction(np.zeros((200, n), bool)) == 0.0
    flipped = positions.copy()
    flipped[100:150, :, 0] = flipped[100:150, ::-1, 0]
    assert gait.gait_type(leap, 1.0, 0.35, flipped) == "flipping"  # a flip names the gait first
    assert gait.gait_type(leap, 0.001, 0.35, positions) == "none"


@given(arrays(bool, st.tuples(st.integers(1, 60), st.integers(1, 6))))
def test_flight_is_the_time_in_the_air_before_the_last_touch(touching):
    """In flight never exceeds the time with no segment down, and equals it when the
    episode ends on the substrate; a body that never touches is never in flight."""
    air = ~touching.any(axis=1)
    f = gait.flight_fraction(touching)
    assert 0.0 <= f <= air.mean() + 1e-12
    if not air[-1]:
        assert f == pytest.approx(air.mean())
    if air.all():
        assert f == 0.0


@pytest.mark.slow
def test_the_simulated_wave_is_measured():
    """The frequency is omega's, and the gait type MuJoCo's touches give is the one the
    paper's point-mass model's touches give for the same wave."""
    from sensecpg_mj.reference.pointmass import PointMassModel

    spec = task_spec("crawl", time_limit=20.0)
    phases = waves.travelling_wave(spec.config.body)
    r = Engine(spec, 1, 1).run(np.zeros(16), phases=phases, record=True)
    f = gait.gait_frequency(r.record["phases"][:, 0], r.record["time"], n_rtts=3)
    assert f == pytest.approx(3.14 / (2 * math.pi), rel=1e-9)  # no feedback: every oscillator at omega
    ref = PointMassModel(spec.config, 1).run(np.zeros(16), spec.n_control_steps, phases=phases)
    length = spec.config.body.body_length
    expected = gait.gait_type(
        ref["touching"][:, 0], ref["middle_x"][-1, 0] - ref["middle_x"][0, 0], length, ref["positions"][:, 0]
    )
    assert expected in ("inching", "crawling")
    assert gait.gait_type(r.record["touching"][:, 0], r.returns[0], length, r.record["positions"][:, 0]) == expected


def test_climbed_step():
    on_top = np.array([[0.36 + 0.07 * i, 0.115] for i in range(5)])  # resting: centre r_seg above the 8 cm face
    assert gait.climbed_step(on_top, 0.35, 0.08)
    pressed = on_top.copy()
    pressed[1, 1] = 0.115 - 0.003  # gripping, sunk 3 mm into the top: the contact's give, still on top
    assert gait.climbed_step(pressed, 0.35, 0.08)
    below = on_top.copy()
    below[0] = [0.30, 0.035]  # the tail still at the foot of the step
    assert not gait.climbed_step(below, 0.35, 0.08)
    against = on_top.copy()
    against[0] = [0.33, 0.10]  # against the edge, centre above the face but not past the edge
    assert not gait.climbed_step(against, 0.35, 0.08)
