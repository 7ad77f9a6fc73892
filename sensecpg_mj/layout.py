"""Where each quantity of the caterpillar lives in a compiled MuJoCo model.

`Layout` resolves the generated names (see `sensecpg_mj.model`) to indices once,
so that the batched CPG code can read and write MuJoCo arrays with plain NumPy
indexing, and `segment_positions` is the planar forward kinematics of the chain,
vectorized over a leading batch axis.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from sensecpg_mj.config import CaterpillarConfig
from sensecpg_mj.model import Names, substrate_sign

__all__ = ["Layout"]


@dataclasses.dataclass(frozen=True)
class Layout:
    n: int
    middle: int
    sign: float
    """+1 when the substrate is below, -1 on the ceiling (see model.substrate_sign)."""
    link_rest: float
    """2 r_seg."""
    segment_body: np.ndarray
    """(N,) body id of segment i."""
    rtts_actuator: np.ndarray
    """(N-2,) actuator id of the RTTS of interior segment 1..N-2."""
    damper_x: np.ndarray
    """(N,) actuator id of segment i's x damper (viscous friction, grip damping)."""
    grip_eq: np.ndarray
    """(N,) equality id of gripper i's x spring (connect or weld)."""
    hold_eq: np.ndarray
    """(N,) equality id of gripper i's z hold (tendon)."""
    anchor_mocap: np.ndarray
    """(N,) mocap index of gripper i's anchor."""
    hold_mocap: np.ndarray
    """(N,) mocap index of the anchor of gripper i's z hold."""
    grip_sensor: np.ndarray
    """(N,) sensordata address of the force on gripper i's anchor (x, y, z, world frame)."""
    hold_sensor: np.ndarray
    """(N,) sensordata address of the force on the anchor of gripper i's z hold."""
    acceleration_sensor: np.ndarray
    """(N,) sensordata address of segment i's acceleration (world frame, an accelerometer's:
    its coordinate acceleration minus gravity)."""
    normal_sensor: np.ndarray | None
    """(N,) sensordata address of the net contact force on segment i (x, y, z, world frame),
    where SimOptions.coulomb is "tendon"; else None."""
    friction_tendon: np.ndarray | None
    """(N,) tendon id of segment i's dry friction, where SimOptions.coulomb is "tendon"."""
    bend_qpos: np.ndarray
    """(N-2,) qpos address of the bending hinge of interior segment 1..N-2."""
    link_qpos: np.ndarray
    """(N-1,) qpos address of the slide of link (i, i+1)."""
    root_x: int
    root_z: int
    root_pitch: int
    root_x0: float
    """World x of the root segment at qpos = 0."""
    root_z0: float
    """World z of the root segment at qpos = 0."""
    visual_geom: np.ndarray
    """(N,) geom id of the visual sphere of segment i."""
    model: mujoco.MjModel = dataclasses.field(compare=False, repr=False, default=None)
    """The compiled model these indices belong to."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel, cfg: CaterpillarConfig) -> "Layout":
        n = cfg.body.n_segments
        nm = Names(n)

        def ids(kind, names_):
            return np.array([getattr(model, kind)(x).id for x in names_], dtype=np.intp)

        def qadr(names_):
            return np.array([model.jnt_qposadr[model.joint(x).id] for x in names_], dtype=np.intp)

        def mocap(names_):
            return np.array([model.body_mocapid[b] for b in ids("body", names_)], dtype=np.intp)

        def sensor(names_):
            return np.array([model.sensor_adr[model.sensor(x).id] for x in names_], dtype=np.intp)

        return cls(
            n=n,
            middle=cfg.body.middle,
            sign=substrate_sign(cfg),
            link_rest=2 * cfg.body.r_seg,
            segment_body=ids("body", [nm.segment(i) for i in range(n)]),
            rtts_actuator=ids("actuator", [nm.rtts(i) for i in range(1, n - 1)]),
            damper_x=ids("actuator", [nm.damper_x(i) for i in range(n)]),
            grip_eq=ids("equality", [nm.grip(i) for i in range(n)]),
            hold_eq=ids("equality", [nm.hold(i) for i in range(n)]),
            anchor_mocap=mocap([nm.anchor(i) for i in range(n)]),
            hold_mocap=mocap([nm.hold(i) for i in range(n)]),
            grip_sensor=sensor([nm.grip_force(i) for i in range(n)]),
            hold_sensor=sensor([nm.hold_force(i) for i in range(n)]),
            acceleration_sensor=sensor([nm.acceleration(i) for i in range(n)]),
            normal_sensor=sensor([nm.normal(i) for i in range(n)]) if cfg.sim.coulomb == "tendon" else None,
            friction_tendon=ids("tendon", [nm.friction(i) for i in range(n)]) if cfg.sim.coulomb == "tendon" else None,
            bend_qpos=qadr([nm.bend(i) for i in range(1, n - 1)]),
            link_qpos=qadr([nm.link(i) for i in range(n - 1)]),
            root_x=int(model.jnt_qposadr[model.joint("root_x").id]),
            root_z=int(model.jnt_qposadr[model.joint("root_z").id]),
            root_pitch=int(model.jnt_qposadr[model.joint("root_pitch").id]),
            root_x0=float(model.body_pos[model.body(nm.segment(cfg.body.middle)).id][0]),
            root_z0=float(model.body_pos[model.body(nm.segment(cfg.body.middle)).id][2]),
            visual_geom=ids("geom", [nm.segment(i) for i in range(n)]),
            model=model,
        )

    def segment_positions(self, qpos: np.ndarray) -> np.ndarray:
        """(P, N, 2) world (x, z) of every segment centre, from qpos of shape (P, nq).

        Planar forward kinematics of the chain in `model.py`: a body's x axis makes
        the world angle psi with +x; a hinge about (0, s, 0) turns it by -s * q. The
        front chain hangs on the root with hinges about (0, sign, 0) and the back
        chain with hinges about (0, -sign, 0).
        """
        qpos = np.asarray(qpos)
        n, m = self.n, self.middle
        out = np.empty((qpos.shape[0], n, 2))
        root = out[:, m]
        root[:, 0] = qpos[:, self.root_x] + self.root_x0
        root[:, 1] = qpos[:, self.root_z] + self.root_z0
        psi_root = -self.sign * qpos[:, self.root_pitch, None]
        if n - 1 > m:
            # front body j = m+1..N-1: hinge bend(j-1), slide link(j-1)
            psi = psi_root - self.sign * np.cumsum(qpos[:, self._front_bends], axis=1)
            length = self.link_rest + qpos[:, self._front_links]
            out[:, m + 1 :, 0] = root[:, 0, None] + np.cumsum(length * np.cos(psi), axis=1)
            out[:, m + 1 :, 1] = root[:, 1, None] + np.cumsum(length * np.sin(psi), axis=1)
        if m > 0:
            # back body j = m-1..0: slide link(j); hinge bend(j+1) from j = m-2 down
            psi = np.repeat(psi_root, m, axis=1)
            if m >= 2:
                psi[:, 1:] += self.sign * np.cumsum(qpos[:, self._back_bends], axis=1)
            length = self.link_rest + qpos[:, self._back_links]
            out[:, m - 1 :: -1, 0] = root[:, 0, None] - np.cumsum(length * np.cos(psi), axis=1)
            out[:, m - 1 :: -1, 1] = root[:, 1, None] - np.cumsum(length * np.sin(psi), axis=1)
        return out

    @property
    def _front_bends(self) -> np.ndarray:  # bend(m) .. bend(N-2)
        return self.bend_qpos[self.middle - 1 : self.n - 2]

    @property
    def _front_links(self) -> np.ndarray:  # link(m) .. link(N-2)
        return self.link_qpos[self.middle : self.n - 1]

    @property
    def _back_bends(self) -> np.ndarray:  # bend(m-1) .. bend(1)
        return self.bend_qpos[self.middle - 2 :: -1]

    @property
    def _back_links(self) -> np.ndarray:  # link(m-1) .. link(0)
        return self.link_qpos[self.middle - 1 :: -1]
