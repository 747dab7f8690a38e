"""The 28-DoF AMP humanoid (Isaac Lab / IsaacGymEnvs HumanoidAMP) built with ``mujoco.MjSpec``,
for the reference body or scaled to one subject.

Written from the tables in ``../shared/reference/humanoid.md`` (sections 1, 3, 5), not from the
original XML. Frame: z-up, the body faces +x, its left is +y. Left bodies, joints and geoms are
generated from the right-side definitions by the mirror y -> -y (hinge ranges about x and z
change sign and swap ends; ranges about y stay).

Structure (fixed): 15 bodies (:data:`BODY_NAMES`), a free joint ``root`` on the pelvis, 28 hinges
in 12 joints (:data:`JOINT_NAMES`, also the qpos/qvel order after the root), one position
actuator per hinge named after it (``ctrl`` = target angle in radians, ``ctrlrange`` = joint
range), box soles ``right_foot_sole`` / ``left_foot_sole``, a ``floor`` plane, a site ``l5s1``
on the torso at the abdomen joint anchor and key-body sites :data:`KEY_SITES` at the origins of
the bodies of the same name (sites and bodies have separate MuJoCo namespaces, so no suffix).

Physics: ``timestep`` 1/120 s, ``implicitfast``; PD as ``<position kp>`` actuators with
``forcerange`` = torque limit, and kd as joint ``damping`` plus joint ``armature``: the
variant humanoid.md section 3 measured as stable at 1/120 s with the ASE gains (``kv`` on a
force-limited actuator diverged). Gains: :mod:`ergorl.sim.gains` (ASE set by default).
Contacts: condim 3, friction (1, 0.005, 0.0001) (MuJoCo's default; the original's condim 1 is
frictionless in MuJoCo); parent-child pairs are excluded by MuJoCo.

Per-subject scaling (``subject`` = one row of the subject table)
-----------------------------------------------------------------
* Lengths: the body offsets that span a subject segment are set to the subject's SMPL
  joint-centre length (``upper_arm_m`` = shoulder -> elbow offset, ``forearm_m``, ``thigh_m``,
  ``shank_m``, ``trunk_m`` (hip-joint centre -> shoulder-joint centre) = the height of the
  shoulder joints above the hips, all trunk offsets scaled alike, ``shoulder_width_m`` and
  ``hip_width_m`` = lateral offsets of the shoulders and hips). Each segment's geoms (sizes,
  positions, fromto) scale by its ratio ``r = length / reference length``. The hand, foot and
  head have no distal joint in the humanoid; their reference lengths are the SMPL-proportioned
  lengths of a 1.611 m body (:data:`REFERENCE_LENGTHS_M`). ``leg_length_m`` and ``stature_m`` are
  not used for geometry: the humanoid's stature follows from its segments (:func:`standing_height`).
* Masses: ``mass_kg`` split over the bodies by de Leva (1996) segment fractions (by ``gender``;
  ``neutral`` or absent = mean of male and female); the trunk is split pelvis 0.4255 / torso
  0.5745 (Winter 2009: pelvis + half abdomen / thorax + half abdomen). Within a body the mass goes
  to its geoms in proportion to reference density x scaled volume; MuJoCo computes inertia from
  the geoms. The reference body (``subject=None``) keeps the original densities (48.89 kg).
* Ranges: the table ranges narrowed by the subject's ROM columns (``rom_<motion>_deg``) on the
  side of the motion given by :data:`ANATOMICAL_MOTIONS` (e.g. hip flexion = negative hip_y).
* Gains: :class:`ergorl.sim.gains.GainScale` with ``m = mass_kg / 48.89`` and ``h`` = ratio of
  (trunk + thigh + shank), the pelvis-to-neck chain that sets the gravity moment arm:
  kp, torque ~ m h; kd ~ m h^1.5; armature ~ m h^2; torque limits also times the strength
  modulation of ``strength_index`` (:func:`ergorl.sim.gains.strength_modulation`).

Notes
-----
* The humanoid's pelvis origin is at hip-joint height (SMPL's pelvis joint is ~0.09 m above the
  hips) and its neck joint sits just below its shoulders (SMPL's is ~5 cm above them), so the
  subject table measures ``trunk_m`` from the hip-joint centre to the shoulder-joint centre: the
  humanoid's shoulders then sit over its hips exactly as high as the subject's, which is what
  arm retargeting needs; the head follows the humanoid's own proportions.
* Standing on zero targets (ASE gains) settles into a static backward lean: COM ~2.3 cm behind the
  ankles and the pelvis ~1.6-1.9 cm back after 5 s (PD sag; the ankles give only ~1.9 x m g h).
* kd is joint damping, which MuJoCo does not clamp by the actuator's forcerange: a joint cannot
  move faster than ``torque_limit / kd`` (``humanoid.damping`` scales kd on its own for this).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any
from xml.etree import ElementTree

import mujoco
import numpy as np

from ergorl.body.norms import DE_LEVA_MASS_PERCENT, default_rom_deg, default_strength_index
from ergorl.errors import ConfigError
from ergorl.rates import CONTROL_SUBSTEPS, PHYSICS_TIMESTEP_S
from ergorl.sim.gains import (
    DEFAULT_DAMPING, DEFAULT_GAIN_SET, DEFAULT_STIFFNESS, UNIT_SCALE, GainScale, JointGains, gain_set,
    strength_modulation,
)

log = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]
Subject = Mapping[str, Any]  # numbers (metres, kg, degrees) plus an optional "gender" string

# ----------------------------------------------------------------------------- simulation options
GRAVITY: Vec3 = (0.0, 0.0, -9.81)
CONDIM = 3
GEOM_FRICTION: Vec3 = (1.0, 0.005, 0.0001)  # MuJoCo default sliding/torsional/rolling
FLOOR_FRICTION: Vec3 = (1.0, 0.005, 0.0001)  # Isaac Lab ground: static/dynamic friction 1.0
JOINT_SOLIMPLIMIT = (0.0, 0.99, 0.01, 0.5, 2.0)  # original default class "body" (first three)
ROOT_HEIGHT_M = 1.0  # pelvis body position in the spec; stand_qpos() sets the standing height

# ----------------------------------------------------------------------------------- names
SIDES = ("right", "left")
BODY_NAMES: tuple[str, ...] = (
    "pelvis", "torso", "head",
    "right_upper_arm", "right_lower_arm", "right_hand", "left_upper_arm", "left_lower_arm", "left_hand",
    "right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin", "left_foot",
)
# Isaac Lab humanoid_amp key_body_names (the 81-D observation's 4 key bodies).
KEY_BODIES: tuple[str, ...] = ("right_hand", "left_hand", "right_foot", "left_foot")
KEY_SITES: tuple[str, ...] = (*KEY_BODIES, "head")  # sites at those body origins
L5S1_SITE = "l5s1"
SOLE_GEOMS: tuple[str, ...] = ("right_foot_sole", "left_foot_sole")
FLOOR_GEOM = "floor"
FOOT_BODIES: tuple[str, ...] = ("right_foot", "left_foot")

# ----------------------------------------------------------------------------- segment lengths
REFERENCE_STATURE_M = 1.611  # measured, humanoid.md section 1a
# Joint-centre lengths / stature of the SMPL neutral average skeleton (the published rest
# offsets in ergorl.embedded.smpl_standin, 1.703 m body).
SMPL_LENGTH_FRACTIONS: Mapping[str, float] = MappingProxyType({
    "trunk": 0.3320, "neck_head": 0.0600, "shoulder_width": 0.2297, "upper_arm": 0.1526,
    "forearm": 0.1570, "hand": 0.0526, "hip_width": 0.0699, "thigh": 0.2276, "shank": 0.2498,
    "foot": 0.0851,
})
SEGMENTS: tuple[str, ...] = tuple(SMPL_LENGTH_FRACTIONS)
# Offsets of the reference humanoid (humanoid.md 1a) that each subject length replaces; hand, foot
# and neck-head have no distal joint, so they take the SMPL-proportioned length at 1.611 m.
_PELVIS_TO_TORSO_M = 0.236151
_TORSO_TO_NECK_M = 0.223894
_SHOULDER_Y_M = 0.18311
_SHOULDER_Z_M = 0.2435  # shoulder joints above the torso origin
_HIP_Y_M = 0.084887
_UPPER_ARM_M = 0.274788
_FOREARM_M = 0.258947
_THIGH_M = 0.421546
_SHANK_M = 0.40987
REFERENCE_LENGTHS_M: Mapping[str, float] = MappingProxyType({
    "trunk": _PELVIS_TO_TORSO_M + _SHOULDER_Z_M,  # hips -> shoulder joints
    "neck_head": SMPL_LENGTH_FRACTIONS["neck_head"] * REFERENCE_STATURE_M,
    "shoulder_width": 2 * _SHOULDER_Y_M,
    "upper_arm": _UPPER_ARM_M,
    "forearm": _FOREARM_M,
    "hand": SMPL_LENGTH_FRACTIONS["hand"] * REFERENCE_STATURE_M,
    "hip_width": 2 * _HIP_Y_M,
    "thigh": _THIGH_M,
    "shank": _SHANK_M,
    "foot": SMPL_LENGTH_FRACTIONS["foot"] * REFERENCE_STATURE_M,
})
# Segments of the pelvis -> neck chain whose length ratio sets the gravity moment arm h.
HEIGHT_SEGMENTS: tuple[str, ...] = ("trunk", "thigh", "shank")

# Drillis & Contini fractions of stature (Winter Fig. 4.1; ergonomics.md 6.3). Trunk = acromion
# (0.818) - greater trochanter (0.530); neck_head = chin to vertex; widths "commonly cited".
DRILLIS_CONTINI_FRACTIONS: Mapping[str, float] = MappingProxyType({
    "trunk": 0.818 - 0.530, "neck_head": 0.130, "shoulder_width": 0.259, "upper_arm": 0.186,
    "forearm": 0.146, "hand": 0.108, "hip_width": 0.191, "thigh": 0.245, "shank": 0.246,
    "foot": 0.152,
})

# ------------------------------------------------------------------------------------ masses
# Winter (2009) Table 4.1 trunk parts (fractions of body weight): thorax 0.216, abdomen 0.139,
# pelvis 0.142. The humanoid's abdomen joint sits mid-abdomen, so half the abdomen goes each way.
_WINTER_PELVIS, _WINTER_ABDOMEN, _WINTER_THORAX = 0.142, 0.139, 0.216
PELVIS_TRUNK_SHARE = (_WINTER_PELVIS + _WINTER_ABDOMEN / 2) / (_WINTER_PELVIS + _WINTER_ABDOMEN + _WINTER_THORAX)
TORSO_TRUNK_SHARE = 1.0 - PELVIS_TRUNK_SHARE

# ------------------------------------------------------------------------------- subject columns
LENGTH_COLUMNS: Mapping[str, str] = MappingProxyType({segment: f"{segment}_m" for segment in SEGMENTS})
REQUIRED_COLUMNS: tuple[str, ...] = ("mass_kg", *LENGTH_COLUMNS.values())
MIN_ROM_DEG = 5.0  # a ROM indicator below this is treated as this (keeps every range open)


# ============================================================================ model definition


@dataclass(frozen=True)
class GeomDef:
    """A geom of the reference body. ``axes``: the segments whose ratios scale x, y, z of pos
    and fromto (and a box's half-extents); a radius scales with the z segment (the long axis)."""

    name: str
    kind: str  # "sphere" | "capsule" | "box"
    size: tuple[float, ...]
    density: float  # kg/m^3 (humanoid.md 1a)
    axes: tuple[str, str, str]
    pos: Vec3 = (0.0, 0.0, 0.0)
    fromto: tuple[float, float, float, float, float, float] | None = None

    @property
    def radius_segment(self) -> str:
        return self.axes[2]


@dataclass(frozen=True)
class HingeDef:
    """One hinge: its name, axis ("x", "y" or "z"), table range (degrees) and gain group."""

    name: str
    axis: str
    range_deg: tuple[float, float]
    group: str


@dataclass(frozen=True)
class BodyDef:
    """A body of the reference humanoid, relative to its parent; ``pos_axes`` name the segments
    whose ratios scale the offset's x, y, z."""

    name: str
    parent: str
    pos: Vec3
    pos_axes: tuple[str, str, str]
    geoms: tuple[GeomDef, ...]
    hinges: tuple[HingeDef, ...] = ()
    sites: tuple[str, ...] = ()
    mass_segment: str = ""  # de Leva segment of this body ("" for pelvis/torso: trunk shares)


def _axes(segment: str) -> tuple[str, str, str]:
    return (segment, segment, segment)


def _ball(prefix: str, ranges_deg: Mapping[str, tuple[float, float]], group: str) -> tuple[HingeDef, ...]:
    """Three hinges about x, y, z (in that order) named ``{prefix}_x`` etc."""
    return tuple(HingeDef(f"{prefix}_{axis}", axis, ranges_deg[axis], group) for axis in "xyz")


_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
_WIDTH_AXES = ("trunk", "shoulder_width", "trunk")

# Centre bodies (humanoid.md 1a, 1b). The clavicle is right-sided and mirrored onto the left.
_RIGHT_CLAVICLE = GeomDef("right_clavicle", "capsule", (0.045,), 1100.0, _WIDTH_AXES,
                          fromto=(-0.0060125, -0.0457775, 0.2287955, -0.016835, -0.128177, 0.2376182))
_PELVIS = BodyDef("pelvis", "world", (0.0, 0.0, ROOT_HEIGHT_M), ("", "", ""), (
    GeomDef("pelvis", "sphere", (0.09,), 2226.0, _axes("trunk"), pos=(0.0, 0.0, 0.07)),
    GeomDef("upper_waist", "sphere", (0.07,), 2226.0, _axes("trunk"), pos=(0.0, 0.0, 0.205)),
))
_TORSO_GEOM = GeomDef("torso", "sphere", (0.11,), 1794.0, _axes("trunk"), pos=(0.0, 0.0, 0.12))
_TORSO = BodyDef("torso", "pelvis", (0.0, 0.0, _PELVIS_TO_TORSO_M), _axes("trunk"), (_TORSO_GEOM,),
                 _ball("abdomen", {"x": (-60, 60), "y": (-60, 90), "z": (-50, 50)}, "abdomen"),
                 sites=(L5S1_SITE,))
_HEAD = BodyDef("head", "torso", (0.0, 0.0, _TORSO_TO_NECK_M), _axes("trunk"), (
    GeomDef("head", "sphere", (0.095,), 1081.0, _axes("neck_head"), pos=(0.0, 0.0, 0.175)),),
    _ball("neck", {"x": (-50, 50), "y": (-40, 60), "z": (-45, 45)}, "neck"), sites=("head",), mass_segment="head")

# Right limbs (humanoid.md 1a, 1b); the left ones are their mirror images.
_RIGHT_ARM = (
    BodyDef("right_upper_arm", "torso", (-0.02405, -_SHOULDER_Y_M, _SHOULDER_Z_M), _WIDTH_AXES, (
        GeomDef("right_upper_arm", "capsule", (0.045,), 982.0, _axes("upper_arm"),
                fromto=(0.0, 0.0, -0.05, 0.0, 0.0, -0.23)),),
        _ball("right_shoulder", {"x": (-180, 45), "y": (-180, 60), "z": (-90, 90)}, "shoulder"),
        mass_segment="upper_arm"),
    BodyDef("right_lower_arm", "right_upper_arm", (0.0, 0.0, -_UPPER_ARM_M), _axes("upper_arm"), (
        GeomDef("right_lower_arm", "capsule", (0.04,), 1056.0, _axes("forearm"),
                fromto=(0.0, 0.0, -0.0525, 0.0, 0.0, -0.1875)),),
        (HingeDef("right_elbow", "y", (-160, 0), "elbow"),), mass_segment="forearm"),
    BodyDef("right_hand", "right_lower_arm", (0.0, 0.0, -_FOREARM_M), _axes("forearm"), (
        GeomDef("right_hand", "sphere", (0.04,), 1865.0, _axes("hand")),),
        sites=("right_hand",), mass_segment="hand"),
)
_RIGHT_LEG = (
    BodyDef("right_thigh", "pelvis", (0.0, -_HIP_Y_M, 0.0), _axes("hip_width"), (
        GeomDef("right_thigh", "capsule", (0.055,), 1269.0, _axes("thigh"),
                fromto=(0.0, 0.0, -0.06, 0.0, 0.0, -0.36)),),
        _ball("right_hip", {"x": (-60, 15), "y": (-140, 60), "z": (-60, 35)}, "hip"), mass_segment="thigh"),
    BodyDef("right_shin", "right_thigh", (0.0, 0.0, -_THIGH_M), _axes("thigh"), (
        GeomDef("right_shin", "capsule", (0.05,), 1014.0, _axes("shank"),
                fromto=(0.0, 0.0, -0.045, 0.0, 0.0, -0.355)),),
        (HingeDef("right_knee", "y", (0, 160), "knee"),), mass_segment="shank"),
    BodyDef("right_foot", "right_shin", (0.0, 0.0, -_SHANK_M), _axes("shank"), (
        GeomDef("right_foot_sole", "box", (0.0885, 0.045, 0.0275), 1141.0, _axes("foot"), pos=(0.045, 0.0, -0.0225)),),
        _ball("right_ankle", {"x": (-30, 30), "y": (-55, 55), "z": (-40, 40)}, "ankle"),
        sites=("right_foot",), mass_segment="foot"),
)


def _mirror_name(name: str) -> str:
    return name.replace("right_", "left_")


def _mirror_vec(v: tuple[float, ...]) -> tuple[float, ...]:
    """y -> -y for a point (3) or a fromto pair (6)."""
    return tuple(-c if i % 3 == 1 else c for i, c in enumerate(v))


def _mirror_range(axis: str, lo: float, hi: float) -> tuple[float, float]:
    """A hinge range under y -> -y: rotations about x and z reverse, about y stay."""
    return (lo, hi) if axis == "y" else (-hi, -lo)


def _mirror_geom(g: GeomDef) -> GeomDef:
    return replace(g, name=_mirror_name(g.name), pos=_mirror_vec(g.pos),
                   fromto=None if g.fromto is None else _mirror_vec(g.fromto))


def _mirror_body(b: BodyDef) -> BodyDef:
    return replace(
        b, name=_mirror_name(b.name), parent=_mirror_name(b.parent), pos=_mirror_vec(b.pos),
        geoms=tuple(_mirror_geom(g) for g in b.geoms), sites=tuple(_mirror_name(s) for s in b.sites),
        hinges=tuple(replace(h, name=_mirror_name(h.name), range_deg=_mirror_range(h.axis, *h.range_deg))
                     for h in b.hinges))


def _body_definitions() -> tuple[BodyDef, ...]:
    """All 15 bodies in tree (depth-first) order, which fixes the DoF order."""
    torso = replace(_TORSO, geoms=(_TORSO_GEOM, _RIGHT_CLAVICLE, _mirror_geom(_RIGHT_CLAVICLE)))
    left_arm = tuple(_mirror_body(b) for b in _RIGHT_ARM)
    left_leg = tuple(_mirror_body(b) for b in _RIGHT_LEG)
    return (_PELVIS, torso, _HEAD, *_RIGHT_ARM, *left_arm, *_RIGHT_LEG, *left_leg)


BODY_DEFS: tuple[BodyDef, ...] = _body_definitions()
HINGE_DEFS: tuple[HingeDef, ...] = tuple(h for b in BODY_DEFS for h in b.hinges)
JOINT_NAMES: tuple[str, ...] = tuple(h.name for h in HINGE_DEFS)
REFERENCE_RANGES_DEG: Mapping[str, tuple[float, float]] = MappingProxyType(
    {h.name: (float(h.range_deg[0]), float(h.range_deg[1])) for h in HINGE_DEFS})
assert tuple(b.name for b in BODY_DEFS) == BODY_NAMES

# ------------------------------------------------------------------- anatomical motion directions
# motion -> (side-free hinge, sign of the motion on the right side / centre). The sign is the
# direction of the joint angle that produces the motion; derived from the axes (R_y(+a) turns +z
# towards +x, R_x(+a) turns -z towards +y) and checked by forward kinematics in the tests:
# abdomen_y > 0 tilts the head forward; hip_y < 0 swings the knee forward; knee > 0 moves the
# ankle back; shoulder_y < 0 raises the hand forward; right shoulder_x < 0 raises the arm sideways
# (right = -y); elbow < 0 brings the hand forward; ankle_y < 0 lifts the toes. Sign 0: symmetric.
ANATOMICAL_MOTIONS: Mapping[str, tuple[str, int]] = MappingProxyType({
    "trunk_flexion": ("abdomen_y", +1), "trunk_extension": ("abdomen_y", -1),
    "trunk_lateral": ("abdomen_x", 0), "trunk_rotation": ("abdomen_z", 0),
    "neck_flexion": ("neck_y", +1), "neck_extension": ("neck_y", -1),
    "shoulder_flexion": ("shoulder_y", -1), "shoulder_abduction": ("shoulder_x", -1),
    "elbow_flexion": ("elbow", -1),
    "hip_flexion": ("hip_y", -1), "hip_extension": ("hip_y", +1), "hip_abduction": ("hip_x", -1),
    "knee_flexion": ("knee", +1),
    "ankle_dorsiflexion": ("ankle_y", -1), "ankle_plantarflexion": ("ankle_y", +1),
})
_HINGE_AXIS = {h.name: h.axis for h in HINGE_DEFS}


def motion_hinges(motion: str) -> tuple[tuple[str, int], ...]:
    """The (hinge name, sign) pairs of an anatomical motion, one per side for limb joints."""
    base, sign = ANATOMICAL_MOTIONS[motion]
    if base in _HINGE_AXIS:
        return ((base, sign),)
    right = f"right_{base}"
    mirrored = sign if _HINGE_AXIS[right] == "y" else -sign
    return ((right, sign), (f"left_{base}", mirrored))


# Sign of the joint angle that flexes each flexing hinge (ankle: dorsiflexion).
FLEXION_SIGN: Mapping[str, int] = MappingProxyType({
    hinge: sign
    for motion in ("trunk_flexion", "neck_flexion", "shoulder_flexion", "elbow_flexion",
                   "hip_flexion", "knee_flexion", "ankle_dorsiflexion")
    for hinge, sign in motion_hinges(motion)
})
ABDUCTION_SIGN: Mapping[str, int] = MappingProxyType({
    hinge: sign for motion in ("shoulder_abduction", "hip_abduction") for hinge, sign in motion_hinges(motion)})


# =============================================================================== parameters


@dataclass(frozen=True)
class HumanoidParameters:
    """Everything that differs between subjects, resolved from one subject row."""

    length_ratio: Mapping[str, float]  # segment -> subject length / reference length
    body_mass_kg: Mapping[str, float] | None  # None: the reference densities
    range_deg: Mapping[str, tuple[float, float]]  # hinge -> (lo, hi)
    gains: Mapping[str, JointGains]  # hinge -> gains
    gain_scale: GainScale


def _float(subject: Subject, column: str) -> float:
    value = float(subject[column])
    if not math.isfinite(value) or value <= 0:
        raise ConfigError(f"subject column {column!r} must be a positive number, got {subject[column]!r}")
    return value


def _check_subject(subject: Subject) -> None:
    missing = [c for c in REQUIRED_COLUMNS if c not in subject]
    if missing:
        raise ConfigError(f"subject row lacks columns {missing} (needed to build the humanoid)")


def length_ratios(subject: Subject | None) -> dict[str, float]:
    """Segment -> subject joint-centre length / reference humanoid length (1 for the reference)."""
    if subject is None:
        return {segment: 1.0 for segment in SEGMENTS}
    return {s: _float(subject, LENGTH_COLUMNS[s]) / REFERENCE_LENGTHS_M[s] for s in SEGMENTS}


def height_ratio(ratios: Mapping[str, float]) -> float:
    """Ratio of the pelvis-to-neck chain (trunk + thigh + shank) to the reference's."""
    ref = sum(REFERENCE_LENGTHS_M[s] for s in HEIGHT_SEGMENTS)
    return sum(ratios[s] * REFERENCE_LENGTHS_M[s] for s in HEIGHT_SEGMENTS) / ref


def mass_fractions(gender: str = "neutral") -> dict[str, float]:
    """Body -> fraction of total mass (de Leva 1996; trunk split by Winter 2009)."""
    if gender in DE_LEVA_MASS_PERCENT:
        percent = DE_LEVA_MASS_PERCENT[gender]
    elif gender == "neutral":
        percent = {k: 0.5 * (DE_LEVA_MASS_PERCENT["male"][k] + DE_LEVA_MASS_PERCENT["female"][k])
                   for k in DE_LEVA_MASS_PERCENT["male"]}
    else:
        raise ConfigError(f"subject gender {gender!r} is not male, female or neutral")
    trunk_share = {"pelvis": PELVIS_TRUNK_SHARE, "torso": TORSO_TRUNK_SHARE}
    raw = {b.name: percent["trunk"] * trunk_share[b.name] if b.name in trunk_share else percent[b.mass_segment]
           for b in BODY_DEFS}
    total = sum(raw.values())
    return {name: value / total for name, value in raw.items()}


def _geom_volume(kind: str, size: np.ndarray, fromto: np.ndarray | None) -> float:
    if kind == "sphere":
        return 4.0 / 3.0 * math.pi * size[0] ** 3
    if kind == "capsule":
        length = float(np.linalg.norm(fromto[3:] - fromto[:3]))
        return math.pi * size[0] ** 2 * length + 4.0 / 3.0 * math.pi * size[0] ** 3
    if kind == "box":
        return 8.0 * float(np.prod(size))
    raise ValueError(f"unknown geom kind {kind!r}")


@dataclass(frozen=True)
class ScaledGeom:
    """A geom's size, position and fromto after scaling."""

    size: np.ndarray
    pos: np.ndarray
    fromto: np.ndarray | None

    def volume(self, kind: str) -> float:
        return _geom_volume(kind, self.size, self.fromto)


def _axis_scale(axes: tuple[str, str, str], ratios: Mapping[str, float]) -> np.ndarray:
    return np.array([ratios[a] if a else 1.0 for a in axes])


def scaled_geom(g: GeomDef, ratios: Mapping[str, float]) -> ScaledGeom:
    """A geom's size, pos and fromto scaled by its segment ratios."""
    scale = _axis_scale(g.axes, ratios)
    size = np.array(g.size) * (scale if g.kind == "box" else ratios[g.radius_segment])
    fromto = None if g.fromto is None else np.array(g.fromto) * np.tile(scale, 2)
    return ScaledGeom(size=size, pos=np.array(g.pos) * scale, fromto=fromto)


def reference_mass_kg() -> float:
    """Mass of the reference body from the table densities (48.89 kg)."""
    ones = length_ratios(None)
    return sum(g.density * scaled_geom(g, ones).volume(g.kind) for b in BODY_DEFS for g in b.geoms)


def narrowed_ranges_deg(subject: Subject | None) -> dict[str, tuple[float, float]]:
    """Table ranges narrowed by the subject's ``rom_<motion>_deg`` columns (absent: unchanged)."""
    ranges = dict(REFERENCE_RANGES_DEG)
    for motion in ANATOMICAL_MOTIONS:
        column = f"rom_{motion}_deg"
        if subject is None or column not in subject:
            continue
        rom = max(_float(subject, column), MIN_ROM_DEG)
        for hinge, sign in motion_hinges(motion):
            lo, hi = ranges[hinge]
            ranges[hinge] = (lo if sign > 0 else max(lo, -rom), hi if sign < 0 else min(hi, rom))
    return ranges


def humanoid_parameters(subject: Subject | None, gains: str = DEFAULT_GAIN_SET,
                        stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING) -> HumanoidParameters:
    """Resolve one subject row (``None`` = reference body) into model parameters; ``stiffness``
    multiplies the base set's kp and armature, ``damping`` its kd (see :meth:`JointGains.stiffened`)."""
    for key, value in (("stiffness", stiffness), ("damping", damping)):
        if not value > 0:
            raise ConfigError(f"humanoid.{key} must be positive, got {value!r}")
    base = gain_set(gains)
    if subject is not None:
        _check_subject(subject)
    ratios = length_ratios(subject)
    if subject is None:
        masses, scale = None, UNIT_SCALE
    else:
        mass = _float(subject, "mass_kg")
        fractions = mass_fractions(str(subject.get("gender", "neutral")))
        masses = {name: mass * f for name, f in fractions.items()}
        strength = subject.get("strength_index")
        scale = GainScale.for_body(mass / reference_mass_kg(), height_ratio(ratios),
                                   strength_modulation(None if strength is None else float(strength), mass))
    return HumanoidParameters(
        length_ratio=MappingProxyType(ratios), body_mass_kg=None if masses is None else MappingProxyType(masses),
        range_deg=MappingProxyType(narrowed_ranges_deg(subject)),
        gains=MappingProxyType({h.name: base[h.group].stiffened(stiffness, damping).scaled(scale) for h in HINGE_DEFS}),
        gain_scale=scale)


# ================================================================================== building

_GEOM_TYPES = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
               "box": mujoco.mjtGeom.mjGEOM_BOX}


