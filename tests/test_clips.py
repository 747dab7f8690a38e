"""Rule-level behaviour of build_clips: selection, joints, skipped records, fatal-only-when-empty."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from conftest import babel_entry, babel_label, smooth_motion
from ergorl.data.amass import save_amass
from ergorl.data.babel import subject_id_from_feat_p
from ergorl.data.clips import ClipSettings, build_clips, load_clip
from ergorl.errors import DataFormatError
from ergorl.outputs import PerClipOutputs
from ergorl.errors import ErgoRLError

CATEGORIES = yaml.safe_load(open("config/config.yaml"))["selection"]["categories"]
INDEX_COLUMNS = {"clip_id", "subject_id", "category", "source", "split", "start_frame", "n_frames", "fps", "path"}


def _write(root, rel, n, fps, flavour="smplh", seed=0):
    m = smooth_motion(n, fps, seed)
    return save_amass(root / rel, m["root_orient"], m["pose_body"], m["trans"], np.zeros(16), "female", fps, flavour)


@pytest.fixture
def dataset(tmp_path, write_babel):
    root = tmp_path / "amass"
    _write(root, "DS/DS/s1/bend 01_poses.npz", 1200, 120.0)  # 10 s at 120 Hz
    _write(root, "DS/s2/squat_01_stageii.npz", 599, 59.94, flavour="smplx")  # ~10 s at 59.94 Hz
    _write(root, "DS/DS/s3/broken_poses.npz", 300, 60.0)
    (root / "DS/DS/s3/broken_poses.npz").write_bytes(b"garbage")
    _write(root, "DS/DS/s3/sit_poses.npz", 600, 60.0)
    entries = {
        "1": babel_entry(1, "DS/DS/s1/bend 01_poses.npz", 10.0, frame_labels=[
            babel_label(["stand"], "stand", 0, 0.5), babel_label(["bend"], "bend over", 0.5, 10.004)]),
        "2": babel_entry(2, "DS/DS/s2/squat_01_poses.npz", 9.99, seq_labels=[babel_label(["squat"], "squat down")]),
        "3": babel_entry(3, "DS/DS/s3/broken_poses.npz", 5.0, frame_labels=[babel_label(["bend"], "bend", 0, 5)]),
        "4": babel_entry(4, "DS/DS/s9/absent_poses.npz", 9.0, frame_labels=[babel_label(["bend"], "bend", 0, 9)]),
        "5": babel_entry(5, "DS/DS/s3/sit_poses.npz", 10.0, frame_labels=[babel_label(["sit"], "sit down", 0, 10)]),
        "6": {"dur": 3.0},  # malformed: no feat_p
    }
    write_babel(entries, "train", tmp_path / "babel")
    write_babel({}, "val", tmp_path / "babel")
    return tmp_path


def test_build_clips_selects_and_skips(dataset, smpl_dir):
    out = dataset / "clips"
    index = build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(out), CATEGORIES, ClipSettings(stride_frames=30))
    assert INDEX_COLUMNS <= set(index.columns)
    assert set(index.category) == {"stoop_bend", "crouch"}
    assert (index.n_frames == 240).all() and (index.fps == 30).all()
    assert set(index.flavour) == {"smplh", "smplx"}
    assert set(index.subject_id) == {"DS_s1", "DS_s2"}
    assert index.clip_id.is_unique
    reloaded = pd.read_parquet(out / "index.parquet")
    pd.testing.assert_frame_equal(reloaded, index)
    skipped = pd.read_csv(out / "skipped.tsv", sep="\t", dtype=str)
    stages = dict(zip(skipped.sid, skipped.stage))
    assert stages == {"3": "load", "4": "resolve", "6": "babel"}
    assert "broken_poses.npz" in skipped.set_index("sid").loc["3", "reason"]
    clip = load_clip(index.path.iloc[0])
    assert clip.joints.shape == (240, 24, 3) and clip.pose_body.shape == (240, 63)
    assert clip.frame_actions.shape == (240,)


def test_demonstration_loads_reach_the_index(dataset, smpl_dir):
    loads = dataset / "loads.tsv"
    loads.write_text("feat_p\tdemo_load_kg\nDS/DS/s1/bend 01_poses.npz\t12.5\n")
    index = build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(dataset / "c2"), CATEGORIES,
                        ClipSettings(stride_frames=30), demo_loads_tsv=loads)
    by_subject = index.groupby("subject_id").demo_load_kg.first()
    assert by_subject["DS_s1"] == 12.5 and np.isnan(by_subject["DS_s2"])  # not listed: unknown
    assert np.isnan(build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(dataset / "c3"),
                                CATEGORIES, ClipSettings(stride_frames=30)).demo_load_kg).all()
    (dataset / "bad.tsv").write_text("feat_p\tload\nx\t1\n")
    with pytest.raises(DataFormatError, match="missing columns"):
        build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(dataset / "c4"), CATEGORIES,
                    ClipSettings(), demo_loads_tsv=dataset / "bad.tsv")


def test_held_out_workers_get_the_new_workers_split(dataset, smpl_dir):
    from ergorl.data.workers import NEW_WORKERS, HeldoutWorkers
    from ergorl.errors import ConfigError

    index = build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(dataset / "h1"), CATEGORIES,
                        ClipSettings(stride_frames=30), heldout=HeldoutWorkers(("DS_s2",)))
    assert set(index.loc[index.subject_id == "DS_s2", "split"]) == {NEW_WORKERS}
    assert set(index.loc[index.subject_id == "DS_s1", "split"]) == {"train"}
    assert set(index.babel_split) == {"train"}  # the BABEL split is kept
    pd.testing.assert_frame_equal(pd.read_parquet(dataset / "h1" / "index.parquet"), index)
    auto = build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(dataset / "h2"), CATEGORIES,
                       ClipSettings(stride_frames=30), heldout=HeldoutWorkers(), seed=0)
    assert auto.groupby("subject_id").split.first().tolist().count(NEW_WORKERS) == 1  # a quarter of 2, at least one
    with pytest.raises(ConfigError, match="DS_s7"):
        build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(dataset / "h3"), CATEGORIES,
                    ClipSettings(stride_frames=30), heldout=HeldoutWorkers(("DS_s7",)))


def test_clip_joints_follow_the_motion(dataset, smpl_dir):
    index = build_clips(dataset / "amass", dataset / "babel", smpl_dir, PerClipOutputs.under(dataset / "clips"), CATEGORIES, ClipSettings())
    clip = load_clip(index.path.iloc[0])
    # the pelvis joint moves with the root translation (z-up world): same displacement
    np.testing.assert_allclose(np.diff(clip.joints[:, 0], axis=0), np.diff(clip.trans, axis=0), atol=1e-5)


def test_nothing_valid_is_fatal(tmp_path, write_babel, smpl_dir):
    write_babel({"4": babel_entry(4, "DS/DS/s9/absent_poses.npz", 9.0)}, "train", tmp_path / "babel")
    write_babel({}, "val", tmp_path / "babel")
    (tmp_path / "amass").mkdir()
    with pytest.raises(ErgoRLError, match="no valid clip"):
        build_clips(tmp_path / "amass", tmp_path / "babel", smpl_dir, PerClipOutputs.under(tmp_path / "clips"), CATEGORIES, ClipSettings())
    assert (tmp_path / "clips" / "skipped.tsv").is_file()


def test_subject_id_from_feat_p():
    assert subject_id_from_feat_p("CMU/CMU/141/141_05_poses.npz") == "CMU_141"
    assert subject_id_from_feat_p("ACCAD/ACCAD/Female1General_c3d/A1 - Stand_poses.npz") == "ACCAD_Female1General_c3d"
