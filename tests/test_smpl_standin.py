"""SMPL stand-in: loads in the real smplx.SMPL, and its skeleton, shape space and skinning behave."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import smplx
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from ergorl.embedded import smpl_standin as standin
from ergorl.embedded.standin_mesh import NUM_VERTICES
from ergorl.embedded.standin_shapes import rest_joints, skeleton_joints
from ergorl.embedded.standin_skeleton import PELVIS_POSITION
from ergorl.smpl.skeleton import SMPL_JOINT_NAMES, SMPL_PARENTS

N_BETAS = 16
EXPECTED_KEYS = {"v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f"}
J = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}
LEFT_RIGHT = [(J[n], J["right_" + n[5:]]) for n in SMPL_JOINT_NAMES if n.startswith("left_")]


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("smpl")
    standin.write_smpl_standin(out)
    return out


@pytest.fixture(scope="module")
def raw(model_dir):
    """The pickled dicts, read the way smplx reads them."""
    out = {}
    for gender in standin.GENDERS:
        with open(model_dir / standin.model_filename(gender), "rb") as f:
            out[gender] = pickle.load(f, encoding="latin1")
    return out


@pytest.fixture(scope="module")
def models(model_dir):
    return {g: smplx.SMPL(model_path=str(model_dir), gender=g, num_betas=N_BETAS).eval() for g in standin.GENDERS}


@torch.no_grad()
def run(model, betas=None, body_pose=None):
    """smplx forward pass on a batch of betas (B, 16); returns (joints, vertices) as numpy."""
    betas = np.zeros((1, N_BETAS)) if betas is None else np.atleast_2d(betas)
    b = betas.shape[0]
    pose = np.zeros((b, 69)) if body_pose is None else body_pose
    out = model(
        betas=torch.as_tensor(betas, dtype=torch.float32),
        body_pose=torch.as_tensor(pose, dtype=torch.float32),
        global_orient=torch.zeros(b, 3), transl=torch.zeros(b, 3),
    )
    return out.joints.numpy().astype(np.float64), out.vertices.numpy().astype(np.float64)


def unit_beta(k: int, value: float = 1.0) -> np.ndarray:
    b = np.zeros(N_BETAS)
    b[k] = value
    return b


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """(..., 23) lengths of the bones joint-parent."""
    parents = list(SMPL_PARENTS[1:])
    return np.linalg.norm(joints[..., 1:24, :] - joints[..., parents, :], axis=-1)


def stature(vertices: np.ndarray) -> np.ndarray:
    return np.ptp(vertices[..., 1], axis=-1)


# ----------------------------------------------------------------------------- file format


def test_smplx_loads_every_gender_and_runs_a_batch(models):
    rng = np.random.default_rng(1)
    batch = 3
    for model in models.values():
        assert model.num_betas == N_BETAS
        joints, vertices = run(model, rng.uniform(-2, 2, (batch, N_BETAS)), rng.uniform(-0.5, 0.5, (batch, 69)))
        assert joints.shape == (batch, 45, 3) and vertices.shape == (batch, NUM_VERTICES, 3)
        assert np.isfinite(vertices).all()


def test_pickle_is_plain_numpy_in_the_smpl_layout(raw):
    for model in raw.values():
        assert set(model) == EXPECTED_KEYS
        assert all(type(v) is np.ndarray for v in model.values())
        assert model["v_template"].shape == (6890, 3)
        assert model["shapedirs"].shape == (6890, 3, standin.SHAPE_SPACE_DIM)
        assert model["posedirs"].shape == (6890, 3, 207)
        assert model["J_regressor"].shape == (24, 6890)
        assert model["weights"].shape == (6890, 24)
        kintree = model["kintree_table"]
        assert kintree.shape == (2, 24) and kintree[0, 0] == 4294967295
        assert tuple(kintree[0, 1:]) == SMPL_PARENTS[1:]
        np.testing.assert_array_equal(kintree[1], np.arange(24))
        faces = model["f"]
        assert faces.ndim == 2 and faces.shape[1] == 3 and np.issubdtype(faces.dtype, np.integer)
        assert faces.min() == 0 and faces.max() == 6889
        assert (faces[:, 0] != faces[:, 1]).all() and (faces[:, 1] != faces[:, 2]).all() and (faces[:, 0] != faces[:, 2]).all()


def test_weights_and_regressor_rows(raw):
    for model in raw.values():
        weights, regressor = model["weights"], model["J_regressor"]
        assert (weights >= 0).all() and np.allclose(weights.sum(1), 1.0, atol=1e-9)
        assert (regressor >= 0).all() and np.allclose(regressor.sum(1), 1.0, atol=1e-9)
        assert ((regressor > 0).sum(1) >= 8).all()  # each joint: a ring of vertices


def test_faces_point_away_from_the_skeleton(raw):
    model = raw["neutral"]
    v, f = model["v_template"], model["f"].astype(np.int64)
    tri = v[f]
    centroid = tri.mean(1)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    joints = rest_joints()
    start, end = joints[list(SMPL_PARENTS[1:])], joints[1:]
    axis = end - start
    t = np.clip(np.einsum("fbc,bc->fb", centroid[:, None] - start, axis) / (axis**2).sum(1), 0.0, 1.0)
    closest = start + t[..., None] * axis  # (F, 23, 3) nearest point on each bone
    nearest = closest[np.arange(len(f)), np.linalg.norm(centroid[:, None] - closest, axis=2).argmin(1)]
    outward = np.einsum("fc,fc->f", normal, centroid - nearest) > 0
    assert outward.mean() > 0.9


def test_write_is_deterministic_and_seed_only_varies_the_surface(tmp_path):
    first = standin.write_smpl_standin(tmp_path / "a", genders=("neutral",), seed=3)[0]
    second = standin.write_smpl_standin(tmp_path / "b", genders=("neutral",), seed=3)[0]
    assert first.read_bytes() == second.read_bytes()
    a, b = standin.build_standin_model("neutral", 3), standin.build_standin_model("neutral", 4)
    assert not np.array_equal(a["v_template"], b["v_template"])
    np.testing.assert_allclose(a["J_regressor"] @ a["v_template"], b["J_regressor"] @ b["v_template"], atol=1e-12)


def test_unknown_gender_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="gender"):
        standin.write_smpl_standin(tmp_path, genders=("robot",))


# ----------------------------------------------------------------------------- rest body


def test_zero_shape_reproduces_the_designed_skeleton(models):
    for gender, model in models.items():
        joints, _ = run(model)
        np.testing.assert_allclose(joints[0, :24], rest_joints(gender), atol=1e-5)
        np.testing.assert_allclose(joints[0, 0], PELVIS_POSITION, atol=1e-5)
    rest = rest_joints()
    for left, right in LEFT_RIGHT:
        np.testing.assert_allclose(rest[left] * (-1, 1, 1) + (2 * rest[0, 0], 0, 0), rest[right], atol=1e-12)
    assert rest[J["left_shoulder"], 0] > rest[J["left_collar"], 0] > rest[0, 0]  # T-pose, left = +x
    assert rest[J["left_wrist"], 1] > rest[J["spine3"], 1]  # arms out, not down
    assert rest[J["left_foot"], 2] > rest[J["left_ankle"], 2]  # feet point forward (+z)


def test_stature_by_gender(models):
    heights = {g: stature(run(m)[1])[0] for g, m in models.items()}
    assert heights["neutral"] == pytest.approx(1.70, abs=0.02)
    assert heights["male"] > heights["neutral"] > heights["female"]
    assert heights["male"] / heights["neutral"] == pytest.approx(1.04, abs=0.01)
    assert heights["female"] / heights["neutral"] == pytest.approx(0.96, abs=0.01)
    feet = run(models["neutral"])[1][0, :, 1].min()
    assert feet == pytest.approx(-1.2, abs=0.03)


def test_landmark_vertices_land_on_the_right_body_parts(models):
    joints, _ = run(models["neutral"])
    j = joints[0]
    nose, reye, leye, rear, lear = j[24:29]
    head = j[J["head"]]
    assert nose[2] > head[2] + 0.05 and abs(nose[0] - head[0]) < 0.01
    assert leye[0] > head[0] > reye[0] and lear[0] > leye[0] and rear[0] < reye[0]
    l_big, l_small, l_heel, r_big, r_small, r_heel = j[29:35]
    for big, small, heel, side in ((l_big, l_small, l_heel, "left"), (r_big, r_small, r_heel, "right")):
        ankle = j[J[side + "_ankle"]]
        assert big[2] > ankle[2] + 0.1 and small[2] > ankle[2] + 0.1 and heel[2] < ankle[2]
        assert max(big[1], small[1], heel[1]) < ankle[1] - 0.05
    tips = j[35:45]
    assert (tips[:5, 0] > j[J["left_wrist"], 0]).all() and (tips[5:, 0] < j[J["right_wrist"], 0]).all()


# ----------------------------------------------------------------------------- shape space


def test_regressor_tracks_the_designed_skeleton_under_shape(raw):
    rng = np.random.default_rng(2)
    for gender, model in raw.items():
        for betas in rng.uniform(-3, 3, (4, N_BETAS)):
            shaped = model["v_template"] + model["shapedirs"][:, :, :N_BETAS].astype(np.float64) @ betas
            np.testing.assert_allclose(model["J_regressor"] @ shaped,
                                       skeleton_joints(gender, betas), atol=1e-6)


def test_beta0_is_stature(models):
    joints, vertices = run(models["neutral"], np.stack([unit_beta(0, v) for v in (-2.0, 0.0, 2.0)]))
    skeleton_height = joints[:, J["head"], 1] - joints[:, [J["left_ankle"], J["right_ankle"]], 1].mean(1)
    assert skeleton_height[2] > skeleton_height[1] > skeleton_height[0]
    np.testing.assert_allclose(skeleton_height[2] - skeleton_height[1], skeleton_height[1] - skeleton_height[0], rtol=1e-3)
    per_unit = (stature(vertices[2]) - stature(vertices[0])) / 4.0
    assert 0.05 < per_unit < 0.07


def test_beta1_is_girth_not_stature(models, raw):
    model = models["neutral"]
    _, vertices = run(model, np.stack([unit_beta(1, -2.0), unit_beta(1, 2.0)]))
    rest = raw["neutral"]["v_template"]
    spine1 = rest_joints()[J["spine1"]]
    waist = (np.abs(rest[:, 1] - spine1[1]) < 0.03) & (np.abs(rest[:, 0] - spine1[0]) < 0.25)
    waist_change = np.ptp(vertices[1, waist, 0]) - np.ptp(vertices[0, waist, 0])
    stature_change = stature(vertices[1]) - stature(vertices[0])
    assert waist_change > 0.04 and waist_change > 5 * abs(stature_change)
    np.testing.assert_allclose(bone_lengths(run(model, unit_beta(1, 2.0))[0][0]),
                               bone_lengths(run(model)[0][0]), atol=1e-5)


def test_beta2_is_leg_length_relative_to_trunk(models):
    joints, _ = run(models["neutral"], np.stack([unit_beta(2, -2.0), unit_beta(2, 2.0)]))
    leg = np.linalg.norm(joints[:, J["left_hip"]] - joints[:, J["left_ankle"]], axis=1)
    trunk = np.linalg.norm(joints[:, J["pelvis"]] - joints[:, J["neck"]], axis=1)
    assert leg[1] - leg[0] > 0.05
    assert leg[1] / trunk[1] > 1.1 * leg[0] / trunk[0]


def local_sizes(model: dict, betas: np.ndarray, gender: str = "neutral") -> np.ndarray:
    """Bone lengths plus every vertex's distance to its most-weighted joint (girth and tips)."""
    vertices = model["v_template"] + model["shapedirs"][:, :, :N_BETAS].astype(np.float64) @ betas
    joints = skeleton_joints(gender, betas)
    owner = model["weights"].argmax(1)
    return np.concatenate([bone_lengths(joints), np.linalg.norm(vertices - joints[owner], axis=1)])


