"""A deterministic, format-faithful stand-in for the licensed SMPL body-model files.

The real ``SMPL_{NEUTRAL,MALE,FEMALE}.pkl`` files cannot be redistributed, so this module
generates plain-numpy pickles with the same keys, shapes and conventions that the real,
unmodified ``smplx.SMPL`` (0.1.28) loads exactly as it loads the originals:

* 6890 vertices, 24 joints, SMPL's kinematic tree and joint order, canonical frame
  (y-up, facing +z, subject's left = +x, metres), T-pose rest posture;
* ``shapedirs`` with 300 components (so smplx keeps 16 betas), of which 0..15 are a
  physically meaningful, linear shape space and 16..299 are zero;
* ``posedirs`` with 207 (= 9 * 23) components, all zero (no pose correctives);
* a ``J_regressor`` that reproduces the designed skeleton exactly, for every shape.

How the body is built
---------------------
The surface is a set of *chains* of elliptical cross-sections (trunk from crotch to crown,
legs, feet, arms). Every cross-section (a *key*) is centred on a point that is an affine
function of the skeleton -- a joint, a *tip* (a vector hung on a joint, e.g. the crown or
the toe), or a fixed fraction between two such points -- and its semi-axes are template
radii times a girth factor of the key's girth group. Rings of vertices interpolate between
keys, so every vertex is linear in (bone vectors, tip vectors, girth factors).

A shape component (or a gender profile) is a :class:`Deformation`: relative changes of bone
lengths, of the lateral extent of bones (shoulder / hip width) and of girth. Because a
deformation is linear and vertices are linear in the parameters,
``shapedirs[:, :, k] = vertices(component k at 1) - vertices(0)`` is exact.

The regressor of each joint is the uniform mean of a full ring of vertices centred on that
joint, which stays centred on the joint for any girth, so ``J_regressor @ v_shaped`` equals
the designed skeleton under every shape.
"""

from __future__ import annotations

import logging
import pickle
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ergorl.smpl.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS

log = logging.getLogger(__name__)

GENDERS: tuple[str, ...] = ("neutral", "male", "female")

NUM_VERTICES = 6890
NUM_JOINTS = len(SMPL_JOINT_NAMES)
SHAPE_SPACE_DIM = 300  # smplx caps num_betas at 10 when shapedirs has fewer components
NUM_SHAPE_COMPONENTS = 16  # meaningful components; the rest of the shape space is zero
POSE_BASIS_DIM = 9 * (NUM_JOINTS - 1)
ROOT_PARENT = 4294967295  # uint32(-1): the root's parent entry in the original kintree_table
PELVIS_POSITION: tuple[float, float, float] = (0.002, -0.24, 0.029)  # template frame, as in SMPL
PICKLE_PROTOCOL = 4
SURFACE_VARIATION = 0.02  # seed-driven relative jitter of the cross-section radii

Vec3 = tuple[float, float, float]
_SIDES = (("left", 1.0), ("right", -1.0))
_JOINT_INDEX = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}

# Neutral rest joints relative to the pelvis (canonical frame, metres): the public SMPL
# average skeleton. Left/right pairs are symmetrised by _symmetric_offsets().
_PUBLISHED_REST_OFFSETS: Mapping[str, Vec3] = {
    "pelvis": (0.0, 0.0, 0.0),
    "left_hip": (0.059, -0.082, -0.018), "right_hip": (-0.060, -0.091, -0.014),
    "spine1": (0.004, 0.124, -0.038),
    "left_knee": (0.102, -0.469, -0.010), "right_knee": (-0.104, -0.474, -0.018),
    "spine2": (0.009, 0.262, -0.012),
    "left_ankle": (0.087, -0.896, -0.047), "right_ankle": (-0.085, -0.894, -0.053),
    "spine3": (0.007, 0.318, -0.009),
    "left_foot": (0.128, -0.956, 0.075), "right_foot": (-0.119, -0.956, 0.077),
    "neck": (-0.007, 0.530, -0.042),
    "left_collar": (0.078, 0.432, -0.028), "right_collar": (-0.076, 0.431, -0.032),
    "head": (0.003, 0.619, 0.008),
    "left_shoulder": (0.201, 0.478, -0.047), "right_shoulder": (-0.190, 0.478, -0.041),
    "left_elbow": (0.457, 0.462, -0.070), "right_elbow": (-0.450, 0.463, -0.072),
    "left_wrist": (0.722, 0.475, -0.077), "right_wrist": (-0.719, 0.470, -0.078),
    "left_hand": (0.809, 0.464, -0.093), "right_hand": (-0.808, 0.461, -0.088),
}

# Surface end points hung on a joint: name -> (anchor joint, vector from it, left side).
_TIP_TEMPLATES: Mapping[str, tuple[str, Vec3]] = {
    "crotch": ("pelvis", (0.0, -0.15, 0.01)),
    "crown": ("head", (0.0, 0.105, 0.0)),
    "{s}_heel": ("{s}_ankle", (0.0, -0.045, -0.075)),
    "{s}_toe": ("{s}_foot", (0.0, -0.002, 0.065)),
    "{s}_fingertip": ("{s}_hand", (0.10, -0.005, 0.0)),
}

