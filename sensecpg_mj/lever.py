"""The paper's lever arm on MuJoCo's bending hinges.

The paper turns the torque of a TS and an RTTS into forces with a lever arm fixed to
2 r_seg: T = -k_TS theta - c_TS theta_dot + k_RTTS (theta_tar - theta), and F = T / (2 r_seg)
on each neighbour, along its link's normal (Eqs. 9 and 10; Table 1's torque units; the
authors' simulator applies k (theta_tar - theta) along the normals, with no lever at all).
A MuJoCo hinge torque acts through the actual link length L: T / L on each neighbour. The
two agree at rest length and part as the links stretch or shorten; a head pushed against
the step's face with 2.2 N shortens its link by 4 mm, and MuJoCo then presses it on the
ground with 0.077 N where the paper's forces press with 0.143 N (docs/DECISIONS.md,
"The paper's lever arm").

Under `SimOptions.ts_lever = "paper"`, `PaperLever` adds the difference as generalized
forces (`qfrc_applied`), once per control step, from the state and the new commands: on
link l's angle psi_l, for each bend i at one of its ends, c_i tau_i (L_l / (2 r_seg) - 1),
with the sign the hinge's torque has on that link (+ on the link behind the bend, - on the
one ahead). tau_i is the hinge's own torque
(RTTS actuator, TS spring and damper), and c_i = +-1 relates the hinge's angle to
psi_behind - psi_ahead. The hinge's torque with the addition is the paper's force pair
F = T / (2 r_seg), exactly at the start of the control step; within it, the addition is held
while the hinge's part follows the state. It is the default since 0.2.7, with the Coulomb
tendon and 0.5 ms (docs/DECISIONS.md, "The default since 0.2.7").
"""

from __future__ import annotations

import numpy as np

from sensecpg_mj.layout import Layout

__all__ = ["PaperLever"]


class PaperLever:
    """The addition that gives MuJoCo's bending hinges the paper's fixed lever, for P copies."""

    def __init__(self, layout: Layout):
        model = layout.model
        if model.nq != model.nv:
            raise ValueError(
                f"PaperLever needs the caterpillar's chain of one-degree-of-freedom joints (nq == nv), got "
                f"nq = {model.nq}, nv = {model.nv}: build the model with sensecpg_mj.model.to_xml"
            )
        n = layout.n
        self._bend = layout.bend_qpos  # (N-2,) hinge of interior segment i = 1..N-2
        self._link = layout.link_qpos  # (N-1,) slide of link (l, l+1)
        self._rest = layout.link_rest
        self._act = layout.rtts_actuator
        # psi = B q: the world angle of every link is linear in the hinge angles (planar chain)
        q0 = np.zeros((1, model.nq))
        psi0 = _link_angles(layout.segment_positions(q0))[0]
        self._B = np.zeros((n - 1, model.nv))
        for j in range(model.nq):
            q = q0.copy()
            q[0, j] = 1e-3
            self._B[:, j] = (_link_angles(layout.segment_positions(q))[0] - psi0) / 1e-3
        self._B = np.round(self._B, 6)  # exactly 0 or +-1 (the slides and root x, z give 0)
        # each link's angle, as the dofs that turn it and their signs: the forces are summed
        # link by link, in one order whatever P is, so that a copy's state is the same bit
        # for bit in a batch of any size (a matrix product may block differently by P)
        self._turns = [(np.flatnonzero(row), row[row != 0.0]) for row in self._B]
        d = self._B[:-1] - self._B[1:]  # psi_behind - psi_ahead of bend i, in q
        self._c = d[np.arange(n - 2), self._bend]
        expected = np.zeros_like(d)
        expected[np.arange(n - 2), self._bend] = self._c
        if not (np.all(np.abs(self._c) == 1.0) and np.array_equal(d, expected)):
            raise ValueError("a bending hinge's angle is not the angle between its two links")
        # the hinge's torque: the RTTS position actuator, the TS joint spring and damper
        jnt = model.dof_jntid[self._bend]
        self._gear = model.actuator_gear[self._act, 0]
        self._gain = model.actuator_gainprm[self._act, 0]
        self._bias = model.actuator_biasprm[self._act, :3]
        self._stiffness = model.jnt_stiffness[jnt]
        self._springref = model.qpos_spring[self._bend]
        self._damping = model.dof_damping[self._bend]

    def hinge_torque(self, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """(P, N-2) the generalized force of each bending hinge: T, in the hinge's sign."""
        q, qd = qpos[:, self._bend], qvel[:, self._bend]
        b = self._bias
        force = self._gain * ctrl[:, self._act] + b[:, 0] + b[:, 1] * q + b[:, 2] * qd
        return self._gear * force - self._stiffness * (q - self._springref) - self._damping * qd

    def forces(self, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """(P, nv) the generalized forces that turn the hinges' T / L into T / (2 r_seg)."""
        ct = self._c * self.hinge_torque(qpos, qvel, ctrl)
        stretch = (self._rest + qpos[:, self._link]) / self._rest - 1.0  # L / (2 r_seg) - 1
        on_psi = np.zeros_like(stretch)
        on_psi[:, :-1] += ct * stretch[:, :-1]  # the link behind each bend
        on_psi[:, 1:] -= ct * stretch[:, 1:]  # and the one ahead of it
        out = np.zeros((qpos.shape[0], self._B.shape[1]))
        for link, (dofs, signs) in enumerate(self._turns):  # out = on_psi @ B
            out[:, dofs] += on_psi[:, link, None] * signs
        return out

    def apply(self, io, rows: np.ndarray | None = None) -> None:
        """Write the forces for the control step that the commands in `io.ctrl` begin, of
        every copy or of the copies where the (P,) bool `rows` is True."""
        forces = self.forces(io.qpos, io.qvel, io.ctrl)
        if rows is None:
            io.qfrc_applied[:] = forces
        else:
            io.qfrc_applied[rows] = forces[rows]


def _link_angles(pos: np.ndarray) -> np.ndarray:
    """(P, N-1) world angle of each link (l -> l+1) from (P, N, 2) segment positions."""
    d = np.diff(pos, axis=1)
    return np.arctan2(d[..., 1], d[..., 0])
