"""The embedded stand-in dataset: real formats and BABEL quirks, read back by the real loaders."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pandas as pd
import pytest

from ergorl.data.amass import load_amass
from ergorl.data.babel import load_babel, resolve_feat_p
from ergorl.data.selection import categories_from_config, select_windows
from ergorl.embedded.dataset import (
    DEFAULT_ACTIVITY_COUNTS, DISTRACTORS, EmbeddedSettings, sample_subjects, write_embedded_dataset,
)
from ergorl.embedded.motions import ACTIVITIES
from ergorl.errors import ConfigError

ALL_ONCE = {activity: 1 for activity in ACTIVITIES}  # crouch_walk too (0 in the default repertoire)
SETTINGS = EmbeddedSettings(n_subjects=5, activities=ALL_ONCE, duration_s=(8.5, 9.0),
                            source_fps=(120.0, 59.94, 250.0), smplx_fraction=0.4)


@pytest.fixture(scope="module")
def embedded(smpl_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("embedded")
    manifest = write_embedded_dataset(root / "amass", root / "babel", root / "overrides.tsv", root / "manifest.tsv",
                                      root / "demo_loads.tsv", smpl_dir, SETTINGS, seed=3)
    return root, manifest


def test_every_babel_entry_resolves_and_loads(embedded):
    root, manifest = embedded
    sequences, failures = load_babel(root / "babel")
    assert failures == []
    by_sid = {s.sid: s for s in sequences}
    assert set(manifest.sid.astype(str)) <= set(by_sid)
    for row in manifest.itertuples():
        path = resolve_feat_p(by_sid[str(row.sid)].feat_p, root / "amass")
        assert path is not None and path.relative_to(root / "amass").as_posix() == row.stored_path
        motion = load_amass(path)
        assert motion.flavour == row.flavour and motion.fps == pytest.approx(row.fps)
        assert motion.n_frames == row.n_frames
    ghost = [s for s in sequences if s.sid not in set(manifest.sid.astype(str))]
    assert len(ghost) == 1 and resolve_feat_p(ghost[0].feat_p, root / "amass") is None


def test_both_flavours_rates_and_renamed_folder(embedded):
    root, manifest = embedded
    assert set(manifest.flavour) == {"smplh", "smplx"}
    assert set(manifest.fps) == {120.0, 59.94, 250.0}
    assert (root / "amass" / "BMLrub").is_dir() and not (root / "amass" / "BioMotionLab_NTroje").exists()
    smplx = manifest[manifest.flavour == "smplx"].stored_path.iloc[0]
    assert smplx.endswith("_stageii.npz") and " " not in smplx
    with np.load(root / "amass" / smplx, allow_pickle=True) as raw:
        assert raw["poses"].shape[1] == 165 and isinstance(raw["markers_latent_vids"].item(), dict)


def test_babel_quirks_are_present(embedded):
    root, _ = embedded
    entries = {**json.loads((root / "babel/train.json").read_text()), **json.loads((root / "babel/val.json").read_text())}
    assert all(isinstance(sid, str) for sid in entries)
    assert any(e["frame_ann"] is None for e in entries.values())
    frame_level = [e for e in entries.values() if e["frame_ann"]]
    assert any(max(lab["end_t"] for lab in e["frame_ann"]["labels"]) > e["dur"] for e in frame_level)
    unsorted = [e for e in frame_level if [lab["start_t"] for lab in e["frame_ann"]["labels"]]
                != sorted(lab["start_t"] for lab in e["frame_ann"]["labels"])]
    assert unsorted
    assert any(lab["act_cat"] == ["transition"] for e in frame_level for lab in e["frame_ann"]["labels"])
    assert all(isinstance(lab["act_cat"], list) for e in frame_level for lab in e["frame_ann"]["labels"])


def test_subjects_are_diverse(embedded, smpl_dir):
    root, manifest = embedded
    overrides = pd.read_csv(root / "overrides.tsv", sep="\t")
    assert len(overrides) == SETTINGS.n_subjects and overrides.subject_id.is_unique
    assert overrides.mass_kg.max() - overrides.mass_kg.min() > 10
    habits = manifest.groupby("subject_id").lift_strategy.first()
    assert habits.max() - habits.min() > 0.3
    assert set(manifest.activity) - set(DISTRACTORS) == set(ACTIVITIES)
    per_subject = manifest[~manifest.activity.isin(DISTRACTORS)].groupby("subject_id").activity.value_counts()
    assert (per_subject == 1).all()
    betas = np.stack([s.betas for s in sample_subjects(12, np.random.default_rng(0))])
    assert betas[:, 0].std() > 0.8 and betas[:, 1].std() > 0.6


def test_same_seed_same_files(embedded, smpl_dir, tmp_path):
    root, manifest = embedded
    again = write_embedded_dataset(tmp_path / "amass", tmp_path / "babel", tmp_path / "o.tsv", tmp_path / "m.tsv",
                                   tmp_path / "l.tsv", smpl_dir, SETTINGS, seed=3)
    pd.testing.assert_frame_equal(manifest, again)
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    assert digest(root / "babel/train.json") == digest(tmp_path / "babel/train.json")
    first = manifest.stored_path.iloc[0]
    with np.load(root / "amass" / first) as a, np.load(tmp_path / "amass" / first) as b:
        np.testing.assert_array_equal(a["poses"], b["poses"])


def test_task_sequences_carry_a_demonstration_load(embedded):
    root, manifest = embedded
    loads = pd.read_csv(root / "demo_loads.tsv", sep="\t")
    assert list(loads.columns) == ["feat_p", "demo_load_kg"] and len(loads) == len(manifest)
    tasks = ~manifest.activity.isin(["wave", "jump", "sit_down"])
    assert manifest.loc[tasks, "demo_load_kg"].between(*SETTINGS.demo_load_kg).all()
    assert (manifest.loc[~tasks, "demo_load_kg"] == 0).all()
    assert manifest.loc[tasks, "demo_load_kg"].nunique() > 1


def test_activity_counts_come_from_config(smpl_dir, tmp_path):
    settings = EmbeddedSettings(n_subjects=1, activities={"twist_lift": 2, "floor_work": 1}, duration_s=(8.5, 9.0),
                                distractors_per_subject=0)
    manifest = write_embedded_dataset(tmp_path / "amass", tmp_path / "babel", tmp_path / "o.tsv", tmp_path / "m.tsv",
                                      tmp_path / "l.tsv", smpl_dir, settings, seed=1)
    assert sorted(manifest.activity) == ["floor_work", "twist_lift", "twist_lift"]
    assert DEFAULT_ACTIVITY_COUNTS["crouch_walk"] == 0 and sum(DEFAULT_ACTIVITY_COUNTS.values()) == 7
    with pytest.raises(ConfigError, match="embedded.activities.*'lunge'"):
        EmbeddedSettings(activities={"lunge": 1})
    with pytest.raises(ConfigError, match="every count is 0"):
        EmbeddedSettings(activities={"stoop_pick": 0})


# The workflow's default categories (config/config.yaml selection.categories).
CATEGORIES = categories_from_config({
    "stoop_bend": {"act_cat": ["bend", "lean", "bow", "touch ground", "take/pick something up", "lift something"],
                   "labels": ["stoop", "bend over", "pick up"]},
    "crouch": {"act_cat": ["crouch", "squat", "kneel"], "labels": ["crouch", "squat"]},
    "reach": {"act_cat": [], "labels": ["reach"]},
    "overhead": {"act_cat": [], "labels": ["overhead", "above head", "raise arms"]},
    "turning_locomotion": {"act_cat": ["walk", "turn", "step"], "labels": ["walk", "turn"],
                           "must_include": {"act_cat": ["turn"], "labels": ["turn"]}},
})
EXPECTED_CATEGORY = {"stoop_pick": "stoop_bend", "twist_lift": "stoop_bend", "squat_pick": "crouch",
                     "floor_work": "crouch", "crouch_walk": "crouch", "forward_reach": "reach",
                     "overhead_work": "overhead", "walk_turn": "turning_locomotion"}


def test_activities_are_selected_into_their_categories_and_distractors_are_not(embedded):
    root, manifest = embedded
    sequences, failures = load_babel(root / "babel")
    assert not [f for f in failures if f[0] != "999999"]
    activity = dict(zip(manifest.feat_p, manifest.activity))
    found: dict[str, set[str]] = {}
    for seq in sequences:
        if seq.feat_p not in activity:
            continue  # the entry whose AMASS file is missing on purpose
        windows = select_windows(seq.labels, CATEGORIES, int(seq.dur * 30), 30.0, 240, 60, 0.5)
        found.setdefault(activity[seq.feat_p], set()).update(w.category for w in windows)
    for name, category in EXPECTED_CATEGORY.items():
        assert found.get(name) == {category}, (name, found.get(name))
    for name in DISTRACTORS:
        assert not found.get(name), (name, found.get(name))
