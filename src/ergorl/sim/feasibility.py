"""Dynamic feasibility of a kinematic reference: where its centre of pressure must be.

Inverse dynamics of the reference (its ``qpos``, finite-difference ``qvel`` and ``qacc``, the
payload's weight at the hands, constraints off) gives the wrench the environment must apply to
the free root; the floor can supply it only through the soles, at a centre of pressure (COP)
inside their support polygon. :func:`reference_cop` returns, per frame, that COP and how far it
lies outside the footprint of the soles on the floor (0 inside): a reference whose COP leaves
the support cannot be tracked by any controller that keeps the feet where the reference puts them.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ergorl.sim.contacts import FLOOR_TOLERANCE_M, SoleFootprints, soles_on_floor
from ergorl.sim.support import support_polygon
from ergorl.sim.tables import FREE_JOINT_NV, HAND_BODIES, ROOT_BODY

MIN_VERTICAL_SHARE = 0.2  # frames whose floor force is below this share of the weight get no COP


@dataclass(frozen=True)
class CopTrace:
    """Per frame of a reference: required COP (x, y), vertical floor force, soles on the floor and
    the COP's distance outside their support polygon (0 inside, NaN without a COP)."""

    cop: np.ndarray  # (n, 2)
    vertical_force_n: np.ndarray  # (n,)
    on_floor: np.ndarray  # (n, 2) bool, SOLE_GEOMS order
    outside_m: np.ndarray  # (n,)

    @property
    def single_support(self) -> np.ndarray:
        """(n,) frames with exactly one sole on the floor."""
        return self.on_floor.sum(axis=1) == 1


def reference_cop(model: mujoco.MjModel, qpos: np.ndarray, fps: float, payload_kg: float = 0.0,
                  qvel: np.ndarray | None = None) -> CopTrace:
    """The COP each frame of a reference (``qpos`` (n, nq) at ``fps``) requires of the floor.

    ``qvel`` defaults to central differences of ``qpos`` (:func:`ergorl.sim.retarget.finite_difference_qvel`);
    ``qacc`` is the gradient of ``qvel``. The payload (``payload_kg``, half at each hand body) is a
    static weight. The root's required wrench (world force, local torque about the root origin) is
    moved to the floor plane: COP = the point on z = 0 about which its horizontal torque vanishes.
    """
    from ergorl.sim.retarget import finite_difference_qvel  # retarget imports mink: only here

    qpos = np.asarray(qpos, dtype=float)
    qvel = finite_difference_qvel(model, qpos, fps) if qvel is None else np.asarray(qvel, dtype=float)
    qacc = np.gradient(qvel, 1.0 / fps, axis=0)
    n = len(qpos)
    saved = model.opt.disableflags
    model.opt.disableflags = saved | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    data = mujoco.MjData(model)
    footprints = SoleFootprints(model)
    root = model.body(ROOT_BODY).id
    hands = [model.body(name).id for name in HAND_BODIES]
    weight = np.array([0.0, 0.0, payload_kg * model.opt.gravity[2] / len(hands)])
    body_weight = -float(np.sum(model.body_mass)) * model.opt.gravity[2]
    cop, fz = np.full((n, 2), np.nan), np.zeros(n)
    on_floor, outside = np.zeros((n, 2), dtype=bool), np.full(n, np.nan)
    try:
        for k in range(n):
            data.qpos[:], data.qvel[:], data.qacc[:] = qpos[k], qvel[k], qacc[k]
            mujoco.mj_inverse(model, data)
            force = data.qfrc_inverse[:3].copy()
            torque = data.xmat[root].reshape(3, 3) @ data.qfrc_inverse[3:FREE_JOINT_NV]
            origin = data.xpos[root].copy()
            for h in hands:  # the payload pulls the hands down: the floor must carry that too
                arm = data.xipos[h] - origin
                force -= weight
                torque -= np.cross(arm, weight)
            fz[k] = force[2]
            footprints.clear()
            feet = soles_on_floor(data, footprints, FLOOR_TOLERANCE_M)
            on_floor[k] = feet
            if force[2] < MIN_VERTICAL_SHARE * body_weight:
                continue
            # torque about c = torque + (origin - c) x force; zero x, y components with c_z = 0
            x = origin[0] - (torque[1] + origin[2] * force[0]) / force[2]
            y = origin[1] + (torque[0] - origin[2] * force[1]) / force[2]
            cop[k] = x, y
            polygon = support_polygon(footprints.points(data, feet), 0.0) if any(feet) else None
            if polygon is not None:
                outside[k] = max(0.0, -polygon.margin(float(x), float(y)))
    finally:
        model.opt.disableflags = saved
    return CopTrace(cop, fz, on_floor, outside)
