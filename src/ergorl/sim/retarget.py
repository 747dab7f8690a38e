"""Offline constrained IK retargeting of SMPL joint positions onto a subject's humanoid.

Per clip (30 Hz SMPL joints, z-up metres):

1. **Root normalisation**: the motion is rotated about z so that the subject faces +x in the
   first frame (heading alignment) and translated so that the first hip centre is at x = y = 0.
2. **Constrained IK** with `mink` (QP-based differential IK on MuJoCo): position targets for the
   humanoid's joint centres (hips, knees, ankles, shoulders, elbows, wrists, head, toes),
   orientation targets for the pelvis and the torso built from the SMPL hips, spine and
   shoulders and for the feet (level sideways), a small posture task towards the previous frame (temporal smoothness), and
   `ConfigurationLimit` (hard joint-limit constraints, the subject's narrowed ranges). The head's
   orientation target is SMPL's own head rotation (the pose parameters composed along the spine),
   not a frame from joint positions: SMPL's head joint sits ahead of its neck joint, so matching
   positions alone would read a neutral head as ~11 deg of neck flexion. Each frame
   is warm-started from the previous one; the first frame is iterated to convergence.
3. **Floor-height correction**: one vertical shift per clip puts the lowest sole point of the
   clip on the floor (z = 0): stance feet on the floor, nothing below it, no per-frame pops.
4. **Joint limits** are enforced exactly (clipped to range) and violations counted (must be 0).

The humanoid's segment lengths are the subject's SMPL joint-centre lengths
(:mod:`ergorl.sim.subject`), so no global rescaling of the targets is needed; the IK error is
the residual distance between matched joint centres.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import mink
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ergorl.rates import CONTROL_DT_S, CONTROL_FPS
from ergorl.smpl.skeleton import JOINT_INDEX as J
from ergorl.sim.standing import stand_qpos
from ergorl.sim.tables import (
    HINGE_QPOS, JOINT_NAMES, KEY_SITES, ROOT_QVEL, ROOT_XY, ROOT_Z, SOLE_GEOMS, box_corners,
)

log = logging.getLogger(__name__)

SOLVER = "daqp"
DAMPING = 1e-2
FIRST_FRAME_ITERATIONS = 60
ITERATIONS_PER_FRAME = 4
POSTURE_COST = 0.05  # pull towards the previous frame's solution (smoothness, null space)
# (No stiffer pull on the hips' ab/adduction and rotation any more: it held them against the
# gimbal lock of an x-y-z chain at full hip flexion; the flexion-first chain has none there, and
# without it the keypoint error fell from 0.98 to 0.84 cm on 20 lifting and crouching clips.)
ORIENTATION_COST = 0.5
FOOT_LEVEL_COST = 0.3  # soles level sideways, yawed along the SMPL foot (ankle and toe fix the rest)
# humanoid site -> (SMPL joint or "hip_centre", position cost). Sites are added to a private
# copy of the model at the humanoid's joint centres.
TARGETS: dict[str, tuple[str, float]] = {
    "pelvis": ("hip_centre", 5.0),
    **{f"{side}_{h}": (f"{side}_{s}", cost) for side in ("left", "right") for h, s, cost in (
        ("thigh", "hip", 2.0), ("shin", "knee", 1.0), ("foot", "ankle", 3.0), ("toe", "foot", 1.0),
        ("upper_arm", "shoulder", 1.5), ("lower_arm", "elbow", 1.0), ("hand", "wrist", 3.0))},
    "head_centre": ("head", 1.0),
}
KEYPOINTS: tuple[str, ...] = tuple(TARGETS)
HEAD_CHAIN = ("spine1", "spine2", "spine3", "neck", "head")  # SMPL joints from the pelvis to the head
# Columns: the humanoid's body axes (forward, left, up) in SMPL's canonical axes (x left, y up, z forward).
SMPL_TO_BODY_AXES = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
HEAD_CENTRE_Z = 0.175  # head sphere centre above the neck joint in the reference humanoid
TOE_DIRECTION = np.array([0.9, 0.0, -0.44])  # SMPL rest ankle -> foot joint: forward and down


@dataclass
class RetargetResult:
    qpos: np.ndarray  # (T, nq)
    qvel: np.ndarray  # (T, nv)
    key_positions: np.ndarray  # (T, len(KEY_SITES), 3)
    targets: np.ndarray  # (T, len(KEYPOINTS), 3) normalised SMPL targets (floor-corrected)
    achieved: np.ndarray  # (T, len(KEYPOINTS), 3)
    limit_clipped: int  # hinge values that IK left outside range before clipping
    heading_rad: float  # rotation applied for heading alignment
    floor_shift_m: float

    @property
    def errors_m(self) -> np.ndarray:
        return np.linalg.norm(self.achieved - self.targets, axis=-1)


def _frame(x_hint: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) with z along ``z_hint`` and x as close to ``x_hint`` as possible."""
    z = z_hint / np.linalg.norm(z_hint, axis=-1, keepdims=True)
    x = x_hint - np.sum(x_hint * z, axis=-1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=-1)