def test_every_meaningful_component_changes_the_body_linearly(raw):
    model = raw["neutral"]
    zero = local_sizes(model, np.zeros(N_BETAS))
    for k in range(N_BETAS):
        change = local_sizes(model, unit_beta(k)) - zero
        assert np.abs(change).max() > 1e-3, f"beta {k} changes nothing measurable"
        rest = skeleton_joints("neutral")
        np.testing.assert_allclose(skeleton_joints("neutral", unit_beta(k, 2.0)) - rest,
                                   2.0 * (skeleton_joints("neutral", unit_beta(k)) - rest), atol=1e-12)
    rms = np.sqrt((model["shapedirs"][:, :, :N_BETAS] ** 2).sum(1).mean(0))
    assert rms[6:].max() < rms[:6].min()  # betas 6..15 are the smaller, mixed variations


def test_components_beyond_16_are_inert(raw, model_dir):
    for model in raw.values():
        assert not model["shapedirs"][:, :, N_BETAS:].any()
    full = smplx.SMPL(model_path=str(model_dir), gender="neutral", num_betas=standin.SHAPE_SPACE_DIM)
    assert full.num_betas == standin.SHAPE_SPACE_DIM
    betas = np.zeros((1, standin.SHAPE_SPACE_DIM))
    betas[0, N_BETAS:] = np.random.default_rng(3).uniform(-3, 3, standin.SHAPE_SPACE_DIM - N_BETAS)
    with torch.no_grad():
        shaped = full(betas=torch.as_tensor(betas, dtype=torch.float32)).vertices.numpy()
        rest = full(betas=torch.zeros(1, standin.SHAPE_SPACE_DIM)).vertices.numpy()
    np.testing.assert_array_equal(shaped, rest)


