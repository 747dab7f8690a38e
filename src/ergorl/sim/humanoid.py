"""The 28-DoF AMP humanoid (Isaac Lab / IsaacGymEnvs HumanoidAMP) as one MuJoCo model: the
walker for the reference body or one subject, composed with the arena, and its MJCF files.

Written from the tables in ``../shared/reference/humanoid.md`` (sections 1, 3, 5), not from the
original XML. The pieces, dm_control / MuJoCo Menagerie style:

* :mod:`ergorl.sim.tables`: names, the free-joint qpos/qvel layout, segment lengths, mass
  shares, body definitions, hinge ranges, anatomical motion signs;
* :mod:`ergorl.sim.subject`: one subject row resolved into length ratios, masses, ranges, gains;
* :mod:`ergorl.sim.walker`: the walker MJCF (bodies, joints, actuators, sites);
* :mod:`ergorl.sim.arena`: floor, physics options, composition (+ scene);
* :mod:`ergorl.sim.standing`: standing pose, standing height, synthetic subjects, standing and
  random-target tests.

This module composes walker + arena (:func:`build_humanoid`) and writes the result as the
self-contained MJCF the workflow stores per subject (:func:`write_humanoid_xml`,
:func:`write_humanoids`), which the executor, retargeting and rendering load. The names most
callers need are re-exported here (``__all__``).

Physics: ``timestep`` 1/120 s, ``implicitfast``; PD as ``<position kp kv>`` actuators whose
``forcerange`` = torque limit clamps the whole drive torque (PhysX's drive), with the joint
``armature`` floored so the explicit servo is stable at 1/120 s (humanoid.md section 3 saw ``kv``
on a force-limited actuator diverge without that floor; ``damping_in_drive`` < 1 moves a share of
kd to passive joint damping). Gains: :mod:`ergorl.sim.gains` (ASE set by default).

Notes
-----
* The humanoid's pelvis origin is at hip-joint height (SMPL's pelvis joint is ~0.09 m above the
  hips) and its neck joint sits just below its shoulders (SMPL's is ~5 cm above them), so the
  subject table measures ``trunk_m`` from the hip-joint centre to the shoulder-joint centre: the
  humanoid's shoulders then sit over its hips exactly as high as the subject's, which is what
  arm retargeting needs; the head follows the humanoid's own proportions.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import mujoco
import pandas as pd

from ergorl.sim.arena import Arena, compose
from ergorl.sim.gains import (
    DEFAULT_ARMATURE_FLOOR, DEFAULT_DAMPING, DEFAULT_DAMPING_IN_DRIVE, DEFAULT_GAIN_SET, DEFAULT_STIFFNESS,
)
from ergorl.sim.standing import stand_qpos, synthetic_subject
from ergorl.sim.subject import Subject
from ergorl.sim.tables import JOINT_NAMES, KEY_SITES
from ergorl.sim.walker import build_walker

__all__ = ["JOINT_NAMES", "KEY_SITES", "build_humanoid", "full_precision_xml", "stand_qpos", "synthetic_subject",
           "write_humanoid_xml", "write_humanoids"]

log = logging.getLogger(__name__)


def build_humanoid(subject: Subject | None = None, gains: str = DEFAULT_GAIN_SET,
                   stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING,
                   armature_floor: float = DEFAULT_ARMATURE_FLOOR,
                   damping_in_drive: float = DEFAULT_DAMPING_IN_DRIVE,
                   arena: Arena = Arena()) -> mujoco.MjSpec:
    """The humanoid for one subject row (``None``: the 48.9 kg, 1.61 m reference body) standing
    in ``arena``: :func:`ergorl.sim.walker.build_walker` composed with the arena.

    ``gains`` picks the base gain set (``"ase"`` or ``"isaacgymenvs"``, see ergorl.sim.gains);
    ``stiffness`` multiplies its kp and armature, ``damping`` its kd (the workflow's
    ``humanoid.stiffness`` and ``humanoid.damping``; the defaults are the workflow's);
    ``armature_floor`` and ``damping_in_drive`` are ``humanoid.armature_floor`` and
    ``humanoid.damping_in_drive``.
    """
    return compose(build_walker(subject, gains, stiffness, damping, armature_floor, damping_in_drive), arena)


def write_humanoid_xml(subject: Subject | None, path: str | Path, gains: str = DEFAULT_GAIN_SET,
                       stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING,
                       armature_floor: float = DEFAULT_ARMATURE_FLOOR,
                       damping_in_drive: float = DEFAULT_DAMPING_IN_DRIVE) -> Path:
    """Write the humanoid as a self-contained MJCF that ``mujoco.MjModel.from_xml_path`` loads."""
    spec = build_humanoid(subject, gains, stiffness, damping, armature_floor=armature_floor,
                          damping_in_drive=damping_in_drive)
    spec.compile()  # validates the spec before writing it
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(full_precision_xml(spec))
    return path


def full_precision_xml(spec: mujoco.MjSpec) -> str:
    """``spec.to_xml()`` with geom masses and the timestep at full precision.

    ``to_xml`` writes 6 significant digits, which would change the masses (and so the total)
    by up to ~1e-4 kg and the timestep 1/120 s; these attributes are rewritten with ``repr``.
    """
    root = ElementTree.fromstring(spec.to_xml())
    for element in root.iter("geom"):
        if "mass" in element.attrib:
            element.set("mass", repr(float(spec.geom(element.get("name")).mass)))
    root.find("option").set("timestep", repr(float(spec.option.timestep)))
    return ElementTree.tostring(root, encoding="unicode")


CONTROLLER_KEYS = ("balance_feedback",)  # humanoid.* keys of the controller, not of the body


def body_options(humanoid: Mapping[str, Any]) -> dict[str, Any]:
    """The config section ``humanoid`` without its controller keys (:data:`CONTROLLER_KEYS`): the
    keyword arguments of :func:`write_humanoid_xml` and :func:`write_humanoids`."""
    return {k: v for k, v in humanoid.items() if k not in CONTROLLER_KEYS}


def write_humanoids(subjects: pd.DataFrame, out_dir: str | Path, gains: str = DEFAULT_GAIN_SET,
                    stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING,
                    armature_floor: float = DEFAULT_ARMATURE_FLOOR,
                    damping_in_drive: float = DEFAULT_DAMPING_IN_DRIVE) -> pd.DataFrame:
    """Rule ``humanoids``: one ``<subject_id>.xml`` per subject row; returns an index with mass, nq, nu."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for row in subjects.to_dict("records"):
        path = write_humanoid_xml(row, out_dir / f"{row['subject_id']}.xml", gains, stiffness, damping,
                                  armature_floor, damping_in_drive)
        model = mujoco.MjModel.from_xml_path(str(path))
        rows.append({"subject_id": row["subject_id"], "path": str(path), "mass_kg": float(model.body_subtreemass[1]),
                     "nq": model.nq, "nu": model.nu})
    return pd.DataFrame(rows)
