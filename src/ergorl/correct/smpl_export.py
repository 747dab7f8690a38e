"""The corrected humanoid motion written back as AMASS-style SMPL pose parameters.

Per clip and frame, each humanoid body's world rotation change from the retargeted reference to
the executed corrected state, D_b = R_b(corrected) R_b(reference)^T, is carried onto the SMPL
joint it drives, as a change of that joint's global rotation: G_j' = D_b G_j (in the recording's
world: retargeting turned the clip about z by its heading, moved its first hip centre to the
origin and shifted it to the floor; those are undone). Humanoid body -> SMPL joint: pelvis ->
pelvis, torso -> spine1..spine3 (the change relative to the pelvis shared 1/3, 2/3, 1 along the
spine), head -> neck and head (1/2, 1 of the change relative to the torso), upper arm ->
shoulder, lower arm -> elbow, thigh -> hip, shin -> knee, foot -> ankle. Every other joint (collars,
wrists, toes, hands, jaw, eyes) keeps the original's local rotation. The local rotations follow
from the new globals along SMPL's tree; ``root_orient`` is the new pelvis rotation and ``trans``
puts the hip centre where the humanoid's pelvis moved it. So a frame the policy and the physics
left as the reference stays the original recording exactly, and the exported joints sit on the
humanoid's joint centres within the retargeting error.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ergorl.rates import CONTROL_FPS
from ergorl.sim.retarget import KEYPOINTS, TARGETS, ik_model
from ergorl.smpl.model import SmplBodyModels
from ergorl.smpl.motion import BodyMotion
from ergorl.smpl.skeleton import JOINT_INDEX as J
from ergorl.smpl.skeleton import SMPL_PARENTS

N_BODY_JOINTS = 22  # SMPL pelvis + the 21 joints of pose_body
SIDES = ("left", "right")
# SMPL joint -> (humanoid body, body it is interpolated from, fraction of the way): fraction 1 and
# no base body mean the joint takes the body's change alone.
JOINT_BODIES: dict[str, tuple[str, str | None, float]] = {
    "pelvis": ("pelvis", None, 1.0),
    "spine1": ("torso", "pelvis", 1.0 / 3.0), "spine2": ("torso", "pelvis", 2.0 / 3.0), "spine3": ("torso", "pelvis", 1.0),
    "neck": ("head", "torso", 0.5), "head": ("head", "torso", 1.0),
    **{f"{side}_{smpl}": (f"{side}_{body}", None, 1.0) for side in SIDES for smpl, body in (
        ("shoulder", "upper_arm"), ("elbow", "lower_arm"), ("hip", "thigh"), ("knee", "shin"), ("ankle", "foot"))},
}
BODIES = tuple(dict.fromkeys(b for body, base, _ in JOINT_BODIES.values() for b in (body, base) if b))


@dataclass(frozen=True)
class ClipFrame:
    """How a retargeted clip sits in the recording's world: heading turned, origin, floor shift."""

    heading_rad: float
    origin: np.ndarray  # (3,) first hip centre on the floor plane (z = 0), recording world
    floor_shift_m: float

    @classmethod
    def of(cls, joints: np.ndarray, heading_deg: float, floor_shift_m: float) -> "ClipFrame":
        """The frame of a clip from its SMPL joints (T, 24, 3) and the retarget index's values."""
        hips = 0.5 * (joints[0, J["left_hip"]] + joints[0, J["right_hip"]])
        return cls(float(np.radians(heading_deg)), hips * np.array([1.0, 1.0, 0.0]), float(floor_shift_m))

    @property
    def rotation(self) -> np.ndarray:
        """Humanoid world -> recording world (about z)."""
        return Rotation.from_euler("z", self.heading_rad).as_matrix()

    def points(self, p: np.ndarray) -> np.ndarray:
        """Humanoid-world points (..., 3) in the recording's world."""
        return (p - np.array([0.0, 0.0, self.floor_shift_m])) @ self.rotation.T + self.origin

    def vectors(self, v: np.ndarray) -> np.ndarray:
        return v @ self.rotation.T


