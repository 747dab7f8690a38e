"""Numpy kinematics on an SMPL rest skeleton: rotations, forward kinematics, analytic limb IK.

Balance geometry (segment masses, centre of mass, support polygon) is in :mod:`.balance`.

Conventions (those of SMPL / smplx and AMASS):

* joints, parents and names are SMPL's 24-joint tree (:mod:`ergorl.smpl.skeleton`);
* the canonical (rest) frame is y-up, facing +z, the subject's left is +x; the rest pose is a
  T-pose and every joint's local frame is aligned with the canonical frame in the rest pose;
* a pose is one local rotation per joint (axis-angle or matrix) relative to the parent frame;
  the root rotation maps the canonical frame to the world and acts about the rest pelvis
  ``J_0``; ``trans`` is then added, so ``pelvis_world = J_0 + trans``;
* the AMASS world is z-up (metres, floor at z = 0). :func:`world_orientation` builds the
  global rotation of an upright segment facing the *heading* ``phi``: the world angle of the
  facing direction from +x, counter-clockwise, i.e. facing ``(cos phi, sin phi, 0)``; in terms
  of the root yaw ``psi`` of ``root_orient = Rz(psi) Rx(90 deg)`` this is ``phi = psi - 90 deg``.

Everything is vectorised over a leading frame axis ``N``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial.transform import Rotation

from ergorl.smpl.skeleton import JOINT_INDEX, N_SMPL_JOINTS, SMPL_JOINT_NAMES, SMPL_PARENTS

__all__ = [
    "JOINT_INDEX", "SMPL_JOINT_NAMES", "SMPL_PARENTS", "N_SMPL_JOINTS", "NUM_BODY_JOINTS", "SIDES",
    "axis_angle_to_matrix", "matrix_to_axis_angle", "axis_rotation", "rot_x", "rot_y", "rot_z",
    "world_orientation", "facing_heading", "normalize", "unwrap_axis_angle",
    "pose_to_local_rotations", "forward_kinematics", "forward_kinematics_from_rotations",
    "global_joint_rotations", "TwoBoneChain", "TwoBoneSolution", "LimbModel", "LegIKResult", "ArmIKResult",
    "Skeleton", "solve_leg_ik", "solve_arm_ik",
]

NUM_BODY_JOINTS = 21  # AMASS pose_body: joints 1..21 (the hand roots 22, 23 are not posed)
SIDES: tuple[str, str] = ("left", "right")
_PARENTS = np.asarray(SMPL_PARENTS)
_SMALL_ANGLE = 1e-8

def _constant(values: tuple[float, ...]) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


CANONICAL_LEFT = _constant((1.0, 0.0, 0.0))
CANONICAL_UP = _constant((0.0, 1.0, 0.0))
CANONICAL_FORWARD = _constant((0.0, 0.0, 1.0))

KNEE_FLEXION_RANGE = (np.deg2rad(2.0), np.deg2rad(150.0))  # min > 0: slightly bent at full stretch
ELBOW_FLEXION_RANGE = (np.deg2rad(3.0), np.deg2rad(150.0))
_HINGE_SIDE_REFERENCE_ANGLE = np.deg2rad(60.0)


# --------------------------------------------------------------------------- rotations


def axis_angle_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Axis-angle vectors (..., 3) -> rotation matrices (..., 3, 3) (scipy's Rotation.from_rotvec)."""
    rotvec = np.asarray(rotvec, dtype=float)
    flat = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix()
    return flat.reshape(rotvec.shape[:-1] + (3, 3))


