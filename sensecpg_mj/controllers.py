"""The paper's three controllers, as policies on the suite's action interface.

Each maps a flat parameter vector (what PGPE optimizes) to named parts and back, and
turns a population of parameter vectors, (P, l), into one batched policy for the
engine: `controller.policy(params)(obs)` gives the actions of the copies in
`obs.copies`.

* SenseCPG, Eqs. (2)-(3): f = W F + b for f_cos and f_sin, with W_cos and W_sin of
  n_osc x M and b_cos and b_sin of n_osc; the clip to [-f_max, f_max] is the task's.
* LocalSenseCPG: the same form with a fixed mask. An RTTS oscillator sees its own
  torque and the x and z tensions of the grippers on its own and the adjacent
  segments; a gripper oscillator sees the RTTS torque of its segment (if it has one)
  and its own tensions. Only unmasked weights are parameters. On the step task the
  hamper flag is one more sensor; the paper feeds it to all oscillators, so both
  SenseCPG and LocalSenseCPG see it in every row.
* Kuramoto, Eq. (13): phi_dot_i = omega + sum_{j != i} kappa_ij sin(phi_i - phi_j - rho_ij),
  no sensors. Through the action interface this is f_cos_i = -sum_j kappa_ij
  sin(phi_j + rho_ij) and f_sin_i = sum_j kappa_ij cos(phi_j + rho_ij), since
  f_cos cos(phi_i) + f_sin sin(phi_i) = sum_j kappa_ij sin(phi_i - phi_j - rho_ij).
  The task clips f to [-f_max, f_max] as for any controller, which bounds the
  summed coupling (the paper does not say whether its Kuramoto was clipped).
* TanhLinear: f = f_max tanh(W F + b), the policy the paper gives DDPG, TRPO and PPO;
  it runs the trained baselines on the engine (`sensecpg_mj.baselines`).
"""

from __future__ import annotations

import abc
from typing import Callable

import numpy as np

from sensecpg_mj.task import TaskSpec

__all__ = [
    "Controller",
    "SenseCPG",
    "LocalSenseCPG",
    "Kuramoto",
    "TanhLinear",
    "CONTROLLERS",
    "make_controller",
    "local_mask",
]


def _rows(copies: np.ndarray):
    """The engine's groups are contiguous runs of copies: a slice avoids a copy."""
    lo, hi = int(copies[0]), int(copies[-1]) + 1
    return slice(lo, hi) if hi - lo == len(copies) else copies


