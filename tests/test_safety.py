"""L5/S1 load from the physics engine, the support polygon and the safety terminations."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from ergorl.errors import ConfigError
from ergorl.rates import CONTROL_SUBSTEPS
from ergorl.sim import contacts as C
from ergorl.sim import humanoid as H
from ergorl.sim import safety as S
from ergorl.sim import standing as ST
from ergorl.sim import support as SP
from ergorl.sim import tables as T
from ergorl.sim.lumbar import (
    FLEXION_AXIS, MOMENT_ARM_M, TORSO_BODY, LumbarWrench, l5s1_compression, lumbar_wrench,
)

SUBJECT = (1.75, 75.0, "male")
SETTLE_STEPS = 120  # 1 s of physics
G = 9.81


@pytest.fixture(scope="module")
def subject() -> dict:
    return ST.synthetic_subject(*SUBJECT)


@pytest.fixture(scope="module")
def model(subject) -> mujoco.MjModel:
    return H.build_humanoid(subject).compile()


@pytest.fixture(scope="module")
def mounted(subject) -> mujoco.MjModel:
    """The same body with its pelvis welded to the world (free joint removed): the posture holds
    without balance control, so the lumbar load depends on the upper body alone. The pelvis geoms
    stop colliding: welded to the world, MuJoCo's parent-child contact filter no longer covers them."""
    spec = H.build_humanoid(subject)
    spec.delete(spec.joint("root"))
    for geom in spec.body("pelvis").geoms:
        geom.contype = geom.conaffinity = 0
    return spec.compile()


def hinge_index(name: str) -> int:
    return T.JOINT_NAMES.index(name)


def upper_body_weight(model: mujoco.MjModel) -> float:
    return float(model.body_subtreemass[model.body(TORSO_BODY).id] * G)


def stoop_targets(flexion_deg: float) -> np.ndarray:
    """Trunk flexed forward, shoulders flexed by the same angle (arms hang vertically)."""
    targets = np.zeros(len(T.JOINT_NAMES))
    targets[hinge_index("abdomen_y")] = T.FLEXION_SIGN["abdomen_y"] * math.radians(flexion_deg)
    for side in ("right", "left"):
        targets[hinge_index(f"{side}_shoulder_y")] = T.FLEXION_SIGN[f"{side}_shoulder_y"] * math.radians(flexion_deg)
    return targets


def set_payload(model: mujoco.MjModel, data: mujoco.MjData, payload_kg: float) -> None:
    for hand in T.HAND_BODIES:
        data.xfrc_applied[model.body(hand).id, 2] = -payload_kg * G / len(T.HAND_BODIES)


def settle(model: mujoco.MjModel, targets: np.ndarray, payload_kg: float = 0.0, steps: int = SETTLE_STEPS,
           qpos: np.ndarray | None = None) -> mujoco.MjData:
    """Hold ``targets`` from the zero pose (standing pose for a free body) for ``steps`` physics steps."""
    data = mujoco.MjData(model)
    if qpos is not None:
        data.qpos[:] = qpos
    data.ctrl[:] = targets
    set_payload(model, data, payload_kg)
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return data


def mean_compression(model: mujoco.MjModel, data: mujoco.MjData, steps: int = 30) -> float:
    """Mean L5/S1 compression over ``steps`` further physics steps (smooths PD ripple)."""
    wrench = LumbarWrench(model)
    values = []
    for _ in range(steps):
        mujoco.mj_step(model, data)
        values.append(wrench(data).compression_n)
    return float(np.mean(values))


