"""SMPL joints through smplx.SMPL on the embedded model, and body-model errors."""

from __future__ import annotations

import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from ergorl.smpl.skeleton import JOINT_INDEX as J
from ergorl.smpl.model import SmplBodyModels, canonical_to_zup
from ergorl.smpl.motion import BodyMotion
from ergorl.errors import BodyModelError, DataFormatError


def motion(n=4, root=(np.pi / 2, 0, 0), betas=None, gender="male"):
    return BodyMotion(root_orient=np.tile(root, (n, 1)), pose_body=np.zeros((n, 63)), trans=np.zeros((n, 3)),
                      betas=np.zeros(16) if betas is None else betas, gender=gender, fps=30.0, source=Path("x"),
                      flavour="smplh")


def test_standing_amass_pose_is_z_up(smpl_dir):
    joints = SmplBodyModels(smpl_dir).joints(motion())
    assert joints.shape == (4, 24, 3)
    head, ankle = joints[0, J["head"]], joints[0, J["left_ankle"]]
    assert head[2] - ankle[2] > 1.2  # z is up in AMASS's world
    assert abs(head[1] - ankle[1]) < 0.15


def test_trans_moves_every_joint(smpl_dir):
    models = SmplBodyModels(smpl_dir)
    m = motion()
    m.trans[:] = [1.0, -2.0, 0.5]
    np.testing.assert_allclose(models.joints(m) - models.joints(motion()), np.broadcast_to([1.0, -2.0, 0.5], (4, 24, 3)), atol=1e-5)


def test_sixteen_betas_change_the_skeleton(smpl_dir):
    models = SmplBodyModels(smpl_dir)
    assert models.get("neutral").num_betas == 16
    tall, short = np.zeros(16), np.zeros(16)
    tall[0], short[0] = 2.0, -2.0
    height = lambda b: np.ptp(models.rest_body(b, "neutral").joints[:, 1])  # noqa: E731
    assert height(tall) - height(short) > 0.15
    last = np.zeros(16)
    last[15] = 3.0
    assert not np.allclose(models.rest_body(last, "neutral").vertices, models.rest_body(np.zeros(16), "neutral").vertices)


def test_canonical_to_zup_faces_plus_x():
    # canonical: y up, facing +z, left +x  ->  z up, facing +x, left +y
    np.testing.assert_allclose(canonical_to_zup(np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]])), np.eye(3)[[2, 0, 1]])


def test_gendered_file_missing_falls_back_to_neutral(smpl_dir, tmp_path, caplog):
    shutil.copy(smpl_dir / "SMPL_NEUTRAL.pkl", tmp_path / "SMPL_NEUTRAL.pkl")
    models = SmplBodyModels(tmp_path)
    assert models.model_file("female").name == "SMPL_NEUTRAL.pkl"
    assert "SMPL_FEMALE.pkl not found" in caplog.text


def test_missing_directory_says_what_to_put_there(tmp_path):
    with pytest.raises(BodyModelError, match="SMPL_NEUTRAL.pkl.*smpl.is.tue.mpg.de"):
        SmplBodyModels(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BodyModelError, match="SMPL_NEUTRAL.pkl not found"):
        SmplBodyModels(tmp_path / "empty")


def test_unreadable_pickle(tmp_path):
    (tmp_path / "SMPL_NEUTRAL.pkl").write_bytes(b"not a pickle")
    with pytest.raises(DataFormatError, match="SMPL_NEUTRAL.pkl: not a usable SMPL model pickle"):
        SmplBodyModels(tmp_path).get("neutral")


def test_pickle_missing_a_key(tmp_path, smpl_dir):
    with open(smpl_dir / "SMPL_NEUTRAL.pkl", "rb") as f:
        data = pickle.load(f)
    del data["J_regressor"]
    with open(tmp_path / "SMPL_NEUTRAL.pkl", "wb") as f:
        pickle.dump(data, f)
    with pytest.raises(DataFormatError, match="J_regressor"):
        SmplBodyModels(tmp_path).get("neutral")


def test_chumpy_pickle_names_the_fix(tmp_path):
    # A pickle that references a module that is not installed, as original SMPL files do with chumpy.
    (tmp_path / "SMPL_NEUTRAL.pkl").write_bytes(b"\x80\x02cchumpy.ch\nCh\nq\x00)\x81q\x01.")
    with pytest.raises(DataFormatError, match="clean_ch.py"):
        SmplBodyModels(tmp_path).get("neutral")


def test_joints_and_rest_body_do_not_depend_on_torch_threads(smpl_dir):
    """Reruns must be bit-identical whatever --cores / the rule's threads are: the forward pass
    (a multi-threaded float32 GEMM rounded differently with 1 and 2 threads) runs pinned."""
    import torch

    rng = np.random.default_rng(0)
    n = 600  # two chunks (512 + 88 frames)
    moving = BodyMotion(root_orient=rng.normal(0.0, 0.8, (n, 3)), pose_body=rng.normal(0.0, 0.4, (n, 63)),
                        trans=rng.normal(0.0, 1.0, (n, 3)), betas=rng.normal(0.0, 1.0, 16), gender="male", fps=30.0,
                        source=Path("x"), flavour="smplh")
    previous = torch.get_num_threads()
    results = {}
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            models = SmplBodyModels(smpl_dir)  # a fresh model: the first call as in a workflow job
            rest = models.rest_body(moving.betas, "female")
            results[threads] = (models.joints(moving), rest.joints, rest.vertices)
            assert torch.get_num_threads() == threads  # the caller's setting is restored
    finally:
        torch.set_num_threads(previous)
    for one, two in zip(results[1], results[2]):
        np.testing.assert_array_equal(one, two)


def test_a_sequence_gives_the_same_joints_first_or_after_others(smpl_dir):
    rng = np.random.default_rng(1)
    n = 90
    seq = BodyMotion(root_orient=rng.normal(0.0, 0.8, (n, 3)), pose_body=rng.normal(0.0, 0.4, (n, 63)),
                     trans=rng.normal(0.0, 1.0, (n, 3)), betas=rng.normal(0.0, 1.0, 16), gender="male", fps=30.0,
                     source=Path("x"), flavour="smplh")
    first = SmplBodyModels(smpl_dir).joints(seq)
    later = SmplBodyModels(smpl_dir)
    later.joints(motion(n=700, betas=rng.normal(0.0, 1.0, 16)))
    later.rest_body(np.zeros(16), "male")
    np.testing.assert_array_equal(first, later.joints(seq))