def _new_spec() -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = "ergorl_amp_humanoid"
    spec.compiler.degree = False  # every angle in this spec is in radians
    spec.option.timestep = PHYSICS_TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = GRAVITY
    # mj_inverse consistent with the implicit integrator (humanoid.md section 5).
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_INVDISCRETE
    spec.worldbody.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
                            condim=CONDIM, friction=FLOOR_FRICTION, rgba=[0.8, 0.8, 0.8, 1.0])
    return spec


def _add_geoms(body: mujoco.MjsBody, b: BodyDef, params: HumanoidParameters) -> None:
    """Add a body's geoms with explicit masses: the reference density x volume, rescaled to the
    subject's body mass (explicit masses also survive the 6-digit MJCF writer; see
    :func:`_full_precision_xml`)."""
    scaled = [scaled_geom(g, params.length_ratio) for g in b.geoms]
    masses = [g.density * s.volume(g.kind) for g, s in zip(b.geoms, scaled)]
    if params.body_mass_kg is not None:
        total = sum(masses)
        masses = [params.body_mass_kg[b.name] * w / total for w in masses]
    for g, s, mass in zip(b.geoms, scaled, masses):
        geom = body.add_geom(name=g.name, type=_GEOM_TYPES[g.kind], condim=CONDIM, friction=GEOM_FRICTION)
        geom.size[: len(s.size)] = s.size
        if s.fromto is not None:
            geom.fromto = s.fromto
        else:
            geom.pos = s.pos
        geom.mass = mass


