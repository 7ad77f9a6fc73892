"""Configuration -> MJCF: the caterpillar as a planar MuJoCo model.

The body is a hinge chain rooted at the middle segment m = N // 2, which carries
slide x, slide z and a hinge (pitch). Every other segment is a body whose parent
is its neighbour towards the middle, attached by

* a hinge at the parent's centre: the bending angle of the parent segment, which
  carries the passive torsion spring (stiffness k_TS, damping c_TS, target 0) and
  the RTTS (a position actuator, kp = k_RTTS);
* a slide along the link: the intersegment Kelvin-Voigt element (stiffness k_seg,
  damping c_seg, rest length 2 r_seg), so the damping acts along the link.

Segment m-1 has only the slide: the root's pitch is the direction of the link
(m-1, m), so every interior segment's bending angle is one hinge, and the chain
has exactly the 2N degrees of freedom of N planar point masses. Rooting at the
middle halves the depth of the tree, which is what the cost of a contact grows
with (see the shared notes and docs/DECISIONS.md).

Sign: a positive bending angle arches the body away from the substrate ("up" on
the ground, "down" on the ceiling), as the paper's bending; negative warps it.

Each segment has

* a visual sphere of radius r_seg and a tiny collision sphere at its centre; the
  substrate's collision surface is offset by r_seg, so the contact acts at the
  centre and a turning segment cannot roll (the paper's point masses slide);
* a gripper, inactive at the start. When the grip begins the suite moves two
  mocap anchors to the segment and activates two equalities: a connect (or a
  position-only weld) to the first anchor, soft, tuned to be a spring of
  stiffness k_grip, and a hard tendon equality that keeps the length of a long
  vertical tendon to the second anchor, i.e. the segment's z, as the paper
  cancels the z force of a gripping segment. Force sensors on the anchors read
  the gripper's tension (Eq. 12);
* a damper actuator along world x, integrated implicitly by `implicitfast` (which
  the stiff rates of these light segments need: c / m_seg = 3333 1/s): it carries
  the viscous friction eta_viscosity while the segment touches and does not grip,
  and the gripper's damping c_grip while it grips.

`python -m sensecpg_mj.model --write models/` writes the standard models.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import sys
import xml.etree.ElementTree as ET

from sensecpg_mj import config as config_lib
from sensecpg_mj.config import CaterpillarConfig

__all__ = [
    "to_xml",
    "names",
    "STANDARD_MODELS",
    "write_standard_models",
    "Names",
    "substrate_sign",
    "through_substrate",
    "depth_into_substrate",
    "implausible",
    "MAX_SPEED",
    "MAX_HEIGHT",
    "MAX_TRAVEL",
    "CEILING_HEIGHT",
    "HOLD_LENGTH",
    "initial_positions",
    "segment_probe_xml",
]

CEILING_HEIGHT = config_lib.Terrain().ceiling_height
"""The default ceiling's height (`Terrain.ceiling_height`, its one home), m."""
# Length of a gripper's z-hold tendon, m. Long, so that it stays vertical while the
# gripper's x spring deflects (1 cm of x tilts it by 1e-4 rad).
HOLD_LENGTH = 100.0
# Segment inertia about its own centre, kg m^2. The paper's segments are point
# masses; this is 1e-4 of m_seg (2 r_seg)^2 and only keeps the mass matrix regular.
_POINT_INERTIA = 1.0e-9

SUBSTRATE_RGBA = "0.55 0.35 0.18 1"  # brown, as in the paper's figures
SUBSTRATE_RGB2 = "0.47 0.29 0.14"  # the substrate's second checker brown: 5 cm squares show motion
MARK_RGBA = "0.93 0.88 0.75 1"  # distance marks across the substrate: every 0.5 m, wider every metre
STEP_RAMP = 2.0e-3
"""m: how far past step_x the step's edge ramp rises, by eps_hampered, to the top. The paper
blocks a centre at the face only while Eq. (14) holds (z <= h + r_seg - eps_hampered); a
centre within eps_hampered below the top goes on over the edge. The frictionless face ends
eps_hampered below the top, and this ramp, with the top's friction, lifts such a centre onto
the top (docs/DECISIONS.md, "The step in centre space")."""
DRAWN_RADIUS = 0.75
"""Drawn segment spheres have this fraction of r_seg, so the links between them show."""
SEGMENT_RGBA = (0.62, 0.85, 0.45, 1.0)
GRIPPING_RGBA = (0.05, 0.35, 0.08, 1.0)  # dark green: a gripping segment


