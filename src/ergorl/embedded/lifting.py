"""Lifting activities: stoop, squat and twisting pick-ups of an object from near the floor and putting it down.

``stoop_pick`` and ``squat_pick`` lift from in front of the feet; ``twist_lift`` picks the object
up beside the feet and puts it down on the other side, twisting and side-bending the trunk
towards each spot with the feet planted (an asymmetric transfer, as when stacking blocks).
Objects lie at floor level (a fraction of the leg length above the floor), so a stoop reaches
60-100 deg of trunk inclination.
"""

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
LIFT_NECK_FLEXION_DEG = (10.0, 35.0)  # neck flexion at the bottom: looking down at the object
PICK_REACH = 0.90  # shoulder-hand distance at the bottom as a fraction of the arm's reach
PICK_DEPTH_RANGE = (0.25, 1.0)
PICK_FORWARD = (0.30, 0.45)  # x leg length: object ahead of the stance centre
PICK_HEIGHT = (0.05, 0.30)  # x leg length: grasp height above the floor (floor-level objects)
TWIST_BEARING_DEG = (35.0, 70.0)  # twist_lift: bearing of each spot off the facing direction
TWIST_SHARE = 0.5  # trunk twist towards the spot, share of its bearing
SIDE_BEND_SHARE = 0.25  # trunk side bend towards the spot, share of its bearing
TWIST_STRATEGY = (0.15, 0.6)  # twist_lift: lift strategy range (stoop-like to half squat), shaded by the habit


def _effective_lift_strategy(activity: str, lift_strategy: float) -> float:
    """A stoop_pick stays stoop-like, a squat_pick squat-like and a twist_lift in between, shaded by the habit."""
    s = float(np.clip(lift_strategy, 0.0, 1.0))
    if activity == "twist_lift":
        return _lerp(TWIST_STRATEGY, s)
    return 0.55 * s if activity == "stoop_pick" else 0.55 + 0.45 * s


def _lerp(pair: tuple[float, float], weight: float) -> float:
    return pair[0] + weight * (pair[1] - pair[0])


def _lift_posture(strategy: float, depth: float, bearing: float = 0.0, neck_flexion: float = 0.0) -> dict[str, object]:
    """Posture channels ``depth`` (0 upright .. 1 bottom) of the way into a lift of ``strategy``
    towards a spot at ``bearing`` (rad, left +) off the facing direction (the trunk twists and
    side-bends towards it), with ``neck_flexion`` (rad) at the bottom."""
    pitch, spine = depth * _lerp(LIFT_PELVIS_PITCH, strategy), depth * _lerp(LIFT_SPINE_FLEXION, strategy)
    twist, side = depth * TWIST_SHARE * bearing, -depth * SIDE_BEND_SHARE * bearing  # side bend: + to the right
    return {
        "knee": KNEE_STAND + depth * (_lerp(LIFT_KNEE, strategy) - KNEE_STAND),
        "pelvis_pitch": pitch,
        "spine": np.array([spine, twist, side]),
        "neck": depth * neck_flexion,
    }


def _solve_lift_depth(metrics: BodyMetrics, stance: Stance, strategy: float, handles: np.ndarray,
                      bearing: float = 0.0) -> tuple[float, np.ndarray]:
    """Bend depth (0..1 of the bottom posture) at which the hands reach ``handles`` (2, 3).

    Handles out of reach even at full depth are raised towards the shoulders until they are
    reachable (the subject grasps as low as the chosen strategy allows); returns (depth, handles).
    """
    def shoulders_at(depth: float, targets: np.ndarray) -> np.ndarray:
        return shoulder_positions(solve_posture(metrics, stance, hand_weight=np.ones(2), hand_target=targets,
                                                **_lift_posture(strategy, depth, bearing)))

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
    """Pick an object up from near the floor, hold it, put it down (``stoop_pick``, ``squat_pick``
    or ``twist_lift``)."""
    strategy = _effective_lift_strategy(activity, habits.lift_strategy)
    down, up = ("squat", "stand_up") if activity == "squat_pick" else ("bend", "straighten")
    twisting = activity == "twist_lift"
    side = (1.0 if rng.random() < 0.5 else -1.0) if twisting else 0.0  # twist_lift: the pick-up side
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

    def floor_handles(bearing: float) -> np.ndarray:
        forward = rng.uniform(*PICK_FORWARD) * metrics.leg_length
        height = rng.uniform(*PICK_HEIGHT) * metrics.leg_length
        lateral = rng.uniform(-0.04, 0.04)
        c, s_ = np.cos(bearing), np.sin(bearing)
        ahead, beside = c * stance.forward + s_ * stance.left, -s_ * stance.forward + c * stance.left
        spot = centre + forward * ahead + lateral * beside + [0.0, 0.0, height]
        return hand_pair(spot, beside, half_width)

    def bottom(bearing: float) -> dict[str, object]:
        depth, handles = _solve_lift_depth(metrics, stance, strategy, floor_handles(bearing), bearing)
        depths.append(depth)
        heights.append(float(handles[:, 2].mean()))
        neck = float(np.deg2rad(rng.uniform(*LIFT_NECK_FLEXION_DEG)))
        return {**_lift_posture(strategy, depth, bearing, neck), "hand_weight": np.ones(2), "hand_target": handles}

    def bearing(sign: float) -> float:
        return sign * float(np.deg2rad(rng.uniform(*TWIST_BEARING_DEG))) if twisting else 0.0

    def cycle() -> list[Phase]:
        tempo = habits.tempo
        pick, place = bottom(bearing(side)), bottom(bearing(-side))
        upright_carry = {**_lift_posture(strategy, 0.0), "hand_weight": np.ones(2), "hand_target": carry_hands}
        upright_free = {**_lift_posture(strategy, 0.0), "hand_weight": np.zeros(2)}
        return [
            Phase(down, jitter(rng, 1.0, tempo), pick),
            Phase("pick_up", jitter(rng, 1.8, tempo), pick, stretchable=True),  # grasping, freeing the object
            Phase(up, jitter(rng, 1.1, tempo), upright_carry),
            Phase("stand", jitter(rng, 0.4, tempo), upright_carry, stretchable=True),  # holding the object
            Phase(down, jitter(rng, 0.9, tempo), place),
            Phase(down, jitter(rng, 1.2, tempo), place),  # placing it
            Phase(up, jitter(rng, 1.0, tempo), upright_free),
            Phase("stand", jitter(rng, 0.4, tempo), upright_free),
        ]

    schedule, cycles = cyclic_schedule(stance, rng, cycle, total)
    params = {"lift_strategy_effective": strategy, "cycles": cycles, "twist_side": side,
              "depth_mean": float(np.mean(depths[: 2 * cycles])),
              "hand_height_mean": float(np.mean(heights[: 2 * cycles]))}
    return schedule_plan(metrics, stance, schedule, t, params)