def quasi_static(model: mujoco.MjModel, qpos: np.ndarray, payload_kg: float) -> mujoco.MjData:
    """A posture held still: zero velocity and acceleration, so cfrc_int is the static load."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    set_payload(model, data, payload_kg)
    mujoco.mj_forward(model, data)
    data.qacc[:] = 0.0
    return data


def stoop_qpos(model: mujoco.MjModel, flexion_deg: float) -> np.ndarray:
    qpos = ST.stand_qpos(model) if model.nq == 35 else np.zeros(model.nq)
    qpos[-len(T.JOINT_NAMES):] = stoop_targets(flexion_deg)
    return qpos


# =================================================================================== lumbar load


def test_l5s1_site_is_the_abdomen_anchor_and_flexion_is_about_torso_y(model):
    data = quasi_static(model, stoop_qpos(model, 30.0), 0.0)
    site = model.site(T.L5S1_SITE).id
    for axis in "xyz":
        np.testing.assert_allclose(data.xanchor[model.joint(f"abdomen_{axis}").id], data.site_xpos[site], atol=1e-12)
    np.testing.assert_array_equal(model.jnt_axis[model.joint("abdomen_y").id], [0.0, 1.0, 0.0])
    assert FLEXION_AXIS == 1 and T.FLEXION_SIGN["abdomen_y"] == +1
    # positive abdomen_y (flexion) tips the torso's long axis forward (+x)
    torso_z = data.xmat[model.body(TORSO_BODY).id].reshape(3, 3)[:, 2]
    assert torso_z[0] > 0.2


def test_wrench_matches_mujoco_force_torque_sensors(subject):
    """The shifted, rotated cfrc_int equals (minus) MuJoCo's own force/torque sensors on l5s1."""
    spec = H.build_humanoid(subject)
    for name, kind in (("l5s1_force", mujoco.mjtSensor.mjSENS_FORCE), ("l5s1_torque", mujoco.mjtSensor.mjSENS_TORQUE)):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=T.L5S1_SITE)
    model = spec.compile()
    data = settle(model, stoop_targets(25.0), payload_kg=8.0, qpos=ST.stand_qpos(model), steps=30)
    mujoco.mj_forward(model, data)  # sensors and wrench of one consistent state
    force, torque = lumbar_wrench(model, data)
    np.testing.assert_allclose(force, -data.sensor("l5s1_force").data, atol=1e-6)
    np.testing.assert_allclose(torque, -data.sensor("l5s1_torque").data, atol=1e-6)


def test_standing_compression_is_the_upper_body_weight(model):
    """Standing still (ASE gains, zero targets, 1 s): the axial force is the upper-body weight and
    the moment is that weight's lean moment about L5/S1; the compression adds moment / 0.05 m."""
    data = settle(model, np.zeros(model.nu), qpos=ST.stand_qpos(model))
    force, torque = lumbar_wrench(model, data)
    weight = upper_body_weight(model)
    assert -force[2] == pytest.approx(weight, rel=0.05)
    assert np.linalg.norm(force) == pytest.approx(weight, rel=0.05)
    # static lean moment of the upper body's weight about L5/S1 (torso frame)
    site = model.site(T.L5S1_SITE).id
    lever = data.subtree_com[model.body(TORSO_BODY).id] - data.site_xpos[site]
    static = data.site_xmat[site].reshape(3, 3).T @ np.cross(lever, [0.0, 0.0, -weight])
    np.testing.assert_allclose(torque, static, atol=0.05 * np.abs(static).max() + 0.2)
    compression = l5s1_compression(force, torque)
    assert compression == pytest.approx(-force[2] + abs(torque[1]) / MOMENT_ARM_M)
    assert compression - abs(torque[1]) / MOMENT_ARM_M == pytest.approx(weight, rel=0.05)
    assert compression < 1.5 * weight  # the standing lean moment is small (a few N m)


def balanced_trunk_qpos(model: mujoco.MjModel) -> np.ndarray:
    """The standing pose with the trunk pitched (abdomen_y) so that the upper body's COM lies
    vertically over L5/S1: the neutral upright posture of the lumbar-load literature, in which the
    disc carries the upper-body weight and no flexion moment."""
    data = mujoco.MjData(model)
    torso, site = model.body(TORSO_BODY).id, model.site(T.L5S1_SITE).id

    def offset(angle: float) -> float:
        data.qpos[:] = ST.stand_qpos(model)
        data.qpos[T.FREE_JOINT_NQ + hinge_index("abdomen_y")] = angle
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        return float(data.subtree_com[torso, 0] - data.site_xpos[site, 0])

    low, high = -0.3, 0.3
    assert offset(low) * offset(high) < 0
    for _ in range(50):
        mid = (low + high) / 2
        low, high = (mid, high) if offset(mid) * offset(low) > 0 else (low, mid)
    qpos = ST.stand_qpos(model)
    qpos[T.FREE_JOINT_NQ + hinge_index("abdomen_y")] = (low + high) / 2
    return qpos