@dataclasses.dataclass(frozen=True)
class Names:
    """Element names of a generated model, indexed by segment."""

    n: int

    @staticmethod
    def segment(i: int) -> str:
        return f"seg{i}"

    @staticmethod
    def bend(i: int) -> str:
        """Hinge carrying the bending angle of interior segment i."""
        return f"bend{i}"

    @staticmethod
    def link(i: int) -> str:
        """Slide carrying the link between segments i and i + 1."""
        return f"link{i}"

    @staticmethod
    def rtts(i: int) -> str:
        return f"rtts{i}"

    @staticmethod
    def turn(k: int) -> str:
        """The tendon whose length is the world angle of link (k, k+1) (seg_damping "full")."""
        return f"turn{k}"

    @staticmethod
    def damper_x(i: int) -> str:
        return f"damper_x{i}"

    @staticmethod
    def hold(i: int) -> str:
        """The z hold of gripper i: its tendon, its equality and its anchor."""
        return f"hold{i}"

    @staticmethod
    def grip_force(i: int) -> str:
        return f"grip_force{i}"

    @staticmethod
    def hold_force(i: int) -> str:
        return f"hold_force{i}"

    @staticmethod
    def acceleration(i: int) -> str:
        return f"acceleration{i}"

    @staticmethod
    def normal(i: int) -> str:
        """The contact force on segment i (SimOptions.coulomb "tendon")."""
        return f"normal{i}"

    @staticmethod
    def friction(i: int) -> str:
        """Segment i's dry-friction tendon and its far anchor (SimOptions.coulomb "tendon")."""
        return f"friction{i}"

    @staticmethod
    def contact(i: int) -> str:
        """Segment i's collision sphere."""
        return f"seg{i}_contact"

    @staticmethod
    def grip(i: int) -> str:
        return f"grip{i}"

    @staticmethod
    def anchor(i: int) -> str:
        return f"anchor{i}"


def names(cfg: CaterpillarConfig) -> Names:
    return Names(cfg.body.n_segments)


def substrate_sign(cfg: CaterpillarConfig) -> float:
    """+1 when the substrate is below the body, -1 for the ceiling."""
    return -1.0 if cfg.terrain.kind == "ceiling" else 1.0


def depth_into_substrate(cfg: CaterpillarConfig, positions):
    """(..., N) how far each segment centre is into the substrate, in centre space (where
    the substrate is grown by r_seg, so a resting centre is at depth 0): MuJoCo's
    soft-contact penetration, into the ground, the step (through its top or its face)
    or the ceiling; negative when the segment is off the substrate. `positions` is
    (..., N, 2) of (x, z)."""
    import numpy as np

    pos = np.asarray(positions)
    x, z, r = pos[..., 0], pos[..., 1], cfg.body.r_seg
    if cfg.terrain.kind == "ceiling":
        return z - (cfg.terrain.ceiling_height - r)
    depth = r - z  # the ground, everywhere
    if cfg.terrain.kind == "step":
        # In centre space the step is the block x >= step_x, z < h + r_seg; a centre inside
        # it is as deep as the nearer of its two faces (a centre blocked at the face
        # presses into the face, not into the top).
        t = cfg.terrain
        inside = np.minimum(x - t.step_x, t.step_height + r - z)
        depth = np.where(x >= t.step_x, np.maximum(depth, inside), depth)
    return depth


def through_substrate(cfg: CaterpillarConfig, positions):
    """(P,) True where a segment's centre has passed through the substrate: more than
    r_seg deep in centre space (`depth_into_substrate`), i.e. below the ground plane
    z = 0, above the ceiling's underside, or inside the step's block.

    A segment rests with its centre r_seg from the surface, and the paper's point masses
    never go below it. In MuJoCo a contact that holds penetrates a few millimetres (at most
    6.5 mm in every committed run); a centre a whole r_seg deep means the contact and the
    gripper's constraints have failed. PGPE finds such failures and exploits them: the
    energy they release has thrown condition B's body high into the air (docs/DECISIONS.md,
    "Divergence"). The engine and the suite treat it as a divergence. `positions` is
    (P, N, 2) or (N, 2) of (x, z)."""
    return (depth_into_substrate(cfg, positions) > cfg.body.r_seg).any(axis=-1)


# Bounds on what a caterpillar can physically do: beyond them the state is a numerical
# failure, however finite (docs/DECISIONS.md, "Divergence"). The stiffest bodies of the
# torque ablation genuinely reach 20-40 m/s and rise 8 m.
MAX_SPEED = 100.0
"""m/s: a segment's speed over a control step."""
MAX_HEIGHT = 100.0
"""m: beyond this plus ten body lengths from the substrate, or as far along x, a body has left
any plausible workspace."""
MAX_TRAVEL = 1.0e4
"""m: how far along x a body may be from its start."""


def implausible(cfg: CaterpillarConfig, positions, previous, dt: float):
    """(P,) True where a state is physically impossible though finite: a segment's centre
    farther than MAX_HEIGHT plus ten body lengths from the substrate or MAX_TRAVEL from the
    origin along x, or moving faster than MAX_SPEED between `previous` and `positions`
    ((P, N, 2) of (x, z), `dt` apart). A body of 1e-9 kg segments thrown 8 km high is one."""
    import numpy as np

    pos, prev = np.asarray(positions), np.asarray(previous)
    height = -depth_into_substrate(cfg, pos)
    far = (height > MAX_HEIGHT + 10.0 * cfg.body.body_length) | (np.abs(pos[..., 0]) > MAX_TRAVEL)
    fast = np.hypot(*(pos - prev).transpose(-1, *range(pos.ndim - 1))) > MAX_SPEED * dt
    return (far | fast | ~np.isfinite(pos).all(axis=-1)).any(axis=-1)


def _f(x: float) -> str:
    return format(float(x), ".12g")


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def initial_positions(cfg: CaterpillarConfig) -> list[tuple[float, float]]:
    """(x, z) of every segment centre at the start: a straight line, touching.

    The paper starts segment i at x = 2 r_seg i, z = r_seg (on the ground).
    """
    b = cfg.body
    z = cfg.terrain.ceiling_height - b.r_seg if cfg.terrain.kind == "ceiling" else b.r_seg
    return [(2.0 * b.r_seg * i, z) for i in range(b.n_segments)]


