"""BABEL loader quirks and feat_p resolution."""

from __future__ import annotations

import pytest

from conftest import babel_entry, babel_label
from ergorl.data.babel import feat_p_candidates, load_babel, load_babel_file, resolve_feat_p, stageii_name
from ergorl.errors import DataFormatError


def test_quirks_unsorted_overlapping_end_past_dur_null_frame_ann(write_babel):
    entries = {
        "7692": babel_entry(7692, "CMU/CMU/141/141_05_poses.npz", 3.83, frame_labels=[
            babel_label(["hop"], "hop right", 2, 3),
            babel_label(["stand"], "stand", 3, 3.834),  # end_t > dur
            babel_label(["hop"], "hop left", 1, 2),
            babel_label(["stand"], "stand", 0, 1),
            babel_label(["transition"], "transition", 0.9, 1.1),  # overlaps
            babel_label(None, "unlabelled", 1.5, 1.6),  # act_cat may be null
        ]),
        "12": babel_entry(12, "CMU/CMU/02/02_01_poses.npz", 5.0,
                          seq_labels=[babel_label(["walk", "turn"], "walk and turn")]),
    }
    path = write_babel(entries)
    seqs, failures = load_babel_file(path, "train")
    assert failures == []
    by_sid = {s.sid: s for s in seqs}
    hop = by_sid["7692"]
    assert hop.frame_level and hop.split == "train"
    assert [lab.start_t for lab in hop.labels] == sorted(lab.start_t for lab in hop.labels)
    assert max(lab.end_t for lab in hop.labels) == pytest.approx(3.83)
    assert any(lab.act_cat == () for lab in hop.labels)
    walk = by_sid["12"]
    assert not walk.frame_level
    assert len(walk.labels) == 1 and (walk.labels[0].start_t, walk.labels[0].end_t) == (0.0, 5.0)
    assert walk.labels[0].act_cat == ("walk", "turn")


def test_malformed_entry_is_reported_not_fatal(write_babel):
    path = write_babel({"1": {"feat_p": "a/a/b/c_poses.npz"},  # no dur
                        "2": babel_entry(2, "a/a/b/d_poses.npz", 2.0)})
    seqs, failures = load_babel_file(path, "train")
    assert [s.sid for s in seqs] == ["2"]
    assert failures[0][0] == "1" and "sequence 1" in failures[0][1] and str(path) in failures[0][1]


def test_bad_files(tmp_path, write_babel):
    with pytest.raises(DataFormatError, match="BABEL directory not found"):
        load_babel(tmp_path / "nowhere")
    (tmp_path / "babel").mkdir()
    with pytest.raises(DataFormatError, match="train.json: BABEL file not found"):
        load_babel(tmp_path / "babel")
    bad = tmp_path / "babel" / "train.json"
    bad.write_text("{not json")
    with pytest.raises(DataFormatError, match="not valid JSON"):
        load_babel_file(bad, "train")
    bad.write_text("[1, 2]")
    with pytest.raises(DataFormatError, match="dict keyed by sequence id"):
        load_babel_file(bad, "train")


def test_stageii_names():
    assert stageii_name("A1 - Stand_poses.npz") == "A1_-_Stand_stageii.npz"


def test_candidates_cover_doubled_renamed_and_smplx_names():
    cands = [str(c) for c in feat_p_candidates("BioMotionLab_NTroje/BioMotionLab_NTroje/rub001/0001_treadmill_norm_poses.npz")]
    assert cands[0] == "BioMotionLab_NTroje/BioMotionLab_NTroje/rub001/0001_treadmill_norm_poses.npz"
    assert "BMLrub/rub001/0001_treadmill_norm_stageii.npz" in cands
    assert "BMLrub/BMLrub/rub001/0001_treadmill_norm_poses.npz" in cands
    assert len(cands) == len(set(cands))


@pytest.mark.parametrize("stored", [
    "ACCAD/ACCAD/Female1General_c3d/A1 - Stand_poses.npz",
    "ACCAD/Female1General_c3d/A1 - Stand_poses.npz",
    "ACCAD/Female1General_c3d/A1_-_Stand_stageii.npz",
])
def test_resolve_feat_p(tmp_path, stored):
    target = tmp_path / stored
    target.parent.mkdir(parents=True)
    target.write_bytes(b"")
    assert resolve_feat_p("ACCAD/ACCAD/Female1General_c3d/A1 - Stand_poses.npz", tmp_path) == target


def test_resolve_renamed_dataset(tmp_path):
    target = tmp_path / "DFaust/DFaust/50002/50002_jumping_jacks_poses.npz"
    target.parent.mkdir(parents=True)
    target.write_bytes(b"")
    assert resolve_feat_p("DFaust_67/DFaust_67/50002/50002_jumping_jacks_poses.npz", tmp_path) == target
    assert resolve_feat_p("DFaust_67/DFaust_67/50002/missing_poses.npz", tmp_path) is None
