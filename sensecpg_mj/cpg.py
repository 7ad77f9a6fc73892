"""The CPG, the grippers and the mechanosensors, vectorized over P copies.

This is the one implementation of the paper's controller-side rules. The single
dm_control environment uses it with P = 1 and the population engine with P
copies, so the two run exactly the same arithmetic.

* Eq. (1): active rotators, phi_dot = omega + f_cos cos(phi) + f_sin sin(phi),
  integrated by forward Euler once per control step (0.01 s).
* Eq. (11): the RTTS target angle of an interior segment follows its phase.
* The gripper rule: a gripper holds while sin(phi_grip) <= theta_grip, and it can
  only begin to hold while its segment is on the substrate.
* Eq. (12): the mechanosensors, RTTS torques then gripper x then z tensions.
* Eq. (14): the head's "hampered" flag on the step.

Oscillators are ordered RTTS 1..N-2, then grippers 0..N-1; an action is
[f_cos of every oscillator, then f_sin of every oscillator].

Timing within a control step k (t_k = k * 0.01 s):
1. `observe` reads the sensors. The drivers run mj_forward at t_k after the physics
   (the engine through `batch.step(stage=mjSTAGE_ACC)`, the suite in `after_step`),
   so forces, contacts and positions describe t_k under the commands that led there,
   as the paper's simulator reads them. (mj_step alone leaves them at the start of its
   last substep, a latency of one timestep that made closed-loop gaits depend on the
   timestep: docs/DECISIONS.md, "The CPG, timing and sensors".)
2. the policy maps the observation to an action;
3. `apply` integrates Eq. (1) to phi_{k+1}, sets the RTTS targets from phi_{k+1},
   decides the grips from phi_{k+1} and the contacts of step 1, and moves the
   anchor of every new grip to its segment's current position (MuJoCo's kinematics
   of the current qpos, so a new grip starts with no spring force);
4. physics advances to t_{k+1}.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import mujoco
import numpy as np

from sensecpg_mj.config import CaterpillarConfig
from sensecpg_mj.layout import Layout
from sensecpg_mj.lever import PaperLever
from sensecpg_mj.model import HOLD_LENGTH

TOP_DEPTH = 4.0e-3
"""m: past step_x, a centre more than this below the top's resting height is against the
face, not on the top. The face blocks centres up to eps_hampered (1 mm) below the top
(`model.STEP_RAMP`), and a segment landing on the top sinks about v tc / 2 into its contact
(1 mm at 1 m/s with 2 ms contacts); 4 mm covers both. Before 0.2.3 the line was half the
step's height, so a head pushed up the face from 40 mm counted as on the top and could grip
it (docs/DECISIONS.md, "The step in centre space")."""
COULOMB_SLIP_SPEED = 1.0e-4
"""m/s: under SimOptions.coulomb "tendon", a segment slower than this at a control step is
at rest, and its friction's limit is eta_static N; faster, eta_dynamic N (the reference's
static friction below the same speed, `reference.STATIC_SPEED`)."""
HAMPER_LOOKAHEAD = 1.0e-3
"""How far ahead of the head Eq. (14)'s step height is looked up, m: MuJoCo's contact keeps
a centre blocked at the face just short of step_x, where h is 0."""

__all__ = ["IO", "CPG", "Observation", "action_size", "sensor_names"]


def action_size(cfg: CaterpillarConfig) -> int:
    """2 (N-2 + N): f_cos then f_sin for every oscillator; 16 for 5 segments."""
    return 2 * cfg.body.n_oscillators


def sensor_names(cfg: CaterpillarConfig, hamper: bool = False) -> list[str]:
    """Labels of the mechanosensors in Eq. (12) order, as the paper writes them."""
    n = cfg.body.n_segments
    labels = [f"T_s{i}" for i in range(1, n - 1)]
    labels += [f"F_gx{j}" for j in range(n)] + [f"F_gz{j}" for j in range(n)]
    return labels + (["H"] if hamper else [])


class IO(Protocol):
    """The MuJoCo arrays the CPG reads and writes, each with a leading batch axis P.

    `sensecpg_mj.runtime.IO` provides them: a `mujoco.batch.Batch` through `bind`, a single
    MjData through `data.field[None]` views.
    """

    qpos: np.ndarray  # (P, nq), read
    qvel: np.ndarray  # (P, nv), read
    ctrl: np.ndarray  # (P, nu), written
    eq_active: np.ndarray  # (P, neq), written
    mocap_pos: np.ndarray  # (P, nmocap, 3), written
    qfrc_applied: np.ndarray  # (P, nv), written (the paper's lever, SimOptions.ts_lever)
    xpos: np.ndarray  # (P, nbody, 3), read (derived)
    actuator_force: np.ndarray  # (P, nu), read (derived)
    actuator_velocity: np.ndarray  # (P, nu), read (derived)
    sensordata: np.ndarray  # (P, nsensordata), read (derived)
    tendon_frictionloss: np.ndarray | None  # (P, ntendon), written (SimOptions.coulomb "tendon")


@dataclasses.dataclass
class Observation:
    """What the CPG measures at a control step, each with a leading batch axis."""

    mechanosensors: np.ndarray  # (P, M) Eq. (12), plus the hamper flag if the task has one
    phases: np.ndarray  # (P, n_osc) oscillator phases, unwrapped
    positions: np.ndarray  # (P, N, 2) segment centres (x, z), world frame
    gripping: np.ndarray  # (P, N) bool
    touching: np.ndarray  # (P, N) bool: on the substrate
    hampered: np.ndarray  # (P,) bool: Eq. (14) for the head (False off the step)
    copies: np.ndarray  # (P,) which copies of a population these rows are
    bending_angles: np.ndarray  # (P, N-2) bending angle of interior segments 1..N-2 (positive = bending)


class CPG:
    """Oscillators, grippers and sensors of P caterpillars sharing one model."""

    def __init__(
        self,
        cfg: CaterpillarConfig,
        layout: Layout,
        batch_size: int = 1,
        hamper_sensor: bool = False,
        copies: np.ndarray | None = None,
    ):
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.copies = np.arange(batch_size) if copies is None else np.asarray(copies)
        if self.copies.shape != (batch_size,):
            raise ValueError(f"copies must have shape ({batch_size},), got {self.copies.shape}")
        self.cfg = cfg
        self.layout = layout
        self.p = batch_size
        self.hamper_sensor = hamper_sensor
        b, t = cfg.body, cfg.terrain
        self.n = b.n_segments
        self.n_rtts = b.n_rtts
        self.n_osc = b.n_oscillators
        self.dt = cfg.sim.control_dt
        self._sign = layout.sign
        self._tol = cfg.sim.touch_tolerance
        self._land = cfg.sim.landing_tolerance
        self._r = b.r_seg
        self._step = t.kind == "step"
        self._z_rest = t.ceiling_height - b.r_seg if t.kind == "ceiling" else b.r_seg
        self.phases = np.zeros((self.p, self.n_osc))
        self.gripping = np.zeros((self.p, self.n), dtype=bool)
        self.anchors = np.zeros((self.p, self.n, 2))
        self.touching = np.zeros((self.p, self.n), dtype=bool)
        self._from_hold = np.zeros((self.p, self.n), dtype=bool)  # held, or released and settling
        self._grip_anywhere = cfg.sim.grip_start == "touching"
        self._grip_tol = cfg.sim.grip_tolerance
        self._may_grip = np.zeros((self.p, self.n), dtype=bool)
        self._cos = np.ones((self.p, self.n_osc))
        self._sin = np.zeros((self.p, self.n_osc))
        # Indices into the MuJoCo arrays; slices where they are contiguous, because this
        # runs every control step and a slice is a view (docs: the benchmark).
        self._seg_bodies = layout.segment_body
        self._bend_qpos = _index(layout.bend_qpos)
        self._rtts_act = _index(layout.rtts_actuator)
        self._rtts_scale = cfg.body.rtts_sensor_scale
        self._dx = _index(layout.damper_x)
        # SimOptions.coulomb "tendon": the z of each segment's contact force, its friction tendon
        self._normal_z = None if layout.normal_sensor is None else layout.normal_sensor + 2
        self._friction = None if layout.friction_tendon is None else _index(layout.friction_tendon)
        self._grip_eq = _index(layout.grip_eq)
        self._hold_eq = _index(layout.hold_eq)
        self._sx = np.stack([layout.grip_sensor, layout.hold_sensor])  # x of both forces
        self._sz = self._sx + 2  # z of both forces
        # the generator writes each segment's two force sensors next to each other
        self._sensors_grouped = bool(
            np.array_equal(layout.grip_sensor, 6 * np.arange(self.n))
            and np.array_equal(layout.hold_sensor, layout.grip_sensor + 3)
        )
        self._hold_offset = self._sign * HOLD_LENGTH
        self._grip_ahead = HOLD_LENGTH if cfg.sim.grip_constraint == "tendon" else 0.0
        self._az = layout.acceleration_sensor + 2  # z of each segment's accelerometer
        self._m, self._g = b.m_seg, b.g
        self._n_sensors = b.n_mechanosensors + int(hamper_sensor)
        # Eq. (11) as theta_tar = c0 - c1 cos(phi), and Eq. (1)'s omega dt
        self._c1 = 0.5 * (b.theta_max - b.theta_min)
        self._c0 = b.theta_min + self._c1
        self._omega_dt = b.omega * self.dt
        if layout.model is None:
            raise ValueError("the CPG needs a Layout made by Layout.from_model")
        self._kin = mujoco.MjData(layout.model)  # scratch data for the kinematics of new grips
        self._mocap = layout.anchor_mocap
        self._hold_mocap = layout.hold_mocap
        # the paper's lever arm 2 r_seg on the bending hinges (SimOptions.ts_lever)
        self._lever = PaperLever(layout) if cfg.sim.ts_lever == "paper" else None

    # -- action -----------------------------------------------------------------
    def check_action(self, action: np.ndarray) -> np.ndarray:
        """Validated, clipped (P, 2 n_osc) float array. Out-of-bounds values are clipped
        to [-f_max, f_max], as Eqs. (2)-(3) clip the feedback; a wrong shape or a
        non-finite value raises ValueError."""
        a = np.asarray(action, dtype=float)
        want = (self.p, 2 * self.n_osc)
        if a.shape != want:
            if self.p == 1 and a.shape == want[1:]:
                a = a[None]
            else:
                raise ValueError(
                    f"action has shape {a.shape}, expected {want[1:] if self.p == 1 else want}: "
                    f"[f_cos, f_sin] of the {self.n_osc} oscillators (RTTS 1..{self.n - 2}, "
                    f"then grippers 0..{self.n - 1})"
                )
        f = self.cfg.body.f_max
        a = np.minimum(np.maximum(a, -f), f)  # np.clip, without its overhead
        if math.isnan(a.sum()):  # one reduction: clipping has made every other value finite
            raise ValueError("action contains NaN values")
        return a

    # -- episode ----------------------------------------------------------------
    def reset(self, io: IO, phases: np.ndarray | None = None, rows: np.ndarray | None = None) -> None:
        """Start an episode: initial phases, then targets and grips as `apply` sets them; of
        every copy, or of the copies where the (P,) bool `rows` is True (the others keep
        their phases and grips, and their commands are rewritten by the next `apply`).

        `io` must hold the initial state with its derived fields computed (mj_forward).
        """
        b = self.cfg.body
        if phases is None:
            phases = np.concatenate([np.full(self.n_rtts, b.rtts_phase0), np.full(self.n, b.gripper_phase0)])
        phases = np.broadcast_to(np.asarray(phases, dtype=float), (self.p, self.n_osc))
        if not np.all(np.isfinite(phases)):
            raise ValueError("initial phases must be finite")
        if rows is None:
            self.phases = phases.copy()
            self.gripping[:] = False
            self.touching[:] = False
            self._from_hold[:] = False
            self.anchors[:] = 0.0
        else:
            rows = np.asarray(rows, dtype=bool)
            self.phases[rows] = phases[rows]
            self.gripping[rows] = False
            self.touching[rows] = False
            self._from_hold[rows] = False
            self.anchors[rows] = 0.0
        self._update_touching(io)
        self._drive(io, rows)

    def observe(self, io: IO) -> Observation:
        """Read the sensors (see the module docstring for their timing)."""
        pos = io.xpos[:, self._seg_bodies, ::2]  # (x, z): a view of the gathered rows
        touching = self._update_touching(io, pos)
        torque = io.actuator_force[:, self._rtts_act]  # k_RTTS (theta_tar - theta)
        # Gripper tension (Eq. 12). In x, the force the gripper exerts on its segment: its
        # equalities' (measured at their anchors) and its damper's, -k_grip (x - x_grip) -
        # c_grip xdot. In z, the force that cancels the segment's other z forces, as the paper
        # freezes z: the hold's force less m a_z, which is zero while the hold keeps z still
        # and removes the segment's own inertia while the hold settles (a grip's onset). z is
        # measured along the substrate normal, from the substrate to the body.
        sd = io.sensordata
        if self._sensors_grouped:  # strided views: grip x, hold x, grip z, hold z
            fx, fz = (
                sd[:, 0 : 6 * self.n : 6] + sd[:, 3 : 6 * self.n : 6],
                sd[:, 2 : 6 * self.n : 6] + sd[:, 5 : 6 * self.n : 6],
            )
        else:
            fx, fz = sd[:, self._sx[0]] + sd[:, self._sx[1]], sd[:, self._sz[0]] + sd[:, self._sz[1]]
        # m a_z = m (accelerometer z - g): the accelerometer reads a - gravity
        fz = fz - self._m * (sd[:, self._az] - self._g)
        hampered = self._hampered(pos)
        # Eq. (12), with the hamper flag last when the task has one
        ms = np.empty((self.p, self._n_sensors))
        nr, n = self.n_rtts, self.n
        np.multiply(torque, self._rtts_scale, out=ms[:, :nr])  # N m, or N (rtts_sensor)
        gx, gz = ms[:, nr : nr + n], ms[:, nr + n : nr + 2 * n]
        np.add(fx, io.actuator_force[:, self._dx], out=gx)
        gx *= self.gripping
        np.multiply(fz, self.gripping, out=gz)
        if self._sign < 0:
            gz *= -1.0
        if self.hamper_sensor:
            ms[:, -1] = hampered
        return Observation(
            mechanosensors=ms,
            phases=self.phases.copy(),
            positions=pos,
            gripping=self.gripping.copy(),
            touching=touching,
            hampered=hampered,
            copies=self.copies,
            bending_angles=io.qpos[:, self._bend_qpos],
        )

    def apply(self, io: IO, action: np.ndarray) -> None:
        """Advance the oscillators with `action` and write the actuator targets and grips."""
        a = self.check_action(action)
        # Eq. (1), forward Euler over one control step; cos/sin of phi_k are cached.
        dphi = a[:, : self.n_osc] * self._cos
        dphi += a[:, self.n_osc :] * self._sin
        dphi *= self.dt
        dphi += self._omega_dt
        self.phases += dphi
        self._drive(io)

    # -- internals --------------------------------------------------------------
    def _drive(self, io: IO, rows: np.ndarray | None = None) -> None:
        b = self.cfg.body
        np.cos(self.phases, out=self._cos)
        np.sin(self.phases, out=self._sin)
        # Eq. (11) on the RTTS phases.
        io.ctrl[:, self._rtts_act] = self._c0 - self._c1 * self._cos[:, : self.n_rtts]
        # The gripper rule. A grip can begin only on the substrate (its contact, or a
        # segment just released: `_may_grip`); once held, the paper freezes the segment's
        # z, so it stays on the substrate until release.
        wants = self._sin[:, self.n_rtts :] <= b.theta_grip
        grip = wants & (self.gripping | self._may_grip)
        if rows is not None:  # a reset of some copies: the others keep their grips
            grip = np.where(rows[:, None], grip, self.gripping)
        onset = grip > self.gripping
        if onset.any():
            self._anchor(io, onset)
        self.gripping = grip
        io.eq_active[:, self._grip_eq] = grip
        io.eq_active[:, self._hold_eq] = grip
        # The x damper: the gripper's c_grip, or viscous friction on a touching free segment.
        damping = self.touching * b.eta_viscosity
        damping[grip] = b.c_grip
        io.ctrl[:, self._dx] = damping
        if self._friction is not None:  # its Coulomb friction (SimOptions.coulomb "tendon")
            limit = np.where(self.touching & ~grip, self._coulomb_limit(io), 0.0)
            if rows is not None:  # a reset of some copies: the others keep their limits
                limit = np.where(rows[:, None], limit, io.tendon_frictionloss[:, self._friction])
            io.tendon_frictionloss[:, self._friction] = limit
        if self._lever is not None:  # from the state and the targets just written
            self._lever.apply(io, rows)

    def _coulomb_limit(self, io: IO) -> np.ndarray:
        """(P, N) the paper's Coulomb friction at t_k, as the limit of each segment's dry
        friction: eta_dynamic N on a sliding segment, eta_static N on one at rest (slower than
        COULOMB_SLIP_SPEED). N is the z force of its contact, the substrate's normal force (the
        frictionless face pushes in x)."""
        b = self.cfg.body
        normal = np.abs(io.sensordata[:, self._normal_z])
        sliding = np.abs(io.actuator_velocity[:, self._dx]) > COULOMB_SLIP_SPEED
        return np.where(sliding, b.eta_dynamic, b.eta_static) * normal

    def _anchor(self, io: IO, onset: np.ndarray) -> None:
        """Anchor each new grip where its segment is now, so the grip starts with no
        force; the z hold's anchor goes below (above on the ceiling) by its length.

        The positions come from MuJoCo's own kinematics of the current qpos, run on a
        scratch MjData for just the copies that start a grip (a few microseconds each,
        against tens for the vectorized NumPy kinematics, which do not shrink with P).
        """
        kin, model, bodies = self._kin, self.layout.model, self._seg_bodies
        for r in np.flatnonzero(onset.any(axis=1)):
            kin.qpos[:] = io.qpos[r]
            mujoco.mj_kinematics(model, kin)
            segs = np.flatnonzero(onset[r])
            now = kin.xpos[bodies[segs]]
            # The hold is the only z constraint of a gripping segment: its anchors sit
            # hold_clearance off the substrate's surface (in centre space), so the segment
            # is lifted off its soft contact, which then neither fights the hold nor gives
            # friction (docs/DECISIONS.md, "The gripper").
            clearance = self.cfg.sim.hold_clearance
            if clearance is not None:  # None: where the segment is (0.1's fight; a negative control)
                now[:, 2] = self._z_rest_at(now[:, 0], now[:, 2]) + self._sign * clearance
            self.anchors[r, segs] = now[:, ::2]
            hold = now.copy()
            now[:, 0] += self._grip_ahead  # the x spring's anchor (ahead of it for the tendon)
            io.mocap_pos[r, self._mocap[segs]] = now
            hold[:, 2] -= self._hold_offset
            io.mocap_pos[r, self._hold_mocap[segs]] = hold

    def _z_rest_at(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The z at which a segment centre at (x, z) rests on the surface it is at: r_seg on
        the ground, h + r_seg on the step's top. Past step_x a centre may be against the face
        (pressed a fraction of a millimetre into it, by MuJoCo's soft contact) or on the top.
        It is on the top from `TOP_DEPTH` below the top's resting height up; lower, it is
        against the face, and its height is measured from the ground, so a head blocked at
        the face is on the ground at the foot of the face and on no substrate above it, as
        the paper's head blocked just short of step_x is."""
        if self._step:
            h = self.cfg.terrain.height(x)
            top = h + self._z_rest
            # the rule of before 0.2.3 (`_update_touching`) took the nearer of the two heights
            line = self._z_rest + 0.5 * h if self._land >= self._tol else top - TOP_DEPTH
            return np.where((h > 0) & (z < line), self._z_rest, top)
        return np.full(np.shape(x), self._z_rest)

    def _update_touching(self, io: IO, pos: np.ndarray | None = None) -> np.ndarray:
        """On the substrate (the paper's z <= r_seg + h(x)): a segment whose contact has
        begun, its centre within landing_tolerance (0) of its resting height, or a gripping
        one; it stays on while it is within touch_tolerance of that height. A grip can begin
        only on the contact or on a segment just released (`SimOptions.grip_start`). A landing
        tolerance of touch_tolerance is the rule of before 0.2.3: on the substrate within that
        band, gripping or not."""
        if pos is None:
            pos = io.xpos[:, self._seg_bodies, ::2]
        z = pos[..., 1]
        if self._step:
            height = z - self._z_rest_at(pos[..., 0], z)
        elif self._sign > 0:
            height = z - self._z_rest
        else:  # the ceiling: the substrate is above
            height = self._z_rest - z
        if self._land >= self._tol:  # the single band of before 0.2.3, exactly
            self.touching = self._may_grip = height <= self._tol
            return self.touching
        contact = height <= self._land
        self.touching = self.gripping | contact | (self.touching & (height <= self._tol))
        # where a grip can begin (SimOptions.grip_start): on the contact, or on a segment its
        # gripper has just released, settling from the hold's clearance within the band
        released = self._from_hold & ~self.gripping & ~contact & (height <= self._tol)
        self._from_hold = self.gripping | released
        settled = height <= self._land + self._grip_tol  # on its contact, within its give
        self._may_grip = self.touching if self._grip_anywhere else (self.gripping | settled | released)
        return self.touching

    def _hampered(self, pos: np.ndarray) -> np.ndarray:
        if not self._step:
            return np.zeros(self.p, dtype=bool)
        t = self.cfg.terrain
        x, z = pos[:, -1, 0], pos[:, -1, 1]
        # Eq. (14) for the head. MuJoCo's contact keeps a blocked centre just short of
        # step_x, so h is looked up HAMPER_LOOKAHEAD ahead.
        return z <= t.height(x + HAMPER_LOOKAHEAD) + self._r - t.eps_hampered


def _index(ids: np.ndarray):
    """ids as a slice when they are a contiguous increasing run, else as they are."""
    ids = np.asarray(ids)
    if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)):
        return slice(int(ids[0]), int(ids[0]) + ids.size)
    return ids