def test_balanced_upright_compression_is_the_upper_body_weight(model):
    """Standing 1 s with the upper body's COM over L5/S1: compression = upper-body weight within 5 %."""
    qpos = balanced_trunk_qpos(model)
    data = settle(model, qpos[T.HINGE_QPOS], qpos=qpos)
    assert mean_compression(model, data) == pytest.approx(upper_body_weight(model), rel=0.05)


def test_payload_on_the_hands_enters_the_wrench(model):
    """xfrc_applied on the hands is part of the dynamics: upright, 10 kg adds its weight to the axial force."""
    qpos = ST.stand_qpos(model)
    unloaded = lumbar_wrench(model, quasi_static(model, qpos, 0.0))[0]
    loaded = lumbar_wrench(model, quasi_static(model, qpos, 10.0))[0]
    assert loaded[2] - unloaded[2] == pytest.approx(-10.0 * G, rel=1e-6)
    settled = [lumbar_wrench(model, settle(model, np.zeros(model.nu), p, qpos=qpos))[0][2] for p in (0.0, 10.0)]
    assert settled[1] - settled[0] == pytest.approx(-10.0 * G, rel=0.05)


def test_flexed_trunk_with_payload_raises_compression(model, mounted):
    standing = mean_compression(model, settle(model, np.zeros(model.nu), qpos=ST.stand_qpos(model)))
    flexed = settle(mounted, stoop_targets(40.0), payload_kg=10.0)
    assert math.degrees(flexed.qpos[hinge_index("abdomen_y")]) == pytest.approx(40.0, abs=5.0)
    loaded = mean_compression(mounted, flexed)
    assert loaded > 2.0 * standing
    load = LumbarWrench(mounted)(flexed)
    assert load.flexion_moment_nm > 20.0  # the load pulls the trunk into flexion (extensors resist)
    assert abs(load.torque_local[1]) > 5 * max(abs(load.torque_local[0]), abs(load.torque_local[2]))


def test_compression_grows_with_payload_at_fixed_posture(model):
    qpos = stoop_qpos(model, 40.0)
    compressions = [LumbarWrench(model)(quasi_static(model, qpos, p)).compression_n for p in (0, 5, 10, 20, 40)]
    assert np.all(np.diff(compressions) > 0), compressions
    assert compressions[2] > 2.0 * LumbarWrench(model)(quasi_static(model, ST.stand_qpos(model), 0.0)).compression_n


# ================================================================================ support polygon


def test_hull_matches_scipy_on_random_points():
    rng = np.random.default_rng(0)
    for n in (3, 4, 8, 16, 40):
        points = rng.normal(size=(n, 2))
        polygon = SP.support_polygon([tuple(p) for p in points.tolist()], buffer_m=0.0)
        hull = ConvexHull(points)
        assert polygon.area_m2 == pytest.approx(hull.volume, rel=1e-9)
        assert sorted(polygon.vertices) == sorted(map(tuple, points[hull.vertices].tolist()))
        for query in rng.normal(scale=1.5, size=(20, 2)):
            expected = _reference_margin(points[hull.vertices], hull, query)
            assert polygon.margin(*query) == pytest.approx(expected, abs=1e-9)


def _reference_margin(vertices: np.ndarray, hull: ConvexHull, p: np.ndarray) -> float:
    """Signed distance by brute force: Qhull's facet planes inside, nearest segment outside."""
    plane = hull.equations[:, :2] @ p + hull.equations[:, 2]
    if plane.max() <= 0:
        return float(-plane.max())
    a, b = vertices, np.roll(vertices, -1, axis=0)
    t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    return -float(np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1).min())


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=12))
def test_polygon_is_convex_ccw_and_contains_its_points(points):
    polygon = SP.support_polygon(points, buffer_m=0.01)
    assert polygon.area_m2 > 0
    assert SP.polygon_area(polygon.vertices) == pytest.approx(polygon.area_m2)
    for x, y in points:
        assert polygon.margin(x, y) >= -1e-9


