"""Body plans: the per-frame description of a motion that the solver turns into SMPL poses.

:class:`FootTracks` (foot placements and contacts), :class:`HandPlan` (relaxed arms blended
towards task targets) and :class:`BodyPlan` (pelvis, trunk, feet, hands and balance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ergorl.embedded import kinematics as kin
from ergorl.embedded.profiles import softmin
from ergorl.embedded.subject import LEFT, RIGHT, heading_frame

CONTACT_SWING, CONTACT_FLAT, CONTACT_TOE = 0, 1, 2


# Relaxed (hanging) arms and elbow orientation, in the heading frame (forward, outward, up).
RELAXED_ARM_REACH = 0.96  # hand at this fraction of the straight-arm reach: elbow ~ 25 deg
RELAXED_ARM_TILT = (0.10, 0.12)  # forward, outward tilt of the hanging arm direction
ARM_SAFE_REACH = 0.97  # blended hand targets stay within this fraction of the arm's reach
ARM_SAFE_TAU = 0.01  # m, softness of that limit
RELAXED_ELBOW_POLE = (-1.0, 0.25, 0.0)  # a hanging arm's elbow points backwards
TASK_ELBOW_POLE = (0.0, 1.0, -0.5)  # a working arm's elbow points outwards and down


def _rotate(vectors: np.ndarray, axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotate vectors (N, 3) about unit axes (N, 3) by angles (N,)."""
    return np.einsum("nij,nj->ni", kin.axis_angle_to_matrix(axes * angles[:, None]), vectors)


@dataclass(frozen=True)
class FootTracks:
    """Planned feet (N, 2, ...): foot-joint position, yaw, pitch (plantarflexion) and contact."""

    pivot: np.ndarray  # (N, 2, 3) world position of the foot joint
    yaw: np.ndarray  # (N, 2) heading of the foot
    pitch: np.ndarray  # (N, 2) rotation about the foot's lateral axis, > 0 heel up
    contact: np.ndarray  # (N, 2) CONTACT_*

    def rotations(self) -> np.ndarray:
        """World rotations (N, 2, 3, 3) of the ankle joints: each foot turned to its yaw and pitch."""
        return kin.world_orientation(self.yaw, self.pitch)

    def ankles(self, skeleton: kin.Skeleton) -> np.ndarray:
        """World ankle positions (N, 2, 3) that put each foot joint at its pivot."""
        offsets = np.stack([skeleton.ankle_to_foot(s) for s in kin.SIDES])
        return self.pivot - np.einsum("nsij,sj->nsi", self.rotations(), offsets)


@dataclass(frozen=True)
class HandPlan:
    """Hand targets: relaxed arms (swinging by ``swing``) blended towards task targets by ``weight``."""

    swing: np.ndarray  # (N, 2) forward swing of the relaxed arm (rad)
    weight: np.ndarray  # (N, 2) 0 relaxed .. 1 at the task target
    target: np.ndarray  # (N, 2, 3) world task target of each hand joint

    def targets(self, shoulders: np.ndarray, heading: np.ndarray, arm_length: float) -> tuple[np.ndarray, np.ndarray]:
        """World hand targets and elbow poles (N, 2, 3) for given shoulder positions (N, 2, 3)."""
        forward, left = heading_frame(heading)
        up = np.broadcast_to([0.0, 0.0, 1.0], forward.shape)
        targets, poles = np.empty_like(shoulders), np.empty_like(shoulders)
        for s, sign in ((LEFT, 1.0), (RIGHT, -1.0)):
            outward = sign * left
            hang = -up + RELAXED_ARM_TILT[0] * forward + RELAXED_ARM_TILT[1] * outward
            hang = _rotate(kin.normalize(hang), -left, self.swing[:, s])
            relaxed = shoulders[:, s] + RELAXED_ARM_REACH * arm_length * hang
            w = self.weight[:, s]
            targets[:, s] = _arc_blend(shoulders[:, s], relaxed, self.target[:, s], w, forward,
                                       ARM_SAFE_REACH * arm_length)
            pole_relaxed = sum(c * v for c, v in zip(RELAXED_ELBOW_POLE, (forward, outward, up)))
            pole_task = sum(c * v for c, v in zip(TASK_ELBOW_POLE, (forward, outward, up)))
            poles[:, s] = (1.0 - w)[:, None] * pole_relaxed + w[:, None] * pole_task
        return targets, poles


def _slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit vectors a, b (N, 3) by w (N,)."""
    omega = np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))
    sin_omega = np.sin(omega)
    small = sin_omega < 1e-6
    safe = np.where(small, 1.0, sin_omega)
    ca = np.where(small, 1.0 - w, np.sin((1.0 - w) * omega) / safe)
    cb = np.where(small, w, np.sin(w * omega) / safe)
    return kin.normalize(ca[:, None] * a + cb[:, None] * b)


def _arc_blend(centre: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray, forward: np.ndarray,
               max_length: float) -> np.ndarray:
    """Blend points a -> b (N, 3) by w (N,) along an arc about ``centre``.

    Directions follow a spherical quadratic Bezier curve whose control direction leans
    ``forward`` the more a and b diverge (so an arm rises from hanging to overhead through the
    front); the distance from ``centre`` is interpolated linearly but kept (softly) below
    ``max_length``: a hand cannot yet reach a target the body has not bent towards.
    """
    da, db = a - centre, b - centre
    la, lb = np.linalg.norm(da, axis=-1), np.linalg.norm(db, axis=-1)
    ua, ub = da / la[:, None], db / lb[:, None]
    spread = 1.0 - np.sum(ua * ub, axis=-1)
    via = kin.normalize(ua + ub + spread[:, None] * forward)
    direction = _slerp(_slerp(ua, via, w), _slerp(via, ub, w), w)
    length = softmin(la + w * (lb - la), max_length, ARM_SAFE_TAU)
    return centre + length[:, None] * direction


@dataclass(frozen=True)
class BodyPlan:
    """Everything that defines a motion, per frame; :func:`solve_body_plan` turns it into poses.

    The pelvis height is either explicit (``pelvis_height``) or follows from the planned knee
    flexion (``knee``) with the feet where they are; either way it never exceeds the legs' reach.
    ``balance`` (0..1) blends in the horizontal pelvis shift that puts the COM over the centre
    of the support polygon, or over ``com_target`` where given (a walk's dynamically planned COM).
    """

    pelvis_xy: np.ndarray  # (N, 2) nominal horizontal pelvis position
    heading: np.ndarray  # (N,)
    pelvis_pitch: np.ndarray  # (N,) forward tilt of the pelvis
    spine: np.ndarray  # (N, 3) total trunk flexion, twist (left), side bend over spine1..3
    neck: np.ndarray  # (N,) neck + head flexion (< 0: extension, looking up)
    collar: np.ndarray  # (N, 2) shoulder-girdle elevation of the left / right collar
    feet: FootTracks
    hands: HandPlan
    balance: np.ndarray  # (N,)
    pelvis_height: np.ndarray | None = None  # (N,)
    knee: np.ndarray | None = None  # (N,) knee flexion when pelvis_height is None
    com_target: np.ndarray | None = None  # (N, 2) where balance puts the COM (None: the support centre)

    @property
    def n_frames(self) -> int:
        """Number of frames N."""
        return self.heading.shape[0]
