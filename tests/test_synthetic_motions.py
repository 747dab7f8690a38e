"""Synthetic construction-like motions: SMPL conventions, physical plausibility, subject habits."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import torch
from smplx.lbs import batch_rigid_transform, batch_rodrigues

from ergorl.embedded import balance
from ergorl.embedded import kinematics as kin
from ergorl.embedded import motions as mo
from ergorl.embedded import overhead as ov
from ergorl.embedded.plan import CONTACT_FLAT, CONTACT_SWING
from ergorl.embedded.schedule import ACTION_VOCABULARY
from ergorl.embedded.subject import FOOT_JOINT_FLOOR_HEIGHT, estimate_stature

# The neutral SMPL average skeleton (canonical frame, relative to the pelvis).
NEUTRAL_OFFSETS = np.array([
    (0.0, 0.0, 0.0), (0.059, -0.082, -0.018), (-0.060, -0.091, -0.014), (0.004, 0.124, -0.038),
    (0.102, -0.469, -0.010), (-0.104, -0.474, -0.018), (0.009, 0.262, -0.012), (0.087, -0.896, -0.047),
    (-0.085, -0.894, -0.053), (0.007, 0.318, -0.009), (0.128, -0.956, 0.075), (-0.119, -0.956, 0.077),
    (-0.007, 0.530, -0.042), (0.078, 0.432, -0.028), (-0.076, 0.431, -0.032), (0.003, 0.619, 0.008),
    (0.201, 0.478, -0.047), (-0.190, 0.478, -0.041), (0.457, 0.462, -0.070), (-0.450, 0.463, -0.072),
    (0.722, 0.475, -0.077), (-0.719, 0.470, -0.078), (0.809, 0.464, -0.093), (-0.808, 0.461, -0.088),
])
PELVIS = np.array([0.002, -0.24, 0.029])

ALL_ACTIVITIES = mo.ACTIVITIES + mo.DISTRACTORS
QUASI_STATIC_ACTIVITIES = ("stoop_pick", "twist_lift", "squat_pick", "floor_work", "forward_reach", "overhead_work",
                           "wave")
RATES = (120.0, 59.94)
SCALES = (0.9, 1.1)
DURATION_S = 12.0
HABITS = mo.SubjectHabits(lift_strategy=0.4, reach_height=1.0, tempo=1.0, stance_width=0.25, step_length=0.68,
                          arm_dominance="right")

SLIP_LIMIT_M = 0.002
MAX_ANGULAR_VELOCITY = 20.0  # rad/s, any joint
MAX_ANGULAR_ACCELERATION = 800.0  # rad/s^2, any joint: a second difference of 0.056 rad at 120 Hz
MAX_PELVIS_ACCELERATION = 25.0  # m/s^2 (a jump landing is ~2 g)
MIN_COM_MARGIN_M = 0.02
DEG = np.pi / 180.0
J = kin.JOINT_INDEX


def rest_skeleton(scale: float = 1.0) -> np.ndarray:
    return NEUTRAL_OFFSETS * scale + PELVIS


@functools.lru_cache(maxsize=None)
def generated(activity: str, fps: float = 120.0, scale: float = 1.0, seed: int = 0,
              habits: mo.SubjectHabits = HABITS, duration: float = DURATION_S):
    """(motion, world joints, global rotations) of one generated sequence, cached per test session."""
    motion = mo.generate_sequence(activity, rest_skeleton(scale), habits, fps, duration, np.random.default_rng(seed))
    joints = kin.forward_kinematics(rest_skeleton(scale), motion.root_orient, motion.pose_body, motion.trans)
    rotations = kin.global_joint_rotations(motion.root_orient, motion.pose_body)
    return motion, joints, rotations


def variants():
    """Every activity at both rates on the average skeleton, and on the scaled skeletons at 120 Hz."""
    cases = [(a, fps, 1.0) for a in ALL_ACTIVITIES for fps in RATES]
    return cases + [(a, 120.0, s) for a in ALL_ACTIVITIES for s in SCALES]


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``mask`` is true."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return list(zip(edges[::2], edges[1::2]))


def angular_rates(rotations: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Angular speed (N-1, J) and acceleration magnitude (N-2, J) of rotation sequences (N, J, 3, 3)."""
    relative = np.swapaxes(rotations[:-1], -1, -2) @ rotations[1:]
    omega = kin.matrix_to_axis_angle(relative) * fps
    return np.linalg.norm(omega, axis=-1), np.linalg.norm(np.diff(omega, axis=0), axis=-1) * fps