# Length group of each bone (named by its child joint or tip, side-free).
_LENGTH_GROUP: Mapping[str, str] = {
    "spine1": "spine", "spine2": "spine", "spine3": "spine", "neck": "spine", "head": "neck",
    "hip": "pelvis", "crotch": "pelvis", "knee": "thigh", "ankle": "shank",
    "foot": "foot", "heel": "foot", "toe": "foot", "crown": "head",
    "collar": "collar", "shoulder": "shoulder", "elbow": "upper_arm", "wrist": "forearm",
    "hand": "hand", "fingertip": "hand",
}
LENGTH_GROUPS: tuple[str, ...] = tuple(dict.fromkeys(_LENGTH_GROUP.values()))
GIRTH_GROUPS: tuple[str, ...] = (
    "hips", "waist", "chest", "shoulders", "neck", "head", "thigh", "knee", "calf", "ankle",
    "foot", "deltoid", "upper_arm", "elbow", "forearm", "hand",
)


# --------------------------------------------------------------------------- deformations


@dataclass(frozen=True)
class Deformation:
    """A linear change of the body per unit amount, relative to the body it is applied to.

    ``length``: length group -> relative change of its bone vectors.
    ``width``: length group -> relative change of the lateral (x) component of its bones.
    ``girth``: girth group -> relative change of the (u, w) semi-axes of its cross-sections.
    """

    length: Mapping[str, float] = field(default_factory=dict)
    width: Mapping[str, float] = field(default_factory=dict)
    girth: Mapping[str, tuple[float, float]] = field(default_factory=dict)


def _uniform(length: float, girth: float) -> Deformation:
    """Every bone scaled by ``length`` and every girth by ``girth`` (relative)."""
    return Deformation(
        length={g: length for g in LENGTH_GROUPS},
        girth={g: (girth, girth) for g in GIRTH_GROUPS},
    )


def _girths(change: float, *groups: str) -> dict[str, tuple[float, float]]:
    return {g: (change, change) for g in groups}


def _mix(amounts: Sequence[float], deformations: Sequence[Deformation]) -> Deformation:
    """The linear combination ``sum_k amounts[k] * deformations[k]``."""
    length: dict[str, float] = {}
    width: dict[str, float] = {}
    girth: dict[str, tuple[float, float]] = {}
    for a, d in zip(amounts, deformations, strict=True):
        for g, c in d.length.items():
            length[g] = length.get(g, 0.0) + a * c
        for g, c in d.width.items():
            width[g] = width.get(g, 0.0) + a * c
        for g, (cu, cw) in d.girth.items():
            u, w = girth.get(g, (0.0, 0.0))
            girth[g] = (u + a * cu, w + a * cw)
    return Deformation(length, width, girth)


_MASS_GIRTH = {
    "hips": (0.08, 0.10), "waist": (0.11, 0.16), "chest": (0.07, 0.09), "shoulders": (0.05, 0.05),
    "neck": (0.07, 0.07), "head": (0.01, 0.01), "thigh": (0.09, 0.09), "knee": (0.04, 0.04),
    "calf": (0.07, 0.07), "ankle": (0.02, 0.02), "foot": (0.02, 0.02), "deltoid": (0.07, 0.07),
    "upper_arm": (0.09, 0.09), "elbow": (0.04, 0.04), "forearm": (0.06, 0.06), "hand": (0.02, 0.02),
}

#: The 16 meaningful shape components, per unit beta (cf. SMPL's PCA betas).
SHAPE_COMPONENTS: tuple[Deformation, ...] = (
    # 0: overall size / stature (+ = taller, ~6 cm per unit)
    _uniform(length=0.034, girth=0.034),
    # 1: girth / body mass
    Deformation(girth=_MASS_GIRTH),
    # 2: leg length relative to the trunk
    Deformation(length={"thigh": 0.025, "shank": 0.025, "spine": -0.025}),
    # 3: arm length
    Deformation(length={"upper_arm": 0.035, "forearm": 0.035, "hand": 0.02}),
    # 4: shoulder width
    Deformation(width={"collar": 0.07, "shoulder": 0.07},
                girth={"shoulders": (0.03, 0.0), "deltoid": (0.02, 0.02)}),
    # 5: hip width
    Deformation(width={"pelvis": 0.12}, girth={"hips": (0.06, 0.015)}),
    # 6: trunk length
    Deformation(length={"spine": 0.012}),
    # 7: neck length
    Deformation(length={"neck": 0.05}),
    # 8: foot length
    Deformation(length={"foot": 0.04}),
    # 9: head size
    Deformation(length={"head": 0.035}, girth=_girths(0.035, "head")),
    # 10: forearm vs upper-arm length
    Deformation(length={"forearm": 0.025, "upper_arm": -0.025}),
    # 11: thigh vs shank length
    Deformation(length={"thigh": 0.02, "shank": -0.02}),
    # 12: belly depth
    Deformation(girth={"waist": (0.01, 0.06)}),
    # 13: chest depth
    Deformation(girth={"chest": (0.0, 0.05), "shoulders": (0.0, 0.03)}),
    # 14: limb muscularity
    Deformation(girth=_girths(0.04, "thigh", "calf", "deltoid", "upper_arm", "forearm")),
    # 15: neck girth and hand size
    Deformation(length={"hand": 0.03}, girth={**_girths(0.05, "neck"), **_girths(0.03, "hand")}),
)
assert len(SHAPE_COMPONENTS) == NUM_SHAPE_COMPONENTS

