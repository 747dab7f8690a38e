"""Lifting activities: stoop and squat pick-ups of an object from near the floor and putting it down."""

from __future__ import annotations

import functools
import logging

import numpy as np
from scipy.optimize import brentq

from ergorl.embedded import kinematics as kin
from ergorl.embedded.schedule import Phase, jitter
from ergorl.embedded.stance import (
    KNEE_STAND, ActivityPlan, Stance, cyclic_schedule, hand_pair, sample_stance, schedule_plan, shoulder_positions,
    solve_posture,
)
from ergorl.embedded.subject import BodyMetrics, SubjectHabits

log = logging.getLogger(__name__)

# Bottom posture of a lift, from stoop (strategy 0) to squat (strategy 1).
LIFT_KNEE = (np.deg2rad(15.0), np.deg2rad(110.0))
LIFT_PELVIS_PITCH = (np.deg2rad(72.0), np.deg2rad(30.0))
LIFT_SPINE_FLEXION = (np.deg2rad(50.0), np.deg2rad(24.0))
LIFT_NECK_SHARE = -0.35  # neck extension relative to the trunk inclination: looks ahead of the hands
PICK_REACH = 0.90  # shoulder-hand distance at the bottom as a fraction of the arm's reach
PICK_DEPTH_RANGE = (0.25, 1.0)


def _effective_lift_strategy(activity: str, lift_strategy: float) -> float:
    """A stoop_pick stays stoop-like and a squat_pick squat-like, shaded by the habit."""
    s = float(np.clip(lift_strategy, 0.0, 1.0))
    return 0.55 * s if activity == "stoop_pick" else 0.55 + 0.45 * s


def _lerp(pair: tuple[float, float], weight: float) -> float:
    return pair[0] + weight * (pair[1] - pair[0])


def _lift_posture(strategy: float, depth: float) -> dict[str, object]:
    """Posture channels ``depth`` (0 upright .. 1 bottom) of the way into a lift of ``strategy``."""
    pitch, spine = depth * _lerp(LIFT_PELVIS_PITCH, strategy), depth * _lerp(LIFT_SPINE_FLEXION, strategy)
    return {
        "knee": KNEE_STAND + depth * (_lerp(LIFT_KNEE, strategy) - KNEE_STAND),
        "pelvis_pitch": pitch,
        "spine": np.array([spine, 0.0, 0.0]),
        "neck": LIFT_NECK_SHARE * (pitch + spine),
    }


def _solve_lift_depth(metrics: BodyMetrics, stance: Stance, strategy: float,
                      handles: np.ndarray) -> tuple[float, np.ndarray]:
    """Bend depth (0..1 of the bottom posture) at which the hands reach ``handles`` (2, 3).

    Handles out of reach even at full depth are raised towards the shoulders until they are
    reachable (the subject grasps as low as the chosen strategy allows); returns (depth, handles).
    """
    def shoulders_at(depth: float, targets: np.ndarray) -> np.ndarray:
        return shoulder_positions(solve_posture(metrics, stance, hand_weight=np.ones(2), hand_target=targets,
                                         **_lift_posture(strategy, depth)))

    @functools.cache
    def excess(depth: float) -> float:
        reach = np.linalg.norm(shoulders_at(depth, handles) - handles, axis=1) / metrics.arm_length
        return float(np.max(reach) - PICK_REACH)

    lo, hi = PICK_DEPTH_RANGE
    if excess(lo) < 0.0:
        return lo, handles
    if excess(hi) <= 0.0:
        return float(brentq(excess, lo, hi, xtol=2e-3)), handles
    for _ in range(3):  # the balance shift moves the shoulders slightly as the handles move
        shoulders = shoulders_at(hi, handles)
        handles = shoulders + PICK_REACH * metrics.arm_length * kin.normalize(handles - shoulders)
    log.debug("lift handles raised to %.2f m to stay within reach", float(handles[:, 2].mean()))
    return hi, handles


def plan_lift(activity: str, metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
               t: np.ndarray, total: float) -> ActivityPlan:
    """Pick an object up from near the floor, hold it, put it down (``stoop_pick`` or ``squat_pick``)."""
    strategy = _effective_lift_strategy(activity, habits.lift_strategy)
    down, up = ("bend", "straighten") if activity == "stoop_pick" else ("squat", "stand_up")
    stance = sample_stance(metrics, habits, rng)
    standing = solve_posture(metrics, stance)
    shoulders = shoulder_positions(standing)
    half_width = 0.4 * metrics.shoulder_width
    centre = np.array([*stance.centre, 0.0])
    carry = (shoulders.mean(axis=0) + 0.45 * metrics.arm_length * stance.forward
             - 0.65 * metrics.arm_length * np.array([0.0, 0.0, 1.0]))
    carry_hands = hand_pair(carry, stance.left, half_width)
    depths: list[float] = []
    heights: list[float] = []

    def floor_handles() -> np.ndarray:
        forward = rng.uniform(0.30, 0.45) * metrics.leg_length
        height = rng.uniform(0.25, 0.40) * metrics.leg_length
        lateral = rng.uniform(-0.04, 0.04)
        spot = centre + forward * stance.forward + lateral * stance.left + [0.0, 0.0, height]
        return hand_pair(spot, stance.left, half_width)

    def bottom(handles: np.ndarray) -> dict[str, object]:
        depth, handles = _solve_lift_depth(metrics, stance, strategy, handles)
        depths.append(depth)
        heights.append(float(handles[:, 2].mean()))
        return {**_lift_posture(strategy, depth), "hand_weight": np.ones(2), "hand_target": handles}

    def cycle() -> list[Phase]:
        tempo = habits.tempo
        pick, place = bottom(floor_handles()), bottom(floor_handles())
        upright_carry = {**_lift_posture(strategy, 0.0), "hand_weight": np.ones(2), "hand_target": carry_hands}
        upright_free = {**_lift_posture(strategy, 0.0), "hand_weight": np.zeros(2)}
        return [
            Phase(down, jitter(rng, 1.0, tempo), pick),
            Phase("pick_up", jitter(rng, 0.4, tempo), pick, stretchable=True),
            Phase(up, jitter(rng, 1.1, tempo), upright_carry),
            Phase("stand", jitter(rng, 0.6, tempo), upright_carry, stretchable=True),  # holding the object
            Phase(down, jitter(rng, 0.9, tempo), place),
            Phase(down, jitter(rng, 0.3, tempo), place),  # putting it down
            Phase(up, jitter(rng, 1.0, tempo), upright_free),
            Phase("stand", jitter(rng, 0.6, tempo), upright_free),
        ]

    schedule, cycles = cyclic_schedule(stance, rng, cycle, total)
    params = {"lift_strategy_effective": strategy, "cycles": cycles, "depth_mean": float(np.mean(depths[: 2 * cycles])),
              "hand_height_mean": float(np.mean(heights[: 2 * cycles]))}
    return schedule_plan(metrics, stance, schedule, t, params)
