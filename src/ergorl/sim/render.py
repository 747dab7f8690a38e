"""Offscreen rendering of humanoid states with MuJoCo's renderer.

Needs an OpenGL backend: set ``MUJOCO_GL=egl`` (Mesa's EGL works without a GPU; Debian packages
libegl1, libegl-mesa0, libgl1-mesa-dri) before mujoco is imported; the workflow does this.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ergorl.sim.arena import FLOOR_GEOM

FLOOR_RGBA = (0.85, 0.85, 0.82, 1.0)
BODY_RGBA = (0.35, 0.55, 0.85, 1.0)
HEADLIGHT_AMBIENT = (0.45, 0.45, 0.45)
HEADLIGHT_DIFFUSE = (0.7, 0.7, 0.7)


def render_states(model: mujoco.MjModel, states: list[np.ndarray], width: int = 480, height: int = 640,
                  azimuth: float = 150.0, elevation: float = -12.0, distance: float = 3.2) -> list[np.ndarray]:
    """RGB images (H, W, 3) of ``model`` at each qpos in ``states``, camera aimed at the pelvis."""
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    model.vis.headlight.ambient[:] = HEADLIGHT_AMBIENT
    model.vis.headlight.diffuse[:] = HEADLIGHT_DIFFUSE
    model.geom_rgba[:] = BODY_RGBA
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
    if floor >= 0:
        model.geom_rgba[floor] = FLOOR_RGBA
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.azimuth, camera.elevation, camera.distance = azimuth, elevation, distance
    images = []
    with mujoco.Renderer(model, height, width) as renderer:
        for qpos in states:
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            camera.lookat[:] = [data.qpos[0], data.qpos[1], 0.8]
            renderer.update_scene(data, camera)
            images.append(renderer.render().copy())
    return images
