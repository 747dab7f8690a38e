"""The walker: the 28-DoF AMP humanoid's MJCF (bodies, joints, actuators, sites) built with
``mujoco.MjSpec`` for the reference body or one subject, without floor or physics options
(those are the arena's, :mod:`ergorl.sim.arena`; :func:`ergorl.sim.humanoid.build_humanoid`
composes the two).

Bodies, geoms and hinges come from :data:`ergorl.sim.tables.BODY_DEFS`, scaled by the subject's
parameters (:mod:`ergorl.sim.subject`). A free joint ``root`` on the pelvis; one position
actuator per hinge named after it (``ctrl`` = target angle in radians, ``ctrlrange`` = joint
range); PD as ``<position kp kv>`` actuators with ``forcerange`` = torque limit clamping the whole
drive torque, as PhysX does (``damping_in_drive`` = 1, the default), or with part or all of kd
moved to passive joint ``damping``, which is not clamped; joint ``armature`` floored so that the
explicit servo is stable at 1/120 s (humanoid.md section 3: ``kv`` on a force-limited actuator
diverged there without the floor). Contacts: condim 3, friction (1, 0.005, 0.0001) (MuJoCo's default; the
original's condim 1 is frictionless in MuJoCo); parent-child pairs are excluded by MuJoCo.
Geom masses are explicit (reference density x scaled volume, rescaled to the subject's body
masses), which also keeps them exact through the MJCF writer.
"""

from __future__ import annotations

import logging

import mujoco
import numpy as np

from ergorl.errors import ConfigError
from ergorl.sim.gains import (
    DEFAULT_ARMATURE_FLOOR, DEFAULT_DAMPING, DEFAULT_DAMPING_IN_DRIVE, DEFAULT_GAIN_SET, DEFAULT_STIFFNESS,
)
from ergorl.sim.subject import HumanoidParameters, Subject, axis_scale, humanoid_parameters, scaled_geom
from ergorl.sim.tables import (
    AXIS_INDEX, BODY_DEFS, CONDIM, JOINT_NAMES, ROOT_JOINT, BodyDef, HingeDef, Vec3,
)

log = logging.getLogger(__name__)

MODEL_NAME = "ergorl_amp_humanoid"
GEOM_FRICTION: Vec3 = (1.0, 0.005, 0.0001)  # MuJoCo default sliding/torsional/rolling
JOINT_SOLIMPLIMIT = (0.0, 0.99, 0.01, 0.5, 2.0)  # original default class "body" (first three)
SITE_SIZE_M = 0.01
SITE_RGBA = (1.0, 0.2, 0.2, 0.5)

_GEOM_TYPES = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
               "box": mujoco.mjtGeom.mjGEOM_BOX}


def _add_geoms(body: mujoco.MjsBody, b: BodyDef, params: HumanoidParameters) -> None:
    """Add a body's geoms with explicit masses: the reference density x volume, rescaled to the
    subject's body mass (explicit masses also survive the 6-digit MJCF writer; see
    :func:`ergorl.sim.humanoid.full_precision_xml`)."""
    scaled = [scaled_geom(g, params.length_ratio) for g in b.geoms]
    masses = [g.density * s.volume(g.kind) for g, s in zip(b.geoms, scaled)]
    if params.body_mass_kg is not None:
        total = sum(masses)
        masses = [params.body_mass_kg[b.name] * w / total for w in masses]
    for g, s, mass in zip(b.geoms, scaled, masses):
        geom = body.add_geom(name=g.name, type=_GEOM_TYPES[g.kind], condim=CONDIM, friction=GEOM_FRICTION)
        geom.size[: len(s.size)] = s.size
        if s.fromto is not None:
            geom.fromto = s.fromto
        else:
            geom.pos = s.pos
        geom.mass = mass


def _add_hinge(body: mujoco.MjsBody, h: HingeDef, params: HumanoidParameters, damping_in_drive: float) -> None:
    axis = np.zeros(3)
    axis[AXIS_INDEX[h.axis]] = 1.0
    joint = body.add_joint(name=h.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                           range=np.radians(params.range_deg[h.name]), limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                           armature=params.gains[h.name].armature)
    joint.solimp_limit = JOINT_SOLIMPLIMIT
    joint.damping[0] = (1.0 - damping_in_drive) * params.gains[h.name].kd


def _add_body(spec: mujoco.MjSpec, b: BodyDef, params: HumanoidParameters, damping_in_drive: float) -> None:
    parent = spec.worldbody if b.parent == "world" else spec.body(b.parent)
    body = parent.add_body(name=b.name, pos=np.array(b.pos) * axis_scale(b.pos_axes, params.length_ratio))
    if b.parent == "world":
        body.add_freejoint(name=ROOT_JOINT)
    for h in b.hinges:
        _add_hinge(body, h, params, damping_in_drive)
    _add_geoms(body, b, params)
    for site in b.sites:
        body.add_site(name=site, size=[SITE_SIZE_M, 0.0, 0.0], rgba=list(SITE_RGBA))


def _add_actuator(spec: mujoco.MjSpec, name: str, params: HumanoidParameters, damping_in_drive: float) -> None:
    g = params.gains[name]
    act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=g.kp, kv=damping_in_drive * g.kd)  # the rest of kd is passive joint damping
    act.ctrlrange = np.radians(params.range_deg[name])
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-g.torque_limit, g.torque_limit]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def build_walker(subject: Subject | None = None, gains: str = DEFAULT_GAIN_SET,
                 stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING,
                 armature_floor: float = DEFAULT_ARMATURE_FLOOR,
                 damping_in_drive: float = DEFAULT_DAMPING_IN_DRIVE) -> mujoco.MjSpec:
    """The walker alone for one subject row (``None``: the 48.9 kg, 1.61 m reference body):
    bodies, joints, actuators and sites, MuJoCo's default options, no floor.

    ``gains`` picks the base gain set (``"ase"`` or ``"isaacgymenvs"``, see ergorl.sim.gains);
    ``stiffness`` multiplies its kp and armature, ``damping`` its kd (the workflow's
    ``humanoid.stiffness`` and ``humanoid.damping``; the defaults are the workflow's).
    """
    if not 0.0 <= damping_in_drive <= 1.0:
        raise ConfigError(f"humanoid.damping_in_drive must be in [0, 1], got {damping_in_drive!r}")
    params = humanoid_parameters(subject, gains, stiffness, damping, armature_floor)
    spec = mujoco.MjSpec()
    spec.modelname = MODEL_NAME
    spec.compiler.degree = False  # every angle in this spec is in radians
    for b in BODY_DEFS:
        _add_body(spec, b, params, damping_in_drive)
    for name in JOINT_NAMES:
        _add_actuator(spec, name, params, damping_in_drive)
    log.debug("walker built: length ratios %s, gain scale %s", dict(params.length_ratio), params.gain_scale)
    return spec
