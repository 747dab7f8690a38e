"""The reference-tracking executor: playback, payload, terminations, records."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ergorl.sim import humanoid as H
from ergorl.sim import safety as S
from ergorl.sim import standing as ST
from ergorl.sim import tables as T
from ergorl.sim.executor import Executor, reference_key_positions
from ergorl.sim.records import SCALAR_LAYOUT, SCALAR_WIDTH, Rollout

SUBJECT = (1.65, 60.0, "neutral")
FRAMES = 240
G = 9.81


@dataclass
class StandInScene:
    """The attributes and ``apply`` of :class:`ergorl.sim.scenes.Scene` that the executor uses."""

    payload_kg: float = 0.0
    params: dict = field(default_factory=dict)
    clearance_geoms: tuple[str, ...] = ()

    def apply(self, spec: mujoco.MjSpec) -> None:
        spec.worldbody.add_geom(name="scene_wall", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 1.0, 1.0],
                                pos=[2.0, 0.0, 1.0])
        self.clearance_geoms = ("scene_wall",)


@pytest.fixture(scope="module")
def subject() -> dict:
    return ST.synthetic_subject(*SUBJECT)


@pytest.fixture(scope="module")
def xml(subject, tmp_path_factory) -> Path:
    return H.write_humanoid_xml(subject, tmp_path_factory.mktemp("humanoid") / "subject.xml")


@pytest.fixture(scope="module")
def executor(xml) -> Executor:
    return Executor(xml)


@pytest.fixture(scope="module")
def standing(executor) -> dict[str, np.ndarray]:
    qpos = np.tile(ST.stand_qpos(executor.model), (FRAMES, 1))
    return {"qpos": qpos, "qvel": np.zeros((FRAMES, executor.model.nv))}


@pytest.fixture(scope="module")
def standing_rollout(executor, standing) -> Rollout:
    return executor.play_reference(standing)


def hinge(name: str) -> int:
    return T.FREE_JOINT_NQ + T.JOINT_NAMES.index(name)


def upper_body_weight(model: mujoco.MjModel) -> float:
    return float(model.body_subtreemass[model.body("torso").id] * G)


def leaning_reference(model: mujoco.MjModel, ankle_deg: float = 15.0, trunk_deg: float = 60.0) -> dict:
    """Ankles dorsiflexed (the straight body tips forward over the toes), trunk flexed and arms
    raised forward, ramped in over 1 s."""
    qpos = np.tile(ST.stand_qpos(model), (FRAMES, 1))
    ramp = np.clip(np.arange(FRAMES) / 30.0, 0.0, 1.0)
    for side in ("right", "left"):
        qpos[:, hinge(f"{side}_ankle_y")] = T.FLEXION_SIGN[f"{side}_ankle_y"] * math.radians(ankle_deg) * ramp
        qpos[:, hinge(f"{side}_shoulder_y")] = T.FLEXION_SIGN[f"{side}_shoulder_y"] * math.radians(90.0) * ramp
    qpos[:, hinge("abdomen_y")] = T.FLEXION_SIGN["abdomen_y"] * math.radians(trunk_deg) * ramp
    return {"qpos": qpos, "qvel": np.zeros((FRAMES, model.nv))}


# ==================================================================================== playback


def test_standing_reference_is_tracked(executor, standing_rollout):
    r, summary = standing_rollout, standing_rollout.summary
    assert summary.success and summary.termination_reason is None and r.termination_step is None
    assert summary.steps == r.steps == FRAMES
    assert summary.root_position_error_m < 0.03
    assert summary.key_body_error_mean_m < 0.03 and summary.key_body_error_max_m < 0.07
    assert summary.joint_angle_rmse_rad < 0.01
    assert summary.mean_foot_slip_m_s < 1e-3 and np.abs(r.foot_slip).max() < 0.01
    assert r.foot_contact.all() and (r.support_area > 0.02).all() and (r.com_margin > 0).all()
    weight = executor.model.body_subtreemass[1] * G
    assert r.foot_normal_force[-30:].sum(axis=1).mean() == pytest.approx(weight, rel=0.02)
    upper = upper_body_weight(executor.model)
    assert upper < summary.peak_l5s1_n < 1.5 * upper
    assert summary.time_above_action_limit_s == 0.0
    np.testing.assert_array_equal(r.frame, np.minimum(np.arange(FRAMES) + 1, FRAMES - 1))


def test_records_have_the_documented_shapes(executor, standing_rollout):
    r, nu = standing_rollout, executor.model.nu
    n = r.steps
    assert (r.targets.shape, r.actuator_force.shape, r.joint_angles.shape) == ((n, nu),) * 3
    assert r.key_positions.shape == (n, len(T.KEY_SITES), 3) and r.foot_contact.dtype == bool
    assert r.scalars.shape == (n, SCALAR_WIDTH)
    for name, width in SCALAR_LAYOUT:
        assert getattr(r, name).shape == ((n,) if width == 1 else (n, width))
    for name in ("com", "lumbar_force", "lumbar_torque", "l5s1_compression", "pelvis_position"):
        assert np.isfinite(getattr(r, name)).all(), name
    # kinematic records are the end-of-step state: key sites equal forward kinematics of the joint record
    data = mujoco.MjData(executor.model)
    data.qpos[:] = executor.data.qpos
    mujoco.mj_kinematics(executor.model, data)
    np.testing.assert_allclose(r.key_positions[-1], data.site_xpos[[executor.model.site(s).id for s in T.KEY_SITES]])
    np.testing.assert_allclose(r.joint_angles[-1], executor.data.qpos[T.HINGE_QPOS])
    np.testing.assert_allclose(r.pelvis_position[-1], executor.data.qpos[T.ROOT_POS])


def test_reference_key_positions_come_from_the_file_or_kinematics(executor, standing):
    keys = reference_key_positions(executor.model, standing["qpos"][:2])
    with_keys = executor.play_reference({**standing, "key_positions": np.repeat(keys[:1], FRAMES, axis=0)})
    assert with_keys.summary.key_body_error_mean_m == pytest.approx(
        executor.play_reference(standing).summary.key_body_error_mean_m)


def test_lumbar_records_equal_mujoco_sensors(subject, tmp_path):
    """The recorded wrench is the last substep's, exactly what force/torque sensors on l5s1 read."""
    spec = H.build_humanoid(subject)
    for name, kind in (("force", mujoco.mjtSensor.mjSENS_FORCE), ("torque", mujoco.mjtSensor.mjSENS_TORQUE)):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=T.L5S1_SITE)
    spec.compile()
    path = tmp_path / "with_sensors.xml"
    path.write_text(spec.to_xml())
    executor = Executor(path, scene=StandInScene(payload_kg=8.0))
    executor.reset(ST.stand_qpos(executor.model), np.zeros(executor.model.nv))
    target = np.zeros(executor.model.nu)
    target[T.JOINT_NAMES.index("abdomen_y")] = 0.4
    for _ in range(5):
        executor.step(target)
    r = executor.rollout()
    np.testing.assert_allclose(r.lumbar_force[-1], -executor.data.sensor("force").data, atol=1e-8)
    np.testing.assert_allclose(r.lumbar_torque[-1], -executor.data.sensor("torque").data, atol=1e-8)


