"""Offscreen rendering of the humanoid (Mesa EGL backend, no GPU)."""

from __future__ import annotations

import mujoco
import numpy as np

from ergorl.sim.humanoid import build_humanoid
from ergorl.sim.render import BACKDROP_BOTTOM, BACKDROP_TOP, Ruler, backdrop_gradient, render_states
from ergorl.sim.standing import stand_qpos
from ergorl.sim.tables import FREE_JOINT_NQ, JOINT_NAMES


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


def test_backdrop_replaces_the_black_sky_and_the_ruler_is_drawn():
    model = build_humanoid(None).compile()
    standing = stand_qpos(model)
    plain, = render_states(model, [standing], width=120, height=160, backdrop=False, elevation=-5.0)
    shown, = render_states(model, [standing], width=120, height=160, elevation=-5.0)
    assert (plain[0] == 0).all()  # top row: nothing drawn, black
    assert np.abs(shown[0].astype(int) - np.round(255 * np.array(BACKDROP_TOP))).max() <= 1
    assert (shown[80:] == plain[80:]).all()  # below the horizon (floor within 15 m, the body) untouched
    ruled, = render_states(model, [standing], width=120, height=160, elevation=-5.0, ruler=Ruler(offset_m=-0.6))
    assert np.abs(ruled.astype(int) - shown.astype(int)).sum(-1).astype(bool).sum() > 50  # the pole's pixels


def test_backdrop_gradient_runs_top_to_bottom():
    image = backdrop_gradient(5, 3)
    assert image.shape == (5, 3, 3) and image.dtype == np.uint8
    assert image[0, 0].tolist() == np.round(255 * np.array(BACKDROP_TOP)).astype(int).tolist()
    assert image[-1, 2].tolist() == np.round(255 * np.array(BACKDROP_BOTTOM)).astype(int).tolist()
