"""AMASS loader: both flavours, their quirks, and every bad-input case."""

from __future__ import annotations

import numpy as np
import pytest

from ergorl.data.amass import load_amass
from ergorl.errors import DataFormatError


def test_smplh_file_loads(write_amass):
    path = write_amass(flavour="smplh", n=300, fps=120.0, gender="female")
    m = load_amass(path)
    assert m.flavour == "smplh" and m.gender == "female" and m.fps == 120.0
    assert m.root_orient.shape == (300, 3) and m.pose_body.shape == (300, 63) and m.trans.shape == (300, 3)
    assert m.betas.shape == (16,)
    assert m.extras["dmpls"].shape == (300, 8)
    with np.load(path) as raw:
        assert raw["poses"].shape == (300, 156)
        assert raw["gender"].shape == () and raw["mocap_framerate"].shape == ()
        np.testing.assert_array_equal(raw["poses"][:, 3:66], m.pose_body)


def test_smplx_file_loads_without_unpickling(write_amass):
    path = write_amass(name="S1_walk_stageii.npz", flavour="smplx", n=120, fps=59.94)
    with np.load(path, allow_pickle=True) as raw:
        assert raw["poses"].shape == (120, 165)
        assert "mocap_frame_rate" in raw and "mocap_framerate" not in raw
        assert str(raw["surface_model_type"]) == "smplx"
        assert isinstance(raw["markers_latent_vids"].item(), dict)
    m = load_amass(path)
    assert m.flavour == "smplx" and m.fps == pytest.approx(59.94)
    with np.load(path, allow_pickle=True) as raw:
        np.testing.assert_array_equal(raw["pose_body"], m.pose_body)
        np.testing.assert_array_equal(raw["root_orient"], m.root_orient)


def test_bytes_gender_is_decoded(tmp_path):
    path = tmp_path / "b_poses.npz"
    np.savez(path, poses=np.zeros((5, 156)), trans=np.zeros((5, 3)), betas=np.zeros(16),
             gender=np.array(b"male"), mocap_framerate=np.array(60))
    assert load_amass(path).gender == "male"


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=True) as raw:
        arrays = {k: raw[k] for k in raw.files}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"trans": None}, "missing key 'trans'"),
        ({"betas": None}, "missing key 'betas'"),
        ({"gender": None}, "missing key 'gender'"),
        ({"poses": None}, "missing key 'poses'"),
        ({"mocap_framerate": None}, "missing frame rate"),
        ({"mocap_framerate": np.array(0.0)}, "not a positive frame rate"),
        ({"mocap_framerate": np.array(np.nan)}, "not a positive frame rate"),
        ({"mocap_framerate": np.array("fast")}, "not a number"),
        ({"gender": np.array("robot")}, "unknown gender"),
        ({"poses": np.zeros((10, 150))}, "'poses' has shape (10, 150)"),
        ({"trans": np.zeros((9, 3))}, "'trans' has shape (9, 3)"),
        ({"poses": np.zeros((0, 156)), "trans": np.zeros((0, 3))}, "zero frames"),
    ],
)
def test_bad_files_name_file_and_problem(write_amass, changes, message):
    path = _rewrite(write_amass(n=10), **changes)
    with pytest.raises(DataFormatError) as err:
        load_amass(path)
    assert message in str(err.value)
    assert str(path) in str(err.value)


def test_nan_frames_are_reported(write_amass):
    path = write_amass(n=10)
    with np.load(path) as raw:
        poses = raw["poses"].copy()
    poses[4, 7] = np.nan
    _rewrite(path, poses=poses)
    with pytest.raises(DataFormatError, match=r"'poses' contains NaN or inf \(first bad frames \[4\]\)"):
        load_amass(path)


def test_smplx_declared_type_must_match_width(write_amass):
    path = _rewrite(write_amass(name="x_stageii.npz", flavour="smplx", n=10), poses=np.zeros((10, 156)))
    with pytest.raises(DataFormatError, match="expected"):
        load_amass(path)


def test_unreadable_and_missing_files(tmp_path):
    bad = tmp_path / "broken_poses.npz"
    bad.write_bytes(b"this is not a zip archive")
    with pytest.raises(DataFormatError, match="not an .npz archive") as error:
        load_amass(bad)
    assert "pickle" not in str(error.value)  # numpy's fallback message for non-zip files
    truncated = tmp_path / "truncated_poses.npz"
    np.savez(truncated, trans=np.zeros((4, 3)))
    truncated.write_bytes(truncated.read_bytes()[:-30])  # zip signature, broken directory
    with pytest.raises(DataFormatError, match="not a readable .npz archive|not an .npz archive"):
        load_amass(truncated)
    with pytest.raises(DataFormatError, match="file not found"):
        load_amass(tmp_path / "absent_poses.npz")
