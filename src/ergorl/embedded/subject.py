"""A synthetic subject: individual movement habits and the body metrics of its rest skeleton.

Also the small heading-frame helper and the floor-contact constants every planner measures
distances with (see :mod:`ergorl.embedded.motions` for the conventions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ergorl.embedded import balance
from ergorl.embedded import kinematics as kin

LEFT, RIGHT = 0, 1


FOOT_JOINT_FLOOR_HEIGHT = 0.025  # m: SMPL foot joint above the floor for a foot in contact
STATURE_PER_HEAD_JOINT_HEIGHT = 1.066  # crown of the head above the floor / head joint height


@dataclass(frozen=True)
class SubjectHabits:
    """Individual movement habits of a synthetic worker."""

    lift_strategy: float  # 0 = stoop (trunk flexion, near-straight knees) ... 1 = squat (deep knees, upright trunk)
    reach_height: float  # preferred reach/overhead hand height as a fraction of stature, e.g. 0.6..1.25
    tempo: float  # speed multiplier, 0.8 (slow) .. 1.25 (fast)
    stance_width: float  # metres between feet, 0.15..0.40
    step_length: float  # metres, 0.55..0.80
    arm_dominance: str  # "right" | "left"

    def __post_init__(self) -> None:
        if self.arm_dominance not in kin.SIDES:
            raise ValueError(f"arm_dominance must be 'left' or 'right', got {self.arm_dominance!r}")
        for name in ("reach_height", "tempo", "stance_width", "step_length"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"SubjectHabits.{name} must be positive, got {getattr(self, name)!r}")

    @property
    def dominant(self) -> int:
        """Index (LEFT / RIGHT) of the dominant arm."""
        return LEFT if self.arm_dominance == "left" else RIGHT


@dataclass(frozen=True)
class BodyMetrics:
    """Subject-dependent distances derived from the rest skeleton (metres)."""

    skeleton: kin.Skeleton
    footprint: balance.Footprint
    stature: float
    leg_length: float  # hip -> ankle at full stretch
    thigh_length: float
    arm_length: float  # shoulder -> hand at full stretch
    hip_width: float
    shoulder_width: float
    ankle_height: np.ndarray  # (2,) ankle above the floor for a flat foot
    knee_height: float  # knee above the floor standing

    @classmethod
    def from_rest(cls, rest_joints: np.ndarray) -> "BodyMetrics":
        """The metrics of a rest skeleton (24, 3) in the canonical frame."""
        skel = kin.Skeleton.from_rest(rest_joints)
        rest = skel.rest
        j = kin.JOINT_INDEX
        ankle_height = np.array([FOOT_JOINT_FLOOR_HEIGHT + rest[j[f"{s}_ankle"], 1] - rest[j[f"{s}_foot"], 1]
                                 for s in kin.SIDES])
        floor_y = np.mean([rest[j[f"{s}_foot"], 1] for s in kin.SIDES]) - FOOT_JOINT_FLOOR_HEIGHT
        knee_y = np.mean([rest[j[f"{s}_knee"], 1] for s in kin.SIDES])
        return cls(
            skeleton=skel,
            footprint=balance.Footprint.from_rest(rest),
            stature=estimate_stature(rest),
            leg_length=float(np.mean([skel.leg(s).chain.max_reach for s in kin.SIDES])),
            thigh_length=float(np.mean([np.linalg.norm(skel.leg(s).chain.upper) for s in kin.SIDES])),
            arm_length=float(np.mean([skel.arm(s).chain.max_reach for s in kin.SIDES])),
            hip_width=float(np.linalg.norm(rest[j["left_hip"]] - rest[j["right_hip"]])),
            shoulder_width=float(np.linalg.norm(rest[j["left_shoulder"]] - rest[j["right_shoulder"]])),
            ankle_height=ankle_height,
            knee_height=float(knee_y - floor_y),
        )

    def leg_reach(self, knee: np.ndarray | float) -> np.ndarray:
        """(..., 2) hip -> ankle distance of the left / right leg at knee flexion ``knee``."""
        knee = np.asarray(knee, dtype=float)
        return np.stack([self.skeleton.leg(s).chain.length(knee) for s in kin.SIDES], axis=-1)

    def hip_offsets(self, pelvis_rotation: np.ndarray) -> np.ndarray:
        """(N, 2, 3) world vectors pelvis -> left / right hip."""
        offsets = np.stack([self.skeleton.offset(kin.JOINT_INDEX[f"{s}_hip"]) for s in kin.SIDES])
        return np.einsum("nij,sj->nsi", pelvis_rotation, offsets)

    def standing_pelvis_height(self, knee: float, pitch: float = 0.0) -> float:
        """Pelvis height with the legs vertical under the hips at knee flexion ``knee``."""
        offsets = self.hip_offsets(kin.world_orientation(np.zeros(1), pitch))[0]
        return float(np.mean(self.ankle_height + self.leg_reach(knee) - offsets[:, 2]))


def estimate_stature(rest_joints: np.ndarray) -> float:
    """Floor-to-crown height (m) of a rest skeleton standing with its feet on the floor."""
    rest = np.asarray(rest_joints, dtype=float)
    j = kin.JOINT_INDEX
    floor_y = np.mean([rest[j[f"{s}_foot"], 1] for s in kin.SIDES]) - FOOT_JOINT_FLOOR_HEIGHT
    return float((rest[j["head"], 1] - floor_y) * STATURE_PER_HEAD_JOINT_HEIGHT)


def heading_frame(heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward and left unit vectors (N, 3) of headings (N,)."""
    heading = np.asarray(heading, dtype=float)
    zero = np.zeros_like(heading)
    forward = np.stack([np.cos(heading), np.sin(heading), zero], axis=-1)
    left = np.stack([-np.sin(heading), np.cos(heading), zero], axis=-1)
    return forward, left