class Controller(abc.ABC):
    """A parameterized policy for one task."""

    name: str

    def __init__(self, spec: TaskSpec):
        self.spec = spec
        self.n_osc = spec.config.body.n_oscillators
        self.n_sensors = spec.n_mechanosensors

    @property
    @abc.abstractmethod
    def num_params(self) -> int: ...

    @abc.abstractmethod
    def unflatten(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Named parts of one parameter vector."""

    @abc.abstractmethod
    def flatten(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        """The parameter vector of named parts (the inverse of `unflatten`)."""

    @abc.abstractmethod
    def policy(self, params: np.ndarray) -> Callable:
        """A batched policy for a population, params of shape (P, num_params)."""

    def _check(self, params: np.ndarray) -> np.ndarray:
        params = np.asarray(params, dtype=float)
        if params.ndim == 1:
            params = params[None]
        if params.ndim != 2 or params.shape[1] != self.num_params:
            raise ValueError(
                f"{self.name} on {self.spec.name} has {self.num_params} parameters; got an array of "
                f"shape {params.shape}"
            )
        if not np.all(np.isfinite(params)):
            raise ValueError(f"{self.name} parameters must be finite")
        return params


class SenseCPG(Controller):
    """Eqs. (2)-(3): every oscillator sees every mechanosensor."""

    name = "sense"

    def __init__(self, spec: TaskSpec):
        super().__init__(spec)
        self.mask = np.ones((self.n_osc, self.n_sensors), dtype=bool)

    @property
    def num_params(self) -> int:
        return 2 * int(self.mask.sum()) + 2 * self.n_osc

    def unflatten(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        theta = self._check(theta)[0]
        k = int(self.mask.sum())
        parts = {}
        for i, name in enumerate(("W_cos", "W_sin")):
            w = np.zeros((self.n_osc, self.n_sensors))
            w[self.mask] = theta[i * k : (i + 1) * k]
            parts[name] = w
        parts["b_cos"] = theta[2 * k : 2 * k + self.n_osc].copy()
        parts["b_sin"] = theta[2 * k + self.n_osc :].copy()
        return parts

    def flatten(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate(
            [
                np.asarray(parts["W_cos"])[self.mask],
                np.asarray(parts["W_sin"])[self.mask],
                np.asarray(parts["b_cos"]).ravel(),
                np.asarray(parts["b_sin"]).ravel(),
            ]
        )

    def policy(self, params: np.ndarray) -> Callable:
        params = self._check(params)
        p, k, n = len(params), int(self.mask.sum()), self.n_osc
        w = np.zeros((p, 2 * n, self.n_sensors))  # [W_cos; W_sin] per copy
        w[:, :n][:, self.mask] = params[:, :k]
        w[:, n:][:, self.mask] = params[:, k : 2 * k]
        b = params[:, 2 * k :].copy()  # [b_cos, b_sin]

        def policy(obs):
            rows = _rows(obs.copies)
            return np.einsum("pam,pm->pa", w[rows], obs.mechanosensors) + b[rows]  # Eqs. (2)-(3)

        return policy


def local_mask(spec: TaskSpec) -> np.ndarray:
    """(n_osc, M) which sensors each oscillator sees in LocalSenseCPG."""
    n = spec.config.body.n_segments
    nr = n - 2
    m = spec.n_mechanosensors
    mask = np.zeros((nr + n, m), dtype=bool)

    def torque(i):  # column of the RTTS torque of interior segment i
        return i - 1

    def gx(j):
        return nr + j

    def gz(j):
        return nr + n + j

    for i in range(1, n - 1):  # RTTS oscillator of segment i: row i - 1
        row = i - 1
        mask[row, torque(i)] = True
        for j in (i - 1, i, i + 1):
            mask[row, gx(j)] = mask[row, gz(j)] = True
    for j in range(n):  # gripper oscillator of segment j: row nr + j
        row = nr + j
        if 1 <= j <= n - 2:
            mask[row, torque(j)] = True
        mask[row, gx(j)] = mask[row, gz(j)] = True
    if spec.hamper_sensor:
        mask[:, -1] = True
    return mask


class LocalSenseCPG(SenseCPG):
    """SenseCPG with the paper's local mask."""

    name = "local"

    def __init__(self, spec: TaskSpec):
        super().__init__(spec)
        self.mask = local_mask(spec)


class Kuramoto(Controller):
    """Eq. (13): kappa_ij and rho_ij for every ordered pair i != j; no sensors."""

    name = "kuramoto"

    def __init__(self, spec: TaskSpec):
        super().__init__(spec)
        self._off = ~np.eye(self.n_osc, dtype=bool)

    @property
    def num_params(self) -> int:
        return 2 * self.n_osc * (self.n_osc - 1)

    def unflatten(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        theta = self._check(theta)[0]
        k = self.n_osc * (self.n_osc - 1)
        kappa, rho = np.zeros((self.n_osc, self.n_osc)), np.zeros((self.n_osc, self.n_osc))
        kappa[self._off], rho[self._off] = theta[:k], theta[k:]
        return {"kappa": kappa, "rho": rho}

    def flatten(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([np.asarray(parts["kappa"])[self._off], np.asarray(parts["rho"])[self._off]])

    def policy(self, params: np.ndarray) -> Callable:
        params = self._check(params)
        p, n = len(params), self.n_osc
        k = n * (n - 1)
        kappa, rho = np.zeros((p, n, n)), np.zeros((p, n, n))
        kappa[:, self._off], rho[:, self._off] = params[:, :k], params[:, k:]

        def policy(obs):
            rows = _rows(obs.copies)
            a = obs.phases[:, None, :] + rho[rows]  # phi_j + rho_ij, (P, i, j)
            kap = kappa[rows]
            f_cos = -(kap * np.sin(a)).sum(axis=2)  # Eq. (13) through f_cos, f_sin
            f_sin = (kap * np.cos(a)).sum(axis=2)
            return np.concatenate([f_cos, f_sin], axis=1)

        return policy


class TanhLinear(Controller):
    """The step-based RL baselines' policy (Fig. 3): f = f_max tanh(W F + b), W of
    2 n_osc x M and b of 2 n_osc, rows in the action order (f_cos, then f_sin). The RL
    agents act in [-1, 1], which the gymnasium adapter rescales to [-f_max, f_max]; this
    is the same map, so a trained agent's weights run on the engine for evaluation."""

    name = "tanh-linear"

    @property
    def num_params(self) -> int:
        return 2 * self.n_osc * (self.n_sensors + 1)

    def unflatten(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        theta = self._check(theta)[0]
        a = 2 * self.n_osc
        return {
            "W": theta[: a * self.n_sensors].reshape(a, self.n_sensors).copy(),
            "b": theta[a * self.n_sensors :].copy(),
        }

    def flatten(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate(
            [np.asarray(parts["W"], dtype=float).ravel(), np.asarray(parts["b"], dtype=float).ravel()]
        )

    def policy(self, params: np.ndarray) -> Callable:
        params = self._check(params)
        a, m = 2 * self.n_osc, self.n_sensors
        w = params[:, : a * m].reshape(len(params), a, m)
        b = params[:, a * m :].copy()
        f_max = self.spec.config.body.f_max

        def policy(obs):
            rows = _rows(obs.copies)
            return f_max * np.tanh(np.einsum("pam,pm->pa", w[rows], obs.mechanosensors) + b[rows])

        return policy


CONTROLLERS = {"sense": SenseCPG, "local": LocalSenseCPG, "kuramoto": Kuramoto, "tanh-linear": TanhLinear}


def make_controller(name: str, spec: TaskSpec) -> Controller:
    try:
        return CONTROLLERS[name](spec)
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}") from None
