"""The reference humanoid's tables: names, coordinate layout, segment lengths, mass shares,
body definitions, hinge ranges and the signs of the anatomical motions.

Written from the tables in ``../shared/reference/humanoid.md`` (sections 1, 3, 5), not from the
original XML. Frame: z-up, the body faces +x, its left is +y. Left bodies, joints and geoms are
generated from the right-side definitions by the mirror y -> -y (hinge ranges about x and z
change sign and swap ends; ranges about y stay).

Structure (fixed): 15 bodies (:data:`BODY_NAMES`), a free joint ``root`` on the pelvis, 28 hinges
in 12 joints (:data:`JOINT_NAMES`, also the qpos/qvel order after the root), key-body sites
:data:`KEY_SITES` at the origins of the bodies of the same name (sites and bodies have separate
MuJoCo namespaces, so no suffix), a site ``l5s1`` on the torso at the abdomen joint anchor and
box soles :data:`SOLE_GEOMS`.

Coordinate layout (one definition for every reader of qpos/qvel): the free joint comes first,
qpos = root position :data:`ROOT_POS` (3), root quaternion :data:`ROOT_QUAT` (w, x, y, z), then
the hinges :data:`HINGE_QPOS`; qvel = root linear and angular velocity :data:`ROOT_QVEL` (6), then
the hinges :data:`HINGE_QVEL`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

Vec3 = tuple[float, float, float]

ROOT_HEIGHT_M = 1.0  # pelvis body position in the spec; stand_qpos() sets the standing height
CONDIM = 3  # contact dimensionality of every geom, body and floor alike

# ----------------------------------------------------------------------------------- names
SIDES = ("right", "left")
BODY_NAMES: tuple[str, ...] = (
    "pelvis", "torso", "head",
    "right_upper_arm", "right_lower_arm", "right_hand", "left_upper_arm", "left_lower_arm", "left_hand",
    "right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin", "left_foot",
)
HAND_BODIES: tuple[str, ...] = ("right_hand", "left_hand")  # the payload hangs here
FOOT_BODIES: tuple[str, ...] = ("right_foot", "left_foot")
# Isaac Lab humanoid_amp key_body_names (the 81-D observation's 4 key bodies).
KEY_BODIES: tuple[str, ...] = (*HAND_BODIES, *FOOT_BODIES)
KEY_SITES: tuple[str, ...] = (*KEY_BODIES, "head")  # sites at those body origins
KEY_SITE_INDEX: Mapping[str, int] = MappingProxyType({name: i for i, name in enumerate(KEY_SITES)})
L5S1_SITE = "l5s1"
HEAD_SITE = "head"
SOLE_GEOMS: tuple[str, ...] = ("right_foot_sole", "left_foot_sole")
ROOT_BODY = "pelvis"
ROOT_JOINT = "root"

# ----------------------------------------------------------------------- free-joint qpos/qvel layout
FREE_JOINT_NQ = 7  # root position (3) + quaternion (4) precede the hinges in qpos
FREE_JOINT_NV = 6  # root linear (3) + angular (3) velocity precede the hinges in qvel
ROOT_POS = slice(0, 3)  # qpos: pelvis position (world)
ROOT_XY = slice(0, 2)  # qpos: pelvis position on the floor
ROOT_Z = 2  # qpos index of the pelvis height
ROOT_QUAT = slice(3, FREE_JOINT_NQ)  # qpos: pelvis orientation (w, x, y, z)
HINGE_QPOS = slice(FREE_JOINT_NQ, None)  # qpos: the hinge angles, JOINT_NAMES order
ROOT_QVEL = slice(0, FREE_JOINT_NV)  # qvel: the root's six velocities
HINGE_QVEL = slice(FREE_JOINT_NV, None)  # qvel: the hinge velocities, JOINT_NAMES order

# -------------------------------------------------------------------------------- box corners
# The eight corners of a box in its own frame, in units of its half-extents (x slowest, z fastest);
# the sole's bottom face is the four with z = -1 (in the same x, y order).
BOX_CORNER_SIGNS = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)])
BOTTOM_CORNER_SIGNS = BOX_CORNER_SIGNS[BOX_CORNER_SIGNS[:, 2] < 0.0]
BOX_CORNER_SIGNS.setflags(write=False)
BOTTOM_CORNER_SIGNS.setflags(write=False)


def box_corners(half_size: np.ndarray, bottom_only: bool = False) -> np.ndarray:
    """Corners (8, 3), or the bottom four (4, 3), of a box geom with half-extents ``half_size``,
    in the geom's frame."""
    return (BOTTOM_CORNER_SIGNS if bottom_only else BOX_CORNER_SIGNS) * half_size


# ----------------------------------------------------------------------------- segment lengths
REFERENCE_STATURE_M = 1.611  # measured, humanoid.md section 1a
# Joint-centre lengths / stature of the SMPL neutral average skeleton (the published rest
# offsets in ergorl.embedded.standin_skeleton, 1.703 m body).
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


BALL_HINGE_ORDER = "yxz"  # flexion, then ab/adduction (side bend), then axial rotation


def _ball(prefix: str, ranges_deg: Mapping[str, tuple[float, float]], group: str) -> tuple[HingeDef, ...]:
    """Three hinges named ``{prefix}_x`` etc., chained in :data:`BALL_HINGE_ORDER`: flexion (y)
    first, so the chain's gimbal lock (middle hinge at +-90 deg) sits at 90 deg of ab/adduction or
    side bend, outside the working range, instead of at 90 deg of shoulder or hip flexion (reaching
    forward, stooping, squatting), where an x-y-z chain makes retargeting swing the outer hinges
    through large angles for a small motion of the limb."""
    return tuple(HingeDef(f"{prefix}_{axis}", axis, ranges_deg[axis], group) for axis in BALL_HINGE_ORDER)


AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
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
