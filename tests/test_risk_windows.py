"""The risk-window dataset: physics rollouts of references with random residuals."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from ergorl.risk.features import N_FEATURES
from ergorl.risk.features import FeatureSpec
from ergorl.risk.windows import WindowSettings, build_windows, collection_limits, smooth_residuals
from ergorl.sim import humanoid as H
from ergorl.sim.executor import reference_key_positions
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings

SETTINGS = WindowSettings(episodes_per_clip=3, episode_steps=28, residual_scale_rad=0.1, residual_knot_s=0.25)
SPEC = FeatureSpec(window_frames=16, stride=4, coupling=1, control_dt_s=1 / 30, tail_threshold=0.8,
                   lumbar_action_limit_n=3400.0, lumbar_limit_n=6400.0)


def stoop_reference(model, frames: int = 240) -> dict[str, np.ndarray]:
    """Stand, bend the trunk 50 deg forward over 2 s, hold, come back up."""
    qpos = np.tile(H.stand_qpos(model), (frames, 1))
    t = np.arange(frames) / 30.0
    bend = np.radians(50.0) * np.clip(np.minimum(t - 1.0, 7.0 - t) / 2.0, 0.0, 1.0)
    qpos[:, 7 + H.JOINT_NAMES.index("abdomen_y")] = bend
    qvel = np.zeros((frames, model.nv))
    qvel[:, 6:] = np.gradient(qpos[:, 7:], axis=0) * 30.0
    return {"qpos": qpos, "qvel": qvel, "key_positions": reference_key_positions(model, qpos)}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("windows")
    subject = H.synthetic_subject(1.7, 70.0, "female")
    subject.update(subject_id="S1", bmi=70.0 / 1.7**2)
    xml = H.write_humanoid_xml(subject, d / "humanoids" / "S1.xml")
    model = __import__("mujoco").MjModel.from_xml_path(str(xml))
    rows = []
    for clip, split in (("c_train", "train"), ("c_val", "val")):
        np.savez(d / f"{clip}.npz", **stoop_reference(model))
        rows.append({"clip_id": clip, "subject_id": "S1", "category": "stoop_bend", "split": split,
                     "path": str(d / f"{clip}.npz")})
    rows.append({"clip_id": "c_broken", "subject_id": "S1", "category": "stoop_bend", "split": "train",
                 "path": str(d / "missing.npz")})
    index, subjects = pd.DataFrame(rows), pd.DataFrame([subject])
    settings = SceneSettings(payload_mode="range", payload_kg=(2.0, 4.0))
    summary = build_windows(index, subjects, d / "humanoids", d / "w.npz", SETTINGS, SPEC, settings, SafetyLimits(), seed=3)
    again = build_windows(index, subjects, d / "humanoids", d / "w2.npz", SETTINGS, SPEC, settings, SafetyLimits(), seed=3)
    return d, summary, again


def test_windows_have_features_targets_and_splits(dataset):
    d, summary, _ = dataset
    w = np.load(d / "w.npz")
    n = len(w["rule_risk"])
    assert w["X"].shape == (n, N_FEATURES) and n == summary["windows"] > 0 and np.isfinite(w["X"]).all()
    assert set(w["split"]) == {"train", "val"} and set(w["clip_id"]) == {"c_train", "c_val"}
    assert np.all((w["rule_risk"] >= 1) & (w["rule_risk"] <= 15)) and np.all((w["rule_u"] >= 0) & (w["rule_u"] <= 1))
    assert w["payload_kg"].min() >= 2.0 and w["payload_kg"].max() <= 4.0
    assert len(w["feature_names"]) == N_FEATURES
    # at most (28 - 16) / 4 + 1 = 4 windows per episode, 3 episodes per clip
    assert n <= 2 * 3 * 4


def test_a_broken_clip_is_listed_not_fatal(dataset):
    _, summary, _ = dataset
    assert len(summary["clips_failed"]) == 1 and summary["clips_failed"][0].startswith("c_broken")


def test_same_seed_same_windows(dataset):
    d, _, _ = dataset
    a, b = np.load(d / "w.npz"), np.load(d / "w2.npz")
    assert np.array_equal(a["X"], b["X"]) and np.array_equal(a["rule_risk"], b["rule_risk"])


def test_targets_agree_with_the_discrete_reba_of_the_last_frame(dataset):
    d, _, _ = dataset
    w = np.load(d / "w.npz")
    names = list(w["feature_names"])
    assert np.array_equal(w["X"][:, names.index("reba_last")], w["rule_reba"])
    assert np.all(w["rule_risk"] >= 1.0)
    # graded and exact REBA differ by less than a point in most windows; the fused target adds the
    # worker's lumbar and strength terms on top (float32 features: to 1e-4)
    graded = w["X"][:, names.index("reba_graded_last")]
    assert np.mean(np.abs(graded - w["rule_reba"]) < 1.0) > 0.8
    terms = graded + w["X"][:, names.index("lumbar_term_last")] + w["X"][:, names.index("strength_term_last")]
    assert np.allclose(w["rule_risk"], np.clip(terms, 1.0, 15.0), atol=1e-4)
    assert np.all(w["X"][:, names.index("lumbar_term_last")] >= 0) and np.all(w["rule_risk"] >= graded - 1e-4)
    trunk = w["X"][:, names.index("trunk_flexion_last")]
    assert trunk.max() > 20.0  # the episodes reach the bent part of the reference


def test_residuals_are_smooth_and_bounded():
    rng = np.random.default_rng(0)
    r = smooth_residuals(rng, 120, 28, 0.25, 0.25)
    assert r.shape == (120, 28) and np.abs(r).max() <= 0.5 + 1e-12
    assert np.abs(np.diff(r, axis=0)).max() < 0.2  # no step larger than a few degrees per control step
    assert not smooth_residuals(rng, 10, 3, 0.0, 0.25).any()


def test_collection_keeps_overloaded_and_off_balance_states():
    limits = collection_limits(SafetyLimits())
    assert limits.lumbar_limit_n > 1e9 and limits.com_outside_grace_s > 1e9
    assert limits.fall_pelvis_height_m == SafetyLimits().fall_pelvis_height_m
    assert math.isfinite(limits.lumbar_limit_n)


def test_settings_are_checked():
    with pytest.raises(ValueError, match="episode_steps"):
        build_windows(pd.DataFrame(), pd.DataFrame({"subject_id": []}), ".", "w.npz", WindowSettings(episode_steps=8),
                      SPEC, SceneSettings(), SafetyLimits(), 0)
    cfg = {"window_frames": 32, "coupling": 1, "split_by": "clip", "val_subject_fraction": 0.25,
           "windows": {"episodes_per_clip": 2, "episode_steps": 40, "stride": 8, "residual_scale_rad": 0.2,
                       "residual_knot_s": 0.3}}
    assert WindowSettings.from_config(cfg) == WindowSettings(2, 40, 0.2, 0.3, "clip", 0.25)


def test_window_ends_follow_the_stride():
    from ergorl.risk.windows import window_ends

    assert window_ends(48, 32, 8) == [31, 39, 47]
    assert window_ends(45, 32, 8) == [31, 39]
    assert window_ends(20, 32, 8) == []


def test_subjects_missing_from_the_table_are_named(tmp_path):
    index = pd.DataFrame([{"clip_id": "c", "subject_id": "ghost", "category": "reach", "split": "train", "path": "x"}])
    subjects = pd.DataFrame([{"subject_id": "S1", "stature_m": 1.7}])
    with pytest.raises(ValueError, match="ghost"):
        build_windows(index, subjects, tmp_path, tmp_path / "w.npz", SETTINGS, SPEC, SceneSettings(), SafetyLimits(), 0)


def test_subject_split_holds_out_whole_workers():
    from ergorl.risk.windows import assign_split

    subjects = np.array(["a", "a", "b", "c", "c", "d"])
    clip_split = np.array(["train", "val", "train", "train", "val", "train"])
    assert assign_split(clip_split, subjects, "clip", 0.25, 0).tolist() == clip_split.tolist()
    split = assign_split(clip_split, subjects, "subject", 0.25, 0)
    val_subjects = set(subjects[split == "val"])
    assert len(val_subjects) == 1 and not val_subjects & set(subjects[split == "train"])
    assert assign_split(clip_split, subjects, "subject", 0.25, 0).tolist() == split.tolist()  # seeded
    with pytest.raises(ValueError, match="two subjects"):
        assign_split(clip_split[:2], subjects[:2], "subject", 0.5, 0)
    with pytest.raises(ValueError, match="split_by"):
        WindowSettings(split_by="random")


def test_new_workers_are_left_out_of_the_windows(dataset, tmp_path):
    """A held-out worker's clip (split new_workers) is never rolled out: here its subject is not
    even in the subject table, which would fail the collection if it were."""
    d, summary, _ = dataset
    index = pd.DataFrame([{"clip_id": c, "subject_id": "S1", "category": "stoop_bend", "split": split,
                           "path": str(d / f"{c}.npz")} for c, split in (("c_train", "train"), ("c_val", "val"))]
                         + [{"clip_id": "c_new", "subject_id": "N1", "category": "stoop_bend", "split": "new_workers",
                             "path": str(d / "c_train.npz")}])
    subject = H.synthetic_subject(1.7, 70.0, "female")
    subject.update(subject_id="S1", bmi=70.0 / 1.7**2)
    settings = SceneSettings(payload_mode="range", payload_kg=(2.0, 4.0))
    left_out = build_windows(index, pd.DataFrame([subject]), d / "humanoids", tmp_path / "w.npz", SETTINGS, SPEC,
                             settings, SafetyLimits(), seed=3)
    assert left_out["new_worker_clips_left_out"] == 1 and summary["new_worker_clips_left_out"] == 0
    w, before = np.load(tmp_path / "w.npz"), np.load(d / "w.npz")
    assert "c_new" not in set(w["clip_id"]) and set(w["split"]) == {"train", "val"}
    np.testing.assert_array_equal(w["X"], before["X"])  # the seen workers' windows are unchanged
