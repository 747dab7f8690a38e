"""Overhead work: raise the hands above the head (to a height set by the subject's reach habit),
lean back and look up, and work there (drilling or fixing at a ceiling)."""

from __future__ import annotations

import numpy as np

from ergorl.embedded.reaching import REACH_FRACTION, HoldTiming, hold_task_plan, working_arms
from ergorl.embedded.stance import ActivityPlan, sample_stance, shoulder_positions, solve_posture
from ergorl.embedded.subject import BodyMetrics, SubjectHabits

OVERHEAD_WORK_AMPLITUDE = 0.03  # m, side-to-side "work" motion of the raised hands
OVERHEAD_MIN_FORWARD = 0.12  # x arm reach: raised hands stay a little in front of the shoulders
OVERHEAD_HEIGHT = (1.0, 1.15)  # x stature: the work spot, from the lowest to the highest reach habit
REACH_HEIGHT_HABITS = (0.6, 1.25)  # the range of SubjectHabits.reach_height
OVERHEAD_TRUNK_EXTENSION_DEG = (5.0, 15.0)  # leaning back under the work
OVERHEAD_NECK_EXTENSION_DEG = (25.0, 45.0)  # looking up at the hands
OVERHEAD_TIMING = HoldTiming("reach_overhead", "overhead_work", move=0.9, hold=4.0, back=0.8, rest=0.8,
                             hold_spread=0.3)


def overhead_hand_targets(shoulders: np.ndarray, height: float, forward: np.ndarray, left: np.ndarray,
                          arm_length: float, both: bool) -> tuple[np.ndarray, float]:
    """(2, 3) hand targets at world ``height`` in front of the shoulders, and the height reached.

    Hands stay within ``REACH_FRACTION`` of the arm's reach and at least
    ``OVERHEAD_MIN_FORWARD`` reach in front of the shoulders; higher wishes are clamped.
    """
    radius = REACH_FRACTION * arm_length
    min_forward = OVERHEAD_MIN_FORWARD * arm_length
    shoulder_z = float(shoulders[:, 2].mean())
    rise = float(np.clip(height - shoulder_z, -radius * 0.8, np.sqrt(radius**2 - min_forward**2)))
    ahead = np.sqrt(radius**2 - rise**2)
    medial = np.stack([-left, left]) * (0.25 * np.linalg.norm(shoulders[0] - shoulders[1]) if both else 0.0)
    targets = shoulders + medial + ahead * forward
    targets[:, 2] = shoulder_z + rise
    return targets, shoulder_z + rise


def plan_overhead(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
                   t: np.ndarray, total: float) -> ActivityPlan:
    """Raise the hands towards the preferred reach height, work there with small motions, lower them."""
    stance = sample_stance(metrics, habits, rng)
    arms = working_arms(habits, rng)
    habit = float(np.clip((habits.reach_height - REACH_HEIGHT_HABITS[0]) / np.ptp(REACH_HEIGHT_HABITS), 0.0, 1.0))
    wish = (OVERHEAD_HEIGHT[0] + habit * np.ptp(OVERHEAD_HEIGHT)) * metrics.stature
    posture = {"collar": np.deg2rad(12.0) * arms,
               "spine": np.array([-np.deg2rad(rng.uniform(*OVERHEAD_TRUNK_EXTENSION_DEG)), 0.0, 0.0]),
               "neck": -np.deg2rad(rng.uniform(*OVERHEAD_NECK_EXTENSION_DEG))}
    shoulders = shoulder_positions(solve_posture(metrics, stance, **posture))
    targets, reached = overhead_hand_targets(shoulders, wish, stance.forward, stance.left,
                                             metrics.arm_length, bool(arms.all()))
    raised = {**posture, "hand_weight": arms, "hand_target": targets}
    params = {"both_arms": float(arms.all()), "hand_target_height": reached, "hand_wish_height": wish}
    return hold_task_plan(metrics, habits, rng, t, total, stance, OVERHEAD_TIMING, lambda: raised,
                          ("collar", "spine", "neck", "hand_weight"), OVERHEAD_WORK_AMPLITUDE, 0.6, params)
