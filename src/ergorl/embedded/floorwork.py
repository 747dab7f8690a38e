"""Floor-level work in a deep crouch: crouch down, reach forward to the floor and work there
(tying rebar, setting tiles or formwork), rise again; feet flat, heels down."""

from __future__ import annotations

import numpy as np

from ergorl.embedded import kinematics as kin
from ergorl.embedded.reaching import (
    POSTURE_REST, REACH_FRACTION, UP, HoldTiming, hold_task_plan, working_arms,
)
from ergorl.embedded.stance import ActivityPlan, sample_stance, shoulder_positions, solve_posture
from ergorl.embedded.subject import BodyMetrics, SubjectHabits

FLOOR_KNEE_DEG = (95.0, 120.0)  # knee flexion of the crouch
# Trunk inclination 30-62 deg: deeper, the head of a worker in a deep crouch drops below the fall
# detector's 0.6 m (safety.fall_head_height_m) while the pelvis is below 0.45 m.
FLOOR_PELVIS_PITCH_DEG = (15.0, 30.0)
FLOOR_SPINE_FLEXION_DEG = (15.0, 32.0)
FLOOR_NECK_FLEXION_DEG = (15.0, 35.0)  # looking down at the hands
FLOOR_TWIST_DEG = 20.0  # at most this trunk twist towards a work spot off to one side
FLOOR_SPOT_FORWARD = (0.25, 0.40)  # x leg length ahead of the stance centre
FLOOR_SPOT_HEIGHT = (0.05, 0.20)  # x leg length above the floor
FLOOR_SPOT_BEARING_DEG = 35.0  # work spots up to this bearing off the facing direction
FLOOR_WORK_AMPLITUDE = 0.03  # m, hand motion while working
FLOOR_TIMING = HoldTiming("crouch", "floor_work", move=1.2, hold=4.0, back=1.1, rest=0.6, hold_spread=0.3,
                          back_action="stand_up")


def plan_floor_work(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
                    t: np.ndarray, total: float) -> ActivityPlan:
    """Crouch, reach forward to a work spot on the floor with the working arm(s), work there, rise."""
    stance = sample_stance(metrics, habits, rng)
    arms = working_arms(habits, rng)
    centre = np.array([*stance.centre, 0.0])

    def crouch_pose() -> dict[str, object]:
        bearing = np.deg2rad(rng.uniform(-FLOOR_SPOT_BEARING_DEG, FLOOR_SPOT_BEARING_DEG))
        twist = float(np.clip(0.5 * bearing, -np.deg2rad(FLOOR_TWIST_DEG), np.deg2rad(FLOOR_TWIST_DEG)))
        posture = {"knee": np.deg2rad(rng.uniform(*FLOOR_KNEE_DEG)),
                   "pelvis_pitch": np.deg2rad(rng.uniform(*FLOOR_PELVIS_PITCH_DEG)),
                   "spine": np.array([np.deg2rad(rng.uniform(*FLOOR_SPINE_FLEXION_DEG)), twist, 0.0]),
                   "neck": np.deg2rad(rng.uniform(*FLOOR_NECK_FLEXION_DEG))}
        ahead = np.cos(bearing) * stance.forward + np.sin(bearing) * stance.left
        spot = (centre + rng.uniform(*FLOOR_SPOT_FORWARD) * metrics.leg_length * ahead
                + rng.uniform(*FLOOR_SPOT_HEIGHT) * metrics.leg_length * UP)
        medial = np.stack([-stance.left, stance.left]) * (0.12 if arms.all() else 0.0)
        shoulders = shoulder_positions(solve_posture(metrics, stance, **posture))
        targets = np.zeros((2, 3))
        for _ in range(2):  # the balance shift moves the shoulders a little once the arms reach out
            to_spot = spot - shoulders
            reach = np.minimum(np.linalg.norm(to_spot, axis=1), REACH_FRACTION * metrics.arm_length)
            targets = shoulders + reach[:, None] * kin.normalize(to_spot) + medial
            shoulders = shoulder_positions(solve_posture(metrics, stance, hand_weight=arms, hand_target=targets,
                                                         **posture))
        return {**posture, "hand_weight": arms, "hand_target": targets}

    return hold_task_plan(metrics, habits, rng, t, total, stance, FLOOR_TIMING, crouch_pose, POSTURE_REST,
                          FLOOR_WORK_AMPLITUDE, 0.3, {"both_arms": float(arms.all())})