def to_xml(cfg: CaterpillarConfig | None = None, *, model_name: str | None = None) -> str:
    """The MJCF of a configuration, as a string, in Menagerie's section order: compiler,
    option, visual, default, asset, worldbody, tendon, actuator, equality, sensor."""
    cfg = cfg or CaterpillarConfig()
    b, t, s = cfg.body, cfg.terrain, cfg.sim
    if s.coulomb == "contact" and not math.isclose(b.eta_static, b.eta_dynamic):
        raise ValueError(
            f"BodyConfig.eta_static ({b.eta_static}) and eta_dynamic ({b.eta_dynamic}) differ, but "
            "MuJoCo's contact friction has one coefficient; set them equal under "
            "SimOptions.coulomb='contact', or use coulomb='tendon', which takes both"
        )
    if s.contact_radius >= b.r_seg:
        raise ValueError(
            f"SimOptions.contact_radius ({s.contact_radius}) must be smaller than BodyConfig.r_seg ({b.r_seg})"
        )
    root = ET.Element("mujoco", model=model_name or f"caterpillar{b.n_segments}_{t.kind}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    _add_options(root, cfg)
    _add_defaults(root, cfg)
    _add_assets(root)
    turns = _add_worldbody(root, cfg)
    _add_tendons(root, cfg, turns)
    _add_actuators(root, cfg)
    _add_equalities(root, cfg)
    _add_sensors(root, cfg)
    ET.indent(root, space="  ")
    # (XML comments may not contain a double hyphen, so the command's flag is not spelled here.)
    header = (
        f"<!-- Generated by sensecpg_mj.model from CaterpillarConfig: N={b.n_segments}, terrain={t.kind}.\n"
        f"     Do not edit; regenerate the standard models as the README says. -->\n"
    )
    return header + ET.tostring(root, encoding="unicode") + "\n"


def _add_options(root: ET.Element, cfg: CaterpillarConfig) -> None:
    """option, visual and statistic: the numerics, and how the scene is seen."""
    b, t, s = cfg.body, cfg.terrain, cfg.sim
    ET.SubElement(
        root,
        "option",
        timestep=_f(cfg.timestep),
        integrator="implicitfast",
        cone="elliptic",
        solver=s.solver,
        iterations=str(s.iterations),
        ls_iterations=str(s.ls_iterations),
        tolerance=_f(s.tolerance),
        impratio=_f(s.impratio),
        gravity=_v(0, 0, -b.g),
    )
    size_scale = max(1.0, b.body_length / 0.35)
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="1280", offheight="720", azimuth="90", elevation="-10")
    ET.SubElement(visual, "map", znear="0.01", zfar=_f(100 * size_scale))
    ET.SubElement(visual, "quality", shadowsize="2048")
    ET.SubElement(visual, "headlight", ambient="0.35 0.35 0.35", diffuse="0.5 0.5 0.5")
    # The scale of the scene for the viewer and its clipping planes: the body, not the
    # far anchors of the z holds.
    z_mid = t.ceiling_height - b.r_seg if t.kind == "ceiling" else b.r_seg
    ET.SubElement(root, "statistic", extent=_f(max(0.5, b.body_length)), center=_v(0.5 * b.body_length, 0, z_mid))


def _add_defaults(root: ET.Element, cfg: CaterpillarConfig) -> None:
    """The default classes: visual and contact geoms, the bend and link joints, the x
    dampers, and the gripper's two equalities."""
    default = ET.SubElement(root, "default")
    _default_geoms(default, cfg)
    _default_joints(default, cfg)
    _default_gripper(default, cfg)


def _default_geoms(default: ET.Element, cfg: CaterpillarConfig) -> None:
    """Visual geoms, and the segments' and the substrate's contact geoms."""
    s = cfg.sim
    mu = cfg.body.eta_dynamic
    solref = _v(cfg.contact_timeconst, s.contact_dampratio)
    solimp = _v(s.contact_impedance, s.contact_impedance, 0.001, 0.5, 2)
    d_vis = ET.SubElement(default, "default", {"class": "visual"})
    ET.SubElement(d_vis, "geom", contype="0", conaffinity="0", group="0", mass="0")
    # condim 1 (frictionless) where the Coulomb friction is a tendon's (SimOptions.coulomb)
    condim = "1" if s.coulomb == "tendon" else "3"
    d_col = ET.SubElement(default, "default", {"class": "segment_contact"})
    ET.SubElement(
        d_col,
        "geom",
        type="sphere",
        size=_f(s.contact_radius),
        contype="1",
        conaffinity="0",
        condim=condim,
        friction=_v(mu, 0, 0),
        solref=solref,
        solimp=solimp,
        group="3",
        rgba="1 0 0 1",
        mass="0",
    )
    d_sub = ET.SubElement(default, "default", {"class": "substrate_contact"})
    ET.SubElement(
        d_sub,
        "geom",
        contype="0",
        conaffinity="1",
        condim=condim,
        friction=_v(mu, 0, 0),
        solref=solref,
        solimp=solimp,
        group="3",
        rgba="0.9 0.6 0.3 0.3",
    )