def smplx_joints(rest: np.ndarray, root_orient: np.ndarray, pose_body: np.ndarray, trans: np.ndarray):
    """Joints and global rotations through smplx.lbs.batch_rigid_transform (+ transl), in float64."""
    n = root_orient.shape[0]
    rotvecs = np.zeros((n, 24, 3))
    rotvecs[:, 0], rotvecs[:, 1:22] = root_orient, pose_body.reshape(n, 21, 3)
    rot_mats = batch_rodrigues(torch.as_tensor(rotvecs.reshape(-1, 3))).reshape(n, 24, 3, 3)
    joints = torch.as_tensor(np.repeat(rest[None], n, axis=0))
    posed, rel = batch_rigid_transform(rot_mats, joints, torch.as_tensor(kin.SMPL_PARENTS), dtype=torch.float64)
    return posed.numpy() + trans[:, None], rel[..., :3, :3].numpy()


# ============================================================================ kinematics


def test_forward_kinematics_matches_smplx():
    rng = np.random.default_rng(0)
    n = 64
    root, pose, trans = rng.normal(size=(n, 3)), rng.normal(scale=0.6, size=(n, 63)), rng.normal(size=(n, 3))
    for scale in (1.0, *SCALES):
        rest = rest_skeleton(scale)
        expected, expected_rot = smplx_joints(rest, root, pose, trans)
        np.testing.assert_allclose(kin.forward_kinematics(rest, root, pose, trans), expected, atol=1e-6)
        np.testing.assert_allclose(kin.global_joint_rotations(root, pose), expected_rot, atol=1e-6)


def test_upright_orientation_convention():
    """Heading phi faces (cos phi, sin phi, 0); Rz(phi + 90) Rx(90) keeps canonical up as world up."""
    phi = np.array([0.0, 0.7, -2.0])
    rot = kin.world_orientation(phi)
    facing = np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=1)
    np.testing.assert_allclose(rot @ kin.CANONICAL_FORWARD, facing, atol=1e-12)
    np.testing.assert_allclose(rot @ kin.CANONICAL_UP, np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-12)
    expected = kin.rot_z(phi + np.pi / 2) @ kin.rot_x(np.full(3, np.pi / 2))
    np.testing.assert_allclose(rot, expected, atol=1e-12)
    np.testing.assert_allclose(kin.facing_heading(rot), phi, atol=1e-12)


def _leg_pose(rest, side, pelvis, pelvis_rot, result):
    local = np.broadcast_to(np.eye(3), (pelvis.shape[0], 24, 3, 3)).copy()
    local[:, 0] = pelvis_rot
    local[:, J[f"{side}_hip"]], local[:, J[f"{side}_knee"]] = result.hip_rotation, result.knee_rotation
    local[:, J[f"{side}_ankle"]] = result.ankle_rotation
    return kin.forward_kinematics_from_rotations(rest, local, pelvis - rest[0])


@pytest.mark.parametrize("side", kin.SIDES)
def test_leg_ik_places_a_flat_foot(side):
    rng = np.random.default_rng(1)
    n, rest = 200, rest_skeleton()
    heading = rng.uniform(-np.pi, np.pi, n)
    pelvis_rot = kin.world_orientation(heading, rng.uniform(-0.2, 1.0, n), rng.uniform(-0.1, 0.1, n))
    pelvis = np.stack([rng.normal(0, 0.1, n), rng.normal(0, 0.1, n), rng.uniform(0.45, 0.9, n)], axis=1)
    ankle = np.stack([rng.normal(0, 0.1, n), rng.normal(0, 0.1, n), np.full(n, 0.086)], axis=1)
    foot_rot = kin.world_orientation(heading + rng.normal(0, 0.3, n))
    result = kin.solve_leg_ik(rest, side, pelvis, pelvis_rot, ankle, foot_rot)
    joints, rotations = _leg_pose(rest, side, pelvis, pelvis_rot, result)
    reachable = result.knee_angle > kin.KNEE_FLEXION_RANGE[0] + 1e-9
    assert reachable.mean() > 0.9
    np.testing.assert_allclose(joints[reachable, J[f"{side}_ankle"]], ankle[reachable], atol=1e-9)
    np.testing.assert_allclose(rotations[:, J[f"{side}_ankle"]], foot_rot, atol=1e-9)  # flat, with its yaw
    assert np.all((result.knee_angle >= 0.0) & (result.knee_angle <= 150 * DEG))
    hip, knee, ankle_rotvec = result.axis_angles()
    np.testing.assert_allclose(knee[:, 1:], 0.0, atol=1e-12)  # hinge about the knee's x axis
    np.testing.assert_allclose(kin.axis_angle_to_matrix(hip), result.hip_rotation, atol=1e-9)
    np.testing.assert_allclose(kin.axis_angle_to_matrix(ankle_rotvec), result.ankle_rotation, atol=1e-9)