def matrix_to_axis_angle(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> axis-angle vectors (..., 3) with angle in [0, pi]."""
    matrix = np.asarray(matrix, dtype=float)
    flat = Rotation.from_matrix(matrix.reshape(-1, 3, 3)).as_rotvec()
    return flat.reshape(matrix.shape[:-2] + (3,))


def axis_rotation(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotation by ``angle`` (...) about a fixed unit ``axis`` (3,) -> (..., 3, 3)."""
    angle = np.asarray(angle, dtype=float)
    return axis_angle_to_matrix(angle[..., None] * np.asarray(axis, dtype=float))


def rot_x(angle: np.ndarray | float) -> np.ndarray:
    return axis_rotation(CANONICAL_LEFT, angle)


def rot_y(angle: np.ndarray | float) -> np.ndarray:
    return axis_rotation(CANONICAL_UP, angle)


def rot_z(angle: np.ndarray | float) -> np.ndarray:
    return axis_rotation(CANONICAL_FORWARD, angle)


def world_orientation(heading: np.ndarray | float, pitch: np.ndarray | float = 0.0,
                      roll: np.ndarray | float = 0.0) -> np.ndarray:
    """Global rotation of an upright segment in the z-up world facing ``heading``.

    ``R = Rz(heading + 90 deg) Rx(90 deg) Rx(pitch) Rz(roll)``: ``Rx(90 deg)`` maps canonical y-up
    to world z-up (canonical +z to world -y), the yaw then turns the facing direction to
    ``(cos heading, sin heading, 0)``. ``pitch`` > 0 tilts the segment forward (for a foot:
    plantarflexion, heel up); ``roll`` > 0 leans it towards the subject's right.
    """
    heading, pitch, roll = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (heading, pitch, roll)))
    return rot_z(heading + np.pi / 2) @ rot_x(np.pi / 2 + pitch) @ rot_z(roll)


def facing_heading(rotation: np.ndarray) -> np.ndarray:
    """Heading (rad) of the canonical forward axis of global rotations (..., 3, 3)."""
    forward = rotation[..., :, 2]
    return np.arctan2(forward[..., 1], forward[..., 0])


def unwrap_axis_angle(rotvec: np.ndarray) -> np.ndarray:
    """Make a sequence (N, ..., 3) of axis-angle vectors continuous in time.

    ``v`` and ``v * (1 - 2 pi / |v|)`` are the same rotation; near an angle of pi the
    canonical representation flips, so each frame takes the representation nearest its
    predecessor.
    """
    out = np.array(rotvec, dtype=float)
    for n in range(1, out.shape[0]):
        v = out[n]
        angle = np.linalg.norm(v, axis=-1, keepdims=True)
        safe = np.where(angle < _SMALL_ANGLE, 1.0, angle)
        candidates = [v]
        for k in (-1.0, 1.0):
            candidates.append(v * (1.0 + k * 2.0 * np.pi / safe))
        candidates = np.stack(candidates)
        distance = np.linalg.norm(candidates - out[n - 1], axis=-1)
        best = np.argmin(distance, axis=0)
        out[n] = np.take_along_axis(candidates, best[None, ..., None], axis=0)[0]
    return out


# --------------------------------------------------------------------------- forward kinematics


def pose_to_local_rotations(root_orient: np.ndarray, pose_body: np.ndarray) -> np.ndarray:
    """(N, 3) root and (N, 63) body axis-angles -> (N, 24, 3, 3) local rotations (hands: identity)."""
    root_orient = np.asarray(root_orient, dtype=float)
    n = root_orient.shape[0]
    rotvecs = np.zeros((n, N_SMPL_JOINTS, 3))
    rotvecs[:, 0] = root_orient
    rotvecs[:, 1:1 + NUM_BODY_JOINTS] = np.asarray(pose_body, dtype=float).reshape(n, NUM_BODY_JOINTS, 3)
    return axis_angle_to_matrix(rotvecs)


