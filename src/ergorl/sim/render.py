"""Offscreen rendering of humanoid states with MuJoCo's renderer.

Needs an OpenGL backend: set ``MUJOCO_GL=egl`` (Mesa's EGL works without a GPU; Debian packages
libegl1, libegl-mesa0, libgl1-mesa-dri) before mujoco is imported; the workflow does this.

Pixels where nothing was drawn (depth at the far clipping plane: the empty space above the
floor's horizon) get a light vertical gradient backdrop instead of black, and an optional
:class:`Ruler` (a vertical pole of alternating bands standing on the floor next to the body)
gives the image a scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ergorl.sim.arena import FLOOR_GEOM

FLOOR_RGBA = (0.85, 0.85, 0.82, 1.0)
BODY_RGBA = (0.35, 0.55, 0.85, 1.0)
HEADLIGHT_AMBIENT = (0.45, 0.45, 0.45)
HEADLIGHT_DIFFUSE = (0.7, 0.7, 0.7)
BACKDROP_TOP = (0.97, 0.97, 0.99)
BACKDROP_BOTTOM = (0.80, 0.84, 0.90)
FAR_FRACTION = 0.98  # depth beyond this share of the far plane counts as background
RULER_RGBA = ((0.1, 0.1, 0.1, 1.0), (0.98, 0.98, 0.98, 1.0))


@dataclass(frozen=True)
class Ruler:
    """A vertical scale pole on the floor, ``offset_m`` to the image's right of the camera's
    look-at point (negative: to the left), ``length_m`` tall in bands of ``band_m``."""

    length_m: float = 1.0
    band_m: float = 0.25
    offset_m: float = -0.75
    width_m: float = 0.03


def backdrop_gradient(height: int, width: int, top: tuple[float, float, float] = BACKDROP_TOP,
                      bottom: tuple[float, float, float] = BACKDROP_BOTTOM) -> np.ndarray:
    """(height, width, 3) uint8 image fading from ``top`` to ``bottom`` (RGB in [0, 1])."""
    w = np.linspace(0.0, 1.0, height)[:, None, None]
    rows = (1 - w) * np.asarray(top)[None, None] + w * np.asarray(bottom)[None, None]
    return np.broadcast_to(np.round(255 * rows).astype(np.uint8), (height, width, 3)).copy()


def add_ruler(scene: mujoco.MjvScene, camera: mujoco.MjvCamera, ruler: Ruler) -> None:
    """Append the ruler's bands to ``scene`` (after ``update_scene``), beside ``camera.lookat``."""
    az = np.deg2rad(camera.azimuth)
    right = np.array([np.sin(az), -np.cos(az), 0.0])  # the image's horizontal, on the floor
    base = np.array([camera.lookat[0], camera.lookat[1], 0.0]) + ruler.offset_m * right
    n_bands = int(round(ruler.length_m / ruler.band_m))
    for k in range(n_bands):
        if scene.ngeom >= scene.maxgeom:
            return
        centre = base + [0.0, 0.0, (k + 0.5) * ruler.band_m]
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                            np.array([ruler.width_m / 2, ruler.width_m / 2, ruler.band_m / 2]), centre,
                            np.eye(3).ravel(), np.asarray(RULER_RGBA[k % 2], dtype=np.float32))
        scene.ngeom += 1


def render_states(model: mujoco.MjModel, states: list[np.ndarray], width: int = 480, height: int = 640,
                  azimuth: float = 150.0, elevation: float = -12.0, distance: float = 3.2,
                  backdrop: bool = True, ruler: Ruler | None = None, lookat_height_m: float = 0.8) -> list[np.ndarray]:
    """RGB images (H, W, 3) of ``model`` at each qpos in ``states``, camera aimed above the pelvis
    (``lookat_height_m`` above the floor)
    (``azimuth`` 90 degrees more than the body's heading gives a side view, body facing right);
    ``backdrop``: a gradient instead of black where nothing is drawn; ``ruler``: a scale pole."""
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
    far_m = model.vis.map.zfar * model.stat.extent
    background = backdrop_gradient(height, width) if backdrop else None
    images = []
    with mujoco.Renderer(model, height, width) as renderer:
        for qpos in states:
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            camera.lookat[:] = [data.qpos[0], data.qpos[1], lookat_height_m]
            renderer.update_scene(data, camera)
            if ruler is not None:
                add_ruler(renderer.scene, camera, ruler)
            image = renderer.render().copy()
            if background is not None:
                renderer.enable_depth_rendering()
                empty = renderer.render() >= FAR_FRACTION * far_m
                renderer.disable_depth_rendering()
                image[empty] = background[empty]
            images.append(image)
    return images
