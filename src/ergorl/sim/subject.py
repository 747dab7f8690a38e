"""Subject parameters: one row of the subject table resolved into what differs between humanoids
(segment length ratios, body masses, narrowed hinge ranges, gains).

Per-subject scaling (``subject`` = one row of the subject table)
-----------------------------------------------------------------
* Lengths: the body offsets that span a subject segment are set to the subject's SMPL
  joint-centre length (``upper_arm_m`` = shoulder -> elbow offset, ``forearm_m``, ``thigh_m``,
  ``shank_m``, ``trunk_m`` (hip-joint centre -> shoulder-joint centre) = the height of the
  shoulder joints above the hips, all trunk offsets scaled alike, ``shoulder_width_m`` and
  ``hip_width_m`` = lateral offsets of the shoulders and hips). Each segment's geoms (sizes,
  positions, fromto) scale by its ratio ``r = length / reference length``. The hand, foot and
  head have no distal joint in the humanoid; their reference lengths are the SMPL-proportioned
  lengths of a 1.611 m body (:data:`ergorl.sim.tables.REFERENCE_LENGTHS_M`). ``leg_length_m`` and
  ``stature_m`` are not used for geometry: the humanoid's stature follows from its segments
  (:func:`ergorl.sim.standing.standing_height`).
* Masses: ``mass_kg`` split over the bodies by de Leva (1996) segment fractions (by ``gender``;
  ``neutral`` or absent = mean of male and female); the trunk is split pelvis 0.4255 / torso
  0.5745 (Winter 2009: pelvis + half abdomen / thorax + half abdomen). Within a body the mass goes
  to its geoms in proportion to reference density x scaled volume; MuJoCo computes inertia from
  the geoms. The reference body (``subject=None``) keeps the original densities (48.89 kg).
* Ranges: the table ranges narrowed by the subject's ROM columns (``rom_<motion>_deg``) on the
  side of the motion given by :data:`ergorl.sim.tables.ANATOMICAL_MOTIONS` (e.g. hip flexion =
  negative hip_y).
* Gains: :class:`ergorl.sim.gains.GainScale` with ``m = mass_kg / 48.89`` and ``h`` = ratio of
  (trunk + thigh + shank), the pelvis-to-neck chain that sets the gravity moment arm:
  kp, torque ~ m h; kd ~ m h^1.5; armature ~ m h^2; torque limits also times the strength
  modulation of ``strength_index`` (:func:`ergorl.sim.gains.strength_modulation`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from ergorl.body.norms import DE_LEVA_MASS_PERCENT
from ergorl.errors import ConfigError
from ergorl.rates import PHYSICS_TIMESTEP_S
from ergorl.sim.gains import (
    DEFAULT_ARMATURE_FLOOR, DEFAULT_DAMPING, DEFAULT_GAIN_SET, DEFAULT_STIFFNESS, UNIT_SCALE, GainScale, JointGains,
    gain_set,
    strength_modulation,
)
from ergorl.sim.tables import (
    ANATOMICAL_MOTIONS, BODY_DEFS, HEIGHT_SEGMENTS, HINGE_DEFS, PELVIS_TRUNK_SHARE, REFERENCE_LENGTHS_M,
    REFERENCE_RANGES_DEG, SEGMENTS, TORSO_TRUNK_SHARE, GeomDef, motion_hinges,
)

Subject = Mapping[str, Any]  # numbers (metres, kg, degrees) plus an optional "gender" string

# ------------------------------------------------------------------------------- subject columns
LENGTH_COLUMNS: Mapping[str, str] = MappingProxyType({segment: f"{segment}_m" for segment in SEGMENTS})
REQUIRED_COLUMNS: tuple[str, ...] = ("mass_kg", *LENGTH_COLUMNS.values())
MIN_ROM_DEG = 5.0  # a ROM indicator below this is treated as this (keeps every range open)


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


def axis_scale(axes: tuple[str, str, str], ratios: Mapping[str, float]) -> np.ndarray:
    """Per-axis scale factors of an offset whose x, y, z span the segments ``axes`` ("" = unscaled)."""
    return np.array([ratios[a] if a else 1.0 for a in axes])


def scaled_geom(g: GeomDef, ratios: Mapping[str, float]) -> ScaledGeom:
    """A geom's size, pos and fromto scaled by its segment ratios."""
    scale = axis_scale(g.axes, ratios)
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
                        stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING,
                        armature_floor: float = DEFAULT_ARMATURE_FLOOR) -> HumanoidParameters:
    """Resolve one subject row (``None`` = reference body) into model parameters; ``stiffness``
    multiplies the base set's kp and armature, ``damping`` its kd (see :meth:`JointGains.stiffened`);
    each joint's armature is then at least ``armature_floor`` x kp h^2 (``JointGains.with_armature_floor``)."""
    for key, value in (("stiffness", stiffness), ("damping", damping)):
        if not value > 0:
            raise ConfigError(f"humanoid.{key} must be positive, got {value!r}")
    if armature_floor < 0:
        raise ConfigError(f"humanoid.armature_floor must be >= 0, got {armature_floor!r}")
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
        gains=MappingProxyType({h.name: base[h.group].stiffened(stiffness, damping).scaled(scale)
                                .with_armature_floor(armature_floor, PHYSICS_TIMESTEP_S) for h in HINGE_DEFS}),
        gain_scale=scale)