def test_extreme_betas_give_plausible_humans(raw):
    model = raw["neutral"]
    corners = np.random.default_rng(4).choice([-3.0, 3.0], (48, N_BETAS))
    vertices = model["v_template"][None] + np.einsum("vck,bk->bvc", model["shapedirs"][:, :, :N_BETAS], corners)
    heights = stature(vertices)
    assert heights.min() > 1.40 and heights.max() < 2.00
    for betas in corners[:8]:
        assert (bone_lengths(skeleton_joints("neutral", betas)) > 0.03).all()
        assert (local_sizes(model, betas)[23:] > 0.0).all()
    single = np.stack([unit_beta(0, -3.0), unit_beta(0, 3.0)])
    lo, hi = stature(model["v_template"][None] + np.einsum("vck,bk->bvc", model["shapedirs"][:, :, :N_BETAS], single))
    assert 1.45 < lo < 1.60 and 1.80 < hi < 1.95


@pytest.fixture(scope="module")
def mirror_index(raw):
    """For each vertex, the index of its mirror image across the body's sagittal plane."""
    rest = raw["neutral"]["v_template"]
    mirrored = rest * (-1, 1, 1) + (2 * PELVIS_POSITION[0], 0, 0)
    distance, index = cKDTree(rest).query(mirrored)
    assert distance.max() < 1e-9
    return index