def _default_joints(default: ET.Element, cfg: CaterpillarConfig) -> None:
    """The bend hinges (k_TS, c_TS) and the link slides (k_seg, c_seg), with their limits."""
    b, s = cfg.body, cfg.sim
    d_bend = ET.SubElement(default, "default", {"class": "bend"})
    # Hard limits (MuJoCo's stiffest stable solref): they stop the stiff RTTS of some
    # bodies from folding a hinge or pushing a segment through its neighbour.
    limit_ref = _v(2.0 * cfg.timestep, 1.0)
    limit_imp = _v(0.99, 0.99, 0.001, 0.5, 2)
    ET.SubElement(
        d_bend,
        "joint",
        type="hinge",
        stiffness=_f(b.k_ts),
        damping=_f(b.c_ts),
        springref="0",
        limited="true",
        range=_v(-s.max_bend, s.max_bend),
        solreflimit=limit_ref,
        solimplimit=limit_imp,
    )
    d_link = ET.SubElement(default, "default", {"class": "link"})
    ET.SubElement(
        d_link,
        "joint",
        type="slide",
        axis="1 0 0",
        stiffness=_f(b.k_seg),
        damping=_f(b.c_seg),
        springref="0",
        limited="true",
        range=_v(-(1.0 - s.min_link_fraction) * 2 * b.r_seg, 1e3),
        solreflimit=limit_ref,
        solimplimit=limit_imp,
    )


def _default_gripper(default: ET.Element, cfg: CaterpillarConfig) -> None:
    """The x dampers (c_grip, eta_viscosity) and the grip and hold equalities."""
    b, s = cfg.body, cfg.sim
    damper_max = max(b.c_grip, b.eta_viscosity, 1e-9)
    d_damp = ET.SubElement(default, "default", {"class": "damper"})
    ET.SubElement(d_damp, "damper", kv="1", ctrlrange=_v(0, damper_max))
    # Gripper: a soft equality with impedance d; each one's solref is set below so that
    # it is a spring of stiffness k_grip (docs/DECISIONS.md). The damping c_grip comes
    # from the implicit dampers.
    d = s.grip_impedance
    d_grip = ET.SubElement(default, "default", {"class": "grip"})
    ET.SubElement(d_grip, "equality", active="false", solimp=_v(d, d, 0.001, 0.5, 2))
    d_hold = ET.SubElement(default, "default", {"class": "hold"})
    hold_tc = s.hold_timeconst if s.hold_timeconst is not None else 2.0 * cfg.timestep
    ET.SubElement(
        d_hold,
        "equality",
        active="false",
        solref=_v(hold_tc, 1.0),
        solimp=_v(s.hold_impedance, s.hold_impedance, 0.001, 0.5, 2),
    )


def _add_assets(root: ET.Element) -> None:
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1="0.85 0.9 0.95",
        rgb2="0.55 0.6 0.7",
        width="256",
        height="256",
    )
    ET.SubElement(
        asset,
        "texture",
        name="substrate",
        type="2d",
        builtin="checker",
        width="256",
        height="256",
        rgb1=SUBSTRATE_RGBA.rsplit(" ", 1)[0],
        rgb2=SUBSTRATE_RGB2,
    )
    ET.SubElement(
        asset, "material", name="substrate", texture="substrate", texrepeat="20 20", texuniform="true", reflectance="0"
    )
    ET.SubElement(asset, "material", name="mark", rgba=MARK_RGBA)
    ET.SubElement(asset, "material", name="link", rgba="0.35 0.5 0.3 1")


def _add_worldbody(root: ET.Element, cfg: CaterpillarConfig) -> dict[int, list[tuple[str, float]]]:
    """The substrate, the grippers' mocap anchors and the hinge chain rooted at the middle
    segment. Returns, per link k, the hinges (with the sign of their axis) whose angles sum
    to the world angle of link (k, k+1), for the full damper's tendons."""
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(
        world, "light", name="sun", pos=_v(0, -1, 3), dir=_v(0, 0.3, -1), directional="true", diffuse="0.8 0.8 0.8"
    )
    ET.SubElement(world, "site", name="origin", pos="0 0 0", size="0.001", group="4")
    _add_substrate(world, cfg, cfg.sim.contact_radius)
    pos0 = initial_positions(cfg)
    _add_anchors(world, cfg, pos0)
    return _add_chain(world, cfg, pos0[cfg.body.middle])


def _add_anchors(world: ET.Element, cfg: CaterpillarConfig, pos0: list[tuple[float, float]]) -> None:
    """Each gripper's two mocap anchors: the x spring's and the z hold's; and under
    SimOptions.coulomb "tendon" each segment's friction anchor, fixed HOLD_LENGTH ahead at its
    initial height, so that its tendon runs along x (a step's height tilts it by 1e-3 rad)."""
    nm = Names(cfg.body.n_segments)
    sign = substrate_sign(cfg)
    if cfg.sim.coulomb == "tendon":
        for i, (x, z) in enumerate(pos0):
            ET.SubElement(world, "site", name=nm.friction(i), pos=_v(x + HOLD_LENGTH, 0, z), size="0.002", group="4")
    for i, (x, z) in enumerate(pos0):
        # The x spring's anchor: at the segment for a connect or weld, HOLD_LENGTH ahead of it
        # for the tendon (the default).
        ahead = HOLD_LENGTH if cfg.sim.grip_constraint == "tendon" else 0.0
        anc = ET.SubElement(world, "body", name=nm.anchor(i), mocap="true", pos=_v(x + ahead, 0, z))
        ET.SubElement(anc, "site", name=nm.anchor(i), size="0.002", group="4")
        # The z hold's anchor, HOLD_LENGTH beyond the segment on the substrate's side.
        hold = ET.SubElement(world, "body", name=nm.hold(i), mocap="true", pos=_v(x, 0, z - sign * HOLD_LENGTH))
        ET.SubElement(hold, "site", name=nm.hold(i), size="0.002", group="4")


