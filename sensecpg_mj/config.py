"""Body, terrain and simulation configuration: the one home of every default.

The paper's Table 1 is written once, as the defaults of `BodyConfig`. The named
variants of the paper (condition A, condition B, the ground/ceiling body) are
derived from it with `dataclasses.replace`, so a change to Table 1 reaches them.

Everything downstream (the MJCF generator, the CPG, the reference model, the
suite, the trainer) reads its numbers from these objects; none of them repeats a
default.

Units are SI throughout: m, kg, s, rad.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal, Mapping

__all__ = [
    "BodyConfig",
    "RTTS_SENSORS",
    "SEG_DAMPING",
    "Terrain",
    "SimOptions",
    "CaterpillarConfig",
    "VARIANTS",
    "variant",
    "parse_assignments",
    "default_contact_timeconst",
    "condition_a",
    "condition_b",
    "ground_ceiling",
    "THETA_MIN_FIG8_CAPTION",
    "PAPER_K_RTTS",
    "RTTS_READINGS",
    "paper_k_rtts",
]

# Fig. 8's caption says condition B could bend "from -1.407 to 1.570"; the text
# only raises the bending angle. The default keeps Table 1's warping angle and
# this value is offered as an option (see docs/DECISIONS.md).
THETA_MIN_FIG8_CAPTION = -1.407


def _check_finite(obj: Any) -> None:
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, bool) or v is None:
            continue
        if isinstance(v, (int, float)) and not math.isfinite(v):
            raise ValueError(f"{type(obj).__name__}.{f.name} must be a finite number, got {v!r}")


def _check_range(
    obj: Any,
    name: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> None:
    v = getattr(obj, name)
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        raise ValueError(f"{type(obj).__name__}.{name} must be a number, got {v!r}")
    bad = (lo is not None and (v <= lo if lo_open else v < lo)) or (hi is not None and (v >= hi if hi_open else v > hi))
    if bad:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else repr(lo)
        hi_s = "inf" if hi is None else repr(hi)
        raise ValueError(f"{type(obj).__name__}.{name} = {v!r} is out of range; allowed: {left}{lo_s}, {hi_s}{right}")


# What the intersegment damper c_seg acts on (BodyConfig.seg_damping).
SEG_DAMPING = ("axial", "full")
RTTS_SENSORS = ("torque", "force")


@dataclasses.dataclass(frozen=True)
class BodyConfig:
    """The caterpillar body and its CPG: Table 1 of the paper, plus N.

    Attribute names follow the paper's symbols (k_RTTS -> `k_rtts`, Theta_max ->
    `theta_max`, ...). Segment 0 is the tail and segment N-1 the head.
    """

    n_segments: int = 5
    """N, the number of segments (point masses). The paper uses 5, 40 and 80."""

    # --- Table 1 -----------------------------------------------------------
    omega: float = 3.14
    """Nominal angular velocity of every oscillator, rad/s (Eq. 1)."""
    theta_grip: float = 0.0
    """Gripping threshold: a gripper holds when sin(phi_grip) <= theta_grip."""
    theta_max: float = 1.047
    """Maximum bending angle of an RTTS, rad (Eq. 11); positive = bending."""
    theta_min: float = -1.047
    """Maximum warping angle of an RTTS, rad (Eq. 11); negative = warping."""
    k_ts: float = 0.007
    """Spring constant of the passive torsion spring TS, kg m^2 s^-2 rad^-1."""
    c_ts: float = 0.007
    """Damping coefficient of the TS, kg m^2 s^-1 rad^-1."""
    k_rtts: float = 0.07
    """Spring constant of the real-time tunable torsion spring, kg m^2 s^-2 rad^-1."""
    k_grip: float = 1000.0
    """Spring constant of a gripper, kg s^-2."""
    c_grip: float = 10.0
    """Damping coefficient of a gripper, kg s^-1."""
    k_seg: float = 300.0
    """Spring constant of the intersegment Kelvin-Voigt element, kg s^-2."""
    c_seg: float = 10.0
    """Damping coefficient of the intersegment Kelvin-Voigt element, kg s^-1."""
    seg_damping: str = "axial"
    """What c_seg damps: "axial", the rate of change of the link's length (the paper's
    Kelvin-Voigt element; the default), or "full", the whole relative velocity of the
    two segments, as the authors' code does, which also damps the turning of the link
    (docs/DECISIONS.md, "The intersegment element")."""
    rtts_sensor: str = "torque"
    """What T_s of Eq. (12) reads: "torque", the RTTS torque k_RTTS (theta_tar - theta),
    N m, as the equations define it (the default), or "force", that torque over the
    lever arm 2 r_seg, N, the scale the authors' code reports (docs/DECISIONS.md,
    "The RTTS sensor is the torque")."""
    eta_viscosity: float = 1.0
    """Viscous friction coefficient on a touching, non-gripping segment, kg s^-1.

    Table 1 prints the unit as kg s^-2; a force eta * xdot needs kg s^-1.
    """
    eta_static: float = 0.1
    """Static Coulomb friction coefficient."""
    eta_dynamic: float = 0.1
    """Dynamic Coulomb friction coefficient."""
    r_seg: float = 0.035
    """Virtual radius of a segment, m; the rest length of a link is 2 r_seg."""
    m_seg: float = 0.003
    """Mass of a segment, kg. (The text's "150 g" body would be 0.03 kg a segment.)"""
    g: float = 9.8
    """Gravitational acceleration, m s^-2."""

    # --- from the text -------------------------------------------------------
    f_max: float = 1.0
    """Clip of the feedback terms f_cos and f_sin, Eqs. (2)-(3)."""
    rtts_phase0: float = 0.0
    """Initial phase of every RTTS oscillator ("all the oscillators were in phase")."""
    gripper_phase0: float = 0.0
    """Initial phase of every gripper oscillator (3 pi / 2 on the ground/ceiling)."""

    def __post_init__(self) -> None:
        if isinstance(self.n_segments, bool) or not isinstance(self.n_segments, int):
            raise ValueError(f"BodyConfig.n_segments must be an integer >= 3, got {self.n_segments!r}")
        _check_finite(self)
        _check_range(self, "n_segments", 3)
        for name in (
            "k_ts",
            "c_ts",
            "k_rtts",
            "k_grip",
            "c_grip",
            "k_seg",
            "c_seg",
            "eta_viscosity",
            "eta_static",
            "eta_dynamic",
            "g",
            "f_max",
        ):
            _check_range(self, name, 0.0)
        for name in ("r_seg", "m_seg", "omega"):
            _check_range(self, name, 0.0, lo_open=True)
        _check_range(self, "theta_grip", -1.0, 1.0)
        _check_range(self, "theta_max", -math.pi, math.pi)
        _check_range(self, "theta_min", -math.pi, self.theta_max)
        if self.rtts_sensor not in RTTS_SENSORS:
            raise ValueError(
                f"BodyConfig.rtts_sensor must be one of {', '.join(map(repr, RTTS_SENSORS))}, got {self.rtts_sensor!r}"
            )
        if self.seg_damping not in SEG_DAMPING:
            raise ValueError(
                f"BodyConfig.seg_damping must be one of {', '.join(map(repr, SEG_DAMPING))}, got {self.seg_damping!r}"
            )

    # Derived counts, in the order the suite uses (Eq. 12 and the action vector).
    @property
    def n_rtts(self) -> int:
        """Number of RTTS oscillators: one per interior segment, 1..N-2."""
        return self.n_segments - 2

    @property
    def n_oscillators(self) -> int:
        """RTTS oscillators 1..N-2, then gripper oscillators 0..N-1."""
        return self.n_rtts + self.n_segments

    @property
    def n_mechanosensors(self) -> int:
        """Eq. (12): N-2 RTTS torques, N gripper x tensions, N gripper z tensions."""
        return self.n_rtts + 2 * self.n_segments

    @property
    def middle(self) -> int:
        """Index of the middle segment, whose x displacement is the reward."""
        return self.n_segments // 2

    @property
    def rtts_sensor_scale(self) -> float:
        """Factor from the RTTS torque to the T_s reading: 1, or 1 / (2 r_seg) for "force"."""
        return 1.0 if self.rtts_sensor == "torque" else 1.0 / (2.0 * self.r_seg)

    @property
    def body_length(self) -> float:
        """N * 2 r_seg, the length the paper divides by (5 x 0.07 m = 0.35 m)."""
        return self.n_segments * 2.0 * self.r_seg

    def replace(self, **changes: Any) -> "BodyConfig":
        return dataclasses.replace(self, **changes)


# The k_RTTS that the text gives the body conditions (Different body dynamics, Different
# environmental conditions). Table 1's k_TS, c_TS and k_RTTS (0.007, 0.007, 0.07) are 2 r_seg
# times round numbers (0.1, 0.1, 1.0), and the authors' simulator applies the RTTS as a force
# k (theta_tar - theta) with no lever arm: these numbers are in that force unit, N/rad, and
# the torque constant of the model is 2 r_seg times them (docs/DECISIONS.md, "The units of
# the body conditions' k_RTTS").
PAPER_K_RTTS = {"condition_a": 0.7, "condition_b": 3.0, "ground_ceiling": 5.0}
RTTS_READINGS = ("force", "torque")
"""How the text's k_RTTS values are read: "force" (N/rad, the default: times 2 r_seg gives
the torque constant) or "torque" (N m/rad, as Table 1's unit; an ablation)."""


def paper_k_rtts(variant_name: str, r_seg: float, reading: str = "force") -> float:
    """The torque constant k_RTTS (N m/rad) of a body condition of the paper under a reading
    of its unit (`RTTS_READINGS`)."""
    if reading not in RTTS_READINGS:
        raise ValueError(f"the k_RTTS reading must be one of {', '.join(map(repr, RTTS_READINGS))}, got {reading!r}")
    value = PAPER_K_RTTS[variant_name]
    return round(value * 2.0 * r_seg, 12) if reading == "force" else value


def condition_a(n_segments: int = 5, rtts_reading: str = "force") -> BodyConfig:
    """Body condition A (Fig. 8a): weak RTTS and weak links ("k_RTTS = 0.7", read as N/rad)."""
    base = BodyConfig(n_segments=n_segments)
    return base.replace(k_rtts=paper_k_rtts("condition_a", base.r_seg, rtts_reading), k_seg=20.0)


def condition_b(n_segments: int = 5, theta_min: float | None = None, rtts_reading: str = "force") -> BodyConfig:
    """Body condition B (Fig. 8b): strong RTTS and links, bending up to 1.570 rad.

    `theta_min` defaults to Table 1's -1.047; pass `THETA_MIN_FIG8_CAPTION` for the
    caption's reading.
    """
    base = BodyConfig(n_segments=n_segments)
    return base.replace(
        k_rtts=paper_k_rtts("condition_b", base.r_seg, rtts_reading),
        k_seg=300.0,
        theta_max=1.570,
        theta_min=base.theta_min if theta_min is None else theta_min,
    )


def ground_ceiling(n_segments: int = 5, rtts_reading: str = "force") -> BodyConfig:
    """The body of the ground and ceiling experiments (Fig. 9)."""
    base = BodyConfig(n_segments=n_segments)
    return base.replace(
        k_seg=300.0,
        c_seg=10.0,
        k_rtts=paper_k_rtts("ground_ceiling", base.r_seg, rtts_reading),
        theta_grip=math.sin(math.pi / 4),
        gripper_phase0=1.5 * math.pi,
    )


def table1(n_segments: int = 5) -> BodyConfig:
    """Table 1 as printed."""
    return BodyConfig(n_segments=n_segments)


VARIANTS = {
    "table1": table1,
    "condition_a": condition_a,
    "condition_b": condition_b,
    "ground_ceiling": ground_ceiling,
}


def variant(name: str, n_segments: int = 5, rtts_reading: str = "force") -> BodyConfig:
    """A named body variant of the paper; raises ValueError listing the names.
    `rtts_reading` reads the text's k_RTTS of the body conditions (`RTTS_READINGS`);
    Table 1's body has its own unit."""
    if name not in VARIANTS:
        raise ValueError(f"unknown body variant {name!r}; choose one of {sorted(VARIANTS)}")
    if name == "table1":
        return VARIANTS[name](n_segments)
    return VARIANTS[name](n_segments, rtts_reading=rtts_reading)


def parse_assignments(cls: type, texts: list[str] | tuple[str, ...], what: str) -> dict[str, Any]:
    """{"m_seg": 0.03} from ["m_seg=0.03"]: KEY=VALUE strings of fields of the dataclass
    `cls`, each VALUE read as the type of the field's default (a float where that is None).
    Raises ValueError naming the bad item and the valid keys; `what` names the option."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for text in texts:
        key, sep, value = text.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise ValueError(f"{what} takes KEY=VALUE, got {text!r} (e.g. {what} {next(iter(fields))}=...)")
        if key not in fields:
            raise ValueError(f"{what}: unknown field {key!r}; valid: {', '.join(sorted(fields))}")
        default = fields[key].default
        try:
            if isinstance(default, bool):
                if value.lower() not in ("true", "false"):
                    raise ValueError
                v: Any = value.lower() == "true"
            elif isinstance(default, int):
                v = int(value)
            elif isinstance(default, str):
                v = value
            else:
                v = float(value)
        except ValueError:
            kind = type(default).__name__ if default is not None else "float"
            raise ValueError(f"{what} {key}: {value!r} is not a {kind}") from None
        if key in out:
            raise ValueError(f"{what} {key} is given twice")
        out[key] = v
    return out


TerrainKind = Literal["flat", "step", "ceiling"]


@dataclasses.dataclass(frozen=True)
class Terrain:
    """The substrate: flat ground, a step, or a ceiling."""

    kind: TerrainKind = "flat"
    step_height: float = 0.08
    """Height of the step, m (Nonsteady motion: 8.0 cm)."""
    step_x: float = 0.35
    """x position of the step's face, m (35 cm). A segment's centre is blocked
    there while it is lower than the step top plus r_seg (the paper's bound is
    eps_hampered lower; docs/DECISIONS.md, "The step in centre space")."""
    eps_hampered: float = 1.0e-3
    """epsilon_hampered of Eq. (14), m."""
    ceiling_height: float = 0.5
    """Height of the ceiling's underside, m (the ceiling task); the body hangs below it."""

    def __post_init__(self) -> None:
        if self.kind not in ("flat", "step", "ceiling"):
            raise ValueError(f"Terrain.kind must be one of 'flat', 'step', 'ceiling', got {self.kind!r}")
        _check_finite(self)
        _check_range(self, "step_height", 0.0)
        _check_range(self, "eps_hampered", 0.0)
        _check_range(self, "ceiling_height", 0.0, lo_open=True)

    def height(self, x):
        """h(x), the height of the substrate under x (0 off the step)."""
        import numpy as np

        if self.kind != "step":
            return np.zeros_like(np.asarray(x, dtype=float))
        return np.where(np.asarray(x) >= self.step_x, self.step_height, 0.0)


@dataclasses.dataclass(frozen=True)
class SimOptions:
    """Numerics of the MuJoCo model: the choices the paper does not make.

    Each default was chosen by measurement; docs/DECISIONS.md has the commands.
    """

    timestep: float | None = None
    """Physics timestep, s. None picks `default_timestep(body)`."""
    control_dt: float = 0.01
    """Control (state) update period of the paper, s: Eq. (1) is integrated once
    per control step."""
    contact_radius: float = 1.0e-4
    """Radius of the collision sphere at each segment centre, m. The substrate's
    collision surface is offset by r_seg - contact_radius, so contacts act at the
    centre and a turning segment cannot roll (the paper's point masses slide)."""
    grip_impedance: float = 0.05
    """MuJoCo impedance d of a gripper equality (a connect by default). With solref =
    (-k_grip (1 - d) w, 0), w the segment's body_invweight0 (about 2 / (3 m_seg)), the
    grip is a spring of stiffness k_grip; the segment's inertia along the held
    directions grows by about 8 % at d = 0.05. See docs/DECISIONS.md, "How the connect
    maps onto k_grip"."""
    hold_clearance: float | None = 5.0e-4
    """How far off the substrate's surface (in centre space) a gripping segment is held,
    m: the z hold's anchors go there, so the segment's soft contact separates and the hold
    is its only z constraint (no constraint fight, no friction while gripping). It must
    exceed the hold's own give under load (docs/DECISIONS.md, "The gripper"). None anchors
    the hold where the segment is, as sensecpg-mj 0.1 did: the hold then fights the
    contact. It is kept only as the validation's negative control."""
    hold_impedance: float = 0.99
    """solimp d of the tendon equality that holds a gripping segment's z: hard."""
    hold_timeconst: float | None = None
    """solref time constant of that equality, s; None is two timesteps, the smallest
    MuJoCo keeps stable."""
    min_link_fraction: float = 0.5
    """A link cannot be compressed below this fraction of its rest length 2 r_seg (a
    limit on its slide): the paper's point masses may pass through each other when the
    stiff RTTS of conditions A, B and the ground/ceiling body crush a link, which is
    singular. It never binds in Table 1 gaits (docs/DECISIONS.md)."""
    max_bend: float = 2.5
    """|bending angle| limit, rad: a hinge folded to pi would put a segment's neighbours
    on top of each other."""
    grip_constraint: Literal["tendon", "connect", "weld"] = "tendon"
    """The equality that is a gripper's x spring. "tendon" (the default): a horizontal
    tendon to an anchor HOLD_LENGTH ahead, whose length it keeps, so it acts along x only,
    as the paper's gripper does. "connect" and a position-only "weld" (torquescale 0), what
    sensecpg-mj 0.1 used, are the same 3-D spring: they also spring the segment's z against
    the z hold, which rings at a grip's onset (docs/DECISIONS.md, "The gripper")."""
    landing_tolerance: float = 0.0
    """A segment is on the substrate when its centre is at most this far above its resting
    height, m (a pressed one is below it, in MuJoCo's soft contact). 0 is the paper's rule,
    z <= r_seg: MuJoCo's segment-substrate contact begins exactly there, so a segment is on
    the substrate while its contact is, and one grazing the substrate from above is not and
    cannot start a grip (docs/DECISIONS.md, "On the substrate"). Set to touch_tolerance it
    gives the rule of before 0.2.3 exactly: a segment is on the substrate anywhere within
    that band, gripping or not, so a hovering one may grip (the ablation, and what a config
    saved before 0.2.3 is read with)."""
    touch_tolerance: float = 6.0e-4
    """A segment that its gripper has just released stays on the substrate until its contact
    begins, while its centre is at most this far above its resting height, m: the gripper
    held it hold_clearance (0.5 mm) off the contact, and 0.1 mm covers the hold's give. A
    gripping segment is always on the substrate, as the paper's frozen z keeps it there."""
    grip_start: Literal["contact", "touching"] = "contact"
    """Where a grip can begin. "contact" (the default, 0.2.4): on a segment whose contact has
    begun (the paper's z <= r_seg), or one its gripper has just released and that is still
    settling from the hold's clearance within touch_tolerance, as the paper's frozen z keeps
    it on the substrate. "touching" (0.2.3): on any segment on the substrate, so also on one
    lifting off its contact within the 0.6 mm band, which the paper's z > r_seg would not
    allow: under the Kuramoto controller segment 1 gripped 0.072 of the time against the
    reference's 0.031 (docs/DECISIONS.md, "A grip begins on the contact"). Friction keeps
    the band either way. A config saved without this field is read with "touching"."""
    grip_tolerance: float = 2.0e-5
    """With grip_start "contact", a grip can begin on a segment at most this far above its
    resting height, m: the give of MuJoCo's soft contact, in which a resting segment sits
    about 17 um deep on Table 1's body and jitters a few micrometres about that, so that
    one resting with little load can read a few micrometres above its resting height. At 0
    such a segment missed the grip the paper's gave it, and Table 1's lag-1.0 wave went
    8.6 % further than the reference's; at 20 um the two agree within 0.4 %."""
    ts_lever: Literal["paper", "link"] = "paper"
    """The lever arm of the TS and RTTS forces. "paper" (the default since 0.2.7): F = T / (2 r_seg)
    on each neighbour, as the paper and the authors' simulator apply them, by adding to the
    hinges' torque the difference from their own T / L once per control step
    (`sensecpg_mj.lever`). "link" (the default until 0.2.6, the ablation): the MuJoCo hinges alone,
    T / L through each link's actual length. The two part as links shorten: a head pushed
    against the step's face shortens its link to 66 mm, and under "link" it is pressed on the
    ground with half the paper's force and rides up the face on the step's default wave.
    "paper" gives MuJoCo the reference's forces to rounding (docs/DECISIONS.md, "The paper's
    lever arm")."""
    coulomb: Literal["contact", "tendon"] = "tendon"
    """Where the substrate's Coulomb friction (eta_dynamic sliding, eta_static at rest) acts.
    "tendon" (the default since 0.2.7): the segment-substrate contacts are frictionless (condim 1),
    and each segment has a horizontal tendon whose dry friction (MuJoCo's frictionloss, a
    constraint that holds the segment up to a limit and slides at it) is set each control
    step to eta N for a free segment on the substrate, N the z force of its contact then and
    eta eta_static if it is at rest, eta_dynamic if it slides (`sensecpg_mj.cpg`). A batch
    sets it per copy (`mujoco.batch.Batch.expand`). "contact" (the default until 0.2.6, the
    ablation): MuJoCo's contact friction. MuJoCo's contact is the convex soft model, in which
    a contact may push its bodies apart while it slides, so a segment pressed on the
    substrate and sliding fast hops off it, which the paper's contact does not allow: the
    closed-loop gate's ground row parts on it under the paper's lever (docs/DECISIONS.md,
    "The ground row's cause")."""
    contact_timeconst: float | None = None
    """solref[0] of the segment-substrate contacts, s. None picks
    `default_contact_timeconst(body, timestep)`."""
    contact_dampratio: float = 1.0
    """solref[1] of the segment-substrate contacts."""
    contact_impedance: float = 0.99
    """solimp dmin = dmax of the contacts: how hard they are."""
    impratio: float = 1.0
    """MuJoCo's frictional-to-normal impedance ratio (elliptic cones)."""
    solver: Literal["Newton", "CG", "PGS"] = "Newton"
    iterations: int = 50
    ls_iterations: int = 20
    tolerance: float = 1.0e-8

    def __post_init__(self) -> None:
        _check_finite(self)
        if self.timestep is not None:
            _check_range(self, "timestep", 0.0, self.control_dt, lo_open=True)
            n = self.control_dt / self.timestep
            if abs(n - round(n)) > 1e-6:
                raise ValueError(
                    f"SimOptions.timestep = {self.timestep!r} must divide control_dt = "
                    f"{self.control_dt!r} into a whole number of substeps"
                )
        _check_range(self, "control_dt", 0.0, lo_open=True)
        _check_range(self, "contact_radius", 0.0, lo_open=True)
        _check_range(self, "grip_impedance", 0.0, 1.0, lo_open=True, hi_open=True)
        _check_range(self, "hold_impedance", 0.0, 1.0, lo_open=True, hi_open=True)
        if self.hold_clearance is not None:
            _check_range(self, "hold_clearance", 0.0)
        if self.hold_timeconst is not None:
            _check_range(self, "hold_timeconst", 0.0, lo_open=True)
        _check_range(self, "touch_tolerance", 0.0)
        _check_range(self, "landing_tolerance", 0.0, self.touch_tolerance)
        _check_range(self, "grip_tolerance", 0.0, self.touch_tolerance)
        if self.contact_timeconst is not None:
            _check_range(self, "contact_timeconst", 0.0, lo_open=True)
        _check_range(self, "contact_dampratio", 0.0, lo_open=True)
        _check_range(self, "contact_impedance", 0.0, 1.0, lo_open=True, hi_open=True)
        _check_range(self, "impratio", 0.0, lo_open=True)
        _check_range(self, "min_link_fraction", 0.0, 1.0, hi_open=True)
        _check_range(self, "max_bend", 0.0, 3.14159, lo_open=True)
        if self.ts_lever not in ("paper", "link"):
            raise ValueError(f"SimOptions.ts_lever must be 'paper' or 'link', got {self.ts_lever!r}")
        if self.coulomb not in ("contact", "tendon"):
            raise ValueError(f"SimOptions.coulomb must be 'contact' or 'tendon', got {self.coulomb!r}")
        if self.grip_start not in ("contact", "touching"):
            raise ValueError(f"SimOptions.grip_start must be 'contact' or 'touching', got {self.grip_start!r}")
        if self.grip_constraint not in ("tendon", "connect", "weld"):
            raise ValueError(
                f"SimOptions.grip_constraint must be 'tendon', 'connect' or 'weld', got {self.grip_constraint!r}"
            )
        if self.solver not in ("Newton", "CG", "PGS"):
            raise ValueError(f"SimOptions.solver must be 'Newton', 'CG' or 'PGS', got {self.solver!r}")
        _check_range(self, "iterations", 1)
        _check_range(self, "ls_iterations", 1)
        _check_range(self, "tolerance", 0.0)


MANY_SEGMENTS = 40
"""From this many segments the soft body takes the larger timestep of `default_timestep`."""


def default_timestep(body: BodyConfig) -> float:
    """The physics timestep used when SimOptions.timestep is None, by RTTS stiffness.

    0.5 ms for every body below `MANY_SEGMENTS` segments (Table 1's, conditions A and B,
    the ground/ceiling body, under either k_RTTS reading), and 2.5 ms for the soft body
    (k_RTTS <= 0.1) with `MANY_SEGMENTS` segments or more (40 and 80); 0.5 ms for a stiff
    body at any length. The contacts and the grippers' z hold take two timesteps
    (`default_contact_timeconst`), so the timestep sets how hard they are: the ceiling's
    gripper tensions are the give of the soft contact and hold under load, and at 1 ms they
    fail the closed-loop gate's ceiling row, at 0.5 ms they pass it (docs/DECISIONS.md,
    "The timestep"; `python train/ceiling_row_study.py`). 0.2.5 took 1 ms up to k_RTTS = 1.
    Stability over 100 s with random feedback (no copy diverges, none passes through the
    substrate): `python -m sensecpg_mj.stability`.
    """
    if body.k_rtts <= 0.1 and body.n_segments >= MANY_SEGMENTS:
        return 0.0025
    return 0.0005


def default_contact_timeconst(body: BodyConfig, timestep: float) -> float:
    """The contacts' solref time constant when SimOptions.contact_timeconst is None: two
    timesteps, the stiffest contact MuJoCo integrates stably, because the paper's contact is
    rigid (the authors' code clips the downward force and velocity at zero). A MuJoCo contact
    stops a segment landing at speed v about v tc / 2 deep: 2.5 mm for a 1 m/s landing at
    the 5 ms of before 0.2.3, which is enough to change which segments reach the substrate
    in a gait that grazes it (docs/DECISIONS.md, "The timestep"). The stiff RTTS of the
    torque ablation (3 and 5 N m rad^-1 on 3 g segments) also need it: a 5 ms contact let
    random feedback drive their segments through the ground ("Contact and friction").
    `body` is kept for rules that depend on it.
    """
    del body
    return 2.0 * timestep


@dataclasses.dataclass(frozen=True)
class CaterpillarConfig:
    """Everything the MJCF generator needs: the body, the terrain, the numerics."""

    body: BodyConfig = dataclasses.field(default_factory=BodyConfig)
    terrain: Terrain = dataclasses.field(default_factory=Terrain)
    sim: SimOptions = dataclasses.field(default_factory=SimOptions)

    def __post_init__(self) -> None:
        for name, cls in (("body", BodyConfig), ("terrain", Terrain), ("sim", SimOptions)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(
                    f"CaterpillarConfig.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}"
                )

    @property
    def timestep(self) -> float:
        return self.sim.timestep if self.sim.timestep is not None else default_timestep(self.body)

    @property
    def contact_timeconst(self) -> float:
        """solref[0] of the contacts: SimOptions' or `default_contact_timeconst`."""
        if self.sim.contact_timeconst is not None:
            return self.sim.contact_timeconst
        return default_contact_timeconst(self.body, self.timestep)

    @property
    def n_substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.sim.control_dt / self.timestep))

    def replace(self, **changes: Any) -> "CaterpillarConfig":
        return dataclasses.replace(self, **changes)

    def with_overrides(
        self,
        body: Mapping[str, Any] | None = None,
        terrain: Mapping[str, Any] | None = None,
        sim: Mapping[str, Any] | None = None,
    ) -> "CaterpillarConfig":
        """A copy with some fields of body, terrain and sim replaced.

        Unknown field names get a ValueError that lists the valid ones.
        """
        parts = {}
        for name, changes in (("body", body), ("terrain", terrain), ("sim", sim)):
            current = getattr(self, name)
            if changes:
                valid = {f.name for f in dataclasses.fields(current)}
                unknown = sorted(set(changes) - valid)
                if unknown:
                    raise ValueError(f"unknown {name} field(s) {unknown}; valid: {sorted(valid)}")
                current = dataclasses.replace(current, **dict(changes))
            parts[name] = current
        return CaterpillarConfig(**parts)

    def to_dict(self) -> dict:
        """The fields, with the timestep and the contact time constant resolved: a saved
        config keeps its physics even if the defaults for its body change later."""
        d = dataclasses.asdict(self)
        d["sim"].update(timestep=self.timestep, contact_timeconst=self.contact_timeconst)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "CaterpillarConfig":
        """The config of `to_dict`. A saved dict whose timestep is None was written before
        saved configs held their resolved numerics (sensecpg-mj 6c72e43): it gets the
        timestep rule of then, with which it ran (k_RTTS <= 0.1: 2 ms, <= 3: 1 ms, else
        0.5 ms), not today's; one whose contact time constant is None, the contact rule of
        before 0.2.3 (5 ms up to k_RTTS = 1, else two timesteps); one without a
        landing_tolerance was written before 0.2.3, when a segment was on the substrate
        anywhere within its touch_tolerance; one without a grip_start, before 0.2.4, when a grip
        could begin anywhere within that band; one without a ts_lever, before 0.2.5, with the
        hinges' own lever ("link"); one without a coulomb, before 0.2.6, with MuJoCo's contact
        friction ("contact"). Unknown sections or fields get a ValueError that
        names them."""
        unknown = sorted(set(d) - {"body", "terrain", "sim"})
        if unknown:
            raise ValueError(f"unknown config section(s) {unknown}; valid: ['body', 'sim', 'terrain']")
        for name, kind in (("body", BodyConfig), ("terrain", Terrain), ("sim", SimOptions)):
            valid = {f.name for f in dataclasses.fields(kind)}
            unknown = sorted(set(d.get(name, {})) - valid)
            if unknown:
                raise ValueError(f"unknown {name} field(s) {unknown}; valid: {sorted(valid)}")
        body = BodyConfig(**d.get("body", {}))
        sim = dict(d.get("sim", {}))
        if "timestep" in sim and sim["timestep"] is None:
            sim["timestep"] = 0.002 if body.k_rtts <= 0.1 else 0.001 if body.k_rtts <= 3.0 else 0.0005
        if "contact_timeconst" in sim and sim["contact_timeconst"] is None:
            ts = sim.get("timestep") or default_timestep(body)
            sim["contact_timeconst"] = 0.005 if body.k_rtts <= 1.0 else 2.0 * ts
        if sim and "landing_tolerance" not in sim:
            sim["landing_tolerance"] = sim.get("touch_tolerance", SimOptions.touch_tolerance)
        if sim and "grip_start" not in sim:
            sim["grip_start"] = "touching"
        if sim and "ts_lever" not in sim:
            sim["ts_lever"] = "link"
        if sim and "coulomb" not in sim:
            sim["coulomb"] = "contact"
        return cls(body=body, terrain=Terrain(**d.get("terrain", {})), sim=SimOptions(**sim))