# ===================================================================================== payload


def forward_stance(reference: dict[str, np.ndarray], dorsiflexion_rad: float = 0.015) -> dict[str, np.ndarray]:
    """The standing reference with a ~1 deg forward lean at the ankles: the zero-target stance
    sags back onto the heels, and a payload at the hands (which hang behind the ankles) would tip
    it over backwards within ~2 s; this puts the centre of gravity over the mid-foot."""
    qpos = reference["qpos"].copy()
    for side in ("right", "left"):
        qpos[:, hinge(f"{side}_ankle_y")] = T.FLEXION_SIGN[f"{side}_ankle_y"] * dorsiflexion_rad
    return {"qpos": qpos, "qvel": reference["qvel"]}


def test_scene_and_payload(xml, executor, standing):
    scene = StandInScene(payload_kg=10.0, params={"goal_radius_m": 0.1})
    loaded_executor = Executor(xml, scene=scene)
    assert loaded_executor.model.geom("scene_wall").id >= 0 and scene.clearance_geoms == ("scene_wall",)
    reference = forward_stance(standing)
    unloaded, loaded = executor.play_reference(reference), loaded_executor.play_reference(reference)
    hands = [loaded_executor.model.body(h).id for h in T.HAND_BODIES]
    np.testing.assert_allclose(loaded_executor.data.xfrc_applied[hands, 2], -10.0 * G / 2)
    assert unloaded.summary.success and loaded.summary.success
    assert loaded.summary.peak_l5s1_n > unloaded.summary.peak_l5s1_n
    assert (loaded.l5s1_compression.mean() - unloaded.l5s1_compression.mean()) > 0.8 * 10.0 * G
    total = loaded.foot_normal_force[-30:].sum(axis=1).mean()
    assert total == pytest.approx((loaded_executor.model.body_subtreemass[1] + 10.0) * G, rel=0.02)
    # the support check uses the body + payload centre of gravity (the hands hang behind the COM)
    assert (loaded.balance_com[:, 0] < loaded.com[:, 0]).all()
    np.testing.assert_allclose(unloaded.balance_com, unloaded.com)
    assert loaded.scene == {"payload_kg": 10.0, "goal_radius_m": 0.1}