def _add_chain(world: ET.Element, cfg: CaterpillarConfig, middle: tuple[float, float]):
    """The middle segment on its root joints and cameras, then the two half-chains. Returns
    the turns of each link (see `_add_worldbody`)."""
    b = cfg.body
    n, m = b.n_segments, b.middle
    nm = Names(n)
    sign = substrate_sign(cfg)
    # Hinge axes: rotation about +y tilts a body's x axis down (-z); front links point +x
    # and back links -x, so the axes differ in sign to make a positive angle arch the body
    # away from the substrate.
    root_body = ET.SubElement(world, "body", name=nm.segment(m), pos=_v(middle[0], 0, middle[1]))
    ET.SubElement(root_body, "joint", name="root_x", type="slide", axis="1 0 0")
    ET.SubElement(root_body, "joint", name="root_z", type="slide", axis="0 0 1")
    ET.SubElement(root_body, "joint", name="root_pitch", type="hinge", axis=_v(0, sign, 0))
    _segment_contents(root_body, cfg, m)
    _add_cameras(root_body, cfg, sign)
    # turns[k]: the hinges whose angles sum to the world angle of link (k, k+1), each with
    # the y component of its axis (rotations about parallel axes add).
    turns: dict[int, list[tuple[str, float]]] = {m - 1: [("root_pitch", sign)]}
    _add_half_chain(root_body, cfg, range(m + 1, n), +1, turns)  # towards the head
    _add_half_chain(root_body, cfg, range(m - 1, -1, -1), -1, turns)  # towards the tail
    return turns


def _add_cameras(root_body: ET.Element, cfg: CaterpillarConfig, sign: float) -> None:
    cam_dist = max(0.6, 1.1 * cfg.body.body_length)
    ET.SubElement(
        root_body,
        "camera",
        name="side",
        mode="trackcom",
        pos=_v(0, -cam_dist, 0.05 * cam_dist * sign),
        xyaxes="1 0 0 0 0 1",
    )
    ET.SubElement(
        root_body,
        "camera",
        name="overview",
        mode="trackcom",
        pos=_v(0, -2.2 * cam_dist, 0.3 * cam_dist * sign),
        xyaxes=_v(1, 0, 0, 0, 0.15 * sign, 1),
    )


def _add_half_chain(
    root_body: ET.Element, cfg: CaterpillarConfig, segments: range, way: int, turns: dict[int, list[tuple[str, float]]]
) -> None:
    """Segments `segments`, each a child of the one before, from the middle towards the head
    (way +1: bend i-1 and link i-1 in segment i) or the tail (way -1: bend i+1 and link i
    in segment i; the tail's first segment turns with the root). Adds each link's turns."""
    r = cfg.body.r_seg
    m = cfg.body.middle
    nm = Names(cfg.body.n_segments)
    sign = substrate_sign(cfg)
    axis = _v(0, way * sign, 0)
    path = [("root_pitch", sign)]
    parent = root_body
    for i in segments:
        if way > 0:
            bend, link, link_axis = i - 1, i - 1, None
            path = path + [(nm.bend(bend), sign)]
            turns[i - 1] = path
        else:
            bend, link, link_axis = (i + 1 if i < m - 1 else None), i, "-1 0 0"
        body = ET.SubElement(parent, "body", name=nm.segment(i), pos=_v(way * 2 * r, 0, 0))
        if way < 0 and bend is not None:
            path = path + [(nm.bend(bend), -sign)]
            turns[i] = path
        if bend is not None:
            joint = {"name": nm.bend(bend), "class": "bend", "pos": _v(-way * 2 * r, 0, 0), "axis": axis}
            ET.SubElement(body, "joint", joint)
        ET.SubElement(
            body, "joint", {"name": nm.link(link), "class": "link", **({"axis": link_axis} if link_axis else {})}
        )
        fromto = _v(-2 * r, 0, 0, 0, 0, 0) if way > 0 else _v(0, 0, 0, 2 * r, 0, 0)
        capsule = {"class": "visual", "type": "capsule", "fromto": fromto, "size": _f(0.25 * r), "material": "link"}
        ET.SubElement(body, "geom", capsule)
        _segment_contents(body, cfg, i)
        parent = body


