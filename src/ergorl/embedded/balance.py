"""Balance geometry on an SMPL skeleton: body-segment masses and the whole-body centre of mass,
foot soles and the signed distance of a point to the support polygon.

Vectorised over a leading frame axis ``N`` like :mod:`.kinematics`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ergorl.body.norms import DE_LEVA_MASS_PERCENT
from ergorl.embedded.kinematics import SIDES, normalize
from ergorl.smpl.skeleton import JOINT_INDEX

__all__ = ["BodySegment", "BODY_SEGMENTS", "TRUNK_SPLIT", "LIMB_SEGMENTS", "segment_mass_fractions", "segment_centres", "center_of_mass",
           "Footprint", "foot_corners", "support_margin"]


# --------------------------------------------------------------------------- centre of mass


@dataclass(frozen=True)
class BodySegment:
    """A body segment between two joints; its COM lies ``com_fraction`` of the way along."""

    name: str
    proximal: str
    distal: str
    mass_fraction: float
    com_fraction: float


def _bilateral(name: str, proximal: str, distal: str, mass: float, com: float) -> tuple[BodySegment, ...]:
    return tuple(BodySegment(f"{s}_{name}", f"{s}_{proximal}", f"{s}_{distal}", mass, com) for s in SIDES)


#: How the de Leva trunk is split over the SMPL spine into lower (pelvis), middle and upper
#: parts: shares in the proportions 11.2 : 16.3 : 16.0 (de Leva's lower / middle / upper trunk).
TRUNK_SPLIT: Mapping[str, float] = MappingProxyType({"lower_trunk": 0.112, "middle_trunk": 0.163,
                                                     "upper_trunk": 0.160})
LIMB_SEGMENTS: tuple[str, ...] = ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")


def segment_mass_fractions(sex: str = "male") -> dict[str, float]:
    """Mass fraction of each segment kind after de Leva (1996), :data:`ergorl.body.norms.DE_LEVA_MASS_PERCENT`.

    Keys: ``lower_trunk``, ``middle_trunk``, ``upper_trunk`` (the trunk split by
    :data:`TRUNK_SPLIT`), ``head_neck`` (de Leva's head, which includes the neck) and the limb
    segments of one side (:data:`LIMB_SEGMENTS`). Normalised so that the whole body, both
    sides' limbs counted, sums to 1.
    """
    percent = DE_LEVA_MASS_PERCENT[sex]
    total = percent["head"] + percent["trunk"] + 2.0 * sum(percent[s] for s in LIMB_SEGMENTS)
    split = sum(TRUNK_SPLIT.values())
    fractions = {part: percent["trunk"] * share / split / total for part, share in TRUNK_SPLIT.items()}
    fractions["head_neck"] = percent["head"] / total
    fractions.update({s: percent[s] / total for s in LIMB_SEGMENTS})
    return fractions


_MASS = segment_mass_fractions("male")

#: Body segments with the male de Leva (1996) masses (:func:`segment_mass_fractions`) and COM
#: positions along each segment; the head + neck COM lies beyond the head joint.
BODY_SEGMENTS: tuple[BodySegment, ...] = (
    BodySegment("lower_trunk", "pelvis", "spine1", _MASS["lower_trunk"], 0.30),
    BodySegment("middle_trunk", "spine1", "spine3", _MASS["middle_trunk"], 0.50),
    BodySegment("upper_trunk", "spine3", "neck", _MASS["upper_trunk"], 0.50),
    BodySegment("head_neck", "neck", "head", _MASS["head_neck"], 1.60),
    *_bilateral("upper_arm", "shoulder", "elbow", _MASS["upper_arm"], 0.577),
    *_bilateral("forearm", "elbow", "wrist", _MASS["forearm"], 0.457),
    *_bilateral("hand", "wrist", "hand", _MASS["hand"], 0.79),
    *_bilateral("thigh", "hip", "knee", _MASS["thigh"], 0.41),
    *_bilateral("shank", "knee", "ankle", _MASS["shank"], 0.44),
    *_bilateral("foot", "ankle", "foot", _MASS["foot"], 0.50),
)
_SEGMENT_PROXIMAL = np.array([JOINT_INDEX[s.proximal] for s in BODY_SEGMENTS])
_SEGMENT_DISTAL = np.array([JOINT_INDEX[s.distal] for s in BODY_SEGMENTS])
_SEGMENT_MASS = np.array([s.mass_fraction for s in BODY_SEGMENTS])
_SEGMENT_COM = np.array([s.com_fraction for s in BODY_SEGMENTS])
assert abs(_SEGMENT_MASS.sum() - 1.0) < 1e-9


def segment_centres(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres of mass (..., S, 3) of :data:`BODY_SEGMENTS` from joints (..., 24, 3), and their
    mass fractions (S,)."""
    proximal = joints[..., _SEGMENT_PROXIMAL, :]
    distal = joints[..., _SEGMENT_DISTAL, :]
    return proximal + _SEGMENT_COM[:, None] * (distal - proximal), _SEGMENT_MASS


def center_of_mass(joints: np.ndarray) -> np.ndarray:
    """Whole-body centre of mass (..., 3) from joint positions (..., 24, 3)."""
    segment_com, mass = segment_centres(joints)
    return np.einsum("s,...sd->...d", mass, segment_com)


# --------------------------------------------------------------------------- support polygon

_REFERENCE_ANKLE_TO_FOOT = 0.125  # forward ankle->foot-joint distance of the SMPL average skeleton (m)


@dataclass(frozen=True)
class Footprint:
    """Rectangle approximating a foot sole, in metres, in the foot's frame.

    The rectangle runs along the foot's forward axis from ``heel_back`` behind the ankle over
    ``length``; laterally it is ``width`` wide, centred between the ankle and the foot joint.
    """

    heel_back: float = 0.07
    length: float = 0.25
    width: float = 0.09

    @classmethod
    def from_rest(cls, rest_joints: np.ndarray) -> "Footprint":
        """The reference footprint scaled by the subject's ankle->foot-joint distance."""
        rest = np.asarray(rest_joints, dtype=float)
        forward = [rest[JOINT_INDEX[f"{s}_foot"], 2] - rest[JOINT_INDEX[f"{s}_ankle"], 2] for s in SIDES]
        scale = float(np.mean(forward)) / _REFERENCE_ANKLE_TO_FOOT
        base = cls()
        return cls(base.heel_back * scale, base.length * scale, base.width * scale)


def foot_corners(ankle: np.ndarray, foot: np.ndarray, foot_rotation: np.ndarray, footprint: Footprint) -> np.ndarray:
    """Ground-plane corners (N, 4, 2) of a foot from its ankle/foot joints (N, 3) and ankle rotation."""
    forward = normalize(foot_rotation[..., :2, 2])
    lateral = np.stack([-forward[..., 1], forward[..., 0]], axis=-1)
    middle = (ankle[..., :2] + foot[..., :2]) / 2.0
    centre_lateral = np.sum((middle - ankle[..., :2]) * lateral, axis=-1, keepdims=True) * lateral
    heel = ankle[..., :2] + centre_lateral - footprint.heel_back * forward
    corners = []
    for along in (0.0, footprint.length):
        for across in (-footprint.width / 2.0, footprint.width / 2.0):
            corners.append(heel + along * forward + across * lateral)
    return np.stack(corners, axis=-2)


def support_margin(point: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of ground points (N, 2) to the convex hull of ``corners`` (N, M, 2).

    Positive inside (distance to the nearest hull edge), negative outside. Every hull edge
    joins two of the corners, so the minimum over the normals of all corner pairs of
    ``max_i(u . c_i) - u . p`` is exact inside and has the right sign outside.
    """
    m = corners.shape[-2]
    i, j = np.triu_indices(m, k=1)
    edges = corners[..., j, :] - corners[..., i, :]
    normals = normalize(np.stack([edges[..., 1], -edges[..., 0]], axis=-1))
    normals = np.concatenate([normals, -normals], axis=-2)  # (N, D, 2)
    support = np.max(np.einsum("ndk,nmk->ndm", normals, corners), axis=-1)
    return np.min(support - np.einsum("ndk,nk->nd", normals, point), axis=-1)