def test_leg_ik_clamps_unreachable_targets_gracefully():
    rest = rest_skeleton()
    pelvis = np.array([[0.0, 0.0, 1.5], [0.0, 0.0, 0.05 + 0.086]])  # far above / on top of the ankle
    rot = kin.world_orientation(np.zeros(2))
    ankle = np.array([[0.06, 0.0, 0.086], [0.06, 0.0, 0.086]])
    result = kin.solve_leg_ik(rest, "left", pelvis, rot, ankle, rot)
    assert np.all(np.isfinite(result.hip_rotation)) and np.all(np.isfinite(result.ankle_rotation))
    np.testing.assert_allclose(result.knee_angle, kin.KNEE_FLEXION_RANGE, atol=1e-12)
    joints, _ = _leg_pose(rest, "left", pelvis, rot, result)
    leg = joints[0, J["left_ankle"]] - joints[0, J["left_hip"]]
    assert leg[2] < -0.8  # fully stretched towards the target, knee slightly bent


def test_arm_ik_reaches_targets_with_hinge_elbow():
    rng = np.random.default_rng(2)
    n, rest = 100, rest_skeleton()
    skel = kin.Skeleton.from_rest(rest)
    collar = kin.world_orientation(rng.uniform(-np.pi, np.pi, n))
    shoulder = rng.normal(0, 0.1, (n, 3)) + [0, 0, 1.4]
    target = shoulder + kin.normalize(rng.normal(size=(n, 3))) * rng.uniform(0.25, 0.55, (n, 1))
    for side in kin.SIDES:
        result = skel.solve_arm(side, shoulder, collar, target, np.tile([0.0, 0.0, -1.0], (n, 1)))
        upper = rest[J[f"{side}_elbow"]] - rest[J[f"{side}_shoulder"]]
        lower = rest[J[f"{side}_hand"]] - rest[J[f"{side}_elbow"]]
        hand = shoulder + np.einsum("nij,nj->ni", collar @ result.shoulder_rotation,
                                    upper + np.einsum("nij,j->ni", result.elbow_rotation, lower))
        np.testing.assert_allclose(hand, target, atol=1e-9)
        assert np.all((result.elbow_angle >= 0.0) & (result.elbow_angle <= 150 * DEG))


def test_center_of_mass_and_support_margin():
    assert sum(s.mass_fraction for s in balance.BODY_SEGMENTS) == pytest.approx(1.0)
    rest = rest_skeleton()
    com = balance.center_of_mass(rest)
    assert rest[J["pelvis"], 1] < com[1] < rest[J["spine2"], 1]  # just above the pelvis in T-pose
    assert abs(com[0] - rest[J["pelvis"], 0]) < 0.01
    square = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]]] * 3)
    points = np.array([[0.5, 0.5], [0.9, 0.5], [1.2, 0.5]])
    np.testing.assert_allclose(balance.support_margin(points, square), [0.5, 0.1, -0.2], atol=1e-12)



def test_segment_masses_follow_the_de_leva_table():
    """BODY_SEGMENTS take the male de Leva percentages (normalised), the trunk split in three."""
    from ergorl.body.norms import DE_LEVA_MASS_PERCENT

    percent = DE_LEVA_MASS_PERCENT["male"]
    mass = {s.name: s.mass_fraction for s in balance.BODY_SEGMENTS}
    total = sum(percent[k] for k in ("head", "trunk")) + 2 * sum(percent[k] for k in balance.LIMB_SEGMENTS)
    assert mass["head_neck"] == pytest.approx(percent["head"] / total, rel=1e-12)
    trunk = mass["lower_trunk"] + mass["middle_trunk"] + mass["upper_trunk"]
    assert trunk == pytest.approx(percent["trunk"] / total, rel=1e-12)
    for side in kin.SIDES:
        for segment in balance.LIMB_SEGMENTS:
            assert mass[f"{side}_{segment}"] == pytest.approx(percent[segment] / total, rel=1e-12)
    split = np.array([mass["lower_trunk"], mass["middle_trunk"], mass["upper_trunk"]]) / trunk
    np.testing.assert_allclose(split, np.array([0.112, 0.163, 0.160]) / 0.435, rtol=1e-12)


# ============================================================================ generated sequences


@pytest.mark.parametrize("activity,fps,scale", variants())
def test_shapes_segments_and_conventions(activity, fps, scale):
    motion, joints, _ = generated(activity, fps, scale)
    n = int(round(DURATION_S * fps))
    assert motion.root_orient.shape == (n, 3) and motion.pose_body.shape == (n, 63) and motion.trans.shape == (n, 3)
    assert motion.fps == fps and motion.contacts.shape == (n, 2) and motion.quasi_static.shape == (n,)
    assert np.all(np.isfinite(motion.root_orient)) and np.all(np.isfinite(motion.pose_body))
    segments = motion.segments
    assert segments[0].start_t == 0.0 and segments[-1].end_t == pytest.approx(n / fps)
    assert all(a.end_t == b.start_t for a, b in zip(segments[:-1], segments[1:]))
    assert all(s.end_t > s.start_t and s.action in ACTION_VOCABULARY for s in segments)
    assert segments[0].action == "stand" and segments[-1].action == "stand"
    assert any(s.action != "stand" for s in segments)
    pelvis = joints[:, J["pelvis"]]
    np.testing.assert_allclose(pelvis, motion.trans + rest_skeleton(scale)[0], atol=1e-12)  # pelvis = J_0 + trans