def forward_kinematics_from_rotations(rest_joints: np.ndarray, local_rotations: np.ndarray,
                                      trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions (N, 24, 3) and global rotations (N, 24, 3, 3).

    Same chain as ``smplx.lbs.batch_rigid_transform`` (root rotation about the rest pelvis)
    followed by adding ``trans``.
    """
    rest = np.asarray(rest_joints, dtype=float)
    bones = rest - rest[np.maximum(_PARENTS, 0)]
    n = local_rotations.shape[0]
    positions = np.empty((n, N_SMPL_JOINTS, 3))
    rotations = np.empty((n, N_SMPL_JOINTS, 3, 3))
    rotations[:, 0] = local_rotations[:, 0]
    positions[:, 0] = rest[0] + np.asarray(trans, dtype=float)
    for j in range(1, N_SMPL_JOINTS):
        p = _PARENTS[j]
        rotations[:, j] = rotations[:, p] @ local_rotations[:, j]
        positions[:, j] = positions[:, p] + rotations[:, p] @ bones[j]
    return positions, rotations


def forward_kinematics(rest_joints: np.ndarray, root_orient: np.ndarray, pose_body: np.ndarray,
                       trans: np.ndarray) -> np.ndarray:
    """World joint positions (N, 24, 3) of an AMASS-style motion on ``rest_joints`` (24, 3)."""
    local = pose_to_local_rotations(root_orient, pose_body)
    return forward_kinematics_from_rotations(rest_joints, local, trans)[0]


def global_joint_rotations(root_orient: np.ndarray, pose_body: np.ndarray) -> np.ndarray:
    """Global (world) rotation of every joint frame, (N, 24, 3, 3)."""
    local = pose_to_local_rotations(root_orient, pose_body)
    rotations = np.empty_like(local)
    rotations[:, 0] = local[:, 0]
    for j in range(1, N_SMPL_JOINTS):
        rotations[:, j] = rotations[:, _PARENTS[j]] @ local[:, j]
    return rotations


# --------------------------------------------------------------------------- two-bone IK


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis (zero vectors stay zero)."""
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _perpendicular_unit(v: np.ndarray, reference: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit component of ``reference`` orthogonal to unit ``v`` (``fallback`` where degenerate)."""
    perp = reference - np.sum(reference * v, axis=-1, keepdims=True) * v
    norm = np.linalg.norm(perp, axis=-1, keepdims=True)
    fb = fallback - np.sum(fallback * v, axis=-1, keepdims=True) * v
    return np.where(norm > 1e-6, perp / np.maximum(norm, 1e-12), normalize(fb))


@dataclass(frozen=True)
class TwoBoneSolution:
    """Result of :meth:`TwoBoneChain.solve`."""

    upper_rotation: np.ndarray  # (N, 3, 3) local rotation of the root joint
    hinge_angle: np.ndarray  # (N,) rotation of the middle joint about its hinge axis
    residual: np.ndarray  # (N,) distance (m) between the reached end point and the target


@dataclass(frozen=True)
class TwoBoneChain:
    """A root-middle-end limb whose middle joint is a hinge (knee, elbow) of fixed local axis.

    ``upper``/``lower`` are the rest bone vectors root->middle and middle->end; rotating the
    middle joint by ``theta`` about ``hinge_axis`` changes the root-end distance to
    ``sqrt(|u|^2 + |l|^2 + 2 (alpha + rho cos(theta - psi)))``, which this class inverts.
    """

    upper: np.ndarray
    lower: np.ndarray
    hinge_axis: np.ndarray
    min_angle: float
    max_angle: float

    @cached_property
    def _alpha(self) -> float:
        return float((self.upper @ self.hinge_axis) * (self.hinge_axis @ self.lower))

    @cached_property
    def _beta_gamma(self) -> tuple[float, float]:
        beta = float(self.upper @ self.lower) - self._alpha
        gamma = float(self.upper @ np.cross(self.hinge_axis, self.lower))
        return beta, gamma

    def length(self, angle: np.ndarray | float) -> np.ndarray:
        """Root-end distance (m) at hinge angle(s) ``angle``."""
        beta, gamma = self._beta_gamma
        angle = np.asarray(angle, dtype=float)
        dot = self._alpha + beta * np.cos(angle) + gamma * np.sin(angle)
        return np.sqrt(self.upper @ self.upper + self.lower @ self.lower + 2.0 * dot)

    @cached_property
    def max_reach(self) -> float:
        return float(self.length(self.min_angle))

    def angle_for_length(self, distance: np.ndarray) -> np.ndarray:
        """Hinge angle giving root-end ``distance``, clamped to [min_angle, max_angle]."""
        beta, gamma = self._beta_gamma
        rho, psi = np.hypot(beta, gamma), np.arctan2(gamma, beta)
        c = (np.asarray(distance) ** 2 - self.upper @ self.upper - self.lower @ self.lower) / 2.0 - self._alpha
        angle = psi + np.arccos(np.clip(c / rho, -1.0, 1.0))
        return np.clip(angle, self.min_angle, self.max_angle)

    def _end_vector(self, angle: np.ndarray) -> np.ndarray:
        return self.upper + axis_rotation(self.hinge_axis, angle) @ self.lower

    @cached_property
    def _bend_sign(self) -> float:
        """+1 if the middle joint lies on the ``hinge x end`` side of the root-end line."""
        v = normalize(self._end_vector(np.asarray(_HINGE_SIDE_REFERENCE_ANGLE)))
        middle_offset = self.upper - (self.upper @ v) * v
        return 1.0 if middle_offset @ np.cross(self.hinge_axis, v) >= 0.0 else -1.0

    def solve(self, root_position: np.ndarray, parent_rotation: np.ndarray, target: np.ndarray,
              pole: np.ndarray) -> TwoBoneSolution:
        """Place the end at world ``target`` (N, 3) with the middle joint towards world ``pole``.

        ``parent_rotation`` (N, 3, 3) is the global rotation of the root joint's parent. The
        swing about the root-target line is fixed by turning the hinge axis perpendicular to
        ``pole`` (so the limb bends towards it); this stays well defined for a straight limb.
        Unreachable targets are approached as closely as the hinge range allows.
        """
        to_target = np.einsum("nji,nj->ni", parent_rotation, target - root_position)
        pole_local = np.einsum("nji,nj->ni", parent_rotation, pole)
        distance = np.linalg.norm(to_target, axis=-1)
        angle = self.angle_for_length(distance)
        end = self._end_vector(angle)
        end_dir = normalize(end)
        bend = self._bend_sign * normalize(np.cross(self.hinge_axis, end_dir))
        target_dir = np.where(distance[:, None] > 1e-9, to_target / np.maximum(distance, 1e-12)[:, None], end_dir)
        pole_dir = _perpendicular_unit(target_dir, pole_local, fallback=bend)
        source = np.stack([end_dir, bend, np.cross(end_dir, bend)], axis=-1)
        dest = np.stack([target_dir, pole_dir, np.cross(target_dir, pole_dir)], axis=-1)
        upper_rotation = dest @ np.swapaxes(source, -1, -2)
        residual = np.abs(np.linalg.norm(end, axis=-1) - distance)
        return TwoBoneSolution(upper_rotation, angle, residual)


# --------------------------------------------------------------------------- skeleton model


@dataclass(frozen=True)
class LimbModel:
    """Joint indices and IK chain of one leg or arm."""

    side: str
    root: int
    middle: int
    end: int
    chain: TwoBoneChain


@dataclass(frozen=True)
class LegIKResult:
    hip_rotation: np.ndarray  # (N, 3, 3) local
    knee_angle: np.ndarray  # (N,) flexion about the knee's +x axis (rad)
    ankle_rotation: np.ndarray  # (N, 3, 3) local
    residual: np.ndarray  # (N,) ankle position error (m)

    @property
    def knee_rotation(self) -> np.ndarray:
        return rot_x(self.knee_angle)

    def axis_angles(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(hip, knee, ankle) local rotations as axis-angle vectors (N, 3) each, SMPL pose format."""
        knee = np.zeros(self.knee_angle.shape + (3,))
        knee[..., 0] = self.knee_angle
        return matrix_to_axis_angle(self.hip_rotation), knee, matrix_to_axis_angle(self.ankle_rotation)


@dataclass(frozen=True)
class ArmIKResult:
    shoulder_rotation: np.ndarray  # (N, 3, 3) local
    elbow_angle: np.ndarray  # (N,) flexion about the elbow's hinge axis (rad)
    elbow_axis: np.ndarray  # (3,) local hinge axis of the elbow
    residual: np.ndarray  # (N,) hand position error (m)

    @property
    def elbow_rotation(self) -> np.ndarray:
        return axis_rotation(self.elbow_axis, self.elbow_angle)


def _joint(side: str, name: str) -> int:
    return JOINT_INDEX[f"{side}_{name}"]


def _limb(rest: np.ndarray, side: str, names: tuple[str, str, str], axis: np.ndarray,
          limits: tuple[float, float]) -> LimbModel:
    root, middle, end = (_joint(side, n) for n in names)
    chain = TwoBoneChain(rest[middle] - rest[root], rest[end] - rest[middle], axis, *limits)
    return LimbModel(side, root, middle, end, chain)


@dataclass(frozen=True)
class Skeleton:
    """A subject's rest skeleton (24, 3) with its leg and arm IK chains.

    Knees flex about +x (positive = shank backwards); elbows flex about -y (left) / +y
    (right), which brings the forearm forward (+z) from the T-pose. The arm chain ends at the
    hand joint with the wrist at its rest (identity) rotation.
    """

    rest: np.ndarray
    legs: dict[str, LimbModel] = field(default_factory=dict)
    arms: dict[str, LimbModel] = field(default_factory=dict)

    @classmethod
    def from_rest(cls, rest_joints: np.ndarray) -> "Skeleton":
        rest = np.asarray(rest_joints, dtype=float)
        if rest.shape != (N_SMPL_JOINTS, 3):
            raise ValueError(f"rest_joints must have shape (24, 3), got {rest.shape}")
        legs = {s: _limb(rest, s, ("hip", "knee", "ankle"), CANONICAL_LEFT, KNEE_FLEXION_RANGE) for s in SIDES}
        arms = {s: _limb(rest, s, ("shoulder", "elbow", "hand"), -CANONICAL_UP if s == "left" else CANONICAL_UP,
                         ELBOW_FLEXION_RANGE) for s in SIDES}
        return cls(rest, legs, arms)

    def leg(self, side: str) -> LimbModel:
        return self.legs[side]

    def arm(self, side: str) -> LimbModel:
        return self.arms[side]

    def offset(self, joint: int, parent: int = 0) -> np.ndarray:
        """Rest vector from ``parent`` to ``joint``."""
        return self.rest[joint] - self.rest[parent]

    def ankle_to_foot(self, side: str) -> np.ndarray:
        return self.offset(_joint(side, "foot"), _joint(side, "ankle"))

    def forward_kinematics(self, local_rotations: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return forward_kinematics_from_rotations(self.rest, local_rotations, trans)

    def solve_leg(self, side: str, pelvis_position: np.ndarray, pelvis_rotation: np.ndarray,
                  ankle_target: np.ndarray, foot_rotation: np.ndarray,
                  knee_pole: np.ndarray | None = None) -> LegIKResult:
        """Analytic leg IK: hip (3 DoF), hinge knee and ankle so the foot has ``foot_rotation``.

        ``foot_rotation`` (N, 3, 3) is the desired global rotation of the ankle joint (e.g.
        :func:`world_orientation` of the foot yaw: flat on the floor). The knee points along
        ``knee_pole`` (default: the foot's horizontal forward direction).
        """
        limb = self.leg(side)
        hip = pelvis_position + pelvis_rotation @ self.offset(limb.root)
        if knee_pole is None:
            forward = foot_rotation[..., :, 2] * np.array([1.0, 1.0, 0.0])
            knee_pole = normalize(forward)
        solution = limb.chain.solve(hip, pelvis_rotation, ankle_target, knee_pole)
        knee_global = pelvis_rotation @ solution.upper_rotation @ rot_x(solution.hinge_angle)
        ankle = np.swapaxes(knee_global, -1, -2) @ foot_rotation
        return LegIKResult(solution.upper_rotation, solution.hinge_angle, ankle, solution.residual)

    def solve_arm(self, side: str, shoulder_position: np.ndarray, collar_rotation: np.ndarray,
                  hand_target: np.ndarray, elbow_pole: np.ndarray) -> ArmIKResult:
        """Analytic arm IK: shoulder (3 DoF) and hinge elbow placing the hand joint at the target."""
        limb = self.arm(side)
        solution = limb.chain.solve(shoulder_position, collar_rotation, hand_target, elbow_pole)
        return ArmIKResult(solution.upper_rotation, solution.hinge_angle, limb.chain.hinge_axis, solution.residual)


def solve_leg_ik(rest_joints: np.ndarray, side: str, pelvis_position: np.ndarray, pelvis_rotation: np.ndarray,
                 ankle_target: np.ndarray, foot_rotation: np.ndarray,
                 knee_pole: np.ndarray | None = None) -> LegIKResult:
    """Functional form of :meth:`Skeleton.solve_leg`."""
    return Skeleton.from_rest(rest_joints).solve_leg(side, pelvis_position, pelvis_rotation, ankle_target,
                                                     foot_rotation, knee_pole)


def solve_arm_ik(rest_joints: np.ndarray, side: str, shoulder_position: np.ndarray, collar_rotation: np.ndarray,
                 hand_target: np.ndarray, elbow_pole: np.ndarray) -> ArmIKResult:
    """Functional form of :meth:`Skeleton.solve_arm`."""
    return Skeleton.from_rest(rest_joints).solve_arm(side, shoulder_position, collar_rotation, hand_target,
                                                     elbow_pole)