def body_rotations(model: mujoco.MjModel, qpos: np.ndarray, bodies: tuple[str, ...] = BODIES) -> dict[str, np.ndarray]:
    """World rotation matrices (T, 3, 3) of ``bodies`` at each qpos (T, nq)."""
    data = mujoco.MjData(model)
    ids = [model.body(name).id for name in bodies]
    out = np.empty((len(bodies), len(qpos), 3, 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[:, t] = data.xmat[ids].reshape(-1, 3, 3)
    return dict(zip(bodies, out))


def keypoints(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """The retargeting keypoints (T, len(KEYPOINTS), 3) of an :func:`ergorl.sim.retarget.ik_model`."""
    data = mujoco.MjData(model)
    ids = [model.site(f"ik_{name}").id for name in KEYPOINTS]
    out = np.empty((len(qpos), len(ids), 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[t] = data.site_xpos[ids]
    return out


def smpl_keypoints(joints: np.ndarray) -> np.ndarray:
    """The SMPL points (T, len(KEYPOINTS), 3) the retargeting keypoints are matched to."""
    hips = 0.5 * (joints[:, J["left_hip"]] + joints[:, J["right_hip"]])
    return np.stack([hips if smpl == "hip_centre" else joints[:, J[smpl]] for smpl, _ in TARGETS.values()], axis=1)


def global_rotations(root_orient: np.ndarray, pose_body: np.ndarray) -> list[Rotation]:
    """Global rotations of SMPL joints 0..21 (each a Rotation over T frames)."""
    out = [Rotation.from_rotvec(root_orient)]
    for j in range(1, N_BODY_JOINTS):
        out.append(out[SMPL_PARENTS[j]] * Rotation.from_rotvec(pose_body[:, 3 * (j - 1): 3 * j]))
    return out


def corrected_pose(root_orient: np.ndarray, pose_body: np.ndarray, reference: dict[str, np.ndarray],
                   corrected: dict[str, np.ndarray], frame: ClipFrame) -> tuple[np.ndarray, np.ndarray]:
    """(root_orient (T, 3), pose_body (T, 63)): the original pose with the humanoid's rotation
    changes (``reference`` -> ``corrected`` body rotations, humanoid world) carried over (module docstring)."""
    turn = Rotation.from_matrix(frame.rotation)
    delta = {b: turn * Rotation.from_matrix(corrected[b]) * Rotation.from_matrix(reference[b]).inv() * turn.inv()
             for b in BODIES}
    original = global_rotations(root_orient, pose_body)
    changes: dict[int, Rotation] = {}
    for name, (body, base, fraction) in JOINT_BODIES.items():
        if base is None:
            changes[J[name]] = delta[body]
        else:
            relative = (delta[body] * delta[base].inv()).as_rotvec()
            changes[J[name]] = Rotation.from_rotvec(fraction * relative) * delta[base]
    new = [changes[0] * original[0]]
    local = np.empty_like(pose_body)
    for j in range(1, N_BODY_JOINTS):
        parent = new[SMPL_PARENTS[j]]
        if j in changes:
            g = changes[j] * original[j]
            local[:, 3 * (j - 1): 3 * j] = (parent.inv() * g).as_rotvec()
        else:
            local[:, 3 * (j - 1): 3 * j] = pose_body[:, 3 * (j - 1): 3 * j]
            g = parent * Rotation.from_rotvec(local[:, 3 * (j - 1): 3 * j])
        new.append(g)
    return new[0].as_rotvec(), local


def hip_translation(models: SmplBodyModels, betas: np.ndarray, gender: str, root_orient: np.ndarray,
                    pose_body: np.ndarray, hip_target: np.ndarray) -> np.ndarray:
    """``trans`` (T, 3) that puts the SMPL hip centre of the pose at ``hip_target`` (T, 3)
    (SMPL joints are affine in ``trans``: one smplx pass at zero translation)."""
    motion = BodyMotion(root_orient, pose_body, np.zeros_like(hip_target), betas, gender, CONTROL_FPS, Path("."), "smplh")
    joints = models.joints(motion)
    hips = 0.5 * (joints[:, J["left_hip"]] + joints[:, J["right_hip"]])
    return hip_target - hips


@dataclass
class ExportedClip:
    """One clip's corrected SMPL motion and the humanoid's joint centres it should sit on."""

    root_orient: np.ndarray  # (F, 3)
    pose_body: np.ndarray  # (F, 63)
    trans: np.ndarray  # (F, 3)
    keypoints: np.ndarray  # (F, len(KEYPOINTS), 3) corrected humanoid joint centres, recording world
    frames: np.ndarray  # (F,) clip frame of each exported frame


def export_clip(model_xml: str | Path, foot_m: float, models: SmplBodyModels, betas: np.ndarray, gender: str,
                root_orient: np.ndarray, pose_body: np.ndarray, joints: np.ndarray, reference_qpos: np.ndarray,
                executed_qpos: np.ndarray, frame: ClipFrame) -> ExportedClip:
    """The SMPL motion of the executed frames ``executed_qpos`` (F, nq), frame f matching the
    clip's frame f (F <= T: a terminated episode ends early) (module docstring)."""
    n = len(executed_qpos)
    model = ik_model(model_xml, foot_m)
    reference = body_rotations(model, reference_qpos[:n])
    corrected = body_rotations(model, executed_qpos)
    root, body = corrected_pose(root_orient[:n], pose_body[:n], reference, corrected, frame)
    original_hips = 0.5 * (joints[:n, J["left_hip"]] + joints[:n, J["right_hip"]])
    hip_target = original_hips + frame.vectors(executed_qpos[:, :3] - reference_qpos[:n, :3])
    trans = hip_translation(models, betas, gender, root, body, hip_target)
    return ExportedClip(root, body, trans, frame.points(keypoints(model, executed_qpos)), np.arange(n))


def amass_arrays(flavour: str, poses_full: np.ndarray, root_orient: np.ndarray, pose_body: np.ndarray,
                 trans: np.ndarray, betas: np.ndarray, gender: str, dmpls: np.ndarray | None) -> dict[str, np.ndarray]:
    """The arrays of an AMASS file of ``flavour`` at 30 Hz: the original's pose parameters
    ``poses_full`` (F, 156 or 165) with the root and body replaced."""
    poses = np.array(poses_full, dtype=np.float64, copy=True)
    poses[:, :3], poses[:, 3:66] = root_orient, pose_body
    n = len(poses)
    if flavour == "smplh":
        return {"poses": poses, "trans": trans, "betas": betas, "gender": np.array(gender),
                "mocap_framerate": np.array(float(CONTROL_FPS)),
                "dmpls": dmpls if dmpls is not None else np.zeros((n, 8))}
    return {"poses": poses, "trans": trans, "betas": betas, "num_betas": np.array(betas.size),
            "gender": np.array(gender), "surface_model_type": np.array("smplx"),
            "mocap_frame_rate": np.array(float(CONTROL_FPS)), "mocap_time_length": np.array(n / CONTROL_FPS),
            "root_orient": poses[:, :3], "pose_body": poses[:, 3:66], "pose_jaw": poses[:, 66:69],
            "pose_eye": poses[:, 69:75], "pose_hand": poses[:, 75:]}