@pytest.mark.parametrize("activity,fps,scale", variants())
def test_forward_kinematics_of_generated_motion_matches_smplx(activity, fps, scale):
    motion, joints, _ = generated(activity, fps, scale)
    expected, _ = smplx_joints(rest_skeleton(scale), motion.root_orient[::7], motion.pose_body[::7], motion.trans[::7])
    np.testing.assert_allclose(joints[::7], expected, atol=1e-6)


@pytest.mark.parametrize("activity,fps,scale", variants())
def test_stance_feet_stay_put_on_the_floor(activity, fps, scale):
    motion, joints, _ = generated(activity, fps, scale)
    rest = rest_skeleton(scale)
    for s, side in enumerate(kin.SIDES):
        ankle, foot = J[f"{side}_ankle"], J[f"{side}_foot"]
        contact = motion.contacts[:, s]
        flat_ankle_height = FOOT_JOINT_FLOOR_HEIGHT + rest[ankle, 1] - rest[foot, 1]
        for a, b in runs(contact == CONTACT_FLAT):  # flat: ankle and foot joint fixed
            slip = np.abs(joints[a:b, [ankle, foot]] - joints[a, [ankle, foot]]).max()
            assert slip < SLIP_LIMIT_M, f"{side} foot slides {1e3 * slip:.2f} mm"
            np.testing.assert_allclose(joints[a:b, ankle, 2], flat_ankle_height, atol=1e-6)
        for a, b in runs(contact != CONTACT_SWING):  # flat or on the toes: the foot joint fixed
            assert np.abs(joints[a:b, foot] - joints[a, foot]).max() < SLIP_LIMIT_M
            np.testing.assert_allclose(joints[a:b, foot, 2], FOOT_JOINT_FLOOR_HEIGHT, atol=1e-6)
    assert np.all(motion.contacts != CONTACT_SWING, axis=1).any()


@pytest.mark.parametrize("activity,fps,scale", variants())
def test_no_joint_below_the_floor(activity, fps, scale):
    _, joints, _ = generated(activity, fps, scale)
    assert joints[..., 2].min() >= FOOT_JOINT_FLOOR_HEIGHT - 1e-9


@pytest.mark.parametrize("activity,fps,scale", variants())
def test_com_over_the_support_polygon_when_quasi_static(activity, fps, scale):
    motion, joints, rotations = generated(activity, fps, scale)
    quasi = motion.quasi_static
    assert quasi[0] and quasi[-1]  # the quiet standing phases
    if activity in QUASI_STATIC_ACTIVITIES:
        assert quasi.mean() > 0.95
    footprint = balance.Footprint.from_rest(rest_skeleton(scale))
    corners = np.concatenate([
        balance.foot_corners(joints[quasi, J[f"{s}_ankle"]], joints[quasi, J[f"{s}_foot"]],
                             rotations[quasi, J[f"{s}_ankle"]], footprint)
        for s in kin.SIDES], axis=1)
    com = balance.center_of_mass(joints[quasi])
    margin = balance.support_margin(com[:, :2], corners)
    assert margin.min() > MIN_COM_MARGIN_M, f"COM {1e3 * margin.min():.0f} mm from the support edge"


@pytest.mark.parametrize("activity", ["stoop_pick", "twist_lift", "squat_pick", "floor_work", "forward_reach",
                                      "overhead_work"])
def test_a_carried_load_is_counterbalanced_when_quasi_static(activity):
    """With 15 kg in the hands of a 70 kg worker the loaded COM stays over the support, as the
    unloaded COM does without load, and the body leans back against the load."""
    from ergorl.embedded.solver import loaded_center_of_mass

    fraction = 15.0 / 70.0
    loaded = mo.generate_sequence(activity, rest_skeleton(1.0), HABITS, 60.0, DURATION_S, np.random.default_rng(0),
                                  load_fraction=fraction)
    free, free_joints, _ = generated(activity, 60.0, 1.0)
    joints = kin.forward_kinematics(rest_skeleton(1.0), loaded.root_orient, loaded.pose_body, loaded.trans)
    rotations = kin.global_joint_rotations(loaded.root_orient, loaded.pose_body)
    quasi = loaded.quasi_static
    footprint = balance.Footprint.from_rest(rest_skeleton(1.0))
    corners = np.concatenate([
        balance.foot_corners(joints[quasi, J[f"{s}_ankle"]], joints[quasi, J[f"{s}_foot"]],
                             rotations[quasi, J[f"{s}_ankle"]], footprint)
        for s in kin.SIDES], axis=1)
    com = loaded_center_of_mass(joints[quasi], fraction)
    assert balance.support_margin(com[:, :2], corners).min() > MIN_COM_MARGIN_M
    assert np.array_equal(quasi, free.quasi_static)  # same plan and timing, only the lean differs
    hands = joints[quasi][:, [J["left_hand"], J["right_hand"]]].mean(axis=1)
    free_hands = free_joints[quasi][:, [J["left_hand"], J["right_hand"]]].mean(axis=1)
    lean = np.linalg.norm(hands[:, :2] - balance.center_of_mass(joints[quasi])[:, :2], axis=1)
    free_lean = np.linalg.norm(free_hands[:, :2] - balance.center_of_mass(free_joints[quasi])[:, :2], axis=1)
    reaching = free_lean > (0.15 if activity == "floor_work" else 0.2)  # the hands well ahead of the body COM
    assert reaching.any()
    back = np.mean(lean[reaching] - free_lean[reaching])  # the body leans back from the load
    assert back > (0.0 if activity == "overhead_work" else 0.01)  # overhead: the load is above, little lean


