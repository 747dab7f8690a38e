"""Offscreen rendering of the humanoid (Mesa EGL backend, no GPU)."""

from __future__ import annotations

import mujoco
import numpy as np

from ergorl.sim.humanoid import build_humanoid
from ergorl.sim.standing import stand_qpos
from ergorl.sim.tables import FREE_JOINT_NQ, JOINT_NAMES
from ergorl.sim.render import render_states


def test_render_standing_and_bent_bodies_differ():
    model = build_humanoid(None).compile()
    standing = stand_qpos(model)
    bent = standing.copy()
    bent[FREE_JOINT_NQ + JOINT_NAMES.index("abdomen_y")] = 1.0  # trunk flexion
    images = render_states(model, [standing, bent], width=160, height=200)
    assert images[0].shape == (200, 160, 3) and images[0].dtype == np.uint8
    assert images[0].std() > 10  # not a blank frame
    assert np.abs(images[0].astype(int) - images[1].astype(int)).mean() > 1.0
    assert isinstance(model, mujoco.MjModel)
