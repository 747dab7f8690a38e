"""The stand-in's surface chains: tubes of elliptical cross-sections along the skeleton.

Every cross-section (a :class:`SectionKey`) is centred on a joint, a tip or a fixed fraction
between two such points, with template semi-axes, a girth group, skinning weights and the
number of vertex rings up to the next key. Limb chains are written for the left side and
mirrored; :func:`surface_chains` adds a seed-driven, left/right-symmetric radius variation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ergorl.embedded.standin_skeleton import SIDES, Vec3, mirrored

SURFACE_VARIATION = 0.02  # seed-driven relative jitter of the cross-section radii


@dataclass(frozen=True)
class SectionKey:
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
        """Whether the key is a single apex vertex (zero semi-axes) closing the chain."""
        return self.radii == (0.0, 0.0)


@dataclass(frozen=True)
class SurfaceChain:
    """A tube of cross-sections; rings lie in planes normal to ``axis`` (the direction of travel)."""

    name: str
    axis: Vec3
    u: Vec3  # first in-plane direction of the rings, perpendicular to axis
    n_around: int
    keys: tuple[SectionKey, ...]


_APEX = (0.0, 0.0)


def _on(joint: str) -> tuple[str, str, float]:
    """A key centred on ``joint`` itself (such keys carry the joint's regressor ring)."""
    return (joint, joint, 0.0)


# Chain tables, one key per line: centre, (u, w) semi-axes in metres, girth group, skinning
# weights, rings up to the next key. Limb chains are written for the left side ("{s}");
# the right side is their mirror image. Vertex counts add up to exactly 6890.
_TRUNK = SurfaceChain("trunk", axis=(0.0, 1.0, 0.0), u=(1.0, 0.0, 0.0), n_around=48, keys=(
    SectionKey(("pelvis", "crotch", 1.0), _APEX, "hips", {"pelvis": 1.0}, 8),
    SectionKey(_on("pelvis"), (0.165, 0.11), "hips", {"pelvis": 1.0}, 4),
    SectionKey(("pelvis", "spine1", 0.5), (0.15, 0.10), "hips", {"pelvis": 1.0}, 4),
    SectionKey(_on("spine1"), (0.14, 0.10), "waist", {"pelvis": 0.5, "spine1": 0.5}, 4),
    SectionKey(("spine1", "spine2", 0.5), (0.145, 0.102), "waist", {"spine1": 1.0}, 4),
    SectionKey(_on("spine2"), (0.155, 0.105), "chest", {"spine1": 0.5, "spine2": 0.5}, 3),
    SectionKey(_on("spine3"), (0.16, 0.11), "chest", {"spine2": 0.5, "spine3": 0.5}, 6),
    SectionKey(("spine3", "neck", 0.5), (0.165, 0.105), "shoulders", {"spine3": 1.0}, 4),
    SectionKey(("spine3", "neck", 0.78), (0.12, 0.08), "shoulders", {"spine3": 0.7, "neck": 0.3}, 3),
    SectionKey(_on("neck"), (0.055, 0.055), "neck", {"spine3": 0.5, "neck": 0.5}, 3),
    SectionKey(("neck", "head", 0.5), (0.05, 0.055), "neck", {"neck": 1.0}, 3),
    SectionKey(_on("head"), (0.065, 0.08), "head", {"neck": 0.5, "head": 0.5}, 4),
    SectionKey(("head", "crown", 0.3), (0.078, 0.095), "head", {"head": 1.0}, 8),
    SectionKey(("head", "crown", 1.0), _APEX, "head", {"head": 1.0}),
))

_LEG = SurfaceChain("{s}_leg", axis=(0.0, -1.0, 0.0), u=(1.0, 0.0, 0.0), n_around=27, keys=(
    SectionKey(_on("{s}_hip"), (0.08, 0.085), "thigh", {"pelvis": 0.5, "{s}_hip": 0.5}, 4),
    SectionKey(("{s}_hip", "{s}_knee", 0.2), (0.082, 0.085), "thigh", {"{s}_hip": 1.0}, 7),
    SectionKey(("{s}_hip", "{s}_knee", 0.75), (0.062, 0.065), "thigh", {"{s}_hip": 1.0}, 3),
    SectionKey(_on("{s}_knee"), (0.05, 0.052), "knee", {"{s}_hip": 0.5, "{s}_knee": 0.5}, 3),
    SectionKey(("{s}_knee", "{s}_ankle", 0.3), (0.05, 0.055), "calf", {"{s}_knee": 1.0}, 7),
    SectionKey(("{s}_knee", "{s}_ankle", 0.85), (0.033, 0.035), "ankle", {"{s}_knee": 1.0}, 2),
    SectionKey(_on("{s}_ankle"), (0.03, 0.033), "ankle", {"{s}_knee": 0.5, "{s}_ankle": 0.5}),
))

_FOOT = SurfaceChain("{s}_foot", axis=(0.0, 0.0, 1.0), u=(1.0, 0.0, 0.0), n_around=20, keys=(
    SectionKey(("{s}_ankle", "{s}_heel", 1.0), _APEX, "foot", {"{s}_ankle": 1.0}, 4),
    SectionKey(_on("{s}_ankle"), (0.038, 0.07), "foot", {"{s}_ankle": 1.0}, 6),
    SectionKey(("{s}_ankle", "{s}_foot", 0.5), (0.045, 0.048), "foot", {"{s}_ankle": 1.0}, 5),
    SectionKey(_on("{s}_foot"), (0.05, 0.02), "foot", {"{s}_ankle": 0.5, "{s}_foot": 0.5}, 4),
    SectionKey(("{s}_foot", "{s}_toe", 1.0), _APEX, "foot", {"{s}_foot": 1.0}),
))

_ARM = SurfaceChain("{s}_arm", axis=(1.0, 0.0, 0.0), u=(0.0, 1.0, 0.0), n_around=24, keys=(
    SectionKey(_on("{s}_collar"), (0.05, 0.05), "deltoid", {"spine3": 0.5, "{s}_collar": 0.5}, 4),
    SectionKey(_on("{s}_shoulder"), (0.055, 0.058), "deltoid", {"{s}_collar": 0.5, "{s}_shoulder": 0.5}, 3),
    SectionKey(("{s}_shoulder", "{s}_elbow", 0.2), (0.05, 0.052), "upper_arm", {"{s}_shoulder": 1.0}, 8),
    SectionKey(("{s}_shoulder", "{s}_elbow", 0.8), (0.04, 0.042), "upper_arm", {"{s}_shoulder": 1.0}, 3),
    SectionKey(_on("{s}_elbow"), (0.036, 0.038), "elbow", {"{s}_shoulder": 0.5, "{s}_elbow": 0.5}, 3),
    SectionKey(("{s}_elbow", "{s}_wrist", 0.25), (0.038, 0.042), "forearm", {"{s}_elbow": 1.0}, 7),
    SectionKey(("{s}_elbow", "{s}_wrist", 0.85), (0.026, 0.03), "forearm", {"{s}_elbow": 1.0}, 2),
    SectionKey(_on("{s}_wrist"), (0.022, 0.03), "hand", {"{s}_elbow": 0.5, "{s}_wrist": 0.5}, 4),
    SectionKey(_on("{s}_hand"), (0.015, 0.045), "hand", {"{s}_wrist": 0.5, "{s}_hand": 0.5}, 3),
    SectionKey(("{s}_hand", "{s}_fingertip", 0.5), (0.011, 0.042), "hand", {"{s}_hand": 1.0}, 4),
    SectionKey(("{s}_hand", "{s}_fingertip", 1.0), _APEX, "hand", {"{s}_hand": 1.0}),
))

_CHAIN_TEMPLATES: tuple[SurfaceChain, ...] = (_TRUNK, _LEG, _FOOT, _ARM)


def _sided_chain(template: SurfaceChain, side: str, sign: float) -> SurfaceChain:
    """The template (written for the left side) formatted and mirrored for ``side``."""

    def fmt_key(key: SectionKey) -> SectionKey:
        start, end, frac = key.point
        return replace(key, point=(start.format(s=side), end.format(s=side), frac),
                       bind={j.format(s=side): w for j, w in key.bind.items()})

    return SurfaceChain(
        name=template.name.format(s=side),
        axis=tuple(mirrored(template.axis, sign)),
        u=tuple(mirrored(template.u, sign)),
        n_around=template.n_around,
        keys=tuple(fmt_key(k) for k in template.keys),
    )


def surface_chains(seed: int) -> tuple[SurfaceChain, ...]:
    """All chains, with seed-driven radius variation shared by mirrored chains."""
    rng = np.random.default_rng(seed)
    chains: list[SurfaceChain] = []
    for template in _CHAIN_TEMPLATES:
        factors = rng.uniform(1.0 - SURFACE_VARIATION, 1.0 + SURFACE_VARIATION, len(template.keys))
        varied = replace(template, keys=tuple(
            replace(k, radii=(k.radii[0] * f, k.radii[1] * f)) if not k.is_apex else k
            for k, f in zip(template.keys, factors, strict=True)
        ))
        sides = SIDES if "{s}" in template.name else (("", 1.0),)
        chains.extend(_sided_chain(varied, side, sign) for side, sign in sides)
    return tuple(chains)