#: Gendered templates relative to the neutral one.
GENDER_PROFILES: Mapping[str, Deformation] = {
    "neutral": Deformation(),
    "male": _mix((1.0, 1.0), (
        _uniform(length=0.04, girth=0.04),
        Deformation(width={"collar": 0.08, "shoulder": 0.08, "pelvis": -0.03},
                    girth={"shoulders": (0.05, 0.02), "chest": (0.03, 0.03), "hips": (-0.03, 0.0)}),
    )),
    "female": _mix((1.0, 1.0), (
        _uniform(length=-0.04, girth=-0.04),
        Deformation(width={"collar": -0.06, "shoulder": -0.06, "pelvis": 0.12},
                    girth={"shoulders": (-0.04, 0.0), "hips": (0.08, 0.04), "thigh": (0.03, 0.03)}),
    )),
}


# --------------------------------------------------------------------------- skeleton


def _side_free(name: str) -> str:
    for side, _ in _SIDES:
        if name.startswith(side + "_"):
            return name[len(side) + 1:]
    return name


def _mirrored(vector: Vec3, sign: float) -> np.ndarray:
    return np.array([sign * vector[0], vector[1], vector[2]])


def _symmetric_offsets() -> np.ndarray:
    """(24, 3) rest offsets from the pelvis, left/right symmetric (magnitudes averaged)."""
    offsets = np.zeros((NUM_JOINTS, 3))
    for j, name in enumerate(SMPL_JOINT_NAMES):
        base = _side_free(name)
        if base == name:  # midline joint: on the symmetry plane
            offsets[j] = (0.0, *_PUBLISHED_REST_OFFSETS[name][1:])
            continue
        left = np.asarray(_PUBLISHED_REST_OFFSETS["left_" + base])
        right = np.asarray(_PUBLISHED_REST_OFFSETS["right_" + base])
        mean = (left + right * (-1.0, 1.0, 1.0)) / 2.0
        offsets[j] = mean * (1.0 if name.startswith("left_") else -1.0, 1.0, 1.0)
    return offsets


def _expand_sided(template: Mapping[str, tuple[str, Vec3]]) -> dict[str, tuple[str, np.ndarray]]:
    expanded: dict[str, tuple[str, np.ndarray]] = {}
    for name, (anchor, vector) in template.items():
        sides = _SIDES if "{s}" in name else (("", 1.0),)
        for side, sign in sides:
            expanded[name.format(s=side)] = (anchor.format(s=side), _mirrored(vector, sign))
    return expanded


_TIPS = _expand_sided(_TIP_TEMPLATES)
_TIP_NAMES: tuple[str, ...] = tuple(_TIPS)
_TIP_ANCHORS = np.array([_JOINT_INDEX[anchor] for anchor, _ in _TIPS.values()])
_POINT_INDEX = {name: i for i, name in enumerate(SMPL_JOINT_NAMES + _TIP_NAMES)}
_BONE_GROUPS: tuple[str | None, ...] = (None,) + tuple(
    _LENGTH_GROUP[_side_free(n)] for n in SMPL_JOINT_NAMES[1:]
)
_TIP_GROUPS: tuple[str, ...] = tuple(_LENGTH_GROUP[_side_free(n)] for n in _TIP_NAMES)
_LATERAL = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class _BodyParams:
    """Everything shape-dependent; vertices and joints are linear in these arrays."""

    bones: np.ndarray  # (24, 3): row 0 the pelvis position, row j the joint minus its parent
    tips: np.ndarray  # (T, 3): each tip minus its anchor joint
    girth: np.ndarray  # (G, 2): scale of the (u, w) semi-axes of each girth group

    def joints(self) -> np.ndarray:
        """(24, 3) joint positions (forward kinematics of the rest bone vectors)."""
        joints = np.zeros_like(self.bones)
        joints[0] = self.bones[0]
        for j in range(1, NUM_JOINTS):
            joints[j] = joints[SMPL_PARENTS[j]] + self.bones[j]
        return joints

    def points(self) -> np.ndarray:
        """(24 + T, 3) joints followed by tips: everything a cross-section is centred on."""
        joints = self.joints()
        return np.concatenate([joints, joints[_TIP_ANCHORS] + self.tips])


def _neutral_params() -> _BodyParams:
    offsets = _symmetric_offsets()
    bones = offsets - offsets[list((0,) + SMPL_PARENTS[1:])]
    bones[0] = PELVIS_POSITION
    tips = np.array([vector for _, vector in _TIPS.values()])
    return _BodyParams(bones, tips, np.ones((len(GIRTH_GROUPS), 2)))


