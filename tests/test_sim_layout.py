"""One definition each: the free-joint layout, key sites, hands, box corners and episode seeds agree
with the compiled model and with the code they replaced."""

from __future__ import annotations

import zlib

import mujoco
import numpy as np

from ergorl.sim import rollouts, tables as T
from ergorl.sim.humanoid import build_humanoid
from ergorl.sim.seeding import episode_seed
from ergorl.sim.standing import stand_qpos


def test_free_joint_layout_matches_the_model():
    model = build_humanoid(None).compile()
    root = model.joint(T.ROOT_JOINT)
    assert root.type == mujoco.mjtJoint.mjJNT_FREE and root.qposadr == 0 and root.dofadr == 0
    assert model.body(int(root.bodyid[0])).name == T.ROOT_BODY
    hinges = [model.joint(name) for name in T.JOINT_NAMES]
    assert [int(j.qposadr[0]) for j in hinges] == list(range(T.FREE_JOINT_NQ, model.nq))
    assert [int(j.dofadr[0]) for j in hinges] == list(range(T.FREE_JOINT_NV, model.nv))
    qpos, qvel = np.arange(model.nq), np.arange(model.nv)
    assert list(qpos[T.ROOT_POS]) == [0, 1, 2] and list(qpos[T.ROOT_XY]) == [0, 1] and qpos[T.ROOT_Z] == 2
    assert list(qpos[T.ROOT_QUAT]) == [3, 4, 5, 6] and len(qpos[T.HINGE_QPOS]) == len(T.JOINT_NAMES)
    assert list(qvel[T.ROOT_QVEL]) == list(range(6)) and len(qvel[T.HINGE_QVEL]) == len(T.JOINT_NAMES)
    standing = stand_qpos(model)
    assert tuple(standing[T.ROOT_QUAT]) == (1.0, 0.0, 0.0, 0.0) and not standing[T.HINGE_QPOS].any()


def test_key_sites_hands_and_feet():
    model = build_humanoid(None).compile()
    assert T.KEY_SITES == (*T.HAND_BODIES, *T.FOOT_BODIES, T.HEAD_SITE)
    assert dict(T.KEY_SITE_INDEX) == {name: i for i, name in enumerate(T.KEY_SITES)}
    data = mujoco.MjData(model)
    data.qpos[:] = stand_qpos(model)
    mujoco.mj_kinematics(model, data)
    for name in (*T.HAND_BODIES, *T.FOOT_BODIES):  # key sites sit at the origins of their bodies
        np.testing.assert_allclose(data.site_xpos[model.site(name).id], data.xpos[model.body(name).id], atol=1e-12)
    assert model.site(T.L5S1_SITE).bodyid == model.body("torso").id


def test_box_corners():
    half = np.array([0.1, 0.05, 0.02])
    corners = T.box_corners(half)
    assert corners.shape == (8, 3) and {tuple(c) for c in np.abs(corners)} == {tuple(half)}
    bottom = T.box_corners(half, bottom_only=True)
    np.testing.assert_array_equal(bottom, [[-0.1, -0.05, -0.02], [-0.1, 0.05, -0.02], [0.1, -0.05, -0.02],
                                           [0.1, 0.05, -0.02]])  # the footprint order of the executor's soles
    np.testing.assert_array_equal(bottom, corners[corners[:, 2] < 0])


def test_episode_seed_is_the_one_rollouts_and_windows_use():
    seq = episode_seed(11, "clip_a", 3)
    assert seq.entropy == [11, zlib.crc32(b"clip_a"), 3]
    assert rollouts.episode_seed is episode_seed
    a = np.random.default_rng(episode_seed(11, "clip_a", 3)).random(4)
    np.testing.assert_array_equal(a, np.random.default_rng(np.random.SeedSequence([11, zlib.crc32(b"clip_a"), 3])).random(4))
    assert not np.array_equal(a, np.random.default_rng(episode_seed(11, "clip_b", 3)).random(4))