def test_degenerate_supports_get_a_buffer():
    b = 0.01
    single = SP.support_polygon([(0.3, 0.2)], buffer_m=b)
    assert single.area_m2 == pytest.approx((2 * b) ** 2)
    assert single.margin(0.3, 0.2) == pytest.approx(b)
    pair = SP.support_polygon([(0.0, 0.0), (0.2, 0.0)], buffer_m=b)
    assert pair.area_m2 == pytest.approx((0.2 + 2 * b) * 2 * b)
    collinear = SP.support_polygon([(0.0, 0.0), (0.1, 0.1), (0.2, 0.2)], buffer_m=b)
    assert collinear.area_m2 > 0 and collinear.margin(0.1, 0.1) > 0
    assert SP.support_polygon([], buffer_m=b) is None
    assert pair.margin(0.1, 0.5) == pytest.approx(-(0.5 - b))


def test_support_cache_reuses_only_unmoved_points():
    cache = SP.SupportCache(buffer_m=0.01, tolerance_m=1e-4)
    square = [(0.0, 0.0), (0.1, 0.0), (0.1, 0.1), (0.0, 0.1)]
    first = cache.polygon(square)
    assert cache.polygon([(x + 5e-5, y) for x, y in square]) is first
    moved = cache.polygon([(x + 0.05, y) for x, y in square])
    assert moved is not first and moved.vertices[0][0] == pytest.approx(0.05)
    assert cache.polygon([]) is None


def test_support_cache_same_points_as_last_call():
    cache = SP.SupportCache(buffer_m=0.01, tolerance_m=1e-4)
    square = [(0.0, 0.0), (0.1, 0.0), (0.1, 0.1), (0.0, 0.1)]
    first = cache.polygon(square)
    drifted = [(x + 5e-5, y) for x, y in square]
    assert cache.polygon(drifted) is first and cache.polygon(list(drifted)) is first
    # drift accumulates against the points the polygon was built from, not the last call's
    assert cache.polygon([(x + 1.5e-4, y) for x, y in square]) is not first
    rebuild = SP.SupportCache(buffer_m=0.01, tolerance_m=-1.0)  # never reuse (bench --rebuild-support)
    assert rebuild.polygon(square) is not rebuild.polygon(square)


def test_polygon_margin_uses_its_edges():
    polygon = SP.support_polygon([(0.0, 0.0), (0.2, 0.0), (0.2, 0.1), (0.0, 0.1)])
    assert polygon.margin(0.1, 0.05) == pytest.approx(0.05) and polygon.margin(0.3, 0.05) == pytest.approx(-0.1)
    assert [e for e in polygon.edges()] == list(zip(polygon.vertices, polygon.vertices[1:] + polygon.vertices[:1]))


def test_floor_contacts_read_the_current_contacts(model):
    """The cached per-count contact views follow the contacts step by step (MjData never moves them)."""
    data = mujoco.MjData(model)
    data.qpos[:] = ST.stand_qpos(model)
    mujoco.mj_forward(model, data)
    contacts = C.FloorContacts(model)
    soles = [model.geom(name).id for name in T.SOLE_GEOMS]
    for _ in range(40):
        mujoco.mj_step(model, data)
        contacts.update(data)
        fresh = [[tuple(c.pos) for c in data.contact if soles[foot] in (c.geom1, c.geom2)] for foot in range(2)]
        assert contacts.feet_in_contact == tuple(bool(f) for f in fresh)
        assert sorted(contacts.points) == sorted((x, y) for f in fresh for x, y, _ in f)
        for foot, mine in enumerate(fresh):
            if mine:
                np.testing.assert_array_equal(contacts.centroid(foot), np.sum(mine, axis=0) / len(mine))


# ================================================================================ safety limits


