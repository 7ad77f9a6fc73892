"""PGPE, policy gradients with parameter-based exploration, as the paper uses it.

NumPy only; it knows nothing about environments. An epoch is

    pgpe = PGPE(num_params, pairs=10, seed=0)
    thetas = pgpe.ask()        # (2K, l): mu + eps_k for k < K, then mu - eps_k in the same order
    pgpe.tell(rewards)         # (2K,) in that order; PGPE maximizes

The default update is the paper's, Eqs. (9)-(10):

    T = [eps_1 .. eps_K],  r_T = r+ - r-,  r_norm_k = 1 / (2 r_max - r+_k - r-_k)
    mu    <- mu + alpha_mu T (r_T * r_norm)                                   (9)
    S_ik  = (eps_ik^2 - sigma_i^2) / sigma_i,  r_S = (r+ + r-) / 2 - b
    sigma <- sigma + alpha_sigma / (r_max - b) S r_S                          (10)
    b     <- (1 - gamma) b + gamma mean(r)

with r_max the best reward seen so far and b a moving-average baseline. The paper
leaves open, and this module decides (docs/DECISIONS.md):

* r_max includes the rewards being told, so every r_norm denominator is >= 0; a pair
  whose two rewards both equal r_max has r_T = 0 and contributes nothing.
* b starts at the first epoch's mean reward and is updated after it is used, so the
  first sigma step is centred on that epoch.
* When r_max - b is (nearly) zero, every reward so far is the same and sigma is left
  as it is.
* mu is clipped to mu_bounds, (-10, 10), and sigma to sigma_bounds, (1e-5, 10), as the
  authors' code did.
* The paper writes one alpha; mu and sigma get their own rates here.

Options that are *not* the paper's method (the defaults of pgpelib and evotorch):

* `ranking=True` replaces the rewards by their centred ranks in [-0.5, 0.5] and uses
  the plain symmetric PGPE gradient, g_mu = sum_k eps_k (f+_k - f-_k) / (2K),
  g_sigma = sum_k ((f+_k + f-_k) / 2 - mean f) S_k / K, instead of r_max and b;
* `optimizer="clipup"` moves mu with ClipUp (Toklu et al. 2020): a normalized step
  of size mu_lr, heavy-ball momentum, and a speed clipped to `clipup_max_speed`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

__all__ = ["PGPE", "centered_ranks"]

# The defaults, written once. The paper: 2K = 20 episodes an epoch, sigma_init 2.0,
# gamma 0.01. The authors' code: sigma's learning rate, and mu clipped to [-10, 10],
# sigma to [1e-5, 10] (the shared notes). mu's rate: measured (docs/DECISIONS.md).
PAIRS = 10
SIGMA_INIT = 2.0
MU_LR = 0.2  # measured: train/learning_rates.py, docs/measurements/learning_rates.txt (the authors' 0.1)
SIGMA_LR = 0.07  # the authors'; also the measured best with mu_lr 0.2
BASELINE_GAMMA = 0.01
MU_BOUNDS = (-10.0, 10.0)
SIGMA_BOUNDS = (1e-5, 10.0)
_TINY = 1e-12


def centered_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks of x scaled to [-0.5, 0.5] (ties get consecutive ranks)."""
    x = np.asarray(x, dtype=float)
    ranks = np.empty(len(x))
    ranks[np.argsort(x, kind="stable")] = np.arange(len(x))
    return ranks / max(len(x) - 1, 1) - 0.5


