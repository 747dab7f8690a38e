"""The walking feedback (ergorl.sim.balance): the law's signs and sizes on hand-made states, its
gate (zero in stationary phases), the batched law against slot-by-slot, and off = today's rollouts
bit for bit."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ergorl.errors import ConfigError
from ergorl.sim import humanoid as H
from ergorl.sim import standing as ST
from ergorl.sim import tables as T
from ergorl.sim.balance import (
    ANKLE_X, ANKLE_Y, HIP_X, HIP_Y, BalanceSettings, BalanceState, BalanceTracks, ReferenceGait, gait_gate,
    heading_tilt, reference_gait,
)
from ergorl.sim.executor import Executor

NU = len(T.JOINT_NAMES)
FRAMES = 20
ON = BalanceSettings(enabled=True, torso_gain=2.0, torso_rate_s=0.0, swing_world_frame=1.0, placement_cd=0.5,
                     placement_cv=0.2, placement_cd_lateral=0.4, placement_cv_lateral=0.1, ankle_kd=1.0,
                     ankle_kv=0.3, ankle_kd_lateral=0.8, ankle_kv_lateral=0.2, max_correction_rad=0.5)


def gait(right_down: bool = True, left_down: bool = False, gate: float = 1.0) -> ReferenceGait:
    """A hand-made reference: COM 0.9 m above the right foot at the origin, upright pelvis facing +x."""
    n = FRAMES
    feet = np.tile(np.array([[0.0, -0.1, 0.08], [0.3, 0.1, 0.08]]), (n, 1, 1))
    return ReferenceGait(com=np.tile([0.0, -0.1, 0.9], (n, 1)), com_velocity=np.zeros((n, 3)), feet=feet,
                         on_floor=np.tile([right_down, left_down], (n, 1)), tilt=np.zeros((n, 3)),
                         tilt_rate=np.zeros((n, 3)), gate=np.full(n, gate), feedforward=np.zeros((n, NU)))


def state(com_offset=(0.0, 0.0), com_velocity=(0.0, 0.0), pitch: float = 0.0, yaw: float = 0.0) -> BalanceState:
    """The reference's configuration with the COM moved by ``com_offset`` (heading frame), pelvis
    pitched by ``pitch`` and the whole body turned by ``yaw``."""
    s = BalanceState.allocate(1)
    c, sn = math.cos(yaw), math.sin(yaw)
    turn = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    g = gait()
    s.feet[0] = g.feet[0] @ turn.T
    s.com[0] = (g.com[0] + [com_offset[0], com_offset[1], 0.0]) @ turn.T
    s.com_velocity[0] = np.array([com_velocity[0], com_velocity[1], 0.0]) @ turn.T
    cp, sp = math.cos(pitch), math.sin(pitch)
    s.pelvis_xmat[0] = turn @ np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return s


def corrections(s: BalanceState, g: ReferenceGait | None = None, settings_: BalanceSettings = ON) -> np.ndarray:
    tracks = BalanceTracks(settings_, 1, FRAMES)
    tracks.set(0, g or gait())
    return tracks.corrections(np.array([0]), np.array([5]), s)[0]


def test_heading_tilt_signs():
    pitch = 0.2
    xmat = np.array([[math.cos(pitch), 0.0, math.sin(pitch)], [0.0, 1.0, 0.0], [-math.sin(pitch), 0.0, math.cos(pitch)]])
    yaw, p, r = heading_tilt(xmat)
    assert (float(yaw), float(p), float(r)) == pytest.approx((0.0, pitch, 0.0))  # R_y(+a) leans forward


def test_com_ahead_places_the_swing_foot_forward_and_leans_the_stance_ankle_back():
    """COM 10 cm ahead of where the reference has it over the stance (right) foot: the swing (left)
    hip flexes by c_d d = 0.05 rad (hip_y < 0 swings the leg forward), the stance ankle rotates
    by +k_d d = +0.1 rad (ankle_y > 0 tips the body back); nothing else moves."""
    out = corrections(state(com_offset=(0.1, 0.0)))
    assert out[HIP_Y[1]] == pytest.approx(-0.05)
    assert out[ANKLE_Y[0]] == pytest.approx(0.1)
    assert out[HIP_Y[0]] == pytest.approx(0.0) and out[ANKLE_Y[1]] == pytest.approx(0.0)
    others = np.delete(out, [HIP_Y[1], ANKLE_Y[0]])
    assert np.abs(others).max() == pytest.approx(0.0, abs=1e-12)


def test_velocity_and_lateral_terms():
    """COM 0.5 m/s too fast and 5 cm too far left (+y): swing hip_y -= c_v v = 0.1 rad, swing hip_x
    += c_d,lat dy = 0.02 rad (abducts the left leg outwards), stance ankle_y += k_v v = 0.15 rad,
    stance ankle_x -= k_d,lat dy = 0.04 rad."""
    out = corrections(state(com_offset=(0.0, 0.05), com_velocity=(0.5, 0.0)))
    assert out[HIP_Y[1]] == pytest.approx(-0.1)
    assert out[HIP_X[1]] == pytest.approx(0.02)
    assert out[ANKLE_Y[0]] == pytest.approx(0.15)
    assert out[ANKLE_X[0]] == pytest.approx(-0.04)


def test_pelvis_pitch_goes_to_the_stance_hip_and_out_of_the_swing_hip():
    """Pelvis pitched 0.1 rad forward: the stance hip extends by torso_gain x 0.1 = 0.2 rad
    (+hip_y turns the pelvis back over a planted leg), the swing hip cancels it (-0.1 rad)."""
    out = corrections(state(pitch=0.1))
    assert out[HIP_Y[0]] == pytest.approx(0.2)
    assert out[HIP_Y[1]] == pytest.approx(-0.1)


def test_corrections_are_clipped_and_gated():
    big = corrections(state(com_offset=(2.0, 0.0)))
    assert np.abs(big).max() == pytest.approx(ON.max_correction_rad)
    closed = corrections(state(com_offset=(0.3, 0.2), pitch=0.3), gait(gate=0.0))
    assert not closed.any()


@settings(max_examples=30, deadline=None)
@given(dx=st.floats(-0.3, 0.3), dy=st.floats(-0.3, 0.3), yaw=st.floats(-math.pi, math.pi))
def test_the_law_is_invariant_to_the_heading(dx, dy, yaw):
    """The same COM error in the heading frame gives the same corrections whichever way the body faces."""
    np.testing.assert_allclose(corrections(state((dx, dy), yaw=yaw)), corrections(state((dx, dy))), atol=1e-9)


def test_batched_law_equals_slot_by_slot():
    rng = np.random.default_rng(0)
    n = 5
    tracks = BalanceTracks(ON, n, FRAMES)
    gaits = [gait(right_down=bool(i % 2), left_down=not i % 2 or i == 4) for i in range(n)]
    for i, g in enumerate(gaits):
        tracks.set(i, g)
    states = [state(tuple(rng.normal(0, 0.05, 2)), tuple(rng.normal(0, 0.2, 2)), float(rng.normal(0, 0.1)),
                    float(rng.uniform(-3, 3))) for _ in range(n)]
    batch = BalanceState.allocate(n)
    for i, s in enumerate(states):
        for name in ("com", "com_velocity", "feet", "pelvis_xmat", "pelvis_angular_velocity"):
            getattr(batch, name)[i] = getattr(s, name)[0]
    frames = np.array([3, 5, 7, 9, 11])
    together = tracks.corrections(np.arange(n), frames, batch)
    for i in range(n):
        single = BalanceTracks(ON, 1, FRAMES)
        single.set(0, gaits[i])
        np.testing.assert_array_equal(single.corrections(np.array([0]), frames[i:i + 1], states[i])[0], together[i])


def test_gait_gate():
    on = np.ones((30, 2), dtype=bool)
    assert not gait_gate(on, 5).any()
    on[15, 1] = False
    gate = gait_gate(on, 5)
    assert gate.sum() == 11 and gate[10] == 1 and gate[9] == 0 and gate[20] == 1 and gate[21] == 0


def test_settings_from_config():
    assert BalanceSettings.from_config(None) == BalanceSettings()
    assert BalanceSettings.from_config({"enabled": True, "ankle_kd": 2}).ankle_kd == 2.0
    with pytest.raises(ConfigError, match="unknown"):
        BalanceSettings.from_config({"ankle_gain": 1.0})


# ============================================================================== on the humanoid


@pytest.fixture(scope="module")
def xml(tmp_path_factory) -> Path:
    return H.write_humanoid_xml(ST.synthetic_subject(1.65, 60.0, "neutral"), tmp_path_factory.mktemp("h") / "s.xml")


def stepping_reference(model, frames: int = 90) -> dict[str, np.ndarray]:
    """Standing, then the left foot lifted (hip and knee flexed, sole level) for half a second and put back."""
    qpos = np.tile(ST.stand_qpos(model), (frames, 1))
    lift = np.sin(np.clip((np.arange(frames) - 30) / 15.0, 0.0, 1.0) * math.pi)
    qpos[:, T.FREE_JOINT_NQ + T.JOINT_NAMES.index("left_hip_y")] -= 0.4 * lift
    qpos[:, T.FREE_JOINT_NQ + T.JOINT_NAMES.index("left_knee")] += 0.8 * lift
    qpos[:, T.FREE_JOINT_NQ + T.JOINT_NAMES.index("left_ankle_y")] -= 0.4 * lift  # sole kept level
    return {"qpos": qpos, "qvel": np.zeros((frames, model.nv))}


def test_reference_gait_finds_the_step(xml):
    executor = Executor(xml)
    g = reference_gait(executor.model, stepping_reference(executor.model), 0.0, BalanceSettings(gait_window_s=0.2))
    assert g.on_floor[:, 0].all() and not g.on_floor[38, 1] and g.on_floor[:30, 1].all()
    assert g.gate[:24].sum() == 0 and g.gate[38] == 1
    assert g.com[0, 2] == pytest.approx(g.com[10, 2]) and not g.feedforward.any()


def test_off_is_bit_identical_and_stationary_phases_unchanged(xml):
    """Feedback off (None or enabled: false) plays exactly today's rollout; on, a standing
    reference (both soles down throughout, the gate closed) is bit for bit the same too, while a
    reference that lifts a foot is changed."""
    model = Executor(xml).model
    standing = {"qpos": np.tile(ST.stand_qpos(model), (60, 1)), "qvel": np.zeros((60, model.nv))}
    stepping = stepping_reference(model)
    for reference in (standing, stepping):
        today = Executor(xml).play_reference(reference)
        off = Executor(xml, balance=BalanceSettings(enabled=False, ankle_kd=5.0)).play_reference(reference)
        np.testing.assert_array_equal(off.targets, today.targets)
        np.testing.assert_array_equal(off.joint_angles, today.joint_angles)
        np.testing.assert_array_equal(off.scalars, today.scalars)
    on = BalanceSettings(enabled=True, feedforward_velocity=1.0)
    stand_on = Executor(xml, balance=on).play_reference(standing)
    stand_off = Executor(xml).play_reference(standing)
    np.testing.assert_array_equal(stand_on.targets, stand_off.targets)
    np.testing.assert_array_equal(stand_on.scalars, stand_off.scalars)


def test_a_lifted_foot_is_balanced_with_feedback_and_not_without(xml):
    """Lifting the left foot without shifting the weight first: open loop the COM leaves the
    right sole and the episode ends (com_outside_support, step 69 of 90); with the feedback
    (stance-side corrections from the COM offset) it survives the 90 steps."""
    stepping = stepping_reference(Executor(xml).model)
    off = Executor(xml).play_reference(stepping)
    on = Executor(xml, balance=BalanceSettings(enabled=True)).play_reference(stepping)
    assert off.termination_reason == "com_outside_support" and off.steps < 80
    assert on.termination_reason is None and on.steps == 90
    assert np.abs(on.targets[:60] - off.targets[:60]).max() > 1e-3
