"""The reward of one control step (paper eq. 4-5): r_t = sum_k w_k(t) R_k(t) - P_term c_t.

Every term is normalised to [-1, 0] before weighting, so the weights alone set the trade-off:
an error ``e`` with a scale ``sigma`` (``rl.reward``) becomes ``exp(-(e / sigma)^2) - 1`` (0 when
exact, -0.63 at one scale, -> -1 far off); the risk term is on the calibrated scale already.

``task``     mean of (``rl.reward.task_parts`` weights): hinge-angle RMS error to the reference
             frame the step targets (``joint_pose_rad``), mean key-body (hands, feet, head)
             position error (``key_body_m``), pelvis position error (``root_m``) and, while the
             demonstration's hand is inside a target region (the phase where the goal applies),
             the closest hand's distance outside the region (``goal_m``);
``risk``     ``-(mu_hat + alpha_tail * rho_hat)`` of the risk student on the window ending at the
             new state (added by :class:`~ergorl.rl.risk_shaping.RiskShaping`), in
             [-(1 + alpha_tail), 0];
``smooth``   mean of the RMS change of the applied residual (``action_rate_rad``) and the RMS
             hinge acceleration (``joint_accel_rad_s2``): jerk-like corrections;
``energy``   ``-mean((tau / tau_max)^2)`` over the actuators (torque limits of the subject's body);
``physics``  mean of (``physics_parts``) stance-foot slip: horizontal speed of a sole that is on the
             floor before and after the step (``foot_slip_m_s``), and balance: the COM margin
             below ``com_margin_m`` (weight 0 by default).

P_term (``terminal_penalty``, 100) is subtracted once, on the step that ends in a safety
termination; never on truncation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ergorl.risk.posture import BODIES
from ergorl.rl.library import EpisodeSpec
from ergorl.rl.settings import REWARD_TERMS, RewardSettings
from ergorl.sim.frames import FrameTable
from ergorl.sim.tables import HAND_BODIES, HINGE_QPOS, KEY_SITES, ROOT_BODY, ROOT_POS

_KEY_ROWS = np.array([BODIES.index(name) for name in KEY_SITES])  # key sites sit at these bodies' origins
_HAND_ROWS = np.array([BODIES.index(name) for name in HAND_BODIES])
_FOOT_ROWS = np.array([BODIES.index(name) for name in ("right_foot", "left_foot")])  # SOLE_GEOMS order
_ROOT_ROW = BODIES.index(ROOT_BODY)


def shaped(error: float, scale: float) -> float:
    """``exp(-(error / scale)^2) - 1`` in (-1, 0]."""
    return math.exp(-(error / scale) ** 2) - 1.0


@dataclass(frozen=True)
class EpisodeTargets:
    """The reference quantities a step's task term compares with, for every frame of the clip."""

    hinges: np.ndarray  # (n, 28)
    key_positions: np.ndarray  # (n, 5, 3)
    root_position: np.ndarray  # (n, 3)
    goal: np.ndarray | None  # (3,) target-region centre
    goal_radius_m: float
    goal_active: np.ndarray  # (n,) bool: the demonstration's hand is inside the region

    @classmethod
    def of(cls, episode: EpisodeSpec) -> "EpisodeTargets":
        ref = episode.reference
        qpos = np.asarray(ref["qpos"], dtype=float)
        keys = np.asarray(ref["key_positions"], dtype=float)
        goal = episode.scene.goal
        n = len(qpos)
        active = np.zeros(n, dtype=bool)
        radius = float(episode.scene.params.get("goal_radius_m", 0.0))
        if goal is not None:
            hand_rows = [KEY_SITES.index(h) for h in HAND_BODIES]
            distance = np.linalg.norm(keys[:, hand_rows] - goal, axis=-1).min(axis=1)
            active = distance <= radius
            active[episode.goal_frame] = True
        return cls(qpos[:, HINGE_QPOS], keys, qpos[:, ROOT_POS], None if goal is None else np.asarray(goal, float),
                   radius, active)