def _vector_change(vectors: np.ndarray, groups: Sequence[str | None], d: Deformation) -> np.ndarray:
    length = np.array([d.length.get(g, 0.0) for g in groups])[:, None]
    width = np.array([d.width.get(g, 0.0) for g in groups])[:, None]
    return length * vectors + width * vectors * _LATERAL


def _deformed(params: _BodyParams, d: Deformation, amount: float = 1.0) -> _BodyParams:
    """``params`` changed by ``amount`` of ``d`` (affine in ``amount``)."""
    girth = np.array([d.girth.get(g, (0.0, 0.0)) for g in GIRTH_GROUPS])
    return _BodyParams(
        bones=params.bones + amount * _vector_change(params.bones, _BONE_GROUPS, d),
        tips=params.tips + amount * _vector_change(params.tips, _TIP_GROUPS, d),
        girth=params.girth * (1.0 + amount * girth),
    )


def _check_gender(gender: str) -> str:
    g = gender.lower()
    if g not in GENDER_PROFILES:
        raise ValueError(f"unknown SMPL gender {gender!r}; expected one of {GENDERS}")
    return g


def _gender_params(gender: str) -> _BodyParams:
    return _deformed(_neutral_params(), GENDER_PROFILES[_check_gender(gender)])


def _shaped_params(gender: str, betas: Sequence[float] | np.ndarray | None) -> _BodyParams:
    base = _gender_params(gender)
    if betas is None:
        return base
    b = np.zeros(NUM_SHAPE_COMPONENTS)
    given = np.asarray(betas, dtype=float).ravel()[:NUM_SHAPE_COMPONENTS]
    b[: given.size] = given
    return _deformed(base, _mix(b, SHAPE_COMPONENTS))


