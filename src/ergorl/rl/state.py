"""Kinematic encodings of humanoid states for the policy: 6D rotations in the heading frame.

Everything here is a function of ``qpos``/``qvel`` rows (the free joint, then the 28 hinges in
:data:`~ergorl.sim.tables.JOINT_NAMES` order), vectorised over a leading axis, so the same code
encodes a simulated state, a reference frame and a whole reference clip (the normalisation
statistics).

* **6D rotation** (Zhou et al., CVPR 2019): the first two columns of the rotation matrix,
  ``[R[:, 0], R[:, 1]]`` (6 numbers, continuous, unlike Euler angles or quaternions).
* **Heading frame**: the pelvis's yaw only (its forward x axis projected on the floor), so the
  observation does not change when the whole motion is turned about the vertical.
* **Joint rotations**: each of the 12 joints as the 6D of its local rotation: a ball joint's three
  hinges composed in their chain order (:data:`~ergorl.sim.tables.BALL_HINGE_ORDER`: flexion y,
  then x, then z, as MuJoCo chains the hinges of one body), elbows and knees their single hinge.

MuJoCo's free joint: ``qvel[0:3]`` is the world-frame linear velocity, ``qvel[3:6]`` the angular
velocity in the pelvis's own frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ergorl.sim.tables import AXIS_INDEX, BODY_DEFS, HINGE_QPOS, HINGE_QVEL, JOINT_NAMES, ROOT_POS, ROOT_QUAT, ROOT_Z

ROOT_LINEAR = slice(0, 3)
ROOT_ANGULAR = slice(3, 6)


@dataclass(frozen=True)
class JointChain:
    """One joint of the policy's encoding: its name and the hinge columns (in chain order) and axes."""

    name: str
    hinges: tuple[int, ...]
    axes: tuple[int, ...]


def _joint_chains() -> tuple[JointChain, ...]:
    column = {name: i for i, name in enumerate(JOINT_NAMES)}
    chains = []
    for body in BODY_DEFS:
        if not body.hinges:
            continue
        first = body.hinges[0].name
        name = first.rsplit("_", 1)[0] if len(body.hinges) > 1 else first
        chains.append(JointChain(name, tuple(column[h.name] for h in body.hinges),
                                 tuple(AXIS_INDEX[h.axis] for h in body.hinges)))
    return tuple(chains)


JOINT_CHAINS: tuple[JointChain, ...] = _joint_chains()  # 12 joints: 8 ball joints, elbows and knees


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in MuJoCo's (w, x, y, z) order."""
    q = np.asarray(quat, dtype=float)
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


_OTHER_AXES = {0: (1, 2), 1: (2, 0), 2: (0, 1)}  # (a, b) with R[a, a] = R[b, b] = c, R[b, a] = s, R[a, b] = -s


def axis_rotation(angle: np.ndarray, axis: int) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about a coordinate axis (0 = x, 1 = y, 2 = z) by ``angle``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    a, b = _OTHER_AXES[axis]
    out = np.zeros((*angle.shape, 3, 3))
    out[..., axis, axis] = 1.0
    out[..., a, a] = c
    out[..., b, b] = c
    out[..., b, a] = s
    out[..., a, b] = -s
    return out


def six_d(matrix: np.ndarray) -> np.ndarray:
    """The 6D encoding (..., 6) of rotation matrices (..., 3, 3): first column, then second."""
    return np.concatenate([matrix[..., :, 0], matrix[..., :, 1]], axis=-1)


def heading_matrix(root_matrix: np.ndarray) -> np.ndarray:
    """The yaw-only rotation (..., 3, 3) of the pelvis's heading (forward x projected on the floor)."""
    yaw = np.arctan2(root_matrix[..., 1, 0], root_matrix[..., 0, 0])
    return axis_rotation(yaw, 2)