class StepReward:
    """The non-risk terms of one environment's steps (per-episode state: the previous frame)."""

    def __init__(self, settings: RewardSettings, torque_limits: np.ndarray, dt: float) -> None:
        self.settings = settings
        self.inverse_torque_limits = 1.0 / np.asarray(torque_limits, dtype=float)
        self.dt = dt
        s = settings
        self._task_weights = np.array([s.task_parts["pose"], s.task_parts["key_bodies"], s.task_parts["root"],
                                       s.task_parts["goal"]], dtype=float)
        self._physics_weights = np.array([s.physics_parts["slip"], s.physics_parts["balance"]], dtype=float)
        self._targets: EpisodeTargets | None = None
        self._previous_feet_xy = np.zeros((2, 2))
        self._previous_on_floor = np.zeros(2, dtype=bool)
        self._previous_velocities = np.zeros(len(torque_limits))

    def reset(self, targets: EpisodeTargets, frame: FrameTable, joint_velocities: np.ndarray) -> None:
        """Start an episode at the state whose frame record is row 0 of ``frame`` (the pre-roll's last)."""
        self._targets = targets
        self._remember(frame, joint_velocities)

    def _remember(self, frame: FrameTable, joint_velocities: np.ndarray) -> None:
        self._previous_feet_xy[:] = frame.xpos[0, _FOOT_ROWS, :2]
        self._previous_on_floor[:] = frame.feet_on_floor[0]
        self._previous_velocities[:] = joint_velocities

    def terms(self, frame: FrameTable, target_frame: int, residual_change: np.ndarray,
              actuator_force: np.ndarray) -> dict[str, float]:
        """R_task, R_smooth, R_energy, R_physics of the step that reached ``frame`` (row 0: the
        executor's ``read_frame`` after the step) aiming at reference frame ``target_frame``."""
        s, t = self.settings, self._targets
        xpos = frame.xpos[0]
        hinges = frame.joint_angles[0]
        pose = shaped(math.sqrt(float(np.mean((hinges - t.hinges[target_frame]) ** 2))), s.joint_pose_rad)
        key_error = float(np.mean(np.linalg.norm(xpos[_KEY_ROWS] - t.key_positions[target_frame], axis=1)))
        keys = shaped(key_error, s.key_body_m)
        root = shaped(float(np.linalg.norm(xpos[_ROOT_ROW] - t.root_position[target_frame])), s.root_m)
        parts = np.array([pose, keys, root, 0.0])
        weights = self._task_weights
        if t.goal is not None and t.goal_active[target_frame]:
            outside = max(0.0, float(np.linalg.norm(xpos[_HAND_ROWS] - t.goal, axis=1).min()) - t.goal_radius_m)
            parts[3] = shaped(outside, s.goal_m)
        else:
            weights = weights * np.array([1.0, 1.0, 1.0, 0.0])
        task = float(parts @ weights / max(weights.sum(), 1e-12))

        velocities = frame.joint_velocities[0]
        rate = shaped(math.sqrt(float(np.mean(residual_change ** 2))), s.action_rate_rad)
        accel = math.sqrt(float(np.mean((velocities - self._previous_velocities) ** 2))) / self.dt
        smooth = 0.5 * (rate + shaped(accel, s.joint_accel_rad_s2))
        energy = -float(np.mean((actuator_force * self.inverse_torque_limits) ** 2))

        feet_xy = xpos[_FOOT_ROWS, :2]
        on_floor = frame.feet_on_floor[0]
        stance = on_floor & self._previous_on_floor
        slip_speed = (float(np.mean(np.linalg.norm(feet_xy[stance] - self._previous_feet_xy[stance], axis=1))) / self.dt
                      if stance.any() else 0.0)
        margin = float(frame.com_margin_m[0])
        shortfall = s.com_margin_m - margin if math.isfinite(margin) else 10.0 * s.com_margin_m
        physics_parts = np.array([shaped(slip_speed, s.foot_slip_m_s), shaped(max(0.0, shortfall), s.com_margin_m)])
        pw = self._physics_weights
        physics = float(physics_parts @ pw / max(pw.sum(), 1e-12))
        self._remember(frame, velocities)
        return {"task": task, "smooth": smooth, "energy": max(energy, -1.0), "physics": physics,
                "pose_error_rad": math.sqrt(float(np.mean((hinges - t.hinges[target_frame]) ** 2))),
                "key_body_error_m": key_error, "foot_slip_m_s": slip_speed}


def weighted_sum(terms: dict[str, float], weights: dict[str, float], names: tuple[str, ...] = REWARD_TERMS) -> float:
    """sum_k w_k R_k over the ``names`` present in ``terms``."""
    return float(sum(weights[k] * terms[k] for k in names if k in terms))