def _add_hinge(body: mujoco.MjsBody, h: HingeDef, params: HumanoidParameters) -> None:
    axis = np.zeros(3)
    axis[_AXIS_INDEX[h.axis]] = 1.0
    joint = body.add_joint(name=h.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                           range=np.radians(params.range_deg[h.name]), limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                           armature=params.gains[h.name].armature)
    joint.solimp_limit = JOINT_SOLIMPLIMIT
    joint.damping[0] = params.gains[h.name].kd


def _add_body(spec: mujoco.MjSpec, b: BodyDef, params: HumanoidParameters) -> None:
    parent = spec.worldbody if b.parent == "world" else spec.body(b.parent)
    body = parent.add_body(name=b.name, pos=np.array(b.pos) * _axis_scale(b.pos_axes, params.length_ratio))
    if b.parent == "world":
        body.add_freejoint(name="root")
    for h in b.hinges:
        _add_hinge(body, h, params)
    _add_geoms(body, b, params)
    for site in b.sites:
        body.add_site(name=site, size=[0.01, 0.0, 0.0], rgba=[1.0, 0.2, 0.2, 0.5])


def _add_actuator(spec: mujoco.MjSpec, name: str, params: HumanoidParameters) -> None:
    g = params.gains[name]
    act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=g.kp, kv=0.0)  # kd lives on the joint as implicit damping
    act.ctrlrange = np.radians(params.range_deg[name])
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-g.torque_limit, g.torque_limit]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def build_humanoid(subject: Subject | None = None, gains: str = DEFAULT_GAIN_SET,
                   stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING) -> mujoco.MjSpec:
    """The humanoid for one subject row (``None``: the 48.9 kg, 1.61 m reference body).

    ``gains`` picks the base gain set (``"ase"`` or ``"isaacgymenvs"``, see ergorl.sim.gains);
    ``stiffness`` multiplies its kp and armature, ``damping`` its kd (the workflow's
    ``humanoid.stiffness`` and ``humanoid.damping``; the defaults are the workflow's).
    """
    params = humanoid_parameters(subject, gains, stiffness, damping)
    spec = _new_spec()
    for b in BODY_DEFS:
        _add_body(spec, b, params)
    for name in JOINT_NAMES:
        _add_actuator(spec, name, params)
    log.debug("humanoid built: length ratios %s, gain scale %s", dict(params.length_ratio), params.gain_scale)
    return spec