def hip_flexion(joints: np.ndarray, rotations: np.ndarray, side: str) -> np.ndarray:
    """Sagittal angle of the thigh in the pelvis frame (flexion > 0)."""
    thigh_world = joints[:, J[f"{side}_knee"]] - joints[:, J[f"{side}_hip"]]
    thigh = np.einsum("nji,nj->ni", rotations[:, J["pelvis"]], thigh_world)
    return np.arctan2(thigh[:, 2], -thigh[:, 1])


@pytest.mark.parametrize("activity,fps,scale", variants())
def test_joint_angles_within_human_ranges(activity, fps, scale):
    motion, joints, rotations = generated(activity, fps, scale)
    pose = motion.pose_body.reshape(-1, 21, 3)
    body = lambda name: pose[:, J[name] - 1]  # noqa: E731
    for side, sign in (("left", -1.0), ("right", 1.0)):
        knee, elbow = body(f"{side}_knee"), body(f"{side}_elbow")
        np.testing.assert_allclose(knee[:, 1:], 0.0, atol=1e-9)  # hinge knees
        assert 0.0 <= knee[:, 0].min() and knee[:, 0].max() <= 150 * DEG
        np.testing.assert_allclose(elbow[:, [0, 2]], 0.0, atol=1e-9)  # hinge elbows, no hyper-extension
        assert 0.0 <= (sign * elbow[:, 1]).min() and (sign * elbow[:, 1]).max() <= 150 * DEG
        flexion = hip_flexion(joints, rotations, side)
        assert flexion.max() <= 125 * DEG and flexion.min() >= -35 * DEG
        assert np.linalg.norm(body(f"{side}_ankle"), axis=1).max() <= 50 * DEG
        upper_arm = joints[:, J[f"{side}_elbow"]] - joints[:, J[f"{side}_shoulder"]]
        trunk_down = -rotations[:, J["spine3"], :, 1]
        elevation = np.arccos(np.sum(kin.normalize(upper_arm) * trunk_down, axis=1))
        assert elevation.max() <= 170 * DEG
    trunk = sum(body(name)[:, 0] for name in ("spine1", "spine2", "spine3"))
    assert trunk.max() <= 90 * DEG and trunk.min() >= -30 * DEG
    neck = body("neck")[:, 0] + body("head")[:, 0]
    assert np.abs(neck).max() <= 60 * DEG


@pytest.mark.parametrize("activity,fps,scale", variants())
def test_trajectories_are_smooth(activity, fps, scale):
    motion, _, _ = generated(activity, fps, scale)
    local = kin.pose_to_local_rotations(motion.root_orient, motion.pose_body)[:, :22]
    speed, accel = angular_rates(local, fps)
    assert speed.max() <= MAX_ANGULAR_VELOCITY
    assert accel.max() <= MAX_ANGULAR_ACCELERATION, kin.SMPL_JOINT_NAMES[np.argmax(accel.max(axis=0))]
    pelvis_accel = np.linalg.norm(np.diff(motion.trans, 2, axis=0), axis=1) * fps**2
    assert pelvis_accel.max() <= MAX_PELVIS_ACCELERATION
    assert np.abs(np.diff(motion.root_orient, axis=0)).max() < 0.5  # continuous axis-angle representation


@pytest.mark.parametrize("activity", ALL_ACTIVITIES)
def test_no_pops_second_differences_shrink_with_the_frame_rate(activity):
    """A C1 motion has second differences ~ 1/fps^2; a velocity jump would give ~ 1/fps."""
    second = {}
    for fps in RATES:
        motion, _, _ = generated(activity, fps)
        second[fps] = np.abs(np.diff(motion.pose_body, 2, axis=0)).max()
    assert second[120.0] <= MAX_ANGULAR_ACCELERATION / 120.0**2
    assert second[120.0] / second[59.94] < 0.4


@pytest.mark.parametrize("activity", ("stoop_pick", "walk_turn", "jump", "sit_down"))
def test_every_rate_samples_the_same_motion(activity):
    fast, _, _ = generated(activity, 120.0)
    slow = mo.generate_sequence(activity, rest_skeleton(), HABITS, 60.0, DURATION_S, np.random.default_rng(0))
    np.testing.assert_allclose(slow.trans, fast.trans[::2], atol=1e-4)
    np.testing.assert_allclose(slow.pose_body, fast.pose_body[::2], atol=1e-3)
    assert [s.action for s in slow.segments] == [s.action for s in fast.segments]