# ================================================================================ terminations


def test_leaning_far_forward_terminates_cleanly(executor):
    r = executor.play_reference(leaning_reference(executor.model))
    assert r.termination_reason in (S.COM_OUTSIDE_SUPPORT, S.FALL)
    assert not r.summary.success and r.summary.termination_reason == r.termination_reason
    assert r.steps < FRAMES and r.termination_step == r.steps - 1
    assert len(r.targets) == len(r.l5s1_compression) == len(r.frame) == r.steps
    assert r.com_margin[-1] < 0


@pytest.fixture
def mujoco_log_in_tmp(tmp_path, monkeypatch) -> None:
    """MuJoCo appends its warnings to MUJOCO_LOG.TXT in the working directory: keep it out of the repo."""
    monkeypatch.chdir(tmp_path)


def test_nan_state_ends_with_physics_divergence(executor, standing, mujoco_log_in_tmp):
    bad = {key: value.copy() for key, value in standing.items()}
    bad["qpos"][0, hinge("right_knee")] = np.nan
    r = executor.play_reference(bad)
    assert r.termination_reason == S.PHYSICS_DIVERGENCE and r.steps == 1 and r.termination_step == 0
    assert np.isnan(r.l5s1_compression).all() and not r.summary.success
    assert math.isnan(r.summary.peak_l5s1_n)


def test_exploding_velocity_ends_with_physics_divergence(executor, mujoco_log_in_tmp):
    executor.reset(ST.stand_qpos(executor.model), np.full(executor.model.nv, 1e12))
    info = executor.step(np.zeros(executor.model.nu))
    assert info.termination == S.PHYSICS_DIVERGENCE and info.done and math.isnan(info.l5s1_compression_n)
    assert executor.rollout().termination_reason == S.PHYSICS_DIVERGENCE


# ======================================================================================== API


def test_step_clips_targets_and_records_grow(executor):
    model = executor.model
    executor.reset(ST.stand_qpos(model), np.zeros(model.nv), capacity=4)
    target = np.full(model.nu, 10.0)
    infos = [executor.step(target) for _ in range(6)]
    assert [i.step for i in infos] == list(range(6))
    r = executor.rollout()
    assert r.steps == 6 and len(r.targets) == 6
    np.testing.assert_array_equal(r.targets[0], model.actuator_ctrlrange[:, 1])
    assert math.isnan(r.summary.root_position_error_m)  # no reference
    assert (r.frame == -1).all()


def test_residuals_are_added_to_the_reference(executor, standing, standing_rollout):
    zero = executor.play_reference(standing, residuals=np.zeros((FRAMES, executor.model.nu)))
    np.testing.assert_allclose(zero.joint_angles, standing_rollout.joint_angles)
    residuals = np.zeros((FRAMES, executor.model.nu))
    residuals[:, T.JOINT_NAMES.index("right_elbow")] = -0.3
    bent = executor.play_reference(standing, residuals=residuals)
    np.testing.assert_allclose(bent.targets[:, T.JOINT_NAMES.index("right_elbow")], -0.3)
    assert bent.summary.joint_angle_rmse_rad > standing_rollout.summary.joint_angle_rmse_rad
    with pytest.raises(ValueError, match="residuals"):
        executor.play_reference(standing, residuals=np.zeros((FRAMES, 3)))
    with pytest.raises(ValueError, match="qpos"):
        executor.reset(np.zeros(3), np.zeros(executor.model.nv))


def test_without_recording(xml, standing):
    quiet = Executor(xml, record=False)
    quiet.reset(standing["qpos"][0], standing["qvel"][0])
    assert quiet.step(np.zeros(quiet.model.nu)).termination is None
    with pytest.raises(RuntimeError, match="record"):
        quiet.rollout()
    assert quiet.play_reference(standing).summary.success  # playback always records
    assert quiet.record is False