def _add_tendons(root: ET.Element, cfg: CaterpillarConfig, turns: dict[int, list[tuple[str, float]]]) -> None:
    b, s = cfg.body, cfg.sim
    n, r = b.n_segments, b.r_seg
    nm = Names(n)
    tendon = ET.SubElement(root, "tendon")
    if b.seg_damping == "full":
        # The authors' damper on the whole relative velocity: the link slide damps its
        # length; the part across the link, of speed L * (the link's turning rate), is a
        # damper c_seg L^2 on the link's world angle, a fixed tendon over the hinges
        # that sum to it (L taken at its rest length 2 r_seg). implicitfast integrates
        # tendon damping implicitly, as it does the joints'.
        for k in range(n - 1):
            fixed = ET.SubElement(tendon, "fixed", name=nm.turn(k), damping=_f(b.c_seg * (2 * r) ** 2))
            for joint, coef in turns[k]:
                ET.SubElement(fixed, "joint", joint=joint, coef=_f(coef))
    for i in range(n):
        line = ET.SubElement(tendon, "spatial", name=nm.hold(i), group="4", width="0.0005")
        ET.SubElement(line, "site", site=nm.segment(i))
        ET.SubElement(line, "site", site=nm.hold(i))
    if s.coulomb == "tendon":
        # the substrate's Coulomb friction: a dry friction along x whose limit the CPG sets
        # each control step (frictionloss; 0 here), as hard as the contact
        solref = _v(cfg.contact_timeconst, 1.0)
        for i in range(n):
            attrs = {"name": nm.friction(i), "group": "4", "frictionloss": "0", "solreffriction": solref}
            line = ET.SubElement(tendon, "spatial", attrs)
            ET.SubElement(line, "site", site=nm.segment(i))
            ET.SubElement(line, "site", site=nm.friction(i))
    if s.grip_constraint == "tendon":
        for i in range(n):
            line = ET.SubElement(tendon, "spatial", name=nm.grip(i), group="4", width="0.0005")
            ET.SubElement(line, "site", site=nm.segment(i))
            ET.SubElement(line, "site", site=nm.anchor(i))


def _add_actuators(root: ET.Element, cfg: CaterpillarConfig) -> None:
    b = cfg.body
    n = b.n_segments
    nm = Names(n)
    actuator = ET.SubElement(root, "actuator")
    for i in range(1, n - 1):
        ET.SubElement(
            actuator,
            "position",
            name=nm.rtts(i),
            joint=nm.bend(i),
            kp=_f(b.k_rtts),
            ctrlrange=_v(b.theta_min, b.theta_max),
        )
    for i in range(n):
        ET.SubElement(
            actuator,
            "damper",
            {
                "name": nm.damper_x(i),
                "class": "damper",
                "site": nm.segment(i),
                "refsite": "origin",
                "gear": "1 0 0 0 0 0",
            },
        )


def _add_equalities(root: ET.Element, cfg: CaterpillarConfig) -> None:
    s = cfg.sim
    n = cfg.body.n_segments
    nm = Names(n)
    equality = ET.SubElement(root, "equality")
    grips = []
    for i in range(n):
        if s.grip_constraint == "tendon":
            # the x spring: a horizontal tendon to the anchor ahead, whose length it keeps
            attrs = {"name": nm.grip(i), "class": "grip", "tendon1": nm.grip(i), "polycoef": "0 0 0 0 0"}
            grips.append(ET.SubElement(equality, "tendon", attrs))
            continue
        attrs = {"name": nm.grip(i), "class": "grip", "site1": nm.segment(i), "site2": nm.anchor(i)}
        if s.grip_constraint == "weld":
            attrs["torquescale"] = "0"  # position only
        grips.append(ET.SubElement(equality, s.grip_constraint, attrs))
    for i in range(n):
        # the hold tendon keeps its length at qpos0, HOLD_LENGTH: the segment's z stays
        ET.SubElement(
            equality, "tendon", {"name": nm.hold(i), "class": "hold", "tendon1": nm.hold(i), "polycoef": "0 0 0 0 0"}
        )
    _set_grip_stiffness(root, grips, cfg)


def _add_sensors(root: ET.Element, cfg: CaterpillarConfig) -> None:
    n = cfg.body.n_segments
    nm = Names(n)
    sensor = ET.SubElement(root, "sensor")
    for i in range(n):
        # The forces the two equalities exert on the segment, measured at their anchors.
        ET.SubElement(sensor, "force", name=nm.grip_force(i), site=nm.anchor(i))
        ET.SubElement(sensor, "force", name=nm.hold_force(i), site=nm.hold(i))
    for i in range(n):
        # The segment's acceleration (world frame, plus -gravity, as an accelerometer reads):
        # the hold's force less m a is the force that cancels the segment's other forces.
        ET.SubElement(sensor, "framelinacc", name=nm.acceleration(i), objtype="site", objname=nm.segment(i))
    if cfg.sim.coulomb == "tendon":
        for i in range(n):
            # The net force of the segment's contacts (world frame): its z is the substrate's
            # normal force N, which sets its dry friction's limit (the step's face pushes in x).
            ET.SubElement(sensor, "contact", name=nm.normal(i), geom1=nm.contact(i), data="force", reduce="netforce")


