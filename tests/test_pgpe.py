"""PGPE (sensecpg_mj.pgpe): the paper's update by hand, symmetry, optimization, state, bad input."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sensecpg_mj.pgpe import PGPE, centered_ranks


def test_a_hand_computed_update():
    p = PGPE(2, pairs=2, sigma_init=2.0, mu_lr=0.1, sigma_lr=0.07, baseline_gamma=0.01, seed=0)
    p._eps = np.array([[1.0, -2.0], [0.5, 3.0]])  # fixed perturbations
    thetas = p.ask()
    np.testing.assert_array_equal(thetas, [[1, -2], [0.5, 3], [-1, 2], [-0.5, -3]])
    out = p.tell(np.array([3.0, 1.0, 1.0, 2.0]))  # r+ = (3, 1), r- = (1, 2)
    # Eq. (9): r_max = 3, r_T = (2, -1), r_norm = 1 / (6 - (4, 3)) = (1/2, 1/3)
    #   mu = 0.1 * [1 * 1 + 0.5 * (-1/3), -2 * 1 + 3 * (-1/3)] = (0.08333, -0.3)
    np.testing.assert_allclose(p.mu, [0.1 * (1 - 1 / 6), 0.1 * (-3.0)], rtol=1e-12)
    # Eq. (10): b = 1.75 (the first epoch's mean), S = ((1-4)/2, 0; (0.25-4)/2, (9-4)/2),
    #   r_S = (2, 1.5) - 1.75, sigma = 2 + 0.07 / (3 - 1.75) * S^T r_S = (2.00525, 1.965)
    np.testing.assert_allclose(p.sigma, [2.00525, 1.965], rtol=1e-12)
    assert p.baseline == pytest.approx(1.75) and p.r_max == 3.0
    assert out == {
        "epoch": 1,
        "mean": 1.75,
        "max": 3.0,
        "best": 3.0,
        "sigma_mean": pytest.approx(1.985125),
        "baseline": pytest.approx(1.75),
    }
    # the next epoch's baseline moves by gamma towards its mean
    p.ask()
    p.tell(np.array([1.0, 1.0, 1.0, 1.0]))
    assert p.baseline == pytest.approx(0.99 * 1.75 + 0.01 * 1.0)


def test_a_hand_computed_clipup_update():
    """ClipUp on the same epoch as above, four times: a step of length mu_lr along Eq. (9)'s
    gradient, heavy-ball momentum 0.9, and the speed clipped at 2 * mu_lr = 0.2."""
    p = PGPE(2, pairs=2, sigma_init=2.0, mu_lr=0.1, seed=0, optimizer="clipup")
    g = np.array([1 - 1 / 6, -3.0])  # Eq. (9)'s sum for these rewards (test above)
    step = 0.1 * g / np.linalg.norm(g)
    expected_mu = [step, 2.9 * step, 4.9 * step, 5.7 * step]
    # speeds 0.1, 0.19, 0.271 clipped to 0.2, then reversed: 0.9 * 0.2 - 0.1 = 0.08
    rewards = [[3.0, 1.0, 1.0, 2.0]] * 3 + [[1.0, 2.0, 3.0, 1.0]]  # the last swaps r+ and r-
    for r, mu in zip(rewards, expected_mu):
        p._eps = np.array([[1.0, -2.0], [0.5, 3.0]])
        p.ask()
        p.tell(np.array(r))
        np.testing.assert_allclose(p.mu, mu, rtol=1e-12)
    np.testing.assert_allclose(p.velocity, 0.8 * step, rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 6), st.integers(1, 8), st.integers(0, 10**6))
def test_samples_are_symmetric_pairs(n, k, seed):
    p = PGPE(n, pairs=k, seed=seed, mu_init=np.arange(n) * 0.5)
    th = p.ask()
    assert th.shape == (2 * k, n)
    np.testing.assert_allclose(th[:k] + th[k:], np.broadcast_to(2 * p.mu, (k, n)), atol=1e-12)
    np.testing.assert_array_equal(p.ask(), th)  # asking again before telling changes nothing


def test_mu_starts_at_zero_and_sigma_at_sigma_init():
    p = PGPE(7, sigma_init=2.0)
    assert np.all(p.mu == 0) and np.all(p.sigma == 2.0) and p.population == 20


@pytest.mark.parametrize("options, tol", [({}, 0.05), ({"ranking": True}, 0.05), ({"optimizer": "clipup"}, 0.4)])
@pytest.mark.parametrize("offset", [0.0, 10.0])
def test_it_maximizes_a_quadratic(options, tol, offset):
    """At the authors' mu rate, 0.1. (At the default 0.2, sigma collapses before mu
    arrives on this function, and mu stops 0.12 short: docs/DECISIONS.md,
    `python train/learning_rates.py --quadratic`.) ClipUp's step keeps its length near
    the optimum, so mu circles it at up to the speed cap, 0.2 an epoch, instead of
    settling: its tolerance is twice that cap (its update is checked exactly above)."""
    c = np.array([1.5, -2.0, 0.5, 3.0, -1.0])
    p = PGPE(5, pairs=10, seed=1, mu_lr=0.1, **options)
    for _ in range(300):
        th = p.ask()
        p.tell(offset - np.sum((th - c) ** 2, axis=1))
    assert np.abs(p.mu - c).max() < tol


def test_it_maximizes_a_bump_far_from_the_start():
    p = PGPE(1, pairs=10, seed=3)
    for _ in range(200):
        th = p.ask()
        p.tell(np.exp(-0.5 * ((th[:, 0] - 4.0) / 1.5) ** 2))
    assert p.mu[0] == pytest.approx(4.0, abs=0.3)


def test_bounds_hold():
    """Steps far too large: every epoch stays within the bounds, and the clips are hit
    (mu at 10, sigma at both 1e-5 and 10), so it is the clip that holds them."""
    p = PGPE(3, pairs=5, seed=0, mu_lr=50.0, sigma_lr=50.0)
    mus, sigmas = [], []
    for _ in range(20):
        th = p.ask()
        p.tell(th.sum(axis=1) * 100)
        mus.append(p.mu.copy())
        sigmas.append(p.sigma.copy())
    mus, sigmas = np.array(mus), np.array(sigmas)
    assert np.all(np.abs(mus) <= 10) and np.all((sigmas >= 1e-5) & (sigmas <= 10))
    assert np.any(mus == 10.0) and np.any(sigmas == 1e-5) and np.any(sigmas == 10.0)


def test_constant_rewards_change_nothing():
    p = PGPE(4, pairs=3, seed=0)
    p.ask()
    p.tell(np.zeros(6))
    assert np.all(p.mu == 0) and np.all(p.sigma == 2.0)


def test_state_dict_round_trip():
    a = PGPE(6, pairs=4, seed=5, optimizer="clipup")
    for _ in range(3):
        a.tell(-np.sum(a.ask() ** 2, axis=1))
    a.ask()  # a pending ask is part of the state
    b = PGPE(6, pairs=4, seed=999, optimizer="clipup")
    b.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(a.ask(), b.ask())
    for _ in range(3):
        r = -np.sum(a.ask() ** 2, axis=1)
        a.tell(r)
        b.tell(-np.sum(b.ask() ** 2, axis=1))
    np.testing.assert_array_equal(a.mu, b.mu)
    np.testing.assert_array_equal(a.sigma, b.sigma)
    assert a.baseline == b.baseline and a.r_max == b.r_max and a.epoch == b.epoch == 6
    with pytest.raises(ValueError, match="6 parameters and 4 pairs"):
        PGPE(5, pairs=4).load_state_dict(a.state_dict())


def test_bad_input():
    p = PGPE(3, pairs=2)
    with pytest.raises(RuntimeError, match="preceding ask"):
        p.tell(np.zeros(4))
    p.ask()
    with pytest.raises(ValueError, match=r"rewards must have shape \(4,\)"):
        p.tell(np.zeros(3))
    with pytest.raises(ValueError, match="NaN or infinite"):
        p.tell(np.array([0.0, np.nan, 1.0, 2.0]))
    for kwargs, match in [
        ({"num_params": 0}, "num_params"),
        ({"pairs": 0}, "pairs"),
        ({"sigma_init": 0.0}, "sigma_init"),
        ({"mu_lr": -1.0}, "mu_lr"),
        ({"baseline_gamma": 2.0}, "baseline_gamma"),
        ({"optimizer": "adam"}, "optimizer"),
    ]:
        args = {"num_params": 3, **kwargs}
        with pytest.raises(ValueError, match=match):
            PGPE(args.pop("num_params"), **args)


def test_centered_ranks():
    np.testing.assert_array_equal(centered_ranks(np.array([3.0, -1.0, 10.0])), [0.0, -0.5, 0.5])


def test_the_papers_slow_baseline_shrinks_sigma_without_information():
    """Rewards that climb but do not depend on the parameters: with the paper's gamma = 0.01
    the baseline lags, and sigma drifts down far more than with the authors' later 0.99
    (docs/DECISIONS.md, "The baseline's smoothing factor")."""
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parent.parent / "train" / "baseline_gamma.py"
    spec = importlib.util.spec_from_file_location("baseline_gamma", path)
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    slow = np.mean([study.sigma_after(0.01, 100, s)[-1] for s in range(3)])
    fast = np.mean([study.sigma_after(0.99, 100, s)[-1] for s in range(3)])
    assert slow < 0.5 * fast and fast > 1.0
