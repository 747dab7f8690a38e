"""Retargeting: joint limits on every frame, small keypoint error, heading and floor normalisation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ergorl.smpl.skeleton import JOINT_INDEX as J
from ergorl.smpl.model import SmplBodyModels
from ergorl.body.subjects import default_descriptors
from ergorl.smpl.motion import BodyMotion
from ergorl.sim.humanoid import write_humanoid_xml
from ergorl.sim.tables import FREE_JOINT_NQ, HINGE_QPOS, JOINT_NAMES, SOLE_GEOMS
from ergorl.sim.references import phase_indices
from ergorl.sim.retarget import (
    _geom_bottom, hinge_ranges, ik_model, normalise_root, smpl_head_orientations, solve_clip,
)


@pytest.fixture(scope="module")
def subject_and_model(smpl_dir, tmp_path_factory):
    models = SmplBodyModels(smpl_dir)
    betas = np.zeros(16)
    betas[0] = 1.0
    subject = default_descriptors(betas, "male", models)
    xml = write_humanoid_xml(subject, tmp_path_factory.mktemp("h") / "s.xml")
    return models, betas, subject, ik_model(xml, subject["foot_m"])


def squat_motion(models, betas, frames=240, heading=0.7):
    """SMPL joints (z-up) of the embedded generator's squat pick-up, rotated to another heading."""
    from scipy.spatial.transform import Rotation

    from ergorl.embedded.motions import SubjectHabits, generate_sequence

    rest = models.rest_body(betas, "male").joints
    habits = SubjectHabits(lift_strategy=0.9, reach_height=1.0, tempo=1.0, stance_width=0.25, step_length=0.65,
                           arm_dominance="right")
    g = generate_sequence("squat_pick", rest, habits, 30.0, 12.0, np.random.default_rng(0))
    motion = BodyMotion(root_orient=g.root_orient, pose_body=g.pose_body, trans=g.trans, betas=betas,
                        gender="male", fps=30.0, source=None, flavour="smplh")
    joints = models.joints(motion)[:frames]
    turn = Rotation.from_euler("z", heading).as_matrix()
    return (joints - joints[0, 0]) @ turn.T + joints[0, 0]  # rotated about the first pelvis position


def test_normalise_root_faces_plus_x_at_origin():
    joints = np.zeros((2, 24, 3))
    joints[:, J["left_hip"]] = [0.0, 1.1, 1.0]  # facing -x... left is +y: forward = +x
    joints[:, J["right_hip"]] = [0.0, 0.9, 1.0]
    joints[:, J["left_hip"], 0] += 5.0
    joints[:, J["right_hip"], 0] += 5.0
    out, heading = normalise_root(joints)
    np.testing.assert_allclose(0.5 * (out[0, J["left_hip"]] + out[0, J["right_hip"]])[:2], 0, atol=1e-12)
    assert out[0, J["left_hip"], 1] > out[0, J["right_hip"], 1] and heading == pytest.approx(0.0)


def test_retargeted_squat_is_within_limits_and_accurate(subject_and_model):
    models, betas, subject, model = subject_and_model
    joints = squat_motion(models, betas)
    result = solve_clip(model, joints)
    lo, hi = hinge_ranges(model)
    assert np.all(result.qpos[:, HINGE_QPOS] >= lo) and np.all(result.qpos[:, HINGE_QPOS] <= hi)
    errors = result.errors_m
    assert errors.mean() < 0.03 and np.percentile(errors, 95) < 0.06
    assert abs(np.degrees(result.heading_rad)) > 10  # the source faced another way
    # knees flex in the squat and the body ends lower
    knee = result.qpos[:, FREE_JOINT_NQ + JOINT_NAMES.index("right_knee")]
    assert knee.max() - knee[0] > 1.0 and result.qpos[:, 2].min() < result.qpos[0, 2] - 0.2
    # smooth: no frame-to-frame pops
    assert np.abs(np.diff(result.qpos[:, HINGE_QPOS], axis=0)).max() < 0.2


def test_floor_correction_puts_the_lowest_sole_on_the_floor(subject_and_model):
    models, betas, subject, model = subject_and_model
    result = solve_clip(model, squat_motion(models, betas, frames=120))
    data = mujoco.MjData(model)
    lowest = []
    for q in result.qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for g in SOLE_GEOMS:
            lowest.append(_geom_bottom(model, data, model.geom(g).id))
    assert min(lowest) == pytest.approx(0.0, abs=2e-3)
    assert max(lowest) < 0.025  # stance feet stay on the floor (deep squat vs ankle ROM: < 2.5 cm)


def test_phase_indices_count_label_changes():
    assert phase_indices(np.array(["a", "a", "b", "b", "a"])).tolist() == [0, 0, 1, 1, 2]


UPRIGHT_FACING_X = np.full(3, 2.0 * np.pi / 3.0 / np.sqrt(3.0))  # Rz(90) Rx(90): canonical -> z-up, facing +x


def test_smpl_head_orientation_is_identity_for_an_upright_neutral_body_facing_plus_x():
    rotation = smpl_head_orientations(UPRIGHT_FACING_X[None], np.zeros((1, 63)))
    np.testing.assert_allclose(rotation[0], np.eye(3), atol=1e-6)


def test_head_orientation_target_keeps_a_neutral_neck_neutral_and_follows_a_nod(subject_and_model):
    """Positions alone pull the humanoid's neck ~11 deg forward (SMPL's head joint sits ahead of
    its neck joint); with SMPL's head rotation as a target a neutral neck stays within a few
    degrees, and a 30 deg nod of SMPL's neck shows up as neck flexion."""
    models, betas, subject, model = subject_and_model
    root = np.tile(UPRIGHT_FACING_X, (30, 1))
    pose = np.zeros((30, 63))
    nod = np.deg2rad(np.linspace(0.0, 30.0, 30))
    pose[:, 3 * (J["neck"] - 1)] = nod  # about SMPL's x (left): flexion
    motion = BodyMotion(root_orient=root, pose_body=pose, trans=np.zeros((30, 3)), betas=betas, gender="male",
                        fps=30.0, source=None, flavour="smplh")
    joints = models.joints(motion)
    neck = FREE_JOINT_NQ + JOINT_NAMES.index("neck_y")
    with_head = solve_clip(model, joints, smpl_head_orientations(root, pose)).qpos[:, neck]
    positions_only = solve_clip(model, joints).qpos[:, neck]
    assert abs(np.degrees(with_head[0])) < 4.0 < abs(np.degrees(positions_only[0]))
    assert np.degrees(with_head[-1] - with_head[0]) == pytest.approx(30.0, abs=8.0)