def _chain_groups() -> tuple[tuple[tuple[int, ...], np.ndarray, np.ndarray], ...]:
    """Joints grouped by their axis sequence: (axes, joint positions, hinge columns (joints, hinges))."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, chain in enumerate(JOINT_CHAINS):
        groups.setdefault(chain.axes, []).append(i)
    return tuple((axes, np.array(joints), np.array([JOINT_CHAINS[j].hinges for j in joints]))
                 for axes, joints in groups.items())


_CHAIN_GROUPS = _chain_groups()


def joint_rotations_6d(hinge_angles: np.ndarray) -> np.ndarray:
    """6D of each joint's local rotation (..., 12 * 6), :data:`JOINT_CHAINS` order (joints that
    share an axis sequence are composed together)."""
    q = np.asarray(hinge_angles, dtype=float)
    out = np.empty((*q.shape[:-1], len(JOINT_CHAINS), 6))
    for axes, joints, columns in _CHAIN_GROUPS:
        angles = q[..., columns]  # (..., joints, hinges)
        rotation = axis_rotation(angles[..., 0], axes[0])
        for k, axis in enumerate(axes[1:], start=1):
            rotation = rotation @ axis_rotation(angles[..., k], axis)
        out[..., joints, :] = six_d(rotation)
    return out.reshape(*q.shape[:-1], -1)


@dataclass(frozen=True)
class RootState:
    """The pelvis of a batch of states in its heading frame (all arrays with the batch's leading shape)."""

    position: np.ndarray  # (..., 3) world
    heading: np.ndarray  # (..., 3, 3) yaw-only rotation
    orientation: np.ndarray  # (..., 3, 3) world rotation of the pelvis
    local_orientation: np.ndarray  # (..., 3, 3) heading^T @ orientation (tilt and lean, no yaw)
    linear_velocity: np.ndarray  # (..., 3) in the heading frame, m/s
    angular_velocity: np.ndarray  # (..., 3) in the heading frame, rad/s


def root_state(qpos: np.ndarray, qvel: np.ndarray) -> RootState:
    """The pelvis pose and velocities of states ``qpos`` (..., nq), ``qvel`` (..., nv)."""
    orientation = quat_to_matrix(qpos[..., ROOT_QUAT])
    heading = heading_matrix(orientation)
    heading_t = np.swapaxes(heading, -1, -2)
    local = heading_t @ orientation
    linear = np.einsum("...ij,...j->...i", heading_t, qvel[..., ROOT_LINEAR])
    angular = np.einsum("...ij,...j->...i", local, qvel[..., ROOT_ANGULAR])
    return RootState(qpos[..., ROOT_POS], heading, orientation, local, linear, angular)


def to_heading_frame(root: RootState, world_vector: np.ndarray) -> np.ndarray:
    """World vectors (..., 3) expressed in the heading frame of ``root``."""
    return np.einsum("...ji,...j->...i", root.heading, world_vector)


def compact_frame(qpos: np.ndarray, qvel: np.ndarray, dt: float, root: RootState | None = None) -> np.ndarray:
    """The history block of states (..., 41): pelvis height (1), pelvis tilt as 6D in the heading
    frame (6), pelvis linear and angular velocity in the heading frame x ``dt`` (6), hinge angles
    (28). ``root``: :func:`root_state` of the same states, if at hand."""
    root = root_state(qpos, qvel) if root is None else root
    return np.concatenate([qpos[..., ROOT_Z:ROOT_Z + 1], six_d(root.local_orientation), root.linear_velocity * dt,
                           root.angular_velocity * dt, qpos[..., HINGE_QPOS]], axis=-1)


def full_frame(qpos: np.ndarray, qvel: np.ndarray, dt: float, root: RootState | None = None) -> np.ndarray:
    """The current-state block (..., 113): pelvis height (1), pelvis 6D in the heading frame (6),
    pelvis linear and angular velocity x ``dt`` (6), each joint's local rotation as 6D (72),
    hinge velocities x ``dt`` (28). ``root``: :func:`root_state` of the same states, if at hand."""
    root = root_state(qpos, qvel) if root is None else root
    return np.concatenate([qpos[..., ROOT_Z:ROOT_Z + 1], six_d(root.local_orientation), root.linear_velocity * dt,
                           root.angular_velocity * dt, joint_rotations_6d(qpos[..., HINGE_QPOS]),
                           qvel[..., HINGE_QVEL] * dt], axis=-1)


COMPACT_FRAME_SIZE = 1 + 6 + 6 + len(JOINT_NAMES)
FULL_FRAME_SIZE = 1 + 6 + 6 + 6 * len(JOINT_CHAINS) + len(JOINT_NAMES)