def skeleton_joints(gender: str = "neutral", betas: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
    """The designed rest joints (24, 3) of the stand-in for ``betas`` (first 16 used; None = zeros).

    This is what ``J_regressor @ (v_template + shapedirs @ betas)`` reproduces.
    """
    return _shaped_params(gender, betas).joints()


def rest_joints(gender: str = "neutral") -> np.ndarray:
    """The designed zero-shape rest joints (24, 3) in the template frame."""
    return skeleton_joints(gender)


# --------------------------------------------------------------------------- surface chains


@dataclass(frozen=True)
class _Key:
    """One elliptical cross-section of a chain.

    Centred at ``start + frac * (end - start)`` (joint or tip names); ``radii`` are the
    semi-axes along the chain's u and w directions, (0, 0) making it a single apex vertex;
    ``bind`` its skinning weights; ``rings`` the rings from it up to the next key.
    """

    point: tuple[str, str, float]
    radii: tuple[float, float]
    girth: str
    bind: Mapping[str, float]
    rings: int = 0

    @property
    def is_apex(self) -> bool:
        return self.radii == (0.0, 0.0)


@dataclass(frozen=True)
class _Chain:
    """A tube of cross-sections; rings lie in planes normal to ``axis`` (the direction of travel)."""

    name: str
    axis: Vec3
    u: Vec3  # first in-plane direction of the rings, perpendicular to axis
    n_around: int
    keys: tuple[_Key, ...]


_APEX = (0.0, 0.0)


def _on(joint: str) -> tuple[str, str, float]:
    """A key centred on ``joint`` itself (such keys carry the joint's regressor ring)."""
    return (joint, joint, 0.0)


# Chain tables, one key per line: centre, (u, w) semi-axes in metres, girth group, skinning
# weights, rings up to the next key. Limb chains are written for the left side ("{s}");
# the right side is their mirror image. Vertex counts add up to exactly 6890.
_TRUNK = _Chain("trunk", axis=(0.0, 1.0, 0.0), u=(1.0, 0.0, 0.0), n_around=48, keys=(
    _Key(("pelvis", "crotch", 1.0), _APEX, "hips", {"pelvis": 1.0}, 8),
    _Key(_on("pelvis"), (0.165, 0.11), "hips", {"pelvis": 1.0}, 4),
    _Key(("pelvis", "spine1", 0.5), (0.15, 0.10), "hips", {"pelvis": 1.0}, 4),
    _Key(_on("spine1"), (0.14, 0.10), "waist", {"pelvis": 0.5, "spine1": 0.5}, 4),
    _Key(("spine1", "spine2", 0.5), (0.145, 0.102), "waist", {"spine1": 1.0}, 4),
    _Key(_on("spine2"), (0.155, 0.105), "chest", {"spine1": 0.5, "spine2": 0.5}, 3),
    _Key(_on("spine3"), (0.16, 0.11), "chest", {"spine2": 0.5, "spine3": 0.5}, 6),
    _Key(("spine3", "neck", 0.5), (0.165, 0.105), "shoulders", {"spine3": 1.0}, 4),
    _Key(("spine3", "neck", 0.78), (0.12, 0.08), "shoulders", {"spine3": 0.7, "neck": 0.3}, 3),
    _Key(_on("neck"), (0.055, 0.055), "neck", {"spine3": 0.5, "neck": 0.5}, 3),
    _Key(("neck", "head", 0.5), (0.05, 0.055), "neck", {"neck": 1.0}, 3),
    _Key(_on("head"), (0.065, 0.08), "head", {"neck": 0.5, "head": 0.5}, 4),
    _Key(("head", "crown", 0.3), (0.078, 0.095), "head", {"head": 1.0}, 8),
    _Key(("head", "crown", 1.0), _APEX, "head", {"head": 1.0}),
))

_LEG = _Chain("{s}_leg", axis=(0.0, -1.0, 0.0), u=(1.0, 0.0, 0.0), n_around=27, keys=(
    _Key(_on("{s}_hip"), (0.08, 0.085), "thigh", {"pelvis": 0.5, "{s}_hip": 0.5}, 4),
    _Key(("{s}_hip", "{s}_knee", 0.2), (0.082, 0.085), "thigh", {"{s}_hip": 1.0}, 7),
    _Key(("{s}_hip", "{s}_knee", 0.75), (0.062, 0.065), "thigh", {"{s}_hip": 1.0}, 3),
    _Key(_on("{s}_knee"), (0.05, 0.052), "knee", {"{s}_hip": 0.5, "{s}_knee": 0.5}, 3),
    _Key(("{s}_knee", "{s}_ankle", 0.3), (0.05, 0.055), "calf", {"{s}_knee": 1.0}, 7),
    _Key(("{s}_knee", "{s}_ankle", 0.85), (0.033, 0.035), "ankle", {"{s}_knee": 1.0}, 2),
    _Key(_on("{s}_ankle"), (0.03, 0.033), "ankle", {"{s}_knee": 0.5, "{s}_ankle": 0.5}),
))

_FOOT = _Chain("{s}_foot", axis=(0.0, 0.0, 1.0), u=(1.0, 0.0, 0.0), n_around=20, keys=(
    _Key(("{s}_ankle", "{s}_heel", 1.0), _APEX, "foot", {"{s}_ankle": 1.0}, 4),
    _Key(_on("{s}_ankle"), (0.038, 0.07), "foot", {"{s}_ankle": 1.0}, 6),
    _Key(("{s}_ankle", "{s}_foot", 0.5), (0.045, 0.048), "foot", {"{s}_ankle": 1.0}, 5),
    _Key(_on("{s}_foot"), (0.05, 0.02), "foot", {"{s}_ankle": 0.5, "{s}_foot": 0.5}, 4),
    _Key(("{s}_foot", "{s}_toe", 1.0), _APEX, "foot", {"{s}_foot": 1.0}),
))

_ARM = _Chain("{s}_arm", axis=(1.0, 0.0, 0.0), u=(0.0, 1.0, 0.0), n_around=24, keys=(
    _Key(_on("{s}_collar"), (0.05, 0.05), "deltoid", {"spine3": 0.5, "{s}_collar": 0.5}, 4),
    _Key(_on("{s}_shoulder"), (0.055, 0.058), "deltoid", {"{s}_collar": 0.5, "{s}_shoulder": 0.5}, 3),
    _Key(("{s}_shoulder", "{s}_elbow", 0.2), (0.05, 0.052), "upper_arm", {"{s}_shoulder": 1.0}, 8),
    _Key(("{s}_shoulder", "{s}_elbow", 0.8), (0.04, 0.042), "upper_arm", {"{s}_shoulder": 1.0}, 3),
    _Key(_on("{s}_elbow"), (0.036, 0.038), "elbow", {"{s}_shoulder": 0.5, "{s}_elbow": 0.5}, 3),
    _Key(("{s}_elbow", "{s}_wrist", 0.25), (0.038, 0.042), "forearm", {"{s}_elbow": 1.0}, 7),
    _Key(("{s}_elbow", "{s}_wrist", 0.85), (0.026, 0.03), "forearm", {"{s}_elbow": 1.0}, 2),
    _Key(_on("{s}_wrist"), (0.022, 0.03), "hand", {"{s}_elbow": 0.5, "{s}_wrist": 0.5}, 4),
    _Key(_on("{s}_hand"), (0.015, 0.045), "hand", {"{s}_wrist": 0.5, "{s}_hand": 0.5}, 3),
    _Key(("{s}_hand", "{s}_fingertip", 0.5), (0.011, 0.042), "hand", {"{s}_hand": 1.0}, 4),
    _Key(("{s}_hand", "{s}_fingertip", 1.0), _APEX, "hand", {"{s}_hand": 1.0}),
))

_CHAIN_TEMPLATES: tuple[_Chain, ...] = (_TRUNK, _LEG, _FOOT, _ARM)


def _sided_chain(template: _Chain, side: str, sign: float) -> _Chain:
    """The template (written for the left side) formatted and mirrored for ``side``."""

    def fmt_key(key: _Key) -> _Key:
        start, end, frac = key.point
        return replace(key, point=(start.format(s=side), end.format(s=side), frac),
                       bind={j.format(s=side): w for j, w in key.bind.items()})

    return _Chain(
        name=template.name.format(s=side),
        axis=tuple(_mirrored(template.axis, sign)),
        u=tuple(_mirrored(template.u, sign)),
        n_around=template.n_around,
        keys=tuple(fmt_key(k) for k in template.keys),
    )


def _chains(seed: int) -> tuple[_Chain, ...]:
    """All chains, with seed-driven radius variation shared by mirrored chains."""
    rng = np.random.default_rng(seed)
    chains: list[_Chain] = []
    for template in _CHAIN_TEMPLATES:
        factors = rng.uniform(1.0 - SURFACE_VARIATION, 1.0 + SURFACE_VARIATION, len(template.keys))
        varied = replace(template, keys=tuple(
            replace(k, radii=(k.radii[0] * f, k.radii[1] * f)) if not k.is_apex else k
            for k, f in zip(template.keys, factors, strict=True)
        ))
        sides = _SIDES if "{s}" in template.name else (("", 1.0),)
        chains.extend(_sided_chain(varied, side, sign) for side, sign in sides)
    return tuple(chains)


# --------------------------------------------------------------------------- mesh layout


@dataclass(frozen=True)
class _Layout:
    """Shape-independent structure of the mesh: vertices = linear map of ``_BodyParams``."""

    key_points: np.ndarray  # (K, P) key centres as combinations of skeleton points
    key_radii: np.ndarray  # (K, 2) template semi-axes
    key_girth: np.ndarray  # (K,) girth-group index
    centre: np.ndarray  # (V, K) vertex ring centre as a combination of key centres
    radius: np.ndarray  # (V, K) vertex semi-axes as a combination of key semi-axes
    dir_u: np.ndarray  # (V, 3) cos(angle) * u of the vertex's chain
    dir_w: np.ndarray  # (V, 3) sin(angle) * w of the vertex's chain
    weights: np.ndarray  # (V, 24) skinning weights
    regressor: np.ndarray  # (24, V) joint regressor
    faces: np.ndarray  # (F, 3)
    chain: np.ndarray  # (V,) index into chain_names
    chain_names: tuple[str, ...]

    def vertices(self, params: _BodyParams) -> np.ndarray:
        """(V, 3) vertex positions of the body described by ``params``."""
        centres = self.key_points @ params.points()
        semi_axes = self.key_radii * params.girth[self.key_girth]
        r = self.radius @ semi_axes
        return self.centre @ centres + r[:, :1] * self.dir_u + r[:, 1:] * self.dir_w

    def permuted(self, order: np.ndarray) -> _Layout:
        """The same mesh with vertex ``order[i]`` renumbered as ``i``."""
        inverse = np.argsort(order)
        return replace(
            self, centre=self.centre[order], radius=self.radius[order], dir_u=self.dir_u[order],
            dir_w=self.dir_w[order], weights=self.weights[order], regressor=self.regressor[:, order],
            faces=inverse[self.faces], chain=self.chain[order],
        )


def _ring_samples(keys: Sequence[_Key]) -> list[tuple[int, int, float]]:
    """(key a, key b, t) of every ring of a chain, t in [0, 1) from a to b; the last key closes it."""
    samples = [(i, i + 1, step / key.rings) for i, key in enumerate(keys[:-1]) for step in range(key.rings)]
    return samples + [(len(keys) - 1, len(keys) - 1, 0.0)]


def _radius_coefficients(a: _Key, b: _Key, t: float) -> tuple[float, float]:
    """Weights of the semi-axes of keys a and b at t: linear, or an elliptical cap at an apex."""
    if b.is_apex:
        return np.sqrt(1.0 - t * t), 0.0
    if a.is_apex:
        return 0.0, np.sqrt(t * (2.0 - t))
    return 1.0 - t, t


def _connect(ring_a: np.ndarray, ring_b: np.ndarray) -> np.ndarray:
    """Outward-facing triangles joining two consecutive rings (either may be a single apex)."""
    if ring_a.size == 1:  # start cap
        return np.stack([ring_b, np.full_like(ring_b, ring_a[0]), np.roll(ring_b, -1)], axis=1)
    if ring_b.size == 1:  # end cap
        return np.stack([ring_a, np.roll(ring_a, -1), np.full_like(ring_a, ring_b[0])], axis=1)
    a0, a1, b0, b1 = ring_a, np.roll(ring_a, -1), ring_b, np.roll(ring_b, -1)
    return np.concatenate([np.stack([a0, a1, b1], axis=1), np.stack([a0, b1, b0], axis=1)])


class _LayoutBuilder:
    """Accumulates the rows of a :class:`_Layout`, chain by chain."""

    def __init__(self, n_keys: int) -> None:
        self.n_keys = n_keys
        self.centre: list[np.ndarray] = []
        self.radius: list[np.ndarray] = []
        self.dir_u: list[np.ndarray] = []
        self.dir_w: list[np.ndarray] = []
        self.weights: list[np.ndarray] = []
        self.chain: list[int] = []
        self.faces: list[np.ndarray] = []
        self.joint_rings: dict[int, np.ndarray] = {}

    @property
    def n_vertices(self) -> int:
        return len(self.chain)

    def _add_ring(self, chain_index: int, chain: _Chain, first_key: int,
                  a: int, b: int, t: float) -> np.ndarray:
        ka, kb = chain.keys[a], chain.keys[b]
        n = 1 if (t == 0.0 and ka.is_apex) else chain.n_around
        centre = np.zeros(self.n_keys)
        centre[first_key + a] += 1.0 - t
        centre[first_key + b] += t
        radius = np.zeros(self.n_keys)
        if n > 1:
            ra, rb = _radius_coefficients(ka, kb, t)
            radius[first_key + a] += ra
            radius[first_key + b] += rb
        axis, u = np.asarray(chain.axis), np.asarray(chain.u)
        w = np.cross(axis, u)
        angles = 2.0 * np.pi * np.arange(n) / n
        bind = np.zeros(NUM_JOINTS)
        for key, share in ((ka, 1.0 - t), (kb, t)):
            for joint, weight in key.bind.items():
                bind[_JOINT_INDEX[joint]] += share * weight
        ids = np.arange(self.n_vertices, self.n_vertices + n)
        self.centre.extend([centre] * n)
        self.radius.extend([radius] * n)
        self.dir_u.extend(np.cos(angles)[:, None] * u * (n > 1))
        self.dir_w.extend(np.sin(angles)[:, None] * w * (n > 1))
        self.weights.extend([bind] * n)
        self.chain.extend([chain_index] * n)
        return ids

    def add_chain(self, chain_index: int, chain: _Chain, first_key: int) -> None:
        rings = []
        for a, b, t in _ring_samples(chain.keys):
            ids = self._add_ring(chain_index, chain, first_key, a, b, t)
            start, end, _ = chain.keys[a].point
            if t == 0.0 and start == end and start in _JOINT_INDEX and ids.size > 1:
                self.joint_rings.setdefault(_JOINT_INDEX[start], ids)
            rings.append(ids)
        self.faces.extend(_connect(r0, r1) for r0, r1 in zip(rings[:-1], rings[1:]))

    def regressor(self) -> np.ndarray:
        missing = [SMPL_JOINT_NAMES[j] for j in range(NUM_JOINTS) if j not in self.joint_rings]
        if missing:
            raise AssertionError(f"no regressor ring for joints {missing}")
        regressor = np.zeros((NUM_JOINTS, self.n_vertices))
        for j, ids in self.joint_rings.items():
            regressor[j, ids] = 1.0 / ids.size
        return regressor


def _key_point_matrix(keys: Sequence[_Key]) -> np.ndarray:
    matrix = np.zeros((len(keys), len(_POINT_INDEX)))
    for i, key in enumerate(keys):
        start, end, frac = key.point
        matrix[i, _POINT_INDEX[start]] += 1.0 - frac
        matrix[i, _POINT_INDEX[end]] += frac
    return matrix


def _natural_layout(seed: int) -> _Layout:
    chains = _chains(seed)
    keys = [k for c in chains for k in c.keys]
    builder = _LayoutBuilder(len(keys))
    first_key = 0
    for index, chain in enumerate(chains):
        builder.add_chain(index, chain, first_key)
        first_key += len(chain.keys)
    if builder.n_vertices != NUM_VERTICES:
        raise AssertionError(f"chains give {builder.n_vertices} vertices, SMPL has {NUM_VERTICES}")
    return _Layout(
        key_points=_key_point_matrix(keys),
        key_radii=np.array([k.radii for k in keys]),
        key_girth=np.array([GIRTH_GROUPS.index(k.girth) for k in keys]),
        centre=np.array(builder.centre),
        radius=np.array(builder.radius),
        dir_u=np.array(builder.dir_u),
        dir_w=np.array(builder.dir_w),
        weights=np.array(builder.weights),
        regressor=builder.regressor(),
        faces=np.concatenate(builder.faces),
        chain=np.array(builder.chain),
        chain_names=tuple(c.name for c in chains),
    )


# --------------------------------------------------------------------------- landmarks


@dataclass(frozen=True)
class _Landmark:
    """A vertex id smplx's VertexJointSelector reads (vertex_ids['smplh'] in smplx 0.1.28)."""

    ids: tuple[int, int]  # (left, right) vertex ids, or (midline id, -1)
    chain: str
    reference: str  # joint or tip the target is offset from
    offset: Vec3  # left-side offset of the target point (m)


_LANDMARKS: tuple[_Landmark, ...] = (
    _Landmark((332, -1), "trunk", "head", (0.0, 0.035, 0.10)),  # nose
    _Landmark((2800, 6260), "trunk", "head", (0.033, 0.065, 0.09)),  # eyes
    _Landmark((583, 4071), "trunk", "head", (0.08, 0.045, 0.0)),  # ears
    _Landmark((3216, 6617), "{s}_foot", "{s}_toe", (-0.02, -0.01, -0.005)),  # big toes
    _Landmark((3226, 6624), "{s}_foot", "{s}_toe", (0.035, -0.01, -0.03)),  # small toes
    _Landmark((3387, 6787), "{s}_foot", "{s}_heel", (0.0, -0.02, 0.01)),  # heels
    _Landmark((2746, 6191), "{s}_arm", "{s}_hand", (0.0, 0.0, 0.05)),  # thumbs
    _Landmark((2319, 5782), "{s}_arm", "{s}_fingertip", (-0.005, 0.0, 0.03)),  # index tips
    _Landmark((2445, 5905), "{s}_arm", "{s}_fingertip", (0.0, 0.0, 0.01)),  # middle tips
    _Landmark((2556, 6016), "{s}_arm", "{s}_fingertip", (-0.005, 0.0, -0.01)),  # ring tips
    _Landmark((2673, 6133), "{s}_arm", "{s}_fingertip", (-0.015, 0.0, -0.03)),  # pinky tips
)


def _landmark_order(layout: _Layout) -> np.ndarray:
    """A vertex order that puts the vertex nearest each landmark target at its smplx id.

    Left targets pick the nearest vertex of their chain; right ids get its mirror image.
    """
    params = _neutral_params()
    vertices = layout.vertices(params)
    points = params.points()
    mirror_plane = 2.0 * PELVIS_POSITION[0]
    chosen: dict[int, int] = {}  # smplx vertex id -> natural vertex index
    for landmark in _LANDMARKS:
        left_id, right_id = landmark.ids
        side = "left" if right_id >= 0 else ""
        chain = layout.chain == layout.chain_names.index(landmark.chain.format(s=side))
        target = points[_POINT_INDEX[landmark.reference.format(s=side)]] + landmark.offset
        left = _nearest(vertices, target, chain, chosen.values())
        chosen[left_id] = left
        if right_id >= 0:
            mirror = vertices[left] * (-1.0, 1.0, 1.0) + (mirror_plane, 0.0, 0.0)
            chosen[right_id] = _nearest(vertices, mirror, np.ones(NUM_VERTICES, bool), chosen.values())
    order = np.arange(NUM_VERTICES)
    position = np.arange(NUM_VERTICES)  # position[natural index] = new index
    for vertex_id, vertex in chosen.items():
        displaced, slot = order[vertex_id], position[vertex]
        order[vertex_id], order[slot] = vertex, displaced
        position[vertex], position[displaced] = vertex_id, slot
    return order


def _nearest(vertices: np.ndarray, target: np.ndarray, allowed: np.ndarray, taken: Iterable[int]) -> int:
    """Index of the allowed, not yet taken vertex nearest to ``target``."""
    allowed = allowed.copy()
    allowed[list(taken)] = False
    distance = np.where(allowed, np.linalg.norm(vertices - target, axis=1), np.inf)
    return int(np.argmin(distance))


def _layout(seed: int) -> _Layout:
    layout = _natural_layout(seed)
    return layout.permuted(_landmark_order(layout))


# --------------------------------------------------------------------------- model files


def _kintree_table() -> np.ndarray:
    parents = np.array(SMPL_PARENTS, dtype=np.int64)
    parents[0] = ROOT_PARENT
    return np.stack([parents, np.arange(NUM_JOINTS, dtype=np.int64)])


def build_standin_model(gender: str = "neutral", seed: int = 0) -> dict[str, np.ndarray]:
    """The stand-in SMPL model of ``gender`` as the plain-numpy dict the real pickle holds.

    Keys: ``v_template`` (6890, 3), ``shapedirs`` (6890, 3, 300), ``posedirs`` (6890, 3, 207),
    ``J_regressor`` (24, 6890), ``weights`` (6890, 24), ``kintree_table`` (2, 24), ``f`` (F, 3).
    ``seed`` sets a small, left/right-symmetric variation of the cross-section radii.
    """
    layout = _layout(seed)
    base = _gender_params(gender)
    v_template = layout.vertices(base)
    shapedirs = np.zeros((NUM_VERTICES, 3, SHAPE_SPACE_DIM), dtype=np.float32)
    for k, component in enumerate(SHAPE_COMPONENTS):
        shapedirs[:, :, k] = layout.vertices(_deformed(base, component)) - v_template
    return {
        "v_template": v_template,
        "shapedirs": shapedirs,
        "posedirs": np.zeros((NUM_VERTICES, 3, POSE_BASIS_DIM), dtype=np.float32),
        "J_regressor": layout.regressor,
        "weights": layout.weights,
        "kintree_table": _kintree_table(),
        "f": layout.faces.astype(np.uint32),
    }


def model_filename(gender: str) -> str:
    """``SMPL_{GENDER}.pkl``, the name smplx.SMPL looks for in a model directory."""
    return f"SMPL_{_check_gender(gender).upper()}.pkl"


def write_smpl_standin(out_dir: str | Path, genders: Sequence[str] = GENDERS, seed: int = 0) -> list[Path]:
    """Write SMPL_NEUTRAL.pkl / SMPL_MALE.pkl / SMPL_FEMALE.pkl into out_dir; return the paths.

    The files are byte-identical for the same ``seed``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for gender in genders:
        started = time.perf_counter()
        path = out / model_filename(gender)
        with path.open("wb") as f:
            pickle.dump(build_standin_model(gender, seed), f, protocol=PICKLE_PROTOCOL)
        log.info("wrote SMPL stand-in %s (%.1f MB, %.2f s)", path,
                 path.stat().st_size / 1e6, time.perf_counter() - started)
        paths.append(path)
    return paths
