"""Static optimisation (ergorl.static_optimisation): the per-keyframe search, interpolation, the file contract."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ergorl.errors import ConfigError, DataFormatError
from ergorl.risk import features as F
from ergorl.risk.headroom import StaticRisk, hinge_groups, joint_group_bounds
from ergorl.sim import humanoid as H
from ergorl.sim import standing as ST
from ergorl.sim.tables import FREE_JOINT_NQ, HINGE_QPOS, JOINT_NAMES
from ergorl.static_optimisation.files import StaticOffsets, load_offsets, write_offsets
from ergorl.static_optimisation.optimise import (
    UPPER_BODY, OptimisationSettings, interpolate, keyframes_of, optimise_clip,
)
from ergorl.static_optimisation.stage import clip_seed

SPEC = F.FeatureSpec(window_frames=32, stride=8, coupling=1, control_dt_s=1 / 30, tail_threshold=0.8,
                     lumbar_action_limit_n=3400.0, lumbar_limit_n=6400.0)
GROUPS = {"abdomen": 0.15, "neck": 0.15, "shoulder": 0.2, "elbow": 0.2, "hip": 0.15, "knee": 0.2, "ankle": 0.1}
UPPER = np.isin(np.array(hinge_groups(list(GROUPS), JOINT_NAMES)), UPPER_BODY)
BOUNDS = joint_group_bounds(GROUPS, JOINT_NAMES) * UPPER


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> mujoco.MjModel:
    xml = H.write_humanoid_xml(ST.synthetic_subject(1.7, 70.0, "neutral"), tmp_path_factory.mktemp("so") / "s.xml")
    return mujoco.MjModel.from_xml_path(str(xml))


def worker() -> np.ndarray:
    return F.subject_vector({"stature_m": 1.7, "mass_kg": 70.0, "bmi": 24.0, "strength_index": 1.0,
                             "rom_trunk_flexion_deg": 80.0, "rom_shoulder_flexion_deg": 180.0,
                             "rom_knee_flexion_deg": 135.0, "age_years": 40.0, "gender": "male"})


def stooping_clip(model: mujoco.MjModel, frames: int = 33) -> np.ndarray:
    """Trunk flexion deepening from 15 to 30 degrees, arms reaching forward (balanced: the centre
    of gravity stays over the feet)."""
    out = np.tile(ST.stand_qpos(model), (frames, 1))
    for t, depth in enumerate(np.linspace(15.0, 30.0, frames)):
        for joint, degrees in (("abdomen_y", depth), ("right_shoulder_y", -60.0), ("left_shoulder_y", -60.0)):
            out[t, FREE_JOINT_NQ + JOINT_NAMES.index(joint)] = np.radians(degrees)
    return out


@pytest.fixture(scope="module")
def result(model):
    static = StaticRisk(model, worker(), 12.0, SPEC)
    settings = OptimisationSettings(keyframe_stride=16, rounds=3, samples=16)
    qpos = stooping_clip(model)
    return optimise_clip(static, qpos, np.ones(len(qpos), dtype=bool), BOUNDS, settings, np.random.default_rng(0)), static, qpos


def test_keyframes_cover_the_clip():
    assert list(keyframes_of(33, 16)) == [0, 16, 32]
    assert list(keyframes_of(30, 16)) == [0, 16, 29]
    assert list(keyframes_of(1, 16)) == [0]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=8), st.integers(1, 12))
def test_interpolation_passes_the_keys_and_never_leaves_their_range(values, stride):
    frames = (len(values) - 1) * stride + 1
    keys = np.arange(len(values)) * stride
    column = np.array(values)[:, None]
    out = interpolate(keys, column, frames)
    assert out.shape == (frames, 1)
    np.testing.assert_allclose(out[keys, 0], values, atol=1e-12)
    assert out.min() >= min(values) - 1e-12 and out.max() <= max(values) + 1e-12  # PCHIP: no overshoot


def test_the_static_risk_goes_down_inside_the_box(result):
    clip, static, qpos = result
    assert clip.offsets.shape == (len(qpos), len(JOINT_NAMES)) and clip.offsets.dtype == np.float32
    assert not clip.optimised[0] and np.all(clip.offsets[0] == 0)  # the episode starts on the reference
    assert clip.optimised[1:].all()
    assert np.all(clip.optimised_risk <= clip.reference_risk + 1e-9)
    assert clip.optimised_risk[1:].mean() < 0.97 * clip.reference_risk[1:].mean()  # at least 3 % lower (measured 4 %)
    assert np.all(np.abs(clip.offsets) <= BOUNDS + 1e-6)  # every frame inside the box
    assert np.all(clip.offsets[:, ~UPPER] == 0)  # the legs keep the reference


def test_the_chosen_postures_hold_the_load_and_stay_balanced(result):
    clip, static, qpos = result
    for k in np.flatnonzero(clip.optimised):
        frame = clip.keyframes[k]
        posture = qpos[frame].copy()
        posture[HINGE_QPOS] += clip.offsets[frame]
        reference = static.planted(qpos[frame], np.zeros((1, len(JOINT_NAMES))))
        scores = static.score(static.planted(posture, np.zeros((1, len(JOINT_NAMES)))),
                              static.hand_positions(reference[0]))
        assert scores.hand_error_m[0] <= 0.05 + 1e-6
        assert scores.balance_margin_m[0] >= 0.0
        assert scores.fused[0] == pytest.approx(clip.optimised_risk[k], abs=1e-6)


def test_a_clip_seed_depends_on_the_clip_and_the_master_seed_only():
    a = clip_seed(0, "clip_a").generate_state(2)
    assert np.array_equal(a, clip_seed(0, "clip_a").generate_state(2))
    assert not np.array_equal(a, clip_seed(0, "clip_b").generate_state(2))
    assert not np.array_equal(a, clip_seed(1, "clip_a").generate_state(2))


def test_settings_refuse_unknown_keys():
    with pytest.raises(ConfigError, match="unknown keys"):
        OptimisationSettings.from_config({"keyframes": 3})
    assert OptimisationSettings.from_config({"categories": ["crouch"]}).categories == ("crouch",)


def test_the_offsets_file_round_trips_and_names_what_is_missing(tmp_path):
    offsets = {"b": np.full((4, 28), 0.01, dtype=np.float32), "a": np.zeros((3, 28), dtype=np.float32)}
    path = tmp_path / "offsets.npz"
    write_offsets(path, offsets, JOINT_NAMES, BOUNDS)
    loaded = load_offsets(path)
    assert set(loaded.offsets) == {"a", "b"} and np.array_equal(loaded.of("b"), offsets["b"])
    with pytest.raises(DataFormatError, match="no clip 'c'"):
        loaded.of("c")
    loaded.check(JOINT_NAMES, joint_group_bounds(GROUPS, JOINT_NAMES))
    with pytest.raises(ConfigError, match="bound_scale"):
        loaded.check(JOINT_NAMES, 0.5 * BOUNDS)
    with pytest.raises(DataFormatError, match="hinge order"):
        loaded.check(tuple(reversed(JOINT_NAMES)))
    with pytest.raises(DataFormatError, match="static_optimisation"):
        load_offsets(tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(DataFormatError, match="bad.npz"):
        load_offsets(tmp_path / "bad.npz")


def test_a_wider_box_than_the_policys_is_refused():
    so = StaticOffsets({}, tuple(JOINT_NAMES), 2.0 * BOUNDS)
    with pytest.raises(ConfigError, match="wider"):
        so.check(JOINT_NAMES, BOUNDS)
