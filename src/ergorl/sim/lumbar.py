"""L5/S1 load from the physics engine: the top-down wrench through the humanoid's abdomen joint.

The humanoid's pelvis is the root and the torso is the child of the 3-DoF abdomen joint, whose
anchor carries the site ``l5s1`` (:mod:`ergorl.sim.tables`). Everything above that joint (the
torso subtree: torso, head, arms, hands) is one free body whose net wrench through the joint
follows from Newton-Euler over the subtree, gravity, the payload (``xfrc_applied`` on the hands)
and any contact of the upper body: MuJoCo's ``cfrc_int`` of the torso after
``mj_rnePostConstraint`` (ergonomics.md 3.4, humanoid.md 5).

``cfrc_int[torso]`` is the wrench the pelvis exerts on the torso subtree, as [torque, force] about
``subtree_com[root]`` in world axes. :class:`LumbarWrench` moves its torque to the L5/S1 site
(``tau_site = tau_c + (c - p) x F``) and rotates both into the site (= torso) frame with
``mju_transformSpatial``, the transform MuJoCo's own force/torque sensors use, then flips the
sign: the returned ``force_local`` / ``torque_local`` are the wrench the **upper body exerts on
the pelvis** (top-down), so standing upright ``force_local`` points down the trunk (local -z).

Compression proxy (ergonomics.md 3.2, 3.4), single-equivalent-muscle model::

    F_c = -force_local[z] + |M_flexion-extension| / 0.05 m

The sagittal (flexion/extension) moment is about the torso's y axis, the ``abdomen_y`` hinge axis;
``FLEXION_SIGN["abdomen_y"] = +1``, so a load that pulls the trunk into flexion (weight ahead of
L5/S1) gives ``torque_local[y] > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ergorl.sim.tables import FLEXION_SIGN, L5S1_SITE

TORSO_BODY = "torso"
FLEXION_JOINT = "abdomen_y"
FLEXION_AXIS = 1  # torso/site-frame axis of the flexion/extension moment (the abdomen_y hinge axis)
AXIAL_AXIS = 2  # trunk long axis (torso z): the compression direction
MOMENT_ARM_M = 0.05  # single-equivalent erector-spinae moment arm (ergonomics.md 3.2)
ACTION_LIMIT_N = 3400.0  # NIOSH 1981 action limit (ergonomics.md 3.1)
MAX_PERMISSIBLE_LIMIT_N = 6400.0  # NIOSH 1981 maximum permissible limit
_AXIS_TOLERANCE = 1e-9


@dataclass(slots=True)
class LumbarLoad:
    """The L5/S1 wrench (upper body on pelvis, site frame) and its compression proxy; a fresh one
    per evaluation (not frozen: that costs a microsecond per step), treat as read-only."""

    force_local: np.ndarray  # (3,) N
    torque_local: np.ndarray  # (3,) N m, about the L5/S1 site
    compression_n: float

    @property
    def flexion_moment_nm(self) -> float:
        """Sagittal moment, positive when the load pulls the trunk into flexion."""
        return float(FLEXION_SIGN[FLEXION_JOINT] * self.torque_local[FLEXION_AXIS])


def l5s1_compression(force_local: np.ndarray, torque_local: np.ndarray, moment_arm_m: float = MOMENT_ARM_M) -> float:
    """Compression proxy: axial force along the trunk (positive when the upper body pushes down on
    the pelvis) plus the extensor force balancing the flexion/extension moment."""
    return float(-force_local[AXIAL_AXIS] + abs(torque_local[FLEXION_AXIS]) / moment_arm_m)


class LumbarWrench:
    """Per-step L5/S1 wrench with the ids, buffers and array views resolved once.

    The views into ``data`` (rows of ``cfrc_int``, ``site_xpos``, ...) are taken on the first
    call with a given ``MjData`` and reused while it stays the same object: MjData arrays never
    move, and skipping the per-access wrapper objects is a measurable share of the step cost.
    """

    def __init__(self, model: mujoco.MjModel, moment_arm_m: float = MOMENT_ARM_M) -> None:
        self.model = model
        self.torso = model.body(TORSO_BODY).id
        self.root = int(model.body_rootid[self.torso])
        self.site = model.site(L5S1_SITE).id
        self.moment_arm_m = moment_arm_m
        if model.site_bodyid[self.site] != self.torso:
            raise ValueError(f"site {L5S1_SITE!r} must sit on the {TORSO_BODY!r} body")
        _check_flexion_axis(model, self.site)
        self._wrench = np.zeros(6)
        self._data: mujoco.MjData | None = None
        self._views: tuple[np.ndarray, ...] = ()

    def __call__(self, data: mujoco.MjData, compute: bool = True) -> LumbarLoad:
        """The current load; ``compute=False`` reuses a ``cfrc_int`` already computed by
        ``mj_rnePostConstraint`` (or by force/torque sensors) for this state."""
        if data is not self._data:
            self._bind(data)
        if compute:
            mujoco.mj_rnePostConstraint(self.model, data)
        interaction, site_pos, subtree_com, site_mat = self._views
        mujoco.mju_transformSpatial(self._wrench, interaction, 1, site_pos, subtree_com, site_mat)
        wrench = -self._wrench  # [torque, force] of the upper body on the pelvis
        _, flexion, _, _, _, axial = wrench.tolist()
        return LumbarLoad(wrench[3:], wrench[:3], -axial + abs(flexion) / self.moment_arm_m)

    def _bind(self, data: mujoco.MjData) -> None:
        self._data = data
        self._views = (data.cfrc_int[self.torso], data.site_xpos[self.site], data.subtree_com[self.root],
                       data.site_xmat[self.site])


def _check_flexion_axis(model: mujoco.MjModel, site: int) -> None:
    """The flexion hinge axis must be the site frame's y axis (the compression formula relies on it)."""
    joint = model.joint(FLEXION_JOINT).id
    site_in_body = np.zeros(9)
    mujoco.mju_quat2Mat(site_in_body, model.site_quat[site])
    axis_in_site = site_in_body.reshape(3, 3).T @ model.jnt_axis[joint]
    expected = np.zeros(3)
    expected[FLEXION_AXIS] = 1.0
    if np.abs(np.abs(axis_in_site) - expected).max() > _AXIS_TOLERANCE:
        raise ValueError(f"{FLEXION_JOINT} axis in the {L5S1_SITE} frame is {axis_in_site}, expected +-y")


def lumbar_wrench(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """(force_local, torque_local): the wrench the upper body exerts on the pelvis through the
    abdomen joint, in the L5/S1 site frame, torque about the site. Runs ``mj_rnePostConstraint``
    on the current state (call after ``mj_forward`` or ``mj_step``)."""
    load = LumbarWrench(model)(data)
    return load.force_local, load.torque_local