@settings(max_examples=8, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=N_BETAS, max_size=N_BETAS))
def test_left_right_symmetry_for_any_shape(models, mirror_index, betas):
    joints, vertices = run(models["neutral"], np.array(betas))
    lengths = bone_lengths(joints[0])
    for left, right in LEFT_RIGHT:
        assert lengths[left - 1] == pytest.approx(lengths[right - 1], abs=1e-5)
    plane_x = joints[0, 0, 0]
    mirrored = vertices[0] * (-1, 1, 1) + (2 * plane_x, 0, 0)
    np.testing.assert_allclose(vertices[0, mirror_index], mirrored, atol=1e-5)


# ----------------------------------------------------------------------------- skinning


def test_knee_flexion_swings_the_shank_about_the_knee(models):
    model = models["neutral"]
    pose = np.zeros((1, 69))
    pose[0, 3 * (J["left_knee"] - 1)] = np.pi / 2  # 90 degrees about +x: the shank swings backwards
    rest_joints, rest_vertices = run(model)
    posed_joints, posed_vertices = run(model, body_pose=pose)
    shank = model.lbs_weights.numpy()[:, J["left_knee"]] > 0.99
    assert shank.sum() > 50
    knee = rest_joints[0, J["left_knee"]]
    np.testing.assert_allclose(posed_joints[0, J["left_knee"]], knee, atol=1e-6)
    before = rest_vertices[0, shank].mean(0) - knee
    after = posed_vertices[0, shank].mean(0) - knee
    quarter_turn = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    np.testing.assert_allclose(after, quarter_turn @ before, atol=1e-5)
    assert after[2] < -0.2  # behind the knee
    right_shank = model.lbs_weights.numpy()[:, J["right_knee"]] > 0.99
    np.testing.assert_allclose(posed_vertices[0, right_shank], rest_vertices[0, right_shank], atol=1e-6)
