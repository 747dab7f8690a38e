"""The MjSpec AMP humanoid: structure, reference numbers, scaling, flexion signs, PD stability."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ergorl.errors import ConfigError
from ergorl.sim import arena as A
from ergorl.sim import humanoid as H
from ergorl.sim import standing as ST
from ergorl.sim import subject as P
from ergorl.sim import tables as T
from ergorl.sim.gains import ASE_GAINS, GainScale, strength_modulation

# (stature m, mass kg, gender): the sweep of the brief, lightest female to heaviest male.
SWEEP = [(1.55, 50.0, "female"), (1.65, 60.0, "neutral"), (1.75, 75.0, "male"),
         (1.85, 90.0, "male"), (1.95, 100.0, "male")]
HEAVIEST = SWEEP[-1]


@pytest.fixture(scope="module")
def reference() -> mujoco.MjModel:
    return H.build_humanoid().compile()


@pytest.fixture(scope="module")
def subjects() -> dict[tuple, dict]:
    return {key: ST.synthetic_subject(*key) for key in SWEEP}


def names(model: mujoco.MjModel, kind: str, n: int) -> list[str]:
    return [getattr(model, kind)(i).name for i in range(n)]


def world_pos(model: mujoco.MjModel, hinges: dict[str, float], body: str, local=(0.0, 0.0, 0.0)) -> np.ndarray:
    """World position of a point of ``body`` with the given hinge angles (others zero)."""
    data = mujoco.MjData(model)
    data.qpos[:] = ST.stand_qpos(model)
    for name, angle in hinges.items():
        data.qpos[model.joint(name).qposadr[0]] = angle
    mujoco.mj_kinematics(model, data)
    b = model.body(body).id
    return data.xpos[b] + data.xmat[b].reshape(3, 3) @ np.asarray(local)


# ----------------------------------------------------------------------------------- structure


def test_structure(reference):
    m = reference
    assert (m.nq, m.nv, m.nu, m.nbody) == (35, 34, 28, 16)
    assert names(m, "body", m.nbody)[1:] == list(T.BODY_NAMES)
    assert names(m, "joint", m.njnt) == ["root", *T.JOINT_NAMES]
    assert names(m, "actuator", m.nu) == list(T.JOINT_NAMES)
    assert len(T.JOINT_NAMES) == 28 and T.JOINT_NAMES[:3] == ("abdomen_y", "abdomen_x", "abdomen_z")
    assert m.joint("root").type == mujoco.mjtJoint.mjJNT_FREE
    assert all(m.jnt_type[1:] == mujoco.mjtJoint.mjJNT_HINGE) and all(m.jnt_limited[1:])
    # one actuator per hinge, acting on the hinge of its name, qpos order
    assert [m.joint(int(j)).name for j in m.actuator_trnid[:, 0]] == list(T.JOINT_NAMES)
    assert list(m.jnt_qposadr[1:]) == list(range(7, 35))
    for site in (*T.KEY_SITES, T.L5S1_SITE):
        assert m.site(site).id >= 0
    assert m.site_bodyid[m.site(T.L5S1_SITE).id] == m.body("torso").id
    for sole in T.SOLE_GEOMS:
        assert m.geom(sole).type == mujoco.mjtGeom.mjGEOM_BOX
    floor = m.geom(A.FLOOR_GEOM)
    assert floor.type == mujoco.mjtGeom.mjGEOM_PLANE and floor.condim == 3 and floor.friction[0] == 1.0
    assert all(m.geom_condim == 3)
    assert m.opt.timestep == pytest.approx(1 / 120) and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert tuple(m.opt.gravity) == (0.0, 0.0, -9.81)


def test_ranges_and_ctrlrange_match_the_table(reference):
    m = reference
    table_rad = np.radians([T.REFERENCE_RANGES_DEG[n] for n in T.JOINT_NAMES])
    np.testing.assert_allclose(m.jnt_range[1:], table_rad, atol=1e-12)
    np.testing.assert_allclose(m.actuator_ctrlrange, m.jnt_range[1:], atol=1e-12)
    assert tuple(np.degrees(m.joint("left_shoulder_x").range)) == pytest.approx((-45, 180))
    assert tuple(np.degrees(m.joint("left_hip_z").range)) == pytest.approx((-35, 60))
    assert tuple(np.degrees(m.joint("right_knee").range)) == pytest.approx((0, 160))


@pytest.mark.parametrize("share", [1.0, 0.25, 0.0])
def test_pd_is_a_clamped_position_drive_with_kd_split_by_damping_in_drive(share):
    m = H.build_humanoid(None, stiffness=1.0, damping=1.0, armature_floor=0.0,
                         damping_in_drive=share).compile()  # the plain base set
    for i, name in enumerate(T.JOINT_NAMES):
        group = next(g for g in ASE_GAINS if g in name)
        gains = ASE_GAINS[group]
        dof = m.joint(name).dofadr[0]
        assert m.actuator_gainprm[i, 0] == gains.kp and m.actuator_biasprm[i, 1] == -gains.kp
        assert m.actuator_biasprm[i, 2] == pytest.approx(-share * gains.kd)  # kv, clamped with the spring
        assert m.dof_damping[dof] == pytest.approx((1.0 - share) * gains.kd)  # passive, not clamped
        assert m.dof_armature[dof] == gains.armature
        assert tuple(m.actuator_forcerange[i]) == (-gains.torque_limit, gains.torque_limit)
        assert m.actuator_forcelimited[i] and m.actuator_ctrllimited[i]
    with pytest.raises(ConfigError, match="damping_in_drive"):
        H.build_humanoid(None, damping_in_drive=1.5)


@pytest.mark.parametrize("ball", ["right_shoulder", "left_hip", "abdomen"])
def test_ball_joints_chain_flexion_first_so_ninety_degrees_of_flexion_is_not_gimbal_lock(ball):
    """The three hinges of a ball joint keep full rank at 90 deg of flexion (reaching forward,
    stooping, squatting); an x-y-z chain loses a rank there (its x and z axes align), which made
    retargeting swing the shoulders through up to 2.6 rad in 0.2 s."""
    m = H.build_humanoid(None).compile()
    d = mujoco.MjData(m)
    names = [f"{ball}_{axis}" for axis in "yxz"]
    assert [n for n in T.JOINT_NAMES if n.startswith(ball)] == names  # flexion (y) first
    d.qpos[:] = H.stand_qpos(m)
    d.qpos[m.joint(names[0]).qposadr[0]] = T.FLEXION_SIGN[names[0]] * np.pi / 2
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    axes = np.array([d.xaxis[m.joint(n).id] for n in names])  # world axes of the three hinges
    assert np.linalg.matrix_rank(axes, tol=1e-3) == 3
    x_then_z = np.abs(axes[1] @ axes[2])
    assert x_then_z < 0.1  # ab/adduction and axial rotation stay orthogonal at 90 deg of flexion


# ------------------------------------------------------------------------------ reference body


def test_reference_mass_height_and_stand_pose(reference):
    m = reference
    assert m.body_subtreemass[1] == pytest.approx(48.9, rel=0.03)
    assert m.body_subtreemass[1] == pytest.approx(P.reference_mass_kg(), abs=1e-9)
    assert ST.standing_height(m) == pytest.approx(1.61, rel=0.03)
    qpos = ST.stand_qpos(m)
    assert qpos[2] == pytest.approx(0.8814, abs=1e-3)  # humanoid.md 1a
    assert np.all(qpos[T.HINGE_QPOS] == 0) and tuple(qpos[T.ROOT_QUAT]) == (1, 0, 0, 0)
    data = mujoco.MjData(m)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(m, data)
    lowest = min(ST.geom_z_extent(m, data, m.geom(s).id)[0] for s in T.SOLE_GEOMS)
    assert lowest == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("gains", ["ase"])
def test_reference_stands_with_ase_gains(gains):
    result = ST.simulate_standing(H.build_humanoid(gains=gains, stiffness=1.0, damping=1.0).compile())
    assert result.pelvis_drop_m < 0.03 and result.horizontal_drift_m < 0.02
    assert result.non_foot_floor_contacts == 0 and result.max_final_joint_speed < 0.05
    assert result.floor_force_n == pytest.approx(result.weight_n, rel=1e-3)


def test_isaacgymenvs_gains_fall():
    """humanoid.md 1c: the IsaacGymEnvs ankles (2 x 200 N m/rad) are below m g h ~ 417."""
    result = ST.simulate_standing(H.build_humanoid(gains="isaacgymenvs", stiffness=1.0, damping=1.0).compile())
    assert result.pelvis_drop_m > 0.3


# ------------------------------------------------------------------------------------ subjects


@pytest.mark.parametrize("key", SWEEP, ids=lambda k: f"{k[1]:.0f}kg_{k[0]}m")
def test_subject_stands_still(subjects, key):
    model = H.build_humanoid(subjects[key]).compile()
    result = ST.simulate_standing(model, steps=600)
    assert result.pelvis_drop_m < 0.03
    assert result.horizontal_drift_m < 0.02
    assert result.non_foot_floor_contacts == 0
    assert result.max_final_joint_speed < 0.05


@pytest.mark.parametrize("key", SWEEP, ids=lambda k: f"{k[1]:.0f}kg_{k[0]}m")
def test_subject_mass_and_stature(subjects, key):
    subject = subjects[key]
    model = H.build_humanoid(subject).compile()
    assert model.body_subtreemass[1] == pytest.approx(subject["mass_kg"], abs=1e-6)
    fractions = P.mass_fractions(subject["gender"])
    for body, fraction in fractions.items():
        assert model.body(body).mass[0] == pytest.approx(fraction * subject["mass_kg"], rel=1e-9)
    # Stature follows the segments: sole-to-ankle, shank, thigh, trunk, neck-to-crown.
    ratios = P.length_ratios(subject)
    sole_to_ankle, neck_to_crown = 0.0225 + 0.0275, 0.175 + 0.095
    hips_to_neck = ratios["trunk"] * (T._PELVIS_TO_TORSO_M + T._TORSO_TO_NECK_M)
    expected = (ratios["foot"] * sole_to_ankle + subject["shank_m"] + subject["thigh_m"]
                + hips_to_neck + ratios["neck_head"] * neck_to_crown)
    assert ST.standing_height(model) == pytest.approx(expected, abs=1e-9)
    assert ST.standing_height(model) == pytest.approx(subject["stature_m"], rel=0.03)


def test_subject_offsets_are_its_segment_lengths(subjects):
    subject = subjects[HEAVIEST]
    m = H.build_humanoid(subject).compile()
    data = mujoco.MjData(m)
    data.qpos[:] = ST.stand_qpos(m)
    mujoco.mj_kinematics(m, data)

    def dist(a: str, b: str) -> float:
        return float(np.linalg.norm(data.xpos[m.body(a).id] - data.xpos[m.body(b).id]))

    for side in T.SIDES:
        assert dist(f"{side}_upper_arm", f"{side}_lower_arm") == pytest.approx(subject["upper_arm_m"])
        assert dist(f"{side}_lower_arm", f"{side}_hand") == pytest.approx(subject["forearm_m"])
        assert dist(f"{side}_thigh", f"{side}_shin") == pytest.approx(subject["thigh_m"])
        assert dist(f"{side}_shin", f"{side}_foot") == pytest.approx(subject["shank_m"])
    shoulders = 0.5 * (data.xpos[m.body("left_upper_arm").id] + data.xpos[m.body("right_upper_arm").id])
    assert np.linalg.norm(shoulders - data.xpos[m.body("pelvis").id]) == pytest.approx(subject["trunk_m"], rel=2e-3)
    assert dist("left_thigh", "right_thigh") == pytest.approx(subject["hip_width_m"])
    assert abs(data.xpos[m.body("left_upper_arm").id, 1] - data.xpos[m.body("right_upper_arm").id, 1]) \
        == pytest.approx(subject["shoulder_width_m"])


def test_rom_narrows_the_right_end(subjects):
    subject = dict(subjects[(1.75, 75.0, "male")])
    subject.update(rom_hip_flexion_deg=100.0, rom_knee_flexion_deg=120.0, rom_shoulder_abduction_deg=150.0,
                   rom_trunk_extension_deg=20.0, rom_ankle_dorsiflexion_deg=15.0, rom_trunk_rotation_deg=30.0)
    ranges = P.narrowed_ranges_deg(subject)
    assert ranges["right_hip_y"] == (-100.0, min(60.0, subject["rom_hip_extension_deg"]))
    assert ranges["left_hip_y"][0] == -100.0
    assert ranges["right_knee"] == (0.0, 120.0) and ranges["left_knee"] == (0.0, 120.0)
    assert ranges["right_shoulder_x"] == (-150.0, 45.0) and ranges["left_shoulder_x"] == (-45.0, 150.0)
    assert ranges["abdomen_y"] == (-20.0, min(90.0, subject["rom_trunk_flexion_deg"]))
    assert ranges["abdomen_z"] == (-30.0, 30.0)
    assert ranges["right_ankle_y"][0] == -15.0
    model = H.build_humanoid(subject).compile()
    np.testing.assert_allclose(np.degrees(model.joint("right_hip_y").range), ranges["right_hip_y"])
    np.testing.assert_allclose(model.actuator_ctrlrange, model.jnt_range[1:])


def test_gain_scaling_formulas(subjects):
    subject = subjects[HEAVIEST]
    params = P.humanoid_parameters(subject, stiffness=1.0, damping=1.0)
    m_ratio = subject["mass_kg"] / P.reference_mass_kg()
    h_ratio = P.height_ratio(P.length_ratios(subject))
    sigma = strength_modulation(subject["strength_index"], subject["mass_kg"])
    assert sigma == pytest.approx(1.0)  # default male index: no modulation beyond size
    assert params.gain_scale == GainScale(m_ratio * h_ratio, m_ratio * h_ratio**1.5, m_ratio * h_ratio**2,
                                          m_ratio * h_ratio * sigma)
    assert params.gains["right_ankle_y"].kp == pytest.approx(400.0 * m_ratio * h_ratio)
    female = P.humanoid_parameters(subjects[(1.55, 50.0, "female")], stiffness=1.0, damping=1.0)
    assert female.gain_scale.torque_limit == pytest.approx(0.67 * female.gain_scale.kp)


@settings(max_examples=15, deadline=None)
@given(stature=st.floats(1.5, 1.95), mass=st.floats(50.0, 100.0), gender=st.sampled_from(["male", "female", "neutral"]))
def test_any_subject_compiles_with_exact_mass(subjects, stature, mass, gender):
    subject = ST.synthetic_subject(stature, mass, gender)
    model = H.build_humanoid(subject).compile()
    assert model.body_subtreemass[1] == pytest.approx(mass, abs=1e-6)
    assert np.all(model.jnt_range[1:, 0] <= 0) and np.all(model.jnt_range[1:, 1] >= 0)
    table = np.radians([T.REFERENCE_RANGES_DEG[n] for n in T.JOINT_NAMES])
    assert np.all(model.jnt_range[1:, 0] >= table[:, 0] - 1e-12) and np.all(model.jnt_range[1:, 1] <= table[:, 1] + 1e-12)


def test_bad_subject_is_refused(subjects):
    subject = dict(subjects[HEAVIEST])
    del subject["thigh_m"]
    with pytest.raises(ConfigError, match="thigh_m"):
        H.build_humanoid(subject)
    with pytest.raises(ConfigError, match="mass_kg"):
        H.build_humanoid({**subjects[HEAVIEST], "mass_kg": -1.0})
    with pytest.raises(ValueError, match="gain set"):
        H.build_humanoid(gains="bogus")


# ------------------------------------------------------------------------------------ MJCF file


@pytest.mark.parametrize("which", ["reference", "heaviest"])
def test_written_xml_reloads(tmp_path, subjects, which):
    subject = None if which == "reference" else subjects[HEAVIEST]
    path = H.write_humanoid_xml(subject, tmp_path / "humanoid.xml")
    loaded = mujoco.MjModel.from_xml_path(str(path))
    built = H.build_humanoid(subject).compile()
    assert (loaded.nq, loaded.nv, loaded.nu, loaded.nbody) == (built.nq, built.nv, built.nu, built.nbody)
    np.testing.assert_array_equal(loaded.body_mass, built.body_mass)
    np.testing.assert_allclose(loaded.body_inertia, built.body_inertia, rtol=1e-5)
    np.testing.assert_allclose(loaded.jnt_range, built.jnt_range, atol=1e-5)
    assert loaded.opt.timestep == built.opt.timestep
    assert "material" not in path.read_text() and "file=" not in path.read_text()


# ------------------------------------------------------------------------------ flexion signs


def test_flexion_sign_table_by_forward_kinematics(reference):
    m = reference
    bend = 0.5  # rad
    zero = {}

    def moved(hinge: str, body: str, local=(0.0, 0.0, 0.0), sign: int | None = None) -> np.ndarray:
        angle = bend * (T.FLEXION_SIGN[hinge] if sign is None else sign)
        return world_pos(m, {hinge: angle}, body, local) - world_pos(m, zero, body, local)

    assert moved("abdomen_y", "head")[0] > 0.05  # trunk flexion tilts the head forward
    assert moved("neck_y", "head", (0, 0, 0.175))[0] > 0.05
    toe = (0.1335, 0.0, -0.05)
    for side in T.SIDES:
        knee, hand = moved(f"{side}_hip_y", f"{side}_shin"), moved(f"{side}_shoulder_y", f"{side}_hand")
        assert knee[0] > 0.1  # hip flexion: knee forward
        assert moved(f"{side}_knee", f"{side}_foot")[0] < -0.1  # knee flexion: ankle backward
        assert hand[0] > 0.1 and hand[2] > 0.05  # shoulder flexion: hand forward and up
        assert moved(f"{side}_elbow", f"{side}_hand")[0] > 0.05  # elbow flexion: hand forward
        assert moved(f"{side}_ankle_y", f"{side}_foot", toe)[2] > 0.02  # dorsiflexion: toes up
        outward = 1.0 if side == "left" else -1.0
        for hinge, body in ((f"{side}_shoulder_x", f"{side}_hand"), (f"{side}_hip_x", f"{side}_shin")):
            assert outward * moved(hinge, body, sign=T.ABDUCTION_SIGN[hinge])[1] > 0.05  # abduction: outward
    assert T.FLEXION_SIGN["abdomen_y"] == 1 and T.FLEXION_SIGN["right_hip_y"] == -1
    assert T.FLEXION_SIGN["right_knee"] == 1 and T.FLEXION_SIGN["left_shoulder_y"] == -1


# ----------------------------------------------------------------------------------- stability


@pytest.mark.parametrize("which", ["reference", "heaviest"])
def test_random_targets_do_not_diverge(subjects, which):
    subject = None if which == "reference" else subjects[HEAVIEST]
    model = H.build_humanoid(subject).compile()
    max_speed = ST.random_target_rollout(model, control_steps=240, seed=0)  # raises on NaN/warnings
    assert math.isfinite(max_speed) and max_speed < 50.0


def test_stiffness_and_damping_multiply_servo_gains_not_torque_limits():
    # without the armature floor only passive damping stays implicit when a drive saturates
    # (a saturated drive's kv is explicit and diverged here), so these bodies keep kd on the joints
    base = H.build_humanoid(None, stiffness=1.0, damping=1.0, armature_floor=0.0, damping_in_drive=0.0).compile()
    stiff = H.build_humanoid(None, stiffness=3.0, damping=0.5, armature_floor=0.0, damping_in_drive=0.0).compile()
    a, j = base.actuator("right_knee").id, base.joint("right_knee").id
    assert stiff.actuator_gainprm[a, 0] == pytest.approx(3 * base.actuator_gainprm[a, 0])
    assert stiff.dof_damping[base.jnt_dofadr[j]] == pytest.approx(0.5 * base.dof_damping[base.jnt_dofadr[j]])
    assert stiff.dof_armature[base.jnt_dofadr[j]] == pytest.approx(3 * base.dof_armature[base.jnt_dofadr[j]])
    np.testing.assert_allclose(stiff.actuator_forcerange, base.actuator_forcerange)
    standing = ST.simulate_standing(stiff)
    assert standing.horizontal_drift_m < 0.01 and standing.non_foot_floor_contacts == 0
    assert ST.random_target_rollout(stiff, seed=1) < 20.0
    with pytest.raises(ConfigError):
        H.build_humanoid(None, stiffness=0.0)
    with pytest.raises(ConfigError, match="damping"):
        H.build_humanoid(None, damping=-1.0)


def test_drive_damping_lets_a_loaded_joint_outrun_the_passive_damping_speed_cap():
    """Passive joint damping is not torque-clamped: a joint cannot outrun torque_limit / kd
    (2-5 rad/s with the base set's kd). In the clamped drive the damping saturates with the
    spring, so a target stepped far away is followed faster than that cap."""
    def peak_speed(share: float) -> tuple[float, float]:
        m = H.build_humanoid(None, damping_in_drive=share).compile()
        d = mujoco.MjData(m)
        d.qpos[:] = H.stand_qpos(m)
        m.opt.gravity[:] = 0.0  # isolates the joint: no gravity torque helps or hinders it
        i = T.JOINT_NAMES.index("right_shoulder_y")
        dof = m.jnt_dofadr[m.actuator_trnid[i, 0]]
        d.ctrl[:] = d.qpos[7:]
        d.ctrl[i] = m.actuator_ctrlrange[i, 0]  # full forward flexion
        speed = 0.0
        for _ in range(120):
            mujoco.mj_step(m, d)
            speed = max(speed, abs(float(d.qvel[dof])))
        cap = m.actuator_forcerange[i, 1] / ASE_GAINS["shoulder"].kd
        return speed, cap

    passive, cap = peak_speed(0.0)
    drive, _ = peak_speed(1.0)
    assert passive < cap + 0.5  # held near the passive cap
    assert drive > 1.5 * passive


def test_armature_floor_keeps_every_explicit_servo_stable():
    """kp h^2 / armature <= 1 / floor on every hinge (the ankles were 2.6-2.8 without it)."""
    h = 1.0 / 120.0
    floored = H.build_humanoid(H.synthetic_subject(1.75, 75.0, "male")).compile()
    plain = H.build_humanoid(H.synthetic_subject(1.75, 75.0, "male"), armature_floor=0.0).compile()
    for i, name in enumerate(T.JOINT_NAMES):
        dof = floored.joint(name).dofadr[0]
        kp = floored.actuator_gainprm[i, 0]
        assert kp * h**2 / floored.dof_armature[dof] <= 0.5 + 1e-12
        assert floored.dof_armature[dof] == pytest.approx(max(plain.dof_armature[dof], 2.0 * kp * h**2))
    ankle = plain.joint("right_ankle_x").dofadr[0]
    assert plain.actuator_gainprm[T.JOINT_NAMES.index("right_ankle_x"), 0] * h**2 / plain.dof_armature[ankle] > 1.0
    with pytest.raises(Exception, match="armature_floor"):
        H.build_humanoid(None, armature_floor=-1.0)