def _centre(joints: np.ndarray, name: str) -> np.ndarray:
    return 0.5 * (joints[:, J[f"left_{name}"]] + joints[:, J[f"right_{name}"]])


def normalise_root(joints: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotate about z so the first frame faces +x and move its hip centre to x = y = 0."""
    left = joints[0, J["left_hip"]] - joints[0, J["right_hip"]]
    forward = np.cross(left, [0.0, 0.0, 1.0])
    heading = float(np.arctan2(forward[1], forward[0]))
    rot = Rotation.from_euler("z", -heading).as_matrix()
    origin = _centre(joints, "hip")[0] * np.array([1.0, 1.0, 0.0])
    return (joints - origin) @ rot.T, heading


def smpl_targets(joints: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Keypoint positions (T, K, 3) and orientation targets (body -> (T, 3, 3)) from SMPL joints.

    Pelvis and torso frames come from the hips/shoulders (lateral) and the spine (up); a foot's
    target is level sideways and yawed along the SMPL ankle -> foot direction, which removes the
    roll about the ankle-toe line that the two position targets leave free.
    """
    hips = _centre(joints, "hip")
    positions = np.stack([hips if smpl == "hip_centre" else joints[:, J[smpl]] for smpl, _ in TARGETS.values()], axis=1)
    left_hips = joints[:, J["left_hip"]] - joints[:, J["right_hip"]]
    pelvis_up = joints[:, J["spine1"]] - joints[:, J["pelvis"]]
    pelvis = _frame(np.cross(left_hips, pelvis_up), pelvis_up)
    left_shoulders = joints[:, J["left_shoulder"]] - joints[:, J["right_shoulder"]]
    torso_up = joints[:, J["neck"]] - joints[:, J["spine2"]]
    torso = _frame(np.cross(left_shoulders, torso_up), torso_up)
    up = np.broadcast_to([0.0, 0.0, 1.0], left_hips.shape)
    feet = {f"{side}_foot": _frame(joints[:, J[f"{side}_foot"]] - joints[:, J[f"{side}_ankle"]], up)
            for side in ("left", "right")}
    return positions, {"pelvis": pelvis, "torso": torso, **feet}


def smpl_head_orientations(root_orient: np.ndarray, pose_body: np.ndarray) -> np.ndarray:
    """World rotations (T, 3, 3) of SMPL's head in the humanoid's body axes, from AMASS
    ``root_orient`` (T, 3) and ``pose_body`` (T, 63): the local rotations composed along
    :data:`HEAD_CHAIN` (a neutral head, all rotations zero, is level and faces forward)."""
    rotation = Rotation.from_rotvec(np.asarray(root_orient, dtype=float))
    pose = np.asarray(pose_body, dtype=float)
    for name in HEAD_CHAIN:
        j = J[name]
        rotation = rotation * Rotation.from_rotvec(pose[:, 3 * (j - 1): 3 * j])
    return rotation.as_matrix() @ SMPL_TO_BODY_AXES


def ik_model(model_xml: str | Path, foot_m: float) -> mujoco.MjModel:
    """The subject's humanoid with retargeting sites at its joint centres (a private copy)."""
    spec = mujoco.MjSpec.from_file(str(model_xml))
    for body in spec.bodies:
        if body.name and body.name in TARGETS and body.name != "pelvis":
            body.add_site(name=f"ik_{body.name}")
    spec.body("pelvis").add_site(name="ik_pelvis")
    head_scale = 1.0  # the head sphere radius tells the head's scale
    head_geoms = [g for g in spec.body("head").geoms]
    if head_geoms:
        head_scale = float(head_geoms[0].size[0]) / 0.095
    spec.body("head").add_site(name="ik_head_centre", pos=[0.0, 0.0, HEAD_CENTRE_Z * head_scale])
    for side in ("left", "right"):
        spec.body(f"{side}_foot").add_site(name=f"ik_{side}_toe", pos=(foot_m * TOE_DIRECTION).tolist())
    return spec.compile()


def posture_costs(model: mujoco.MjModel) -> np.ndarray:
    """Per-DoF cost of the posture task (zero on the free root)."""
    cost = np.full(model.nv, POSTURE_COST)
    cost[ROOT_QVEL] = 0.0
    return cost


def hinge_ranges(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (rad) of the 28 hinges, in qpos order."""
    ids = [model.joint(name).id for name in JOINT_NAMES]
    rng = model.jnt_range[ids]
    return rng[:, 0], rng[:, 1]


def solve_clip(model: mujoco.MjModel, joints: np.ndarray, head_orientations: np.ndarray | None = None) -> RetargetResult:
    """Retarget one clip of SMPL joints (T, 24, 3) onto ``model`` (from :func:`ik_model`), with
    the head's world orientations (T, 3, 3, :func:`smpl_head_orientations`) as a target if given."""
    joints, heading = normalise_root(joints)
    positions, rotations = smpl_targets(joints)
    if head_orientations is not None:
        rotations["head"] = Rotation.from_euler("z", -heading).as_matrix() @ np.asarray(head_orientations, dtype=float)
    config = mink.Configuration(model)
    q0 = stand_qpos(model)
    q0[ROOT_XY] = positions[0, 0, :2]  # over the first hip centre, at the standing height
    config.update(q0)
    position_tasks = [mink.FrameTask(f"ik_{name}", "site", position_cost=cost, orientation_cost=0.0)
                      for name, (_, cost) in TARGETS.items()]
    orientation_tasks = {body: mink.FrameTask(body, "body", position_cost=0.0,
                                              orientation_cost=FOOT_LEVEL_COST if "foot" in body else ORIENTATION_COST)
                         for body in rotations}
    posture = mink.PostureTask(model, cost=posture_costs(model))
    tasks = [*position_tasks, *orientation_tasks.values(), posture]
    limits = [mink.ConfigurationLimit(model)]
    n = joints.shape[0]
    qpos = np.empty((n, model.nq))
    for t in range(n):
        for task, p in zip(position_tasks, positions[t]):
            task.set_target(mink.SE3.from_translation(p))
        for body, task in orientation_tasks.items():
            task.set_target(mink.SE3.from_rotation(mink.SO3.from_matrix(rotations[body][t])))
        posture.set_target(config.q.copy())
        for _ in range(FIRST_FRAME_ITERATIONS if t == 0 else ITERATIONS_PER_FRAME):
            velocity = mink.solve_ik(config, tasks, CONTROL_DT_S, SOLVER, damping=DAMPING, limits=limits)
            config.integrate_inplace(velocity, CONTROL_DT_S)
        qpos[t] = config.q
    return _finish(model, qpos, positions, heading)


def _finish(model: mujoco.MjModel, qpos: np.ndarray, targets: np.ndarray, heading: float) -> RetargetResult:
    lo, hi = hinge_ranges(model)
    hinges = qpos[:, HINGE_QPOS]
    clipped = int(np.sum((hinges < lo - 1e-9) | (hinges > hi + 1e-9)))
    qpos[:, HINGE_QPOS] = np.clip(hinges, lo, hi)
    data = mujoco.MjData(model)
    soles = [model.geom(g).id for g in SOLE_GEOMS]
    lowest = np.inf
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for g in soles:
            lowest = min(lowest, _geom_bottom(model, data, g))
    shift = -float(lowest)
    qpos[:, ROOT_Z] += shift
    targets = targets + np.array([0.0, 0.0, shift])
    site_ids = [model.site(f"ik_{name}").id for name in KEYPOINTS]
    key_ids = [model.site(name).id for name in KEY_SITES]
    achieved = np.empty_like(targets)
    keys = np.empty((len(qpos), len(key_ids), 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        achieved[t] = data.site_xpos[site_ids]
        keys[t] = data.site_xpos[key_ids]
    return RetargetResult(qpos=qpos, qvel=finite_difference_qvel(model, qpos, CONTROL_FPS), key_positions=keys,
                          targets=targets, achieved=achieved, limit_clipped=clipped, heading_rad=heading,
                          floor_shift_m=shift)


def _geom_bottom(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> float:
    """Lowest world z of a box geom."""
    corners = box_corners(model.geom_size[geom])
    world = data.geom_xpos[geom] + corners @ data.geom_xmat[geom].reshape(3, 3).T
    return float(world[:, 2].min())


def finite_difference_qvel(model: mujoco.MjModel, qpos: np.ndarray, fps: float) -> np.ndarray:
    """Generalised velocities by central differences on the configuration manifold."""
    n = len(qpos)
    qvel = np.zeros((n, model.nv))
    if n < 2:
        return qvel
    dt = 1.0 / fps
    for t in range(n):
        a, b = max(t - 1, 0), min(t + 1, n - 1)
        mujoco.mj_differentiatePos(model, qvel[t], (b - a) * dt, qpos[a], qpos[b])
    return qvel
