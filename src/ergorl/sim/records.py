"""The executor's records: the outcome of one control step (:class:`StepInfo`), the per-step
arrays of an episode (:class:`Rollout`, per-step scalars in one table laid out by
:data:`SCALAR_LAYOUT`) and its episode-level numbers (:class:`RolloutSummary`, :func:`summarise`).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ergorl.sim.tables import HINGE_QPOS, KEY_SITES, ROOT_POS

@dataclass(slots=True)
class StepInfo:
    """Outcome of one control step (a fresh one per step, treat as read-only)."""

    step: int  # index of this step since reset
    termination: str | None  # safety reason code, None = safe
    l5s1_compression_n: float
    above_action_limit: bool  # compression above the NIOSH action limit (a flag, not a termination)

    @property
    def done(self) -> bool:
        return self.termination is not None


@dataclass(frozen=True)
class RolloutSummary:
    """Episode-level numbers of a rollout (tracking errors NaN without a reference)."""

    success: bool
    termination_reason: str | None
    steps: int
    peak_l5s1_n: float
    time_above_action_limit_s: float
    mean_squared_torque: float  # (N m)^2 over steps and actuators
    mean_foot_slip_m_s: float  # horizontal contact-point speed of soles in contact
    root_position_error_m: float  # mean pelvis position error
    key_body_error_mean_m: float
    key_body_error_max_m: float
    joint_angle_rmse_rad: float


# Per-step scalars share one float table written with a single row assignment per step (the
# cheapest way to record ~20 numbers from Python); the named Rollout arrays are column views of it.
SCALAR_LAYOUT: tuple[tuple[str, int], ...] = (
    ("pelvis_position", 3), ("com", 3), ("balance_com", 3), ("lumbar_force", 3), ("lumbar_torque", 3),
    ("l5s1_compression", 1), ("support_area", 1), ("com_margin", 1), ("foot_normal_force", 2),
    ("foot_tangential_force", 2), ("foot_slip", 2),
)
SCALAR_WIDTH = sum(width for _, width in SCALAR_LAYOUT)


@dataclass
class Rollout:
    """Per-control-step records (row ``k`` = after step ``k``) and the episode outcome.

    Column views of ``scalars`` (world frame unless noted): ``pelvis_position`` (n, 3), ``com``
    (n, 3) whole-body COM, ``balance_com`` (n, 3) body + payload centre of gravity (what the
    support check uses; = ``com`` without payload), ``lumbar_force`` / ``lumbar_torque`` (n, 3) upper body on pelvis at
    L5/S1 in the torso frame (N, N m), ``l5s1_compression`` (n,) N, ``support_area`` (n,) m^2 (0
    without support), ``com_margin`` (n,) signed COM distance to the support boundary (+ inside,
    -inf without support; of ``balance_com``), ``foot_normal_force`` / ``foot_tangential_force`` (n, 2) floor force
    per foot (right, left), N, ``foot_slip`` (n, 2) horizontal speed of a sole's contact centroid
    while in contact (0 off the floor), m/s. Rows of a diverged step are NaN but for the pelvis.
    """

    targets: np.ndarray  # (n, nu) applied joint targets (clipped ctrl), rad
    actuator_force: np.ndarray  # (n, nu) actuator torques, N m
    joint_angles: np.ndarray  # (n, nu) hinge angles, rad
    key_positions: np.ndarray  # (n, len(KEY_SITES), 3) key-site positions
    foot_contact: np.ndarray  # (n, 2) bool: sole touches the floor
    frame: np.ndarray  # (n,) reference frame each row is compared with (-1: none)
    scalars: np.ndarray  # (n, SCALAR_WIDTH), laid out by SCALAR_LAYOUT
    steps: int = 0
    termination_reason: str | None = None
    termination_step: int | None = None  # row of the terminating step
    summary: RolloutSummary | None = None
    scene: dict[str, Any] = field(default_factory=dict)
    pelvis_position: np.ndarray = field(init=False, repr=False)
    com: np.ndarray = field(init=False, repr=False)
    balance_com: np.ndarray = field(init=False, repr=False)
    lumbar_force: np.ndarray = field(init=False, repr=False)
    lumbar_torque: np.ndarray = field(init=False, repr=False)
    l5s1_compression: np.ndarray = field(init=False, repr=False)
    support_area: np.ndarray = field(init=False, repr=False)
    com_margin: np.ndarray = field(init=False, repr=False)
    foot_normal_force: np.ndarray = field(init=False, repr=False)
    foot_tangential_force: np.ndarray = field(init=False, repr=False)
    foot_slip: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = 0
        for name, width in SCALAR_LAYOUT:
            setattr(self, name, self.scalars[:, start] if width == 1 else self.scalars[:, start:start + width])
            start += width

    @classmethod
    def allocate(cls, capacity: int, n_joints: int, n_keys: int = len(KEY_SITES)) -> "Rollout":
        n, nan = capacity, np.nan
        return cls(targets=np.full((n, n_joints), nan), actuator_force=np.full((n, n_joints), nan),
                   joint_angles=np.full((n, n_joints), nan), key_positions=np.full((n, n_keys, 3), nan),
                   foot_contact=np.zeros((n, 2), dtype=bool), frame=np.full(n, -1, dtype=np.int64),
                   scalars=np.full((n, SCALAR_WIDTH), nan))

    @property
    def capacity(self) -> int:
        return len(self.targets)

    def clear(self) -> None:
        """Forget all rows (for reuse in the next episode)."""
        for array in (self.targets, self.actuator_force, self.joint_angles, self.key_positions, self.scalars):
            array.fill(np.nan)
        self.foot_contact.fill(False)
        self.frame.fill(-1)
        self.steps, self.termination_reason, self.termination_step, self.summary = 0, None, None, None

    def resized(self, capacity: int) -> "Rollout":
        """A copy with the per-step arrays cut or padded (NaN / False / -1) to ``capacity`` rows."""
        fresh = Rollout.allocate(capacity, self.targets.shape[1], self.key_positions.shape[1])
        keep = min(capacity, self.capacity)
        for name in _PRIMARY_ARRAYS:
            getattr(fresh, name)[:keep] = getattr(self, name)[:keep]
        fresh.steps, fresh.termination_reason = self.steps, self.termination_reason
        fresh.termination_step, fresh.summary, fresh.scene = self.termination_step, self.summary, dict(self.scene)
        return fresh


_PRIMARY_ARRAYS = ("targets", "actuator_force", "joint_angles", "key_positions", "foot_contact", "frame", "scalars")


SCALAR_ROW = struct.Struct(f"{SCALAR_WIDTH}d")  # one row of the scalar table (native float64)


def summarise(rollout: Rollout, reference: dict[str, np.ndarray] | None, action_limit_n: float,
              control_dt_s: float) -> RolloutSummary:
    """Episode numbers of the first ``rollout.steps`` rows (``reference``: rows already aligned)."""
    n = rollout.steps
    compression = rollout.l5s1_compression[:n]
    finite = compression[np.isfinite(compression)]
    in_contact = rollout.foot_contact[:n]
    slip = rollout.foot_slip[:n][in_contact]
    torque = rollout.actuator_force[:n]
    nan = math.nan
    if reference is None:
        root_err = key_mean = key_max = rmse = nan
    else:
        root_err = float(np.linalg.norm(rollout.pelvis_position[:n] - reference["qpos"][:, ROOT_POS], axis=1).mean())
        key_err = np.linalg.norm(rollout.key_positions[:n] - reference["key_positions"], axis=2)
        key_mean, key_max = float(key_err.mean()), float(key_err.max())
        rmse = float(np.sqrt(np.mean((rollout.joint_angles[:n] - reference["qpos"][:, HINGE_QPOS]) ** 2)))
    return RolloutSummary(
        success=rollout.termination_reason is None, termination_reason=rollout.termination_reason, steps=n,
        peak_l5s1_n=float(finite.max()) if len(finite) else nan,
        time_above_action_limit_s=float(np.sum(finite > action_limit_n) * control_dt_s),
        mean_squared_torque=float(np.nanmean(torque**2)) if n else nan,
        mean_foot_slip_m_s=float(slip.mean()) if len(slip) else 0.0,
        root_position_error_m=root_err, key_body_error_mean_m=key_mean, key_body_error_max_m=key_max,
        joint_angle_rmse_rad=rmse)