def test_limits_from_config():
    limits = S.SafetyLimits.from_config({"lumbar_limit_n": 5000, "com_outside_grace_s": 0.25})
    assert limits.lumbar_limit_n == 5000.0 and limits.com_outside_grace_s == 0.25
    assert limits.lumbar_action_limit_n == 3400.0 and limits.fall_pelvis_height_m == 0.45
    assert S.SafetyLimits.from_config(None) == S.SafetyLimits()
    with pytest.raises(ConfigError, match="unknown safety keys"):
        S.SafetyLimits.from_config({"lumbar_limit": 5000})
    with pytest.raises(ConfigError, match="non-negative"):
        S.SafetyLimits(support_lost_grace_s=-1.0)


# ============================================================================ terminations


def posed(model: mujoco.MjModel, qpos: np.ndarray, payload_kg: float = 0.0, static: bool = False) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    set_payload(model, data, payload_kg)
    mujoco.mj_forward(model, data)
    if static:
        data.qacc[:] = 0.0  # held still: the lumbar check sees the static load
    return data


def grounded(model: mujoco.MjModel, qpos: np.ndarray, depth_m: float = 1e-3) -> np.ndarray:
    """``qpos`` shifted down so that its lowest sole point is ``depth_m`` below the floor."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    lowest = min(ST.geom_z_extent(model, data, model.geom(name).id)[0] for name in T.SOLE_GEOMS)
    shifted = qpos.copy()
    shifted[2] -= lowest + depth_m
    return shifted


def leaning_qpos(model: mujoco.MjModel, lean_deg: float) -> np.ndarray:
    """The whole straight body pitched forward about the ankles, soles flat on the floor."""
    qpos = ST.stand_qpos(model)
    half = math.radians(lean_deg) / 2
    qpos[T.ROOT_QUAT] = (math.cos(half), 0.0, math.sin(half), 0.0)  # about +y: the head goes forward
    for side in ("right", "left"):
        qpos[T.FREE_JOINT_NQ + hinge_index(f"{side}_ankle_y")] = -math.radians(lean_deg)  # dorsiflexion keeps the sole flat
    return grounded(model, qpos)


def lying_qpos(model: mujoco.MjModel, height_m: float) -> np.ndarray:
    """The body face down, horizontal, its pelvis at ``height_m``."""
    qpos = ST.stand_qpos(model)
    qpos[2] = height_m
    qpos[T.ROOT_QUAT] = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)
    return qpos


@pytest.fixture
def monitor(model) -> S.SafetyMonitor:
    return S.SafetyMonitor(model)


def check_at(monitor: S.SafetyMonitor, data: mujoco.MjData, *times_s: float) -> list[str | None]:
    monitor.reset(data)
    return [monitor.check(data, t) for t in times_s]


def test_quiet_standing_is_safe_for_3_s(model, monitor):
    data = mujoco.MjData(model)
    data.qpos[:] = ST.stand_qpos(model)
    mujoco.mj_forward(model, data)
    monitor.reset(data)
    margins = []
    for step in range(90):  # 3 s of 30 Hz control steps
        for _ in range(CONTROL_SUBSTEPS):
            mujoco.mj_step(model, data)
        assert monitor.check(data, (step + 1) / 30) is None
        margins.append(monitor.reading.com_margin_m)
    reading = monitor.reading
    assert reading.feet_in_contact == (True, True)
    assert 0.02 < reading.support.area_m2 < 0.1 and min(margins) > 0.005
    assert reading.lumbar.compression_n < 1.5 * upper_body_weight(model)
    assert not monitor.action_limit_exceeded


def test_joint_beyond_its_range(model, monitor):
    qpos = grounded(model, ST.stand_qpos(model))
    knee = T.FREE_JOINT_NQ + hinge_index("right_knee")
    qpos[knee] = model.jnt_range[model.joint("right_knee").id, 0] - 0.04  # within the tolerance
    assert check_at(monitor, posed(model, qpos), 0.0) == [None]
    qpos[knee] = model.jnt_range[model.joint("right_knee").id, 0] - 0.1
    assert check_at(monitor, posed(model, qpos), 0.0) == [S.JOINT_LIMIT]


def test_lumbar_overload_and_action_limit_flag(model, monitor):
    qpos = grounded(model, stoop_qpos(model, 40.0))
    moderate = posed(model, qpos, payload_kg=60.0, static=True)
    assert check_at(monitor, moderate, 0.0) == [None]
    assert 3400.0 < monitor.reading.lumbar.compression_n < 6400.0
    assert monitor.reading.above_action_limit and monitor.action_limit_exceeded
    heavy = posed(model, qpos, payload_kg=150.0, static=True)
    assert check_at(monitor, heavy, 0.0) == [S.LUMBAR_OVERLOAD]
    assert monitor.reading.lumbar.compression_n > 6400.0


def test_falling_body(model, monitor):
    airborne_low = posed(model, lying_qpos(model, 0.3))
    assert check_at(monitor, airborne_low, 0.0) == [S.FALL]


def squat_qpos(model: mujoco.MjModel, pelvis_pitch_deg: float = 5.0, shank_pitch_deg: float = 15.0) -> np.ndarray:
    """A deep squat, feet flat: thighs 20 deg above horizontal, shanks ``shank_pitch_deg`` forward,
    the trunk pitched forward by ``pelvis_pitch_deg`` (by default nearly upright, which puts the
    COM behind the heels: a squat that a body can hold needs the trunk and shanks forward)."""
    thigh_pitch, shank_pitch, pelvis_pitch = math.radians(-110), math.radians(shank_pitch_deg), math.radians(pelvis_pitch_deg)
    qpos = ST.stand_qpos(model)
    qpos[T.ROOT_QUAT] = (math.cos(pelvis_pitch / 2), 0.0, math.sin(pelvis_pitch / 2), 0.0)
    for side in ("right", "left"):
        qpos[T.FREE_JOINT_NQ + hinge_index(f"{side}_hip_y")] = thigh_pitch - pelvis_pitch
        qpos[T.FREE_JOINT_NQ + hinge_index(f"{side}_knee")] = shank_pitch - thigh_pitch
        qpos[T.FREE_JOINT_NQ + hinge_index(f"{side}_ankle_y")] = -shank_pitch
    return grounded(model, qpos)


def test_a_deep_squat_is_not_a_fall(model, monitor):
    squat = posed(model, squat_qpos(model))
    assert squat.xpos[monitor.root, 2] < S.SafetyLimits().fall_pelvis_height_m  # the pelvis is low ...
    assert squat.site_xpos[monitor.head_site, 2] > S.SafetyLimits().fall_head_height_m  # ... the head is not
    assert check_at(monitor, squat, 0.0) == [None]


def test_lying_on_the_floor_is_a_non_foot_contact(model):
    lying = posed(model, lying_qpos(model, 0.1))
    assert lying.ncon > 0
    no_fall = S.SafetyMonitor(model, S.SafetyLimits(fall_pelvis_height_m=0.0, fall_head_height_m=0.0))
    assert check_at(no_fall, lying, 0.0) == [S.NON_FOOT_CONTACT]
    assert check_at(S.SafetyMonitor(model), lying, 0.0) == [S.FALL]  # a fall is reported first


def test_com_outside_the_feet_for_longer_than_the_grace(model, monitor):
    lean = posed(model, leaning_qpos(model, 15.0))
    upright = posed(model, grounded(model, ST.stand_qpos(model)))
    assert check_at(monitor, lean, 0.0, 0.4, 0.6) == [None, None, S.COM_OUTSIDE_SUPPORT]
    assert monitor.reading.com_margin_m < -0.05 and monitor.reading.feet_in_contact == (True, True)
    # back inside resets the grace timer
    monitor.reset(lean)
    assert [monitor.check(lean, 0.0), monitor.check(lean, 0.4), monitor.check(upright, 0.45),
            monitor.check(lean, 0.5), monitor.check(lean, 0.9), monitor.check(lean, 1.1)] == [
        None, None, None, None, None, S.COM_OUTSIDE_SUPPORT]


def test_dynamic_phases_interrupt_the_com_grace(model, monitor):
    """Outside the support in a dynamic phase of the demonstration (static_balance=False) does
    not count towards the grace; the margin is still measured."""
    lean = posed(model, leaning_qpos(model, 15.0))
    monitor.reset(lean)
    assert [monitor.check(lean, t, static_balance=t < 0.3 or t > 0.5) for t in (0.0, 0.2, 0.4, 0.6, 1.0, 1.2)] == [
        None, None, None, None, None, S.COM_OUTSIDE_SUPPORT]
    assert monitor.reading.com_margin_m < -0.05
    monitor.reset(lean)
    assert [monitor.check(lean, t, static_balance=False) for t in (0.0, 1.0, 2.0)] == [None, None, None]


def test_static_support_frames_of_a_kinematic_reference(model):
    """Standing and a squat with trunk and shanks forward are statically supported; an upright-trunk
    squat (COM behind the heels), a 15 deg lean about the ankles and a body in the air are not."""
    standing = grounded(model, ST.stand_qpos(model), depth_m=0.0)
    lifted = standing.copy()
    lifted[2] += 0.2
    frames = np.stack([standing, grounded(model, squat_qpos(model, 40.0, 35.0), depth_m=0.0),
                       grounded(model, squat_qpos(model), depth_m=0.0),
                       grounded(model, leaning_qpos(model, 15.0), depth_m=0.0), lifted])
    assert C.static_support_frames(model, frames).tolist() == [True, True, False, False, False]


def test_both_feet_off_the_floor(model, monitor):
    lifted = ST.stand_qpos(model)
    lifted[2] += 0.2
    data = posed(model, lifted)
    assert check_at(monitor, data, 0.0, 0.5, 0.6) == [None, None, S.SUPPORT_LOST]
    assert monitor.reading.support is None and monitor.reading.com_margin_m == -math.inf


def test_one_foot_keeps_support(model, monitor):
    qpos = grounded(model, ST.stand_qpos(model))
    qpos[T.FREE_JOINT_NQ + hinge_index("left_hip_y")] = -0.5  # left leg swung forward, off the floor
    qpos[T.FREE_JOINT_NQ + hinge_index("left_knee")] = 0.8
    data = posed(model, qpos)
    assert check_at(monitor, data, 0.0, 0.6)[1] in (None, S.COM_OUTSIDE_SUPPORT)
    assert monitor.reading.feet_in_contact == (True, False)
    assert monitor.reading.support is not None


def test_non_finite_state_and_warnings_are_divergence(model, monitor):
    data = posed(model, ST.stand_qpos(model))
    monitor.reset(data)
    data.qpos[10] = np.nan
    mujoco.mj_forward(model, data)
    assert monitor.check(data, 0.0) == S.PHYSICS_DIVERGENCE
    assert monitor.reading is S.DIVERGED_READING
    data = posed(model, ST.stand_qpos(model))
    monitor.reset(data)
    data.qvel[0] = np.inf
    assert monitor.check(data, 0.0) == S.PHYSICS_DIVERGENCE
    data = posed(model, grounded(model, ST.stand_qpos(model)))
    monitor.reset(data)
    assert monitor.check(data, 0.0) is None
    data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number += 1
    assert monitor.check(data, 0.1) == S.PHYSICS_DIVERGENCE
    monitor.reset(data)  # counted from the reset on
    assert monitor.check(data, 0.2) is None


def test_support_polygon_is_the_footprint_of_soles_in_contact():
    """The support area is the hull of the contacting soles' bottom rectangles, not of raw
    contact points (which collapse to an edge when a loaded sole tilts slightly)."""
    from ergorl.sim.contacts import SoleFootprints
    from ergorl.sim.humanoid import build_humanoid
    from ergorl.sim.standing import stand_qpos
    from ergorl.sim.support import support_polygon
    from ergorl.sim.tables import SOLE_GEOMS

    model = build_humanoid(None).compile()
    data = mujoco.MjData(model)
    data.qpos[:] = stand_qpos(model)
    mujoco.mj_forward(model, data)
    footprints = SoleFootprints(model)
    both = support_polygon(footprints.points(data, (True, True)))
    one = support_polygon(footprints.points(data, (True, False)))
    sole = model.geom_size[model.geom(SOLE_GEOMS[0]).id]
    assert one.area_m2 == pytest.approx(4 * sole[0] * sole[1], rel=1e-6)
    assert both.area_m2 > 2 * one.area_m2
    assert footprints.points(data, (False, False)) == []