def write_humanoid_xml(subject: Subject | None, path: str | Path, gains: str = DEFAULT_GAIN_SET,
                       stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING) -> Path:
    """Write the humanoid as a self-contained MJCF that ``mujoco.MjModel.from_xml_path`` loads."""
    spec = build_humanoid(subject, gains, stiffness, damping)
    spec.compile()  # validates the spec before writing it
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(_full_precision_xml(spec))
    return path


def _full_precision_xml(spec: mujoco.MjSpec) -> str:
    """``spec.to_xml()`` with geom masses and the timestep at full precision.

    ``to_xml`` writes 6 significant digits, which would change the masses (and so the total)
    by up to ~1e-4 kg and the timestep 1/120 s; these attributes are rewritten with ``repr``.
    """
    root = ElementTree.fromstring(spec.to_xml())
    for element in root.iter("geom"):
        if "mass" in element.attrib:
            element.set("mass", repr(float(spec.geom(element.get("name")).mass)))
    root.find("option").set("timestep", repr(float(spec.option.timestep)))
    return ElementTree.tostring(root, encoding="unicode")


# ================================================================================ standing pose


def _geom_z_extent(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> tuple[float, float]:
    """Lowest and highest world z of a sphere, capsule or box geom."""
    z = data.geom_xpos[geom, 2]
    rot_z = data.geom_xmat[geom].reshape(3, 3)[2]  # third row: world z of each local axis
    size = model.geom_size[geom]
    kind = model.geom_type[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        half = float(np.abs(rot_z) @ size)
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        half = size[0] + abs(rot_z[2]) * size[1]
    elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        half = size[0]
    else:
        raise ValueError(f"geom {geom} has a type without a z extent here")
    return z - half, z + half


def _body_geoms(model: mujoco.MjModel) -> list[int]:
    floor = model.geom(FLOOR_GEOM).id
    return [g for g in range(model.ngeom) if g != floor]


def stand_qpos(model: mujoco.MjModel) -> np.ndarray:
    """qpos with all hinges at zero, upright, and the soles just touching the floor (z = 0)."""
    data = mujoco.MjData(model)
    qpos = np.zeros(model.nq)
    qpos[2] = ROOT_HEIGHT_M
    qpos[3] = 1.0  # identity quaternion
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    lowest = min(_geom_z_extent(model, data, model.geom(name).id)[0] for name in SOLE_GEOMS)
    qpos[2] -= lowest
    return qpos


def standing_height(model: mujoco.MjModel) -> float:
    """Height of the highest body geom (the top of the head) in the standing pose."""
    data = mujoco.MjData(model)
    data.qpos[:] = stand_qpos(model)
    mujoco.mj_kinematics(model, data)
    return max(_geom_z_extent(model, data, g)[1] for g in _body_geoms(model))


# =========================================================================== synthetic subjects


def synthetic_subject(stature_m: float, mass_kg: float, gender: str = "neutral") -> dict[str, Any]:
    """A subject row from stature and mass alone, for tests and measurements.

    Segment lengths: Drillis & Contini fractions of stature (ergonomics.md 6.3, landmark to
    landmark) times a joint-centre factor that turns them into SMPL joint-centre lengths,
    calibrated on the SMPL neutral average skeleton (factor = SMPL fraction / D&C fraction; e.g.
    thigh 0.245 -> 0.228 of stature). ROM: AAOS norms times the sex factor and strength: sex
    factor times (mass / 75 kg)^(2/3), both from ergorl.body.norms.
    """
    row: dict[str, Any] = {"stature_m": stature_m, "mass_kg": mass_kg, "gender": gender}
    for segment in SEGMENTS:
        joint_centre_factor = SMPL_LENGTH_FRACTIONS[segment] / DRILLIS_CONTINI_FRACTIONS[segment]
        row[LENGTH_COLUMNS[segment]] = DRILLIS_CONTINI_FRACTIONS[segment] * joint_centre_factor * stature_m
    row["leg_length_m"] = row["thigh_m"] + row["shank_m"]
    row.update(default_rom_deg(gender))
    row["strength_index"] = default_strength_index(mass_kg, gender)
    return row


# ============================================================================ measurement helpers


@dataclass(frozen=True)
class StandingResult:
    """Outcome of holding zero targets from the standing pose."""

    pelvis_drop_m: float
    horizontal_drift_m: float
    max_final_joint_speed: float  # rad/s over the hinges at the end
    non_foot_floor_contacts: int  # contacts of non-sole geoms with the floor, summed over steps
    floor_force_n: float  # total floor normal force at the end
    weight_n: float


def _floor_contacts(model: mujoco.MjModel, data: mujoco.MjData) -> Iterator[int]:
    floor = model.geom(FLOOR_GEOM).id
    for i in range(data.ncon):
        if floor in (data.contact[i].geom1, data.contact[i].geom2):
            yield i


def _other_geom(model: mujoco.MjModel, data: mujoco.MjData, contact: int) -> int:
    c = data.contact[contact]
    return c.geom2 if c.geom1 == model.geom(FLOOR_GEOM).id else c.geom1


def check_warnings(data: mujoco.MjData) -> None:
    """Raise if MuJoCo recorded any warning (bad qacc, full contact buffer, ...)."""
    issued = {mujoco.mjtWarning(i).name: int(data.warning[i].number)
              for i in range(int(mujoco.mjtWarning.mjNWARNING)) if data.warning[i].number}
    if issued:
        raise RuntimeError(f"MuJoCo warnings during the rollout: {issued}")


def simulate_standing(model: mujoco.MjModel, steps: int = 600) -> StandingResult:
    """Hold all-zero targets from :func:`stand_qpos` for ``steps`` physics steps."""
    data = mujoco.MjData(model)
    data.qpos[:] = stand_qpos(model)
    data.ctrl[:] = 0.0
    mujoco.mj_forward(model, data)
    start = data.qpos[:3].copy()
    soles = {model.geom(name).id for name in SOLE_GEOMS}
    bad_contacts = 0
    for _ in range(steps):
        mujoco.mj_step(model, data)
        bad_contacts += sum(_other_geom(model, data, i) not in soles for i in _floor_contacts(model, data))
    check_warnings(data)
    force = np.zeros(6)
    normal = 0.0
    for i in _floor_contacts(model, data):
        mujoco.mj_contactForce(model, data, i, force)
        normal += force[0]
    return StandingResult(
        pelvis_drop_m=float(start[2] - data.qpos[2]),
        horizontal_drift_m=float(np.linalg.norm(data.qpos[:2] - start[:2])),
        max_final_joint_speed=float(np.abs(data.qvel[6:]).max()),
        non_foot_floor_contacts=bad_contacts, floor_force_n=float(normal),
        weight_n=float(model.body_subtreemass[1] * -model.opt.gravity[2]))


def random_target_rollout(model: mujoco.MjModel, control_steps: int = 240, seed: int = 0) -> float:
    """Track uniformly random targets within ctrlrange (a new one each 30 Hz control step, 4
    physics steps each) from the standing pose; returns max |qvel| and raises on divergence."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    data.qpos[:] = stand_qpos(model)
    low, high = model.actuator_ctrlrange.T
    max_speed = 0.0
    for _ in range(control_steps):
        data.ctrl[:] = rng.uniform(low, high)
        for _ in range(CONTROL_SUBSTEPS):
            mujoco.mj_step(model, data)
        if not np.all(np.isfinite(data.qvel)):
            raise RuntimeError("the rollout diverged (non-finite qvel)")
        max_speed = max(max_speed, float(np.abs(data.qvel).max()))
    check_warnings(data)
    return max_speed
