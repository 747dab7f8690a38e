"""The stand-in's template skeleton: rest joints, surface tips, length and girth groups.

The neutral rest joints are the public SMPL average skeleton, symmetrised left/right; *tips*
are surface end points hung on a joint (crown, heels, toes, fingertips, crotch). Every bone
and tip belongs to a *length group* and every cross-section to a *girth group*, the units a
shape deformation (:mod:`.standin_shapes`) changes. :class:`BodyParams` holds everything
shape-dependent; joints and vertices are linear in it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ergorl.smpl.skeleton import JOINT_INDEX, SMPL_JOINT_NAMES, SMPL_PARENTS

NUM_JOINTS = len(SMPL_JOINT_NAMES)
PELVIS_POSITION: tuple[float, float, float] = (0.002, -0.24, 0.029)  # template frame, as in SMPL


Vec3 = tuple[float, float, float]
SIDES = (("left", 1.0), ("right", -1.0))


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


def _side_free(name: str) -> str:
    for side, _ in SIDES:
        if name.startswith(side + "_"):
            return name[len(side) + 1:]
    return name


def mirrored(vector: Vec3, sign: float) -> np.ndarray:
    """``vector`` with its lateral (x) component multiplied by ``sign`` (-1: mirrored to the right side)."""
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
        sides = SIDES if "{s}" in name else (("", 1.0),)
        for side, sign in sides:
            expanded[name.format(s=side)] = (anchor.format(s=side), mirrored(vector, sign))
    return expanded

_TIPS = _expand_sided(_TIP_TEMPLATES)
_TIP_NAMES: tuple[str, ...] = tuple(_TIPS)
_TIP_ANCHORS = np.array([JOINT_INDEX[anchor] for anchor, _ in _TIPS.values()])
POINT_INDEX = {name: i for i, name in enumerate(SMPL_JOINT_NAMES + _TIP_NAMES)}
BONE_GROUPS: tuple[str | None, ...] = (None,) + tuple(
    _LENGTH_GROUP[_side_free(n)] for n in SMPL_JOINT_NAMES[1:]
)
TIP_GROUPS: tuple[str, ...] = tuple(_LENGTH_GROUP[_side_free(n)] for n in _TIP_NAMES)


@dataclass(frozen=True)
class BodyParams:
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


def neutral_params() -> BodyParams:
    """Body parameters of the neutral, zero-shape template."""
    offsets = _symmetric_offsets()
    bones = offsets - offsets[list((0,) + SMPL_PARENTS[1:])]
    bones[0] = PELVIS_POSITION
    tips = np.array([vector for _, vector in _TIPS.values()])
    return BodyParams(bones, tips, np.ones((len(GIRTH_GROUPS), 2)))