@pytest.mark.parametrize("activity", ALL_ACTIVITIES)
def test_deterministic_per_seed_and_varied_between_seeds(activity):
    slow = dataclasses.replace(HABITS, tempo=0.8)  # the minimum duration suits the slowest subjects too
    a = mo.generate_sequence(activity, rest_skeleton(), slow, 30.0, mo.MIN_DURATION_S, np.random.default_rng(7))
    b = mo.generate_sequence(activity, rest_skeleton(), slow, 30.0, mo.MIN_DURATION_S, np.random.default_rng(7))
    c = mo.generate_sequence(activity, rest_skeleton(), slow, 30.0, mo.MIN_DURATION_S, np.random.default_rng(8))
    for field in ("root_orient", "pose_body", "trans"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert a.segments == b.segments
    assert np.abs(a.trans - c.trans).max() > 0.05


# ============================================================================ subject habits and activities


def bottom_of_first_pick(activity: str, lift_strategy: float) -> tuple[float, float]:
    """(trunk inclination, mean knee flexion) where the hands are lowest while picking up."""
    habits = mo.SubjectHabits(lift_strategy, 1.0, 1.0, 0.25, 0.68, "right")
    motion, joints, _ = generated(activity, habits=habits)
    pick = next(s for s in motion.segments if s.action == "pick_up")
    frames = np.arange(int(pick.start_t * motion.fps), int(pick.end_t * motion.fps))
    k = frames[np.argmin(joints[frames][:, [J["left_hand"], J["right_hand"]], 2].mean(axis=1))]
    trunk = kin.normalize(joints[k, J["neck"]] - joints[k, J["pelvis"]])
    pose = motion.pose_body[k].reshape(21, 3)
    knee = (pose[J["left_knee"] - 1, 0] + pose[J["right_knee"] - 1, 0]) / 2.0
    return float(np.arccos(trunk[2])), float(knee)


def test_lift_strategy_stoop_versus_squat():
    stoop_trunk, stoop_knee = bottom_of_first_pick("stoop_pick", 0.0)
    squat_trunk, squat_knee = bottom_of_first_pick("squat_pick", 1.0)
    assert stoop_trunk > squat_trunk + 30 * DEG
    assert stoop_knee + 60 * DEG < squat_knee
    assert stoop_trunk > 75 * DEG and stoop_knee < 35 * DEG
    assert squat_knee > 90 * DEG
    squatter_stooping_trunk, squatter_stooping_knee = bottom_of_first_pick("stoop_pick", 1.0)
    assert squatter_stooping_knee > stoop_knee + 20 * DEG  # habits shade the activity
    assert squatter_stooping_trunk < stoop_trunk


def test_lift_hands_reach_low_in_front_of_the_feet():
    motion, joints, _ = generated("stoop_pick")
    pick = next(s for s in motion.segments if s.action == "pick_up")
    k = int((pick.start_t + pick.end_t) / 2 * motion.fps)
    hands = joints[k, [J["left_hand"], J["right_hand"]]]
    feet = joints[k, [J["left_ankle"], J["right_ankle"]]]
    forward = heading_of(motion)[k]
    ahead = (hands[:, :2] - feet[:, :2].mean(axis=0)) @ np.array([np.cos(forward), np.sin(forward)])
    assert np.all(hands[:, 2] < 0.35) and np.all(ahead > 0.1)


def trunk_angles(joints: np.ndarray, k: int, heading: float) -> tuple[float, float, float]:
    """(inclination from vertical, twist of the shoulder line against the hip line (left +),
    lateral lean (right +)) of frame ``k``, degrees."""
    up = kin.normalize(joints[k, J["neck"]] - joints[k, J["pelvis"]])
    hips = joints[k, J["left_hip"]] - joints[k, J["right_hip"]]
    shoulders = joints[k, J["left_shoulder"]] - joints[k, J["right_shoulder"]]
    twist = np.arctan2(hips[0] * shoulders[1] - hips[1] * shoulders[0], hips[:2] @ shoulders[:2])
    left = np.array([-np.sin(heading), np.cos(heading), 0.0])
    return float(np.rad2deg(np.arccos(up[2]))), float(np.rad2deg(twist)), float(-np.rad2deg(np.arcsin(up @ left)))


def test_twist_lift_twists_and_bends_towards_each_spot_with_the_feet_planted():
    motion, joints, _ = generated("twist_lift")
    heading = heading_of(motion)
    lows = [s for s in motion.segments if s.action == "pick_up"]
    assert lows, "a twist lift picks something up"
    side = motion.params["twist_side"]
    assert side in (-1.0, 1.0)
    k = int((lows[0].start_t + lows[0].end_t) / 2 * motion.fps)
    inclination, twist, lean = trunk_angles(joints, k, heading[k])
    assert inclination > 45.0
    assert side * twist > 12.0  # towards the pick-up side
    assert side * lean < -3.0  # leaning sideways towards it too (lean is + to the right)
    hands = joints[k, [J["left_hand"], J["right_hand"]]].mean(axis=0) - joints[k, J["pelvis"]]
    left = np.array([-np.sin(heading[k]), np.cos(heading[k])])
    assert side * (hands[:2] @ left) > 0.1  # the object lies beside the feet
    place = next(s for s in motion.segments if s.action == "bend" and s.start_t > lows[0].end_t + 1.0)
    k2 = int(place.end_t * motion.fps) - 1
    assert side * trunk_angles(joints, k2, heading[k2])[1] < -5.0  # put down on the other side
    feet = joints[:, [J["left_ankle"], J["right_ankle"]], :2]
    assert np.ptp(feet, axis=0).max() < 1e-6  # planted


def test_floor_work_is_a_deep_crouch_reaching_low_with_the_head_up():
    motion, joints, _ = generated("floor_work")
    work = np.zeros(len(joints), dtype=bool)
    for s in motion.segments:
        if s.action == "floor_work":
            work[int(s.start_t * motion.fps):int(s.end_t * motion.fps)] = True
    assert work.mean() > 0.3
    pose = motion.pose_body[work].reshape(-1, 21, 3)
    knees = np.abs(pose[:, [J["left_knee"] - 1, J["right_knee"] - 1], 0])
    assert np.median(knees) > 95 * DEG
    hand = joints[work][:, [J["left_hand"], J["right_hand"]], 2].min(axis=1)
    assert np.median(hand) < 0.45  # working low, at knee height or below
    assert np.median(joints[work, J["pelvis"], 2]) < joints[0, J["pelvis"], 2] - 0.3  # a deep crouch
    assert joints[work, J["head"], 2].min() > 0.65  # not taken for a fall (safety.fall_head_height_m)
    labels = {s.action for s in motion.segments}
    assert {"crouch", "floor_work", "stand_up"} <= labels


def heading_of(motion) -> np.ndarray:
    return np.unwrap(kin.facing_heading(kin.axis_angle_to_matrix(motion.root_orient)))


def test_walk_turn_heading_and_travel():
    motion, joints, _ = generated("walk_turn")
    turn = motion.params["turn_angle_deg"]
    assert 60.0 <= abs(turn) <= 120.0
    heading = heading_of(motion)
    t = np.arange(len(heading)) / motion.fps
    first, last = motion.segments[0], motion.segments[-1]
    start = heading[t < first.end_t].mean()
    end = heading[t >= last.start_t].mean()
    assert np.rad2deg(end - start) == pytest.approx(turn, abs=10.0)
    assert "turn" in [s.action for s in motion.segments]
    path = np.sum(np.linalg.norm(np.diff(joints[:, J["pelvis"], :2], axis=0), axis=1))
    assert path > 3.0
    assert np.linalg.norm(joints[-1, J["pelvis"], :2] - joints[0, J["pelvis"], :2]) > 2.0


@pytest.mark.parametrize("activity", ("walk_turn", "crouch_walk"))
def test_gait_steps_lift_the_feet_and_swing_or_carry_with_the_arms(activity):
    motion, joints, _ = generated(activity)
    walking = np.zeros(len(joints), dtype=bool)
    for side in range(2):
        swings = runs(motion.contacts[:, side] == CONTACT_SWING)
        assert len(swings) >= 3
        lowest = joints[:, [J[f"{kin.SIDES[side]}_foot"], J[f"{kin.SIDES[side]}_ankle"]], 2].min(axis=1)
        for a, b in swings:
            walking[a:b] = True
            assert 0.04 <= lowest[a:b].max() - FOOT_JOINT_FLOOR_HEIGHT <= 0.12
    heading = heading_of(motion)
    forward = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    legs = np.sum((joints[:, J["left_ankle"], :2] - joints[:, J["right_ankle"], :2]) * forward, axis=1)
    arms = np.sum((joints[:, J["left_hand"], :2] - joints[:, J["right_hand"], :2]) * forward, axis=1)
    if activity == "crouch_walk":
        assert np.corrcoef(legs[walking], arms[walking])[0, 1] < -0.5  # arms swing opposite to the legs
        return
    # walk_turn carries the load: both hands together in front of the pelvis, below the shoulders
    assert np.abs(arms[walking]).max() < 0.02
    hands = joints[:, [J["left_hand"], J["right_hand"]]].mean(axis=1)
    ahead = np.sum((hands[:, :2] - joints[:, J["pelvis"], :2]) * forward, axis=1)
    assert ahead[walking].min() > 0.15
    assert np.all(hands[walking, 2] < joints[walking, J["left_shoulder"], 2] - 0.2)


def test_crouch_walk_is_low_and_flexed():
    motion, joints, rotations = generated("crouch_walk")
    segment = next(s for s in motion.segments if s.action == "crouch_walk")
    frames = slice(int(segment.start_t * motion.fps) + 30, int(segment.end_t * motion.fps) - 30)
    pose = motion.pose_body[frames].reshape(-1, 21, 3)
    knees = pose[:, [J["left_knee"] - 1, J["right_knee"] - 1], 0]
    standing_pelvis = joints[0, J["pelvis"], 2]
    assert joints[frames, J["pelvis"], 2].max() < standing_pelvis - 0.08
    assert 45 * DEG <= np.median(knees) <= 85 * DEG
    trunk = kin.normalize(joints[frames, J["neck"]] - joints[frames, J["pelvis"]])
    assert 25 * DEG <= np.median(np.arccos(trunk[:, 2])) <= 55 * DEG


def test_overhead_hand_height_follows_reach_habit_above_the_head():
    heights = []
    for reach in (0.75, 0.95, 1.15):
        habits = mo.SubjectHabits(0.4, reach, 1.0, 0.25, 0.68, "left")
        motion, joints, _ = generated("overhead_work", habits=habits)
        stature = estimate_stature(rest_skeleton())
        target = motion.params["hand_target_height"]
        assert target <= motion.params["hand_wish_height"] + 1e-9
        assert target > joints[0, J["head"], 2]  # above the head
        assert motion.params["hand_wish_height"] == pytest.approx(
            stature * np.interp(reach, ov.REACH_HEIGHT_HABITS, ov.OVERHEAD_HEIGHT))
        work = np.zeros(len(joints), dtype=bool)
        for s in motion.segments:
            if s.action == "overhead_work":
                work[int(s.start_t * motion.fps) + 40:int(s.end_t * motion.fps) - 40] = True
        hand = joints[work, J["left_hand"], 2]  # the dominant hand always works
        assert np.abs(hand - target).max() < 0.05
        heights.append(hand.mean())
    assert heights[0] < heights[1] < heights[2]


def test_stature_estimate_matches_the_rest_skeleton():
    assert estimate_stature(rest_skeleton()) == pytest.approx(1.70, abs=0.03)
    neutral = estimate_stature(rest_skeleton())
    assert estimate_stature(rest_skeleton(1.1)) == pytest.approx(1.1 * neutral, rel=0.02)


def test_bodies_scale_per_subject():
    standing = {}
    for scale in SCALES:
        _, joints, _ = generated("stoop_pick", scale=scale)
        standing[scale] = joints[0, J["pelvis"], 2]
        motion, walk_joints, _ = generated("walk_turn", scale=scale)
        leg = np.linalg.norm(NEUTRAL_OFFSETS[J["left_ankle"]] - NEUTRAL_OFFSETS[J["left_hip"]]) * scale
        assert motion.params["step_length"] <= 0.9 * leg
    assert standing[1.1] / standing[0.9] == pytest.approx(1.1 / 0.9, rel=0.03)


def test_distractors_look_like_their_actions():
    wave, wave_joints, _ = generated("wave")
    waving = next(s for s in wave.segments if s.action == "wave")
    k = slice(int(waving.start_t * wave.fps), int(waving.end_t * wave.fps))
    hand = wave_joints[k, J["right_hand"]]  # dominant hand raised above the head, moving side to side
    assert hand[:, 2].max() > wave_joints[0, J["head"], 2]
    assert np.ptp(hand[:, 0]) + np.ptp(hand[:, 1]) > 0.15
    jump, jump_joints, _ = generated("jump")
    airborne = np.all(jump.contacts == CONTACT_SWING, axis=1)
    assert airborne.any() and "land" in [s.action for s in jump.segments]
    assert jump_joints[airborne][:, [J["left_foot"], J["right_foot"]], 2].max() > FOOT_JOINT_FLOOR_HEIGHT + 0.03
    sit, sit_joints, _ = generated("sit_down")
    assert sit_joints[:, J["pelvis"], 2].min() < sit_joints[0, J["pelvis"], 2] - 0.3
    assert np.all(sit.contacts == CONTACT_FLAT)


def test_action_vocabulary_has_babel_labels():
    from ergorl.embedded.dataset import ACTION_LABELS

    assert set(ACTION_VOCABULARY) <= set(ACTION_LABELS)


def test_invalid_arguments_are_rejected():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="unknown activity"):
        mo.generate_sequence("dance", rest_skeleton(), HABITS, 120.0, 12.0, rng)
    with pytest.raises(ValueError, match="duration"):
        mo.generate_sequence("wave", rest_skeleton(), HABITS, 120.0, mo.MIN_DURATION_S - 1.0, rng)
    with pytest.raises(ValueError, match="rest_joints"):
        mo.generate_sequence("wave", rest_skeleton()[:20], HABITS, 120.0, 12.0, rng)
    with pytest.raises(ValueError, match="arm_dominance"):
        mo.SubjectHabits(0.5, 1.0, 1.0, 0.25, 0.68, "both")
