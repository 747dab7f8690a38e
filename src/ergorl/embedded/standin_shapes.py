"""The stand-in's shape and gender spaces: linear deformations of the template body.

A shape component (or a gender profile) is a :class:`Deformation`: relative changes of bone
lengths, of the lateral extent of bones (shoulder / hip width) and of girth. The 16
meaningful components (cf. SMPL's PCA betas) and the gender profiles are defined here, with
the designed rest joints of any gender and betas (:func:`skeleton_joints`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ergorl.embedded.standin_skeleton import (
    BONE_GROUPS, GIRTH_GROUPS, LENGTH_GROUPS, TIP_GROUPS, BodyParams, neutral_params,
)

GENDERS: tuple[str, ...] = ("neutral", "male", "female")
NUM_SHAPE_COMPONENTS = 16  # meaningful components; the rest of the shape space is zero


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


_LATERAL = np.array([1.0, 0.0, 0.0])


def _vector_change(vectors: np.ndarray, groups: Sequence[str | None], d: Deformation) -> np.ndarray:
    length = np.array([d.length.get(g, 0.0) for g in groups])[:, None]
    width = np.array([d.width.get(g, 0.0) for g in groups])[:, None]
    return length * vectors + width * vectors * _LATERAL


def deformed(params: BodyParams, d: Deformation, amount: float = 1.0) -> BodyParams:
    """``params`` changed by ``amount`` of ``d`` (affine in ``amount``)."""
    girth = np.array([d.girth.get(g, (0.0, 0.0)) for g in GIRTH_GROUPS])
    return BodyParams(
        bones=params.bones + amount * _vector_change(params.bones, BONE_GROUPS, d),
        tips=params.tips + amount * _vector_change(params.tips, TIP_GROUPS, d),
        girth=params.girth * (1.0 + amount * girth),
    )


def check_gender(gender: str) -> str:
    """``gender`` lower-cased; ValueError unless it is one of GENDERS."""
    g = gender.lower()
    if g not in GENDER_PROFILES:
        raise ValueError(f"unknown SMPL gender {gender!r}; expected one of {GENDERS}")
    return g


def gender_params(gender: str) -> BodyParams:
    """Zero-shape body parameters of ``gender`` (the neutral template deformed by its profile)."""
    return deformed(neutral_params(), GENDER_PROFILES[check_gender(gender)])


def _shaped_params(gender: str, betas: Sequence[float] | np.ndarray | None) -> BodyParams:
    base = gender_params(gender)
    if betas is None:
        return base
    b = np.zeros(NUM_SHAPE_COMPONENTS)
    given = np.asarray(betas, dtype=float).ravel()[:NUM_SHAPE_COMPONENTS]
    b[: given.size] = given
    return deformed(base, _mix(b, SHAPE_COMPONENTS))


def skeleton_joints(gender: str = "neutral", betas: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
    """The designed rest joints (24, 3) of the stand-in for ``betas`` (first 16 used; None = zeros).

    This is what ``J_regressor @ (v_template + shapedirs @ betas)`` reproduces.
    """
    return _shaped_params(gender, betas).joints()


def rest_joints(gender: str = "neutral") -> np.ndarray:
    """The designed zero-shape rest joints (24, 3) in the template frame."""
    return skeleton_joints(gender)
