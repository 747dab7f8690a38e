"""The arena: the floor, the physics options and the composition of walker + arena (+ scene).

The walker (:mod:`ergorl.sim.walker`) carries only the humanoid's bodies, joints, actuators and
sites; everything about the world it stands in lives here: ``timestep`` 1/120 s
(:data:`ergorl.rates.PHYSICS_TIMESTEP_S`), ``implicitfast``, gravity, ``invdiscrete`` (mj_inverse
consistent with the implicit integrator, humanoid.md section 5) and the ``floor`` plane (condim 3,
friction 1 as the Isaac Lab ground). :func:`compose` puts a walker into an arena (a copy of the
walker spec with the arena's options and floor added), the same model, element for element, as
the single spec built before the split; a scene
(:class:`ergorl.sim.scenes.Scene`) then adds its static geoms with :func:`add_scene`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco

from ergorl.rates import PHYSICS_TIMESTEP_S
from ergorl.sim.tables import CONDIM, Vec3

FLOOR_GEOM = "floor"
GRAVITY: Vec3 = (0.0, 0.0, -9.81)
FLOOR_FRICTION: Vec3 = (1.0, 0.005, 0.0001)  # Isaac Lab ground: static/dynamic friction 1.0
FLOOR_SIZE: Vec3 = (0.0, 0.0, 0.05)  # infinite plane; 0.05 = grid spacing of its rendering
FLOOR_RGBA = (0.8, 0.8, 0.8, 1.0)


class SceneLike(Protocol):
    """What composition and the executor need of :class:`ergorl.sim.scenes.Scene`."""

    payload_kg: float
    params: dict
    clearance_geoms: tuple[str, ...]

    def apply(self, spec: mujoco.MjSpec) -> None: ...


@dataclass(frozen=True)
class Arena:
    """Physics options and floor of the world the walker stands in."""

    timestep_s: float = PHYSICS_TIMESTEP_S
    integrator: mujoco.mjtIntegrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    gravity: Vec3 = GRAVITY
    inverse_discrete: bool = True  # mjENBL_INVDISCRETE
    floor_friction: Vec3 = FLOOR_FRICTION

    def apply(self, spec: mujoco.MjSpec) -> mujoco.MjSpec:
        """Set these options on ``spec`` and add the floor to its world body, in place. The floor
        is a world geom, so it compiles to geom 0 ahead of any body's geoms."""
        spec.option.timestep = self.timestep_s
        spec.option.integrator = self.integrator
        spec.option.gravity = self.gravity
        if self.inverse_discrete:
            spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_INVDISCRETE
        spec.worldbody.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=list(FLOOR_SIZE),
                                condim=CONDIM, friction=self.floor_friction, rgba=list(FLOOR_RGBA))
        return spec

    def spec(self) -> mujoco.MjSpec:
        """The arena alone: a spec with these options and the floor."""
        spec = mujoco.MjSpec()
        spec.compiler.degree = False  # every angle is in radians, as in the walker
        return self.apply(spec)


def compose(walker: mujoco.MjSpec, arena: Arena = Arena(), scene: SceneLike | None = None) -> mujoco.MjSpec:
    """The walker (from :func:`ergorl.sim.walker.build_walker`) standing in ``arena``, plus the
    scene's geoms: a new spec (``walker`` itself is left as it was)."""
    spec = arena.apply(walker.copy())
    if scene is not None:
        add_scene(spec, scene)
    return spec


def add_scene(spec: mujoco.MjSpec, scene: SceneLike) -> mujoco.MjSpec:
    """Add a scene's static geoms (walls, ceiling, goal site) to a composed spec, in place."""
    scene.apply(spec)
    return spec