def _set_grip_stiffness(root: ET.Element, grips: list[ET.Element], cfg: CaterpillarConfig) -> None:
    """solref of each gripper equality, so that it holds like a spring of stiffness k_grip.

    For a soft equality with impedance d and solref = (-K, 0), MuJoCo's constraint
    force in one held direction obeys (m + 1/R) a = F - (K / (d R)) r, where m is
    the segment's mass in that direction, r the distance from the anchor and
    R = (1 - d) / d * w the regularizer, with w the body's inverse weight at qpos0
    (`body_invweight0`, MuJoCo's approximation of 1/m: 2 / (3 m) here, because it
    averages over the absent y direction too). The static stiffness K / (d R) equals
    k_grip for K = k_grip (1 - d) w; the inertia grows by 1 / (m R), 8 % at d = 0.05.
    w is read from a first compile of the model.
    """
    import mujoco

    for g in grips:
        g.set("solref", "-1 0")
    m = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    d = cfg.sim.grip_impedance
    for i, g in enumerate(grips):
        if cfg.sim.grip_constraint == "tendon":
            w = m.tendon_invweight0[m.tendon(Names.grip(i)).id]
        else:
            w = m.body_invweight0[m.body(Names.segment(i)).id, 0]
        g.set("solref", _v(-cfg.body.k_grip * (1.0 - d) * w, 0))


def _segment_contents(body: ET.Element, cfg: CaterpillarConfig, i: int) -> None:
    b = cfg.body
    ET.SubElement(
        body, "inertial", pos="0 0 0", mass=_f(b.m_seg), diaginertia=_v(_POINT_INERTIA, _POINT_INERTIA, _POINT_INERTIA)
    )
    # rgba rather than a material, so a renderer can recolour gripping segments.
    ET.SubElement(
        body,
        "geom",
        {
            "name": f"seg{i}",
            "class": "visual",
            "type": "sphere",
            "size": _f(DRAWN_RADIUS * b.r_seg),
            "rgba": _v(*SEGMENT_RGBA),
        },
    )
    ET.SubElement(body, "geom", {"name": Names.contact(i), "class": "segment_contact"})
    ET.SubElement(body, "site", name=f"seg{i}", size="0.002", group="4")


def _add_substrate(world: ET.Element, cfg: CaterpillarConfig, rho: float) -> None:
    """The visible substrate and its collision surface, offset by r_seg - rho."""
    b, t = cfg.body, cfg.terrain
    extent = max(20.0, 4 * b.body_length)
    off = b.r_seg - rho
    if t.kind == "ceiling":
        _add_ceiling(world, t.ceiling_height, extent, off)
        return
    ground = {"name": "ground", "class": "visual", "type": "plane", "pos": "0 0 0"}
    ET.SubElement(world, "geom", {**ground, "size": _v(extent, 0.5, 0.1), "material": "substrate"})
    contact = {"name": "ground_contact", "class": "substrate_contact", "type": "plane", "pos": _v(0, 0, off)}
    ET.SubElement(world, "geom", {**contact, "size": _v(extent, 1, 0.1)})
    _add_marks(world, extent, 0.0005, below=t.step_x + b.r_seg if t.kind == "step" else None)
    if t.kind == "step":
        _add_step(world, cfg, extent, rho, off)


def _add_ceiling(world: ET.Element, zc: float, extent: float, off: float) -> None:
    """The ceiling at height zc: a drawn slab, its downward-facing contact plane, marks, and
    a light from below."""
    slab = {"name": "ceiling", "class": "visual", "type": "box", "pos": _v(0, 0, zc + 0.01)}
    ET.SubElement(world, "geom", {**slab, "size": _v(extent, 0.5, 0.01), "material": "substrate"})
    plane = {"name": "ceiling_contact", "class": "substrate_contact", "type": "plane", "pos": _v(0, 0, zc - off)}
    ET.SubElement(world, "geom", {**plane, "quat": "0 1 0 0", "size": _v(extent, 1, 0.1)})
    _add_marks(world, extent, zc - 0.0005)
    # the underside faces away from the sun: light it from below
    ET.SubElement(
        world,
        "light",
        name="below",
        pos=_v(0, -1, zc - 3),
        dir=_v(0, 0.3, 1),
        directional="true",
        diffuse="0.6 0.6 0.6",
    )


def _add_step(world: ET.Element, cfg: CaterpillarConfig, extent: float, rho: float, off: float) -> None:
    """The step of Figs. 6 and 7: drawn, and in collision a frictionless face block up to
    eps_hampered below the top, the edge ramp and the top slab."""
    t, r = cfg.terrain, cfg.body.r_seg
    h, xs, eps = t.step_height, t.step_x, t.eps_hampered
    half = extent / 2
    # Drawn with its top at step_height and its face r_seg ahead of step_x, where
    # a drawn ball whose centre is blocked at step_x touches it.
    drawn = {"name": "step", "class": "visual", "type": "box", "pos": _v(xs + r + half, 0, h / 2)}
    ET.SubElement(world, "geom", {**drawn, "size": _v(half, 0.5, h / 2), "material": "substrate"})
    # In centre space (the collision sphere's radius rho added): a centre is blocked at
    # x = step_x while z < h + r_seg - eps_hampered, Eq. (14)'s condition, as the reference
    # does. The paper's face only stops forward motion, so the block is frictionless
    # (condim 1, and priority over the segments' friction). Above it the edge ramp rises
    # by eps_hampered over STEP_RAMP to the top, a slab with the substrate's friction.
    top, face = h + off, xs + rho
    low = top - eps
    block = {"name": "step_contact", "class": "substrate_contact", "type": "box"}
    block.update(pos=_v(face + half, 0, low / 2), size=_v(half, 1, low / 2))
    ET.SubElement(world, "geom", {**block, "condim": "1", "priority": "1", "friction": "0 0 0"})
    # the ramp: a box whose top face runs from (face, low) to (face + STEP_RAMP, top),
    # turned about y; its thickness (2 eps) lies below that line, behind the face
    slope = math.atan2(eps, STEP_RAMP)
    length, thick = math.hypot(eps, STEP_RAMP), eps
    cx = face + 0.5 * STEP_RAMP + thick * math.sin(slope)
    cz = low + 0.5 * eps - thick * math.cos(slope)
    ramp = {"name": "step_edge_contact", "class": "substrate_contact", "type": "box", "pos": _v(cx, 0, cz)}
    quat = _v(math.cos(-slope / 2), 0, math.sin(-slope / 2), 0)
    ET.SubElement(world, "geom", {**ramp, "quat": quat, "size": _v(length / 2, 1, thick)})
    top_slab = {"name": "step_top_contact", "class": "substrate_contact", "type": "box"}
    top_slab.update(pos=_v(face + STEP_RAMP + half, 0, top - eps / 2), size=_v(half, 1, eps / 2))
    ET.SubElement(world, "geom", top_slab)


