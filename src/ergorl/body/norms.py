"""Population norms for the subject descriptors AMASS does not carry: range of motion and
strength. Torch-free, so the body builder and the embedded data source can use them without
loading the SMPL layer. README, "Subject descriptors", gives the sources.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

# AAOS norms (degrees; ../shared/reference/ergonomics.md 6.4).
ROM_NORMS_DEG: dict[str, float] = {
    "rom_trunk_flexion_deg": 80.0, "rom_trunk_extension_deg": 25.0, "rom_trunk_lateral_deg": 35.0,
    "rom_trunk_rotation_deg": 45.0, "rom_neck_flexion_deg": 45.0, "rom_neck_extension_deg": 45.0,
    "rom_shoulder_flexion_deg": 180.0, "rom_shoulder_abduction_deg": 180.0, "rom_elbow_flexion_deg": 150.0,
    "rom_hip_flexion_deg": 120.0, "rom_hip_extension_deg": 30.0, "rom_knee_flexion_deg": 135.0,
    "rom_ankle_dorsiflexion_deg": 40.0, "rom_ankle_plantarflexion_deg": 50.0,
}
# Ankle dorsiflexion is the weight-bearing (lunge) range, typically 35-45 deg (Konor et al. 2012;
# unverified here), not the passive straight-knee AAOS norm of 20 deg, which would forbid the
# squats and crouches the study simulates.
# ROM is larger in females (Soucie et al. 2011); a modest factor, overridable per subject.
ROM_SEX_FACTOR: dict[str, float] = {"female": 1.05, "male": 0.97, "neutral": 1.0}
ROM_MAX_DEG: dict[str, float] = {"rom_shoulder_flexion_deg": 180.0, "rom_shoulder_abduction_deg": 180.0}
# Strength relative to a 75 kg male: muscle cross-section ~ mass^(2/3) (allometric scaling),
# female/male ratio about 2/3 for whole-body strength.
STRENGTH_REFERENCE_MASS_KG = 75.0
STRENGTH_MASS_EXPONENT = 2.0 / 3.0
STRENGTH_SEX_FACTOR: dict[str, float] = {"male": 1.0, "female": 0.67, "neutral": 0.83}

# de Leva (1996) Table 4 mass % (reference/ergonomics.md 6.2); normalised to sum 1 when used.
DE_LEVA_MASS_PERCENT: Mapping[str, Mapping[str, float]] = MappingProxyType({
    "male": MappingProxyType({"head": 6.94, "trunk": 43.46, "upper_arm": 2.71, "forearm": 1.62,
                              "hand": 0.61, "thigh": 14.16, "shank": 4.33, "foot": 1.37}),
    "female": MappingProxyType({"head": 6.68, "trunk": 42.57, "upper_arm": 2.55, "forearm": 1.38,
                                "hand": 0.56, "thigh": 14.78, "shank": 4.81, "foot": 1.29}),
})


def default_rom_deg(gender: str) -> dict[str, float]:
    """Norm ROM of a subject of this sex (degrees), capped at the anatomical ceilings."""
    factor = ROM_SEX_FACTOR[gender]
    return {k: min(v * factor, ROM_MAX_DEG.get(k, float("inf"))) for k, v in ROM_NORMS_DEG.items()}


def default_strength_index(mass_kg: float, gender: str = "male") -> float:
    """Strength index (1.0 = a 75 kg male): sex factor x (mass / 75 kg)^(2/3)."""
    return STRENGTH_SEX_FACTOR[gender] * (mass_kg / STRENGTH_REFERENCE_MASS_KG) ** STRENGTH_MASS_EXPONENT