class PGPE:
    """Symmetric-sampling PGPE over a flat parameter vector."""

    def __init__(
        self,
        num_params: int,
        *,
        pairs: int = PAIRS,
        sigma_init: float = SIGMA_INIT,
        mu_lr: float = MU_LR,
        sigma_lr: float = SIGMA_LR,
        baseline_gamma: float = BASELINE_GAMMA,
        seed: int | None = None,
        mu_init: np.ndarray | float = 0.0,
        mu_bounds: tuple[float, float] = MU_BOUNDS,
        sigma_bounds: tuple[float, float] = SIGMA_BOUNDS,
        ranking: bool = False,
        optimizer: str = "sgd",
        clipup_momentum: float = 0.9,
        clipup_max_speed: float | None = None,
    ):
        _require_int("num_params", num_params, 1)
        _require_int("pairs", pairs, 1)
        for name, v, lo in (("sigma_init", sigma_init, 0.0), ("mu_lr", mu_lr, 0.0), ("sigma_lr", sigma_lr, 0.0)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= lo) or (name == "sigma_init" and v <= 0):
                raise ValueError(
                    f"{name} must be a finite number {'> 0' if name == 'sigma_init' else '>= 0'}, got {v!r}"
                )
        if not (0.0 <= baseline_gamma <= 1.0):
            raise ValueError(f"baseline_gamma must be in [0, 1], got {baseline_gamma!r}")
        for name, (lo, hi) in (("mu_bounds", mu_bounds), ("sigma_bounds", sigma_bounds)):
            if not lo < hi:
                raise ValueError(f"{name} must be (low, high) with low < high, got {(lo, hi)!r}")
        if sigma_bounds[0] <= 0:
            raise ValueError(f"sigma_bounds must be positive, got {sigma_bounds!r}")
        if optimizer not in ("sgd", "clipup"):
            raise ValueError(f"optimizer must be 'sgd' (the paper's) or 'clipup', got {optimizer!r}")
        if not 0.0 <= clipup_momentum < 1.0:
            raise ValueError(f"clipup_momentum must be in [0, 1), got {clipup_momentum!r}")
        self.num_params = int(num_params)
        self.pairs = int(pairs)
        self.mu_lr, self.sigma_lr = float(mu_lr), float(sigma_lr)
        self.baseline_gamma = float(baseline_gamma)
        self.mu_bounds, self.sigma_bounds = tuple(map(float, mu_bounds)), tuple(map(float, sigma_bounds))
        self.ranking = bool(ranking)
        self.optimizer = optimizer
        self.clipup_momentum = float(clipup_momentum)
        self.clipup_max_speed = float(2 * mu_lr if clipup_max_speed is None else clipup_max_speed)
        self.rng = np.random.default_rng(seed)
        self.mu = np.clip(np.broadcast_to(np.asarray(mu_init, dtype=float), (self.num_params,)).copy(), *self.mu_bounds)
        self.sigma = np.clip(np.full(self.num_params, float(sigma_init)), *self.sigma_bounds)
        self.baseline: float | None = None
        self.r_max = -math.inf
        self.velocity = np.zeros(self.num_params)
        self.epoch = 0
        self._eps: np.ndarray | None = None

    @property
    def population(self) -> int:
        return 2 * self.pairs

    def ask(self) -> np.ndarray:
        """(2K, l) parameter sets: mu + eps_k for k = 0..K-1, then mu - eps_k in the same order.

        Asking again before telling returns the same sets."""
        if self._eps is None:
            self._eps = self.rng.standard_normal((self.pairs, self.num_params)) * self.sigma
        return np.concatenate([self.mu + self._eps, self.mu - self._eps])

    def tell(self, rewards: np.ndarray) -> dict:
        """Update mu and sigma from the rewards of the last `ask`; returns a summary."""
        if self._eps is None:
            raise RuntimeError("tell() needs the parameter sets of a preceding ask()")
        r = np.asarray(rewards, dtype=float)
        if r.shape != (self.population,):
            raise ValueError(
                f"rewards must have shape ({self.population},), one per row of ask() "
                f"(mu + eps_k first, then mu - eps_k), got {r.shape}"
            )
        if not np.all(np.isfinite(r)):
            raise ValueError("rewards contain NaN or infinite values; give failed episodes a finite reward")
        eps, K = self._eps, self.pairs
        s = self.sigma
        S = (eps * eps - s * s) / s  # (K, l), Eq. (10)
        self.r_max = max(self.r_max, float(r.max()))
        if self.baseline is None:
            self.baseline = float(r.mean())
        if self.ranking:
            f = centered_ranks(r)
            fp, fm = f[:K], f[K:]
            g_mu = eps.T @ (fp - fm) / (2 * K)
            g_sigma = S.T @ ((fp + fm) / 2 - f.mean()) / K
        else:
            rp, rm = r[:K], r[K:]
            denom = 2.0 * self.r_max - rp - rm  # >= 0 since r_max >= every reward
            r_norm = np.where(denom > _TINY, 1.0 / np.maximum(denom, _TINY), 0.0)
            g_mu = eps.T @ ((rp - rm) * r_norm)  # Eq. (9)
            spread = self.r_max - self.baseline
            g_sigma = (S.T @ ((rp + rm) / 2 - self.baseline)) / spread if spread > _TINY else np.zeros_like(s)
        if self.optimizer == "clipup":
            norm = float(np.linalg.norm(g_mu))
            step = g_mu * (self.mu_lr / norm) if norm > 0 else np.zeros_like(g_mu)
            self.velocity = self.clipup_momentum * self.velocity + step
            speed = float(np.linalg.norm(self.velocity))
            if speed > self.clipup_max_speed:
                self.velocity *= self.clipup_max_speed / speed
            self.mu = self.mu + self.velocity
        else:
            self.mu = self.mu + self.mu_lr * g_mu
        self.sigma = self.sigma + self.sigma_lr * g_sigma  # Eq. (10)
        np.clip(self.mu, *self.mu_bounds, out=self.mu)
        np.clip(self.sigma, *self.sigma_bounds, out=self.sigma)
        self.baseline = (1.0 - self.baseline_gamma) * self.baseline + self.baseline_gamma * float(r.mean())
        self.epoch += 1
        self._eps = None
        return {
            "epoch": self.epoch,
            "mean": float(r.mean()),
            "max": float(r.max()),
            "best": self.r_max,
            "sigma_mean": float(self.sigma.mean()),
            "baseline": self.baseline,
        }

    # -- state -------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly: arrays, scalars and the RNG state."""
        return {
            "mu": self.mu.copy(),
            "sigma": self.sigma.copy(),
            "velocity": self.velocity.copy(),
            "baseline": np.nan if self.baseline is None else self.baseline,
            "r_max": self.r_max,
            "epoch": self.epoch,
            "rng": self.rng.bit_generator.state,
            "eps": None if self._eps is None else self._eps.copy(),
            "hyper": {
                "num_params": self.num_params,
                "pairs": self.pairs,
                "mu_lr": self.mu_lr,
                "sigma_lr": self.sigma_lr,
                "baseline_gamma": self.baseline_gamma,
                "mu_bounds": self.mu_bounds,
                "sigma_bounds": self.sigma_bounds,
                "ranking": self.ranking,
                "optimizer": self.optimizer,
                "clipup_momentum": self.clipup_momentum,
                "clipup_max_speed": self.clipup_max_speed,
            },
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        hyper = dict(state["hyper"])
        if hyper["num_params"] != self.num_params or hyper["pairs"] != self.pairs:
            raise ValueError(
                f"the state is for {hyper['num_params']} parameters and {hyper['pairs']} pairs, this "
                f"PGPE has {self.num_params} and {self.pairs}"
            )
        mu, sigma = np.asarray(state["mu"], dtype=float), np.asarray(state["sigma"], dtype=float)
        if mu.shape != (self.num_params,) or sigma.shape != (self.num_params,):
            raise ValueError("the state's mu and sigma do not match num_params")
        self.mu, self.sigma = mu.copy(), sigma.copy()
        self.velocity = np.asarray(state["velocity"], dtype=float).copy()
        b = float(state["baseline"])
        self.baseline = None if math.isnan(b) else b
        self.r_max = float(state["r_max"])
        self.epoch = int(state["epoch"])
        self.rng.bit_generator.state = state["rng"]
        eps = state.get("eps")
        self._eps = None if eps is None else np.asarray(eps, dtype=float).copy()
        for key in (
            "mu_lr",
            "sigma_lr",
            "baseline_gamma",
            "ranking",
            "optimizer",
            "clipup_momentum",
            "clipup_max_speed",
        ):
            setattr(self, key, hyper[key])
        self.mu_bounds, self.sigma_bounds = tuple(hyper["mu_bounds"]), tuple(hyper["sigma_bounds"])


def _require_int(name: str, v: Any, lo: int) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