def _add_marks(world: ET.Element, extent: float, z: float, below: float | None = None) -> None:
    """Distance marks across the substrate, drawn only: every 0.5 m from the origin, the
    whole metres twice as wide (before `below`, where the step begins)."""
    n = int(extent / 0.5)
    for k in range(-n, n + 1):
        x = 0.5 * k
        if below is not None and x >= below:
            break
        width = 0.006 if k % 2 == 0 else 0.003
        ET.SubElement(
            world,
            "geom",
            {
                "name": f"mark{k + n}",
                "class": "visual",
                "type": "box",
                "pos": _v(x, 0, z),
                "size": _v(width, 0.3, 0.0005),
                "material": "mark",
            },
        )


def segment_probe_xml(cfg: CaterpillarConfig | None = None) -> str:
    """One segment of the caterpillar on its substrate, free in the plane (slide x,
    slide z, hinge), built with the same geoms and contact parameters as the chain:
    for tests of the contact model (a turned segment must slide, not roll)."""
    cfg = cfg or CaterpillarConfig()
    full = ET.fromstring(to_xml(cfg))
    probe = ET.Element("mujoco", model="segment_probe")
    for tag in ("compiler", "option", "visual", "default", "asset"):
        probe.append(full.find(tag))
    world = ET.SubElement(probe, "worldbody")
    for geom in full.find("worldbody").findall("geom"):
        world.append(geom)
    x, z = initial_positions(cfg)[0]
    body = ET.SubElement(world, "body", name="seg0", pos=_v(x, 0, z))
    ET.SubElement(body, "joint", name="x", type="slide", axis="1 0 0")
    ET.SubElement(body, "joint", name="z", type="slide", axis="0 0 1")
    ET.SubElement(body, "joint", name="pitch", type="hinge", axis="0 1 0")
    _segment_contents(body, cfg, 0)
    return ET.tostring(probe, encoding="unicode")


# ---------------------------------------------------------------------------
# Standard models
# ---------------------------------------------------------------------------


def _std(n: int, kind: str) -> CaterpillarConfig:
    body = config_lib.BodyConfig(n_segments=n)
    return CaterpillarConfig(body=body, terrain=config_lib.Terrain(kind=kind))


STANDARD_MODELS = {
    "caterpillar5_flat.xml": lambda: _std(5, "flat"),
    "caterpillar5_step.xml": lambda: _std(5, "step"),
    "caterpillar5_ceiling.xml": lambda: CaterpillarConfig(
        body=config_lib.ground_ceiling(5), terrain=config_lib.Terrain(kind="ceiling")
    ),
    "caterpillar40_flat.xml": lambda: _std(40, "flat"),
    "caterpillar80_flat.xml": lambda: _std(80, "flat"),
}


def write_standard_models(out_dir: str | pathlib.Path) -> list[pathlib.Path]:
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for fname, make in STANDARD_MODELS.items():
        path = out / fname
        path.write_text(to_xml(make(), model_name=fname[:-4]))
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sensecpg_mj.model",
        description="Generate the caterpillar MJCF models. With --write DIR, writes the standard "
        "models (5 segments flat/step/ceiling, 40 and 80 segments flat); otherwise prints "
        "one model to stdout.",
    )
    parser.add_argument("--write", metavar="DIR", help="write the standard models into DIR")
    parser.add_argument("--segments", type=int, default=5, help="N for the printed model (default 5)")
    parser.add_argument("--terrain", choices=["flat", "step", "ceiling"], default="flat")
    parser.add_argument(
        "--body",
        choices=sorted(config_lib.VARIANTS),
        default="table1",
        help="named body variant of the paper (default table1)",
    )
    args = parser.parse_args(argv)
    if args.write:
        for p in write_standard_models(args.write):
            print(p)
        return 0
    try:
        cfg = CaterpillarConfig(
            body=config_lib.variant(args.body, args.segments), terrain=config_lib.Terrain(kind=args.terrain)
        )
    except ValueError as e:
        parser.error(str(e))
    sys.stdout.write(to_xml(cfg))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
