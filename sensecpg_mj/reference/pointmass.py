"""The paper's point-mass caterpillar, in NumPy: the reference the MuJoCo model is checked against.

This module is written from the paper (Ishige et al., Soft Robotics 2019, section
"Mechanical System", Table 1, Eqs. 1-3, 11, 12, 14) and from the facts the shared
notes record about the authors' public simulator. It deliberately shares no code
with the MuJoCo side (`sensecpg_mj.cpg`, `.model`, `.layout`, the suite); it reads
only the configuration (`sensecpg_mj.config`) and the bounds of a plausible state (`model.MAX_*`).

The model
---------
N point masses (0 = tail, N-1 = head) of mass m_seg move in a vertical plane. The
state lives in the *substrate frame*: x along the substrate, z the distance from
it. Positions are reported in world coordinates, z_world = z on the ground and the
step, z_world = Terrain.ceiling_height - z on the ceiling.

* Gravity: -m g along z; on the ceiling the authors rotate gravity by pi instead of
  building a ceiling, so it is +m g (away from the substrate). `gravity_scale`
  multiplies it.
* Links (i, i+1): Kelvin-Voigt, spring k_seg with rest length 2 r_seg, damper
  c_seg. `damping="axial"` damps the relative velocity along the link (a true
  Kelvin-Voigt element); `damping="full"` damps the whole relative velocity, as the
  authors' code does (it also resists bending). The default is the body's
  `seg_damping`, as in the MuJoCo model.
* Bending at every interior segment i: theta_i is the signed angle between link
  (i-1 -> i) and link (i -> i+1), positive when segment i lies on the far side of
  the line through its neighbours from the substrate (the body arches away from
  the substrate: "bending"), negative for warping. The torque
  T_i = T_TS + T_RTTS = -k_TS theta - c_TS dtheta/dt + k_RTTS (theta_tar - theta)
  (the paper's T_TS with target 0, and the undamped RTTS) acts through forces of
  magnitude T_i / (2 r_seg) perpendicular to each link on segments i-1 and i+1, and
  minus their sum on i (the lever arm is fixed to 2 r_seg, as the paper says), so
  internal forces conserve linear momentum. dtheta/dt is computed analytically
  from the velocities.
* Eq. (11): theta_tar = (Theta_max - Theta_min) / 2 (1 - cos phi_seg) + Theta_min.
* Grippers: a gripper holds while sin(phi_grip) <= theta_grip and its segment is on
  the substrate; once held, z is frozen (vz = 0, the z force cancelled), so the
  segment stays on the substrate: grip = wants & (gripping | on_substrate). While
  holding, F_grip = -k_grip (x - x_grip) - c_grip vx pulls x towards x_grip, the x
  of the grip onset. Grips are decided once per control step.
* Contact (the authors' rule, no penetration spring): a mass is on the substrate
  when z <= r_seg + h(x). A mass that would go below is put back on r_seg + h(x)
  and its downward velocity is zeroed; the normal force is N = max(-F_z, 0), where
  F_z is the sum of the other z forces, and it cancels the downward force.
* Friction on a mass on the substrate that does not grip: if |vx| > 1e-4 m/s,
  -sign(vx) eta_dynamic N - eta_viscosity vx (the viscous term is switchable with
  `viscous`); else static friction cancels the applied F_x up to eta_static N.
* Step: h(x) = step_height for x >= step_x, else 0. A mass that would move to
  x >= step_x while z < r_seg + step_height - eps_hampered is blocked at the face:
  x is put just short of step_x (1e-9 m) and its forward velocity is zeroed.

Control step (cfg.sim.control_dt), in this order: read the sensors; clip the
action [f_cos..., f_sin...] to [-f_max, f_max]; Eq. (1) by one forward Euler step,
phi += dt (omega + f_cos cos phi + f_sin sin phi); Eq. (11) targets and the grips
from the new phases and the current on-substrate flags; integrate the mechanics
over control_dt in sub-steps of dt_sub.

Integration: velocity Verlet with forces from new positions and old velocities,
x_{n+1} = x_n + v_n dt + a_n dt^2 / 2, a_{n+1} = F(x_{n+1}, v_n) / m,
v_{n+1} = v_n + (a_n + a_{n+1}) dt / 2, and the contact, grip and step constraints
after each sub-step. The acceleration is recomputed from the state at the start of
every control step, because the targets and grips change there (and callers may
write the state).

That scheme (`integrator="verlet"`, the default) is the definition. Its explicit link
and TS dampers limit the sub-step to about 1.3e-4 s (below). `integrator="implicit"` takes
the same forces and constraints in a scheme that is stable at any sub-step, for the
population engine: semi-implicit Euler with the velocity-linear forces implicit, as
MuJoCo's `implicitfast` treats its dampers. Each sub-step solves
(m I - dt dF/dv) dv = dt F(x_n, v_n), where dF/dv (`_damping_jacobian`) is the exact
derivative of the link dampers c_seg, the TS dampers c_TS, the grip dampers c_grip and the
viscous friction of sliding masses. It then sets v_{n+1} = v_n + dv and
x_{n+1} = x_n + dt v_{n+1}, and applies the position constraints. The constraints hold their
velocities inside the solve, so a damper cannot drag a held mass:
* a static-friction hold's vx goes to zero;
* a frozen grip's vz goes to zero;
* a mass that the substrate pushes (a positive normal force) keeps its vz, and one stopped
  at the step's face and pushed into it keeps its vx. The constraint force takes up the
  dampers' change, as the explicit rules' normal force and face do.

Without those holds the dampers lift pressed masses off the ground for a sub-step and drop
their friction, and the gaits part from the explicit scheme's however small the sub-step
is. With them, the default `IMPLICIT_DT_SUB` = 1 ms stays within 5 % of the
explicit scheme on every body and size (`python -m sensecpg_mj.reference.convergence`).

`compiled=True` runs the sub-steps in a Numba kernel (`reference.compiled`). The explicit
kernel repeats `_forces` and `_integrate` element by element and gives the same states bit
for bit. The implicit kernel solves the band of the matrix without pivoting, where NumPy
solves the dense matrix, so the two agree to rounding.

Decisions where the paper is unclear
------------------------------------
* Sub-steps. The paper's dt = 0.01 s is unstable: the explicit treatment of the
  link dampers (c_seg / m_seg = 3333 1/s, a chain Laplacian of up to 4 c / m) limits
  the step to about 1.3e-4 s. Measured with
  `python -m sensecpg_mj.reference.pointmass --stability`: 5 segments, 10 s of an
  open-loop travelling wave (zero action; neighbouring oscillators lag by 0.5 and
  by 1.57 rad, two copies; the grips come and go), sub-steps that divide 0.01 s.
  Unstable = a non-finite state or a speed above 1e3 m/s; the unstable runs grew
  to 1e3-1e8 m/s, the stable ones stayed at the speeds a fine step gives (the
  stiff bodies genuinely reach 10-20 m/s: k_RTTS = 3-5 N m/rad on 3 g masses).

  =====================================  ===============  =============  ========
  body                                   largest stable   unstable from  max |v|
  =====================================  ===============  =============  ========
  Table 1, flat                          1.25e-4 s        1.43e-4 s      2.1 m/s
  condition A (k_RTTS 0.7, k_seg 20)     1.25e-4 s        1.43e-4 s      5.9 m/s
  condition B (k_RTTS 3, Theta_max 1.57) 1.25e-4 s        1.43e-4 s      12.7 m/s
  ground/ceiling body (k_RTTS 5), ground 1.25e-4 s        1.43e-4 s      21.5 m/s
  the same body on the ceiling           1.25e-4 s        1.43e-4 s      21.6 m/s
  =====================================  ===============  =============  ========

  (2e-4 and 1.67e-4 blew up too; 1.11e-4, 1e-4 and 5e-5 were stable, with the
  same maximum speeds.) `DEFAULT_DT_SUB` = 6.25e-5 s, half the largest stable
  step: 160 sub-steps a control step.
* Static friction also zeroes the residual |vx| <= 1e-4 m/s of a mass it holds
  (it "sticks"); the authors' rule leaves that residual speed, a slow drift.
* F_gz (Eq. 12) is the whole z force the gripper applies to cancel the other z
  forces (the substrate's normal force does not act on a gripping segment, as in
  the authors' code), so a gripping segment at rest on the ground reads +m g and
  one on the ceiling -m g (substrate frame, positive away from the substrate).
* Eq. (14) for the head: z_head <= h(x_probe) + r_seg - eps_hampered with
  x_probe = x_head + max(eps_hampered, 2e-9 m). A head blocked at the face sits
  1e-9 m short of step_x, where h is 0, so h is looked up just ahead of it; a head
  within eps_hampered of the face and lower than the step top counts as hampered.
* `grip_z="spring"` is a variant for the validation, not the paper: a gripping
  mass's z is held by the same spring and damper as its x (what one soft MuJoCo
  weld would do) instead of being frozen.
* With `contact = False` there is no substrate at all: no contact, no friction, no
  step and no grips (held grips release at the next control step).

Limits of the model (not of the integrator): theta is measured in (-pi, pi], so a
body folded past pi sees its torque jump; and nothing keeps two masses apart, so
strong RTTS forces can crush a link. In the open-loop wave above, condition B
compressed a link to 0.014 m and the ground/ceiling body to 0.007 m (rest 0.07 m),
and the 40-segment ground/ceiling body
(k_RTTS 5) crushed links to zero length, flinging masses at 100-500 m/s whatever
the step (1.25e-4, 6.25e-5 and 3.1e-5 s all did); a link of zero length is
reported as divergence. The 40-segment Table 1 body was stable at 1.25e-4 s and
unstable at 1.43e-4 s, like the 5-segment bodies.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

import numpy as np

from sensecpg_mj.config import SEG_DAMPING, CaterpillarConfig
from sensecpg_mj.model import MAX_HEIGHT, MAX_SPEED, MAX_TRAVEL
from sensecpg_mj.task import SimulationDiverged

__all__ = [
    "PointMassModel",
    "SimulationDiverged",
    "DEFAULT_DT_SUB",
    "IMPLICIT_DT_SUB",
    "INTEGRATORS",
    "STATIC_SPEED",
]

# Functions that give the same bits in NumPy and in the compiled engine
# (`sensecpg_mj.reference.compiled`) on every CPU. NumPy's np.arctan2 and np.hypot dispatch
# to SIMD kernels on CPUs with AVX-512 that round differently from the C library in the
# last bit, and Python's math.hypot is not the C library's either, so the two engines
# parted by an ulp on such a CPU. atan2 is the C library's element by element (N - 2 calls
# a force evaluation cost little), as the compiled engine's; a length is the square root
# of the sum of squares, rounded as IEEE 754 prescribes in both (a link is 70 mm: no
# overflow for hypot to guard against).
_ATAN2 = np.frompyfunc(math.atan2, 2, 1)


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.asarray(_ATAN2(y, x), dtype=np.float64)


def _hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.sqrt(x * x + y * y)


INTEGRATORS = ("verlet", "implicit")
"""The sub-step schemes (`PointMassModel(integrator=...)`; see the module docstring)."""

LEVERS = ("paper", "link")
"""The lever arms of the TS and RTTS forces (`PointMassModel(lever=...)`)."""

DEFAULT_DT_SUB = 6.25e-5
"""Default mechanical sub-step of the explicit ("verlet") scheme, s (see the module
docstring for the measurement)."""

IMPLICIT_DT_SUB = 1.0e-3
"""Default sub-step of the "implicit" scheme, s: the largest of the convergence study's
whose gaits stay within `reference.convergence.TOLERANCE` of the explicit scheme's
(`python -m sensecpg_mj.reference.convergence`)."""

STATIC_SPEED = 1.0e-4
"""|vx| at or below which friction is static, m/s (the authors' threshold)."""

_FACE_GAP = 1.0e-9
"""How far short of step_x a blocked mass is held, m: it must stay where h = 0."""


def _diverged(step: int, rows: np.ndarray) -> SimulationDiverged:
    rows = np.asarray(rows)
    return SimulationDiverged(
        f"point-mass state became non-finite or impossible during control step {step} "
        f"(batch rows {rows.tolist()}); try a smaller dt_sub",
        step=step,
        rows=rows,
    )


def _as_bool(name: str, v) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {v!r}")
    return bool(v)


class PointMassModel:
    """P independent copies of the paper's point-mass caterpillar, vectorized over P."""

    def __init__(
        self,
        cfg: CaterpillarConfig,
        batch_size: int = 1,
        *,
        dt_sub: float | None = None,
        damping: str | None = None,
        viscous: bool = True,
        hamper_sensor: bool = False,
        grip_z: str = "frozen",
        compiled: bool = False,
        integrator: str = "verlet",
        lever: str = "paper",
    ):
        if not isinstance(cfg, CaterpillarConfig):
            raise ValueError(f"cfg must be a CaterpillarConfig, got {type(cfg).__name__}")
        if isinstance(batch_size, (bool, np.bool_)) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
        if grip_z not in ("frozen", "spring"):
            raise ValueError(f"grip_z must be 'frozen' or 'spring', got {grip_z!r}")
        self.grip_z = grip_z
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(map(repr, INTEGRATORS))}, got {integrator!r}")
        self.integrator = integrator
        """"verlet": velocity Verlet, every force explicit (the definition); "implicit": the
        velocity-linear forces (dampers, viscous friction) implicit, for large sub-steps."""
        if damping is None:
            damping = cfg.body.seg_damping
        if damping not in SEG_DAMPING:
            raise ValueError(f"damping must be one of {', '.join(map(repr, SEG_DAMPING))}, got {damping!r}")
        self.viscous = _as_bool("viscous", viscous)
        if lever not in LEVERS:
            raise ValueError(f"lever must be one of {', '.join(map(repr, LEVERS))}, got {lever!r}")
        self.lever = lever
        """"paper": F = T / (2 r_seg), the paper's (the definition); "link": T / L through the
        actual link length, as a MuJoCo hinge alone acts (`SimOptions.ts_lever`), NumPy only."""
        self.compiled = _as_bool("compiled", compiled)
        if self.compiled and lever != "paper":
            raise ValueError("the compiled kernel has the paper's lever only; use compiled=False for lever='link'")
        """Run the sub-steps in the Numba kernel (`reference.compiled`), the same equations
        to the last bit; False runs them in NumPy, the readable definition."""
        if self.compiled:
            from sensecpg_mj.reference import compiled as compiled_lib

            if not compiled_lib.available():
                raise ValueError(compiled_lib.MISSING)
        self.hamper_sensor = _as_bool("hamper_sensor", hamper_sensor)
        control_dt = cfg.sim.control_dt
        if dt_sub is None:
            dt_sub = IMPLICIT_DT_SUB if integrator == "implicit" else DEFAULT_DT_SUB
        if (
            isinstance(dt_sub, bool)
            or not isinstance(dt_sub, (int, float, np.floating))
            or not math.isfinite(dt_sub)
            or not 0.0 < dt_sub <= control_dt
        ):
            raise ValueError(f"dt_sub must be a number in (0, control_dt = {control_dt}], got {dt_sub!r}")
        n_sub = control_dt / dt_sub
        if abs(n_sub - round(n_sub)) > 1e-6 * n_sub:
            raise ValueError(
                f"dt_sub = {dt_sub!r} must divide control_dt = {control_dt!r} into a whole number of sub-steps"
            )

        self.cfg = cfg
        self.p = int(batch_size)
        self.damping = damping
        self.n_substeps = int(round(n_sub))
        self.dt_sub = control_dt / self.n_substeps
        self.control_dt = control_dt

        b, t = cfg.body, cfg.terrain
        self.n = b.n_segments
        self.n_rtts = b.n_rtts
        self.n_osc = b.n_oscillators
        self.action_size = 2 * self.n_osc
        self.n_mechanosensors = b.n_mechanosensors + int(self.hamper_sensor)
        self.ceiling = t.kind == "ceiling"
        self.on_step = t.kind == "step"

        # Hooks for validation tests.
        self._external_force = np.zeros((self.p, self.n, 2))
        self.gravity_scale = 1.0
        """Multiplies gravity; 0 disables it."""
        self.contact = True
        """False removes the substrate: no contact, friction, step or grips."""

        shape = (self.p, self.n)
        self._x, self._z = np.zeros(shape), np.zeros(shape)
        self._vx, self._vz = np.zeros(shape), np.zeros(shape)
        self._ax, self._az = np.zeros(shape), np.zeros(shape)
        self.x_grip = np.zeros(shape)
        self.z_grip = np.zeros(shape)
        self.gripping = np.zeros(shape, dtype=bool)
        self.phases = np.zeros((self.p, self.n_osc))
        self.targets = np.zeros((self.p, self.n_rtts))
        self.step_count = 0
        self.reset()

    # -- state access (substrate frame, writable) --------------------------------
    def _setter(name):  # noqa: N805 - a small property factory
        def get(self):
            return getattr(self, name)

        def put(self, value):
            arr = getattr(self, name)
            value = np.asarray(value, dtype=float)
            try:
                arr[...] = np.broadcast_to(value, arr.shape)
            except ValueError:
                raise ValueError(f"{name[1:]} must broadcast to {arr.shape}, got {value.shape}") from None

        return property(get, put, doc=f"{name[1:]} of every mass, (P, N), substrate frame.")

    x = _setter("_x")
    z = _setter("_z")
    vx = _setter("_vx")
    vz = _setter("_vz")
    del _setter

    @property
    def external_force(self) -> np.ndarray:
        """(P, N, 2) extra force (x, z in the substrate frame) on every mass; zeros by default.

        Assigning broadcasts into the array; in-place edits work too.
        """
        return self._external_force

    @external_force.setter
    def external_force(self, value) -> None:
        value = np.asarray(value, dtype=float)
        try:
            self._external_force[...] = np.broadcast_to(value, self._external_force.shape)
        except ValueError:
            raise ValueError(
                f"external_force must broadcast to {self._external_force.shape}, got {value.shape}"
            ) from None

    @property
    def time(self) -> float:
        return self.step_count * self.control_dt

    # -- reset / observe / step ---------------------------------------------------
    def reset(self, phases=None) -> None:
        """Straight body resting on the substrate, at rest; phases from the config or `phases`."""
        b = self.cfg.body
        if phases is None:
            ph = np.concatenate([np.full(self.n_rtts, b.rtts_phase0), np.full(self.n, b.gripper_phase0)])
            ph = np.broadcast_to(ph, (self.p, self.n_osc))
        else:
            ph = np.asarray(phases, dtype=float)
            if ph.shape not in ((self.n_osc,), (self.p, self.n_osc)):
                raise ValueError(f"phases must have shape ({self.n_osc},) or ({self.p}, {self.n_osc}), got {ph.shape}")
            if not np.all(np.isfinite(ph)):
                raise ValueError("phases must be finite")
            ph = np.broadcast_to(ph, (self.p, self.n_osc))
        self.phases[...] = ph
        self._x[...] = 2.0 * b.r_seg * np.arange(self.n)
        self._z[...] = b.r_seg
        self._vx[...] = 0.0
        self._vz[...] = 0.0
        self.gripping[...] = False
        self.x_grip[...] = 0.0
        self.z_grip[...] = 0.0
        self.step_count = 0
        self._set_targets_and_grips()

    def observe(self) -> dict:
        """Sensors and state at the current time (arrays are copies)."""
        on = self._on_substrate(self._x, self._z)
        _, _, fgx, fgz, _, _ = self._forces(self._x, self._z, self._vx, self._vz, on & ~self.gripping)
        theta, _ = self._angles(self._x, self._z, self._vx, self._vz)
        b = self.cfg.body
        torque = b.k_rtts * (self.targets - theta) * b.rtts_sensor_scale  # N m, or N (rtts_sensor)
        hampered = self.hampered()
        parts = [torque, fgx, fgz]  # Eq. (12)
        if self.hamper_sensor:
            parts.append(hampered[:, None].astype(float))
        return {
            "mechanosensors": np.concatenate(parts, axis=1),
            "phases": self.phases.copy(),
            "positions": self.world_positions(),
            "gripping": self.gripping.copy(),
            "touching": on | self.gripping,
            "hampered": hampered,
            "bending_angles": theta,
        }

    def step(self, action) -> None:
        """One control step with `action` = [f_cos of every oscillator, f_sin of every oscillator];
        SimulationDiverged if a copy's state becomes non-finite or impossible."""
        bad = self.advance(action)
        if bad.any():
            raise _diverged(self.step_count - 1, np.flatnonzero(bad))

    def advance(self, action) -> np.ndarray:
        """`step` without the raise: returns (P,) True where a copy's state became non-finite
        or impossible in this step (the caller freezes or drops those copies)."""
        a = self._check_action(action)
        b = self.cfg.body
        a = np.clip(a, -b.f_max, b.f_max)  # Eqs. (2)-(3)
        f_cos, f_sin = a[:, : self.n_osc], a[:, self.n_osc :]
        # Eq. (1), forward Euler once per control step.
        ph = self.phases
        self.phases = ph + self.control_dt * (b.omega + f_cos * np.cos(ph) + f_sin * np.sin(ph))
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            self._set_targets_and_grips()
            self._integrate()
        self.step_count += 1
        finite = np.isfinite(self._x) & np.isfinite(self._z) & np.isfinite(self._vx) & np.isfinite(self._vz)
        # a finite state can still be impossible: faster than any the body reaches, or out of
        # any plausible workspace (the bounds are the MuJoCo side's, model.MAX_*)
        with np.errstate(invalid="ignore"):
            impossible = (
                (_hypot(self._vx, self._vz) > MAX_SPEED)
                | (self._z > MAX_HEIGHT + 10.0 * self.cfg.body.body_length + self.cfg.body.r_seg)
                | (np.abs(self._x) > MAX_TRAVEL)
            )
        return (~finite | impossible).any(axis=1)

    def run(self, policy: Callable[[dict], np.ndarray] | np.ndarray, n_steps: int, phases=None) -> dict:
        """Reset, then run `n_steps` control steps, recording k = 0..n_steps.

        `policy` is a callable obs -> (P, A) actions, or a constant (A,) or (P, A) array.
        """
        if isinstance(n_steps, (bool, np.bool_)) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps must be a non-negative integer, got {n_steps!r}")
        if not callable(policy):
            const = np.asarray(policy, dtype=float)
            if const.shape not in ((self.action_size,), (self.p, self.action_size)):
                raise ValueError(
                    f"constant actions must have shape ({self.action_size},) or "
                    f"({self.p}, {self.action_size}), got {const.shape}"
                )
            const = np.broadcast_to(const, (self.p, self.action_size)).copy()
            policy = lambda obs: const  # noqa: E731
        self.reset(phases)
        t1 = n_steps + 1
        rec = {
            "time": np.arange(t1) * self.control_dt,
            "phases": np.zeros((t1, self.p, self.n_osc)),
            "positions": np.zeros((t1, self.p, self.n, 2)),
            "gripping": np.zeros((t1, self.p, self.n), dtype=bool),
            "touching": np.zeros((t1, self.p, self.n), dtype=bool),
            "mechanosensors": np.zeros((t1, self.p, self.n_mechanosensors)),
            "middle_x": np.zeros((t1, self.p)),
            "actions": np.zeros((n_steps, self.p, self.action_size)),
        }
        mid = self.cfg.body.middle
        for k in range(t1):
            obs = self.observe()
            for key in ("phases", "positions", "gripping", "touching", "mechanosensors"):
                rec[key][k] = obs[key]
            rec["middle_x"][k] = obs["positions"][:, mid, 0]
            if k == n_steps:
                break
            act = self._check_action(policy(obs))
            rec["actions"][k] = act
            self.step(act)
        return rec

    # -- derived quantities ----------------------------------------------------------
    def world_positions(self) -> np.ndarray:
        """(P, N, 2) positions (x, z) in world coordinates."""
        zw = self.cfg.terrain.ceiling_height - self._z if self.ceiling else self._z
        return np.stack([self._x, zw], axis=-1)

    def bending_angles(self) -> np.ndarray:
        """(P, N-2) theta_i of the interior segments; positive = arched away from the substrate."""
        return self._angles(self._x, self._z, self._vx, self._vz)[0]

    def forces(self) -> np.ndarray:
        """(P, N, 2) total force (x, z) on every mass at the current state, substrate frame.

        Includes gravity, the external force and the constraint forces (normal force,
        friction, grippers), i.e. m times the acceleration the next sub-step starts from.
        """
        on = self._on_substrate(self._x, self._z) & ~self.gripping
        fx, fz, _, _, _, _ = self._forces(self._x, self._z, self._vx, self._vz, on)
        return np.stack([fx, fz], axis=-1)

    def hampered(self) -> np.ndarray:
        """(P,) Eq. (14) for the head; False off the step and without a substrate."""
        if not (self.on_step and self.contact):
            return np.zeros(self.p, dtype=bool)
        t, r = self.cfg.terrain, self.cfg.body.r_seg
        probe = self._x[:, -1] + max(t.eps_hampered, 2.0 * _FACE_GAP)
        return self._z[:, -1] <= t.height(probe) + r - t.eps_hampered  # Eq. (14)

    # -- internals ---------------------------------------------------------------------
    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=float)
        if a.shape == (self.action_size,) and self.p == 1:
            a = a[None]
        if a.shape != (self.p, self.action_size):
            raise ValueError(
                f"action must have shape ({self.p}, {self.action_size})"
                + (f" or ({self.action_size},)" if self.p == 1 else "")
                + f", got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError("action contains non-finite values")
        return a

    def _floor(self, x: np.ndarray):
        """r_seg + h(x): the lowest z of a mass centre (a scalar off the step)."""
        r = self.cfg.body.r_seg
        if self.on_step:
            return r + self.cfg.terrain.height(x)
        return r

    def _on_substrate(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        if not self.contact:
            return np.zeros(x.shape, dtype=bool)
        return z <= self._floor(x)

    def _set_targets_and_grips(self) -> None:
        """Eq. (11) targets and the gripper rule, from the current phases and state."""
        b = self.cfg.body
        self.targets = (
            0.5 * (b.theta_max - b.theta_min) * (1.0 - np.cos(self.phases[:, : self.n_rtts])) + b.theta_min
        )  # Eq. (11)
        wants = np.sin(self.phases[:, self.n_rtts :]) <= b.theta_grip
        on = self._on_substrate(self._x, self._z)
        grip = wants & (self.gripping | on) & self.contact
        onset = grip & ~self.gripping
        self.x_grip = np.where(onset, self._x, self.x_grip)
        self.z_grip = np.where(onset, self._z, self.z_grip)
        if self.grip_z == "frozen":
            self._vz[grip] = 0.0
        self.gripping = grip
        # Targets and grips changed: the acceleration of the Verlet scheme is re-evaluated.
        self._ax, self._az = self._accelerations(self._x, self._z, self._vx, self._vz)

    def _accelerations(self, x, z, vx, vz):
        on = self._on_substrate(x, z) & ~self.gripping
        fx, fz, _, _, _, _ = self._forces(x, z, vx, vz, on)
        m = self.cfg.body.m_seg
        return fx / m, fz / m

    def _angles(self, x, z, vx, vz):
        """theta_i and dtheta_i/dt of the interior segments."""
        return self._link_angles(
            x[:, 1:] - x[:, :-1], z[:, 1:] - z[:, :-1], vx[:, 1:] - vx[:, :-1], vz[:, 1:] - vz[:, :-1]
        )

    @staticmethod
    def _link_angles(dx, dz, dvx, dvz):
        """theta and dtheta/dt from the link vectors (i -> i+1) and their rates."""
        ax, az, bx, bz = dx[:, :-1], dz[:, :-1], dx[:, 1:], dz[:, 1:]
        # theta = alpha_a - alpha_b, alpha the direction of a link: positive when the
        # chain turns clockwise (x right, z away from the substrate) at i, i.e. when
        # segment i lies above the line through its neighbours.
        theta = _atan2(az * bx - ax * bz, ax * bx + az * bz)
        len2 = dx * dx + dz * dz
        dalpha = (dx * dvz - dz * dvx) / len2  # d(alpha)/dt of every link
        return theta, dalpha[:, :-1] - dalpha[:, 1:]

    def _forces(self, x, z, vx, vz, on):
        """Total force on every mass, constraints included.

        `on`: masses on the substrate and not gripping. Returns (Fx, Fz, F_gx, F_gz,
        static, pressed), `static` flagging masses held by static friction and `pressed`
        those that the substrate pushes (a positive normal force).
        """
        b = self.cfg.body
        r = b.r_seg
        fx = self.external_force[..., 0].copy()
        fz = self.external_force[..., 1].copy()
        # Links: Kelvin-Voigt elements, rest length 2 r_seg.
        dx, dz = x[:, 1:] - x[:, :-1], z[:, 1:] - z[:, :-1]
        dvx, dvz = vx[:, 1:] - vx[:, :-1], vz[:, 1:] - vz[:, :-1]
        length = _hypot(dx, dz)
        ux, uz = dx / length, dz / length
        spring = b.k_seg * (length - 2.0 * r)
        if self.damping == "axial":
            axial = spring + b.c_seg * (dvx * ux + dvz * uz)
            lx, lz = axial * ux, axial * uz
        else:
            lx, lz = spring * ux + b.c_seg * dvx, spring * uz + b.c_seg * dvz
        fx[:, :-1] += lx
        fz[:, :-1] += lz
        fx[:, 1:] -= lx
        fz[:, 1:] -= lz
        # Bending: TS (target 0) and RTTS torques at the interior segments.
        theta, dtheta = self._link_angles(dx, dz, dvx, dvz)
        torque = -b.k_ts * theta - b.c_ts * dtheta + b.k_rtts * (self.targets - theta)
        uax, uaz, ubx, ubz = ux[:, :-1], uz[:, :-1], ux[:, 1:], uz[:, 1:]
        # -f times the counter-clockwise normal of each link on the outer masses,
        # which turns link a counter-clockwise and link b clockwise: theta grows.
        if self.lever == "paper":
            f = torque / (2.0 * r)  # F_TS = T / (2 r_seg): the lever arm is fixed to 2 r_seg
            fx[:, :-2] += f * uaz
            fz[:, :-2] -= f * uax
            fx[:, 2:] += f * ubz
            fz[:, 2:] -= f * ubx
            fx[:, 1:-1] -= f * (uaz + ubz)
            fz[:, 1:-1] += f * (uax + ubx)
        else:  # T / L, through each link's own length (a MuJoCo hinge's)
            fa, fb = torque / length[:, :-1], torque / length[:, 1:]
            fx[:, :-2] += fa * uaz
            fz[:, :-2] -= fa * uax
            fx[:, 2:] += fb * ubz
            fz[:, 2:] -= fb * ubx
            fx[:, 1:-1] -= fa * uaz + fb * ubz
            fz[:, 1:-1] += fa * uax + fb * ubx
        # Gravity, towards the substrate (away from it on the ceiling: rotated by pi).
        g = b.m_seg * b.g * self.gravity_scale
        fz += g if self.ceiling else -g
        # Grippers: x spring-damper to the grip point; the z force is cancelled.
        grip = self.gripping
        fgx = np.where(grip, -b.k_grip * (x - self.x_grip) - b.c_grip * vx, 0.0)
        if self.grip_z == "frozen":
            fgz = np.where(grip, -fz, 0.0)
            support = on
        else:  # the variant: z held by the same spring and damper as x
            fgz = np.where(grip, -b.k_grip * (z - self.z_grip) - b.c_grip * vz, 0.0)
            support = on | (grip & (z <= self._floor(x)) & self.contact)
        # Contact: the normal force cancels the force towards the substrate.
        normal = np.where(support, np.maximum(-(fz + np.where(support & grip, fgz, 0.0)), 0.0), 0.0)
        # Friction on touching, free masses (F_x is the applied force, friction not included).
        moving = np.abs(vx) > STATIC_SPEED
        dynamic = -np.sign(vx) * b.eta_dynamic * normal
        if self.viscous:
            dynamic = dynamic - b.eta_viscosity * vx
        static_lim = b.eta_static * normal
        static = np.minimum(np.maximum(-fx, -static_lim), static_lim)
        friction = np.where(on, np.where(moving, dynamic, static), 0.0)
        held = on & ~moving & (np.abs(fx) <= static_lim)
        fx = fx + friction + fgx
        fz = fz + normal + fgz
        return fx, fz, fgx, fgz, held, normal > 0.0

    def _integrate(self) -> None:
        """Velocity Verlet over one control step, with the constraints after each sub-step."""
        if self.integrator == "implicit":
            self._integrate_implicit()
            return
        if self.compiled:
            self._integrate_compiled()
            return
        b, t = self.cfg.body, self.cfg.terrain
        dt = self.dt_sub
        half_dt2 = 0.5 * dt * dt
        m = b.m_seg
        x, z, vx, vz, ax, az = self._x, self._z, self._vx, self._vz, self._ax, self._az
        grip = self.gripping
        frozen = self.grip_z == "frozen"
        contact = self.contact
        step = self.on_step and contact
        face_block_z = b.r_seg + t.step_height - t.eps_hampered
        # Overflow is silenced: divergence is detected (and named) once per control step.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for _ in range(self.n_substeps):
                xn = x + vx * dt + ax * half_dt2
                zn = z + vz * dt + az * half_dt2
                if frozen:
                    zn = np.where(grip, z, zn)  # a held z is frozen
                if step:
                    blocked = (x < t.step_x) & (xn >= t.step_x) & (zn < face_block_z)
                    if blocked.any():
                        xn = np.where(blocked, t.step_x - _FACE_GAP, xn)
                        vx = np.where(blocked, np.minimum(vx, 0.0), vx)
                else:
                    blocked = None
                if contact:
                    floor = self._floor(xn)
                    below = (zn < floor) & ~(grip & frozen)
                    zn = np.where(below, floor, zn)
                    vz = np.where(below, np.maximum(vz, 0.0), vz)
                    on = (zn <= floor) & ~grip
                else:
                    on = np.zeros(xn.shape, dtype=bool)
                fx, fz, _, _, held, _ = self._forces(xn, zn, vx, vz, on)
                ax1, az1 = fx / m, fz / m
                vx = vx + (ax + ax1) * (0.5 * dt)
                vz = vz + (az + az1) * (0.5 * dt)
                # Velocity constraints: held z, substrate, face, static friction.
                if frozen:
                    vz = np.where(grip, 0.0, np.where(on, np.maximum(vz, 0.0), vz))
                else:
                    vz = np.where(on | (grip & (zn <= floor)), np.maximum(vz, 0.0), vz) if contact else vz
                if blocked is not None:
                    vx = np.where(blocked, np.minimum(vx, 0.0), vx)
                vx = np.where(held, 0.0, vx)
                x, z, ax, az = xn, zn, ax1, az1
        self._x[...] = x
        self._z[...] = z
        self._vx[...] = vx
        self._vz[...] = vz
        self._ax, self._az = ax, az

    def _damping_jacobian(self, x, z, on, vx):
        """dF/dv of the forces linear in the velocities, (P, 2N, 2N), dofs interleaved
        (x_0, z_0, x_1, ...): the link dampers c_seg, the TS dampers c_TS, the grip dampers
        c_grip and the viscous friction of sliding masses. Every other force is taken at
        the sub-step's start velocity."""
        b = self.cfg.body
        p, n = x.shape
        jac = np.zeros((p, n, 2, n, 2))
        dx, dz = x[:, 1:] - x[:, :-1], z[:, 1:] - z[:, :-1]
        length = _hypot(dx, dz)
        ux, uz = dx / length, dz / length
        u = np.stack([ux, uz], axis=-1)  # (P, N-1, 2)

        def add(i, j, block):  # block (P, K, 2, 2) onto the mass pairs (i[k], j[k])
            jac[:, i, :, j, :] += np.moveaxis(block, 1, 0)

        # Links: F_i = c_seg (u u^T or I) (v_{i+1} - v_i), F_{i+1} = -F_i.
        if self.damping == "axial":
            link = b.c_seg * u[..., :, None] * u[..., None, :]
        else:
            link = np.broadcast_to(b.c_seg * np.eye(2), (p, n - 1, 2, 2))
        lo, hi = np.arange(n - 1), np.arange(1, n)
        add(lo, lo, -link)
        add(hi, hi, -link)
        add(lo, hi, link)
        add(hi, lo, link)
        # TS dampers: F = -(c_TS / 2 r_seg) g (h . v), dtheta/dt = h . v over masses j..j+2,
        # h = (-w_a, w_a + w_b, -w_b), w = normal / length; g = (-n_a, n_a + n_b, -n_b).
        if n > 2:
            nrm = np.stack([-uz, ux], axis=-1)  # counter-clockwise normals of the links
            w = nrm / length[..., None]
            na, nb, wa, wb = nrm[:, :-1], nrm[:, 1:], w[:, :-1], w[:, 1:]
            g = (-na, na + nb, -nb)
            h = (-wa, wa + wb, -wb)
            scale = -b.c_ts / (2.0 * b.r_seg)
            base = np.arange(n - 2)
            for a in range(3):
                for c in range(3):
                    add(base + a, base + c, scale * g[a][..., :, None] * h[c][..., None, :])
        jac = jac.reshape(p, 2 * n, 2 * n)
        grip = self.gripping
        xdof = 2 * np.arange(n)
        jac[:, xdof, xdof] -= np.where(grip, b.c_grip, 0.0)
        if self.grip_z == "spring":
            jac[:, xdof + 1, xdof + 1] -= np.where(grip, b.c_grip, 0.0)
        if self.viscous:
            sliding = on & (np.abs(vx) > STATIC_SPEED)
            jac[:, xdof, xdof] -= np.where(sliding, b.eta_viscosity, 0.0)
        return jac

    def _integrate_implicit(self) -> None:
        """Semi-implicit Euler over one control step: each sub-step solves
        (m I - dt dF/dv) dv = dt F(x, v) for the velocity change, with the held
        velocities (a frozen grip's vz, a static-friction hold's vx) fixed at zero, then
        moves the masses by dt v and applies the position constraints."""
        if self.compiled:
            self._integrate_implicit_compiled()
            return
        b, t = self.cfg.body, self.cfg.terrain
        dt, m = self.dt_sub, b.m_seg
        x, z, vx, vz = self._x.copy(), self._z.copy(), self._vx.copy(), self._vz.copy()
        p, n = x.shape
        grip = self.gripping
        frozen = self.grip_z == "frozen"
        contact = self.contact
        step = self.on_step and contact
        face_block_z = b.r_seg + t.step_height - t.eps_hampered
        eye = np.eye(2 * n)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for _ in range(self.n_substeps):
                on = self._on_substrate(x, z) & ~grip
                fx, fz, _, _, held, pressed = self._forces(x, z, vx, vz, on)
                a = m * eye - dt * self._damping_jacobian(x, z, on, vx)
                rhs = dt * np.stack([fx, fz], axis=-1).reshape(p, 2 * n)
                v = np.stack([vx, vz], axis=-1).reshape(p, 2 * n)
                # Velocities the constraints hold: a static-friction hold's vx and a frozen
                # grip's vz go to zero; the vz of a mass that the substrate pushes, and the vx
                # of one that the step's face stops, keep their values (the constraint force
                # takes up the dampers' change, as the explicit rules' do).
                at_face = (x == t.step_x - _FACE_GAP) & (z < face_block_z) & (fx > 0.0) if step else held & False
                fixed = np.stack([held | at_face, (grip & frozen) | pressed], axis=-1).reshape(p, 2 * n)
                target = np.stack([np.where(held, -vx, 0.0), np.where(grip & frozen, -vz, 0.0)], axis=-1)
                target = target.reshape(p, 2 * n)
                a = np.where(fixed[:, :, None], eye, a)
                rhs = np.where(fixed, target, rhs)
                v = v + np.linalg.solve(a, rhs[..., None])[..., 0]
                vx, vz = v[:, 0::2].copy(), v[:, 1::2].copy()
                # Velocity constraint: the substrate.
                if contact:
                    vz = np.where(on | (grip & ~frozen & (z <= self._floor(x))), np.maximum(vz, 0.0), vz)
                xn, zn = x + dt * vx, z + dt * vz
                if frozen:
                    zn = np.where(grip, z, zn)
                if step:
                    blocked = (x < t.step_x) & (xn >= t.step_x) & (zn < face_block_z)
                    xn = np.where(blocked, t.step_x - _FACE_GAP, xn)
                    vx = np.where(blocked, np.minimum(vx, 0.0), vx)
                if contact:
                    floor = self._floor(xn)
                    below = (zn < floor) & ~(grip & frozen)
                    zn = np.where(below, floor, zn)
                    vz = np.where(below, np.maximum(vz, 0.0), vz)
                x, z = xn, zn
        self._x[...], self._z[...], self._vx[...], self._vz[...] = x, z, vx, vz

    def _kernel_parameters(self):
        """The float parameters and flags of the compiled kernels (`reference.compiled`)."""
        from sensecpg_mj.reference import compiled as C

        b, t = self.cfg.body, self.cfg.terrain
        par = np.zeros(C.N_PAR)
        par[C.K_SEG], par[C.C_SEG], par[C.R_SEG] = b.k_seg, b.c_seg, b.r_seg
        par[C.K_TS], par[C.C_TS], par[C.K_RTTS] = b.k_ts, b.c_ts, b.k_rtts
        par[C.GRAVITY] = b.m_seg * b.g * self.gravity_scale
        par[C.K_GRIP], par[C.C_GRIP] = b.k_grip, b.c_grip
        par[C.ETA_DYNAMIC], par[C.ETA_STATIC], par[C.ETA_VISCOSITY] = b.eta_dynamic, b.eta_static, b.eta_viscosity
        par[C.MASS], par[C.STEP_X], par[C.STEP_HEIGHT] = b.m_seg, t.step_x, t.step_height
        par[C.FACE_BLOCK_Z] = b.r_seg + t.step_height - t.eps_hampered
        par[C.FACE_GAP], par[C.STATIC_SPEED], par[C.DT] = _FACE_GAP, STATIC_SPEED, self.dt_sub
        flags = np.zeros(C.N_FLAGS, dtype=np.bool_)
        flags[C.AXIAL], flags[C.CEILING] = self.damping == "axial", self.ceiling
        flags[C.FROZEN], flags[C.CONTACT] = self.grip_z == "frozen", self.contact
        flags[C.ON_STEP], flags[C.VISCOUS] = self.on_step, self.viscous
        return par, flags

    def _kernel_inputs(self):
        """The grips, targets and external force as the kernels take them."""
        return (
            np.ascontiguousarray(self.x_grip, dtype=float),
            np.ascontiguousarray(self.z_grip, dtype=float),
            np.ascontiguousarray(self.gripping),
            np.ascontiguousarray(self.targets, dtype=float),
            self._external_force,
        )

    def _integrate_compiled(self) -> None:
        """`_integrate` in the Numba kernel, in place on the state arrays."""
        from sensecpg_mj.reference import compiled as C

        par, flags = self._kernel_parameters()
        self._ax = np.ascontiguousarray(self._ax, dtype=float)
        self._az = np.ascontiguousarray(self._az, dtype=float)
        state = (self._x, self._z, self._vx, self._vz, self._ax, self._az)
        C.integrate(*state, *self._kernel_inputs(), par, flags, self.n_substeps)

    def _integrate_implicit_compiled(self) -> None:
        """`_integrate_implicit` in the Numba kernel, in place on the state arrays."""
        from sensecpg_mj.reference import compiled as C

        par, flags = self._kernel_parameters()
        state = (self._x, self._z, self._vx, self._vz)
        C.integrate_implicit(*state, *self._kernel_inputs(), par, flags, self.n_substeps)


# -- stability measurement -----------------------------------------------------------------
def _wave_phases(cfg: CaterpillarConfig, lag: float) -> np.ndarray:
    b = cfg.body
    rtts = b.rtts_phase0 - lag * np.arange(1, b.n_segments - 1)
    grip = b.gripper_phase0 - lag * np.arange(b.n_segments)
    return np.concatenate([rtts, grip])


def stability_run(
    cfg: CaterpillarConfig,
    dt_sub: float,
    seconds: float = 10.0,
    lags=(0.5, 1.57),
    blowup_speed: float = 1.0e3,
    **kwargs,
) -> tuple[bool, float]:
    """Run an open-loop travelling wave (zero action) for `seconds`.

    Returns (stable, the largest speed seen). Unstable = non-finite or faster than
    `blowup_speed`, far above what the bodies reach when integrated finely (the
    stiff bodies B and ground/ceiling genuinely reach 10-40 m/s: k_RTTS = 3-5 on
    3 g masses stores joules).
    """
    model = PointMassModel(cfg, len(lags), dt_sub=dt_sub, **kwargs)
    model.reset(np.stack([_wave_phases(cfg, lag) for lag in lags]))
    zero = np.zeros((len(lags), model.action_size))
    vmax = 0.0
    try:
        for _ in range(int(round(seconds / model.control_dt))):
            model.step(zero)
            vmax = max(vmax, float(np.max(np.hypot(model.vx, model.vz))))
            if vmax > blowup_speed:
                return False, vmax
    except FloatingPointError:
        return False, math.inf
    return True, vmax


def _stability_scan(seconds: float) -> None:
    from sensecpg_mj import config as config_lib

    cases = [
        ("table1 flat", config_lib.CaterpillarConfig(body=config_lib.table1())),
        ("condition A", config_lib.CaterpillarConfig(body=config_lib.condition_a())),
        ("condition B", config_lib.CaterpillarConfig(body=config_lib.condition_b())),
        ("ground body", config_lib.CaterpillarConfig(body=config_lib.ground_ceiling())),
        (
            "ceiling body",
            config_lib.CaterpillarConfig(body=config_lib.ground_ceiling(), terrain=config_lib.Terrain(kind="ceiling")),
        ),
    ]
    divisors = [50, 60, 70, 80, 90, 100, 200]
    for name, cfg in cases:
        results = []
        for n in divisors:
            dt = cfg.sim.control_dt / n
            ok, vmax = stability_run(cfg, dt, seconds)
            results.append(f"{dt:.3e}:{'ok' if ok else 'BLOWS UP'}(vmax {vmax:.3g})")
        print(f"{name:14s} " + "  ".join(results), flush=True)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stability", action="store_true", help="measure the largest stable dt_sub")
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    if args.stability:
        _stability_scan(args.seconds)
    else:
        parser.print_help()
