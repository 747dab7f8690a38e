"""Forward reaching: reach out with one or both arms, hold with small manipulation motions, return.

Also the helpers the other arm tasks share: which arms work, the figure-of-eight hand
oscillation of a task hold, and the phases of one task-hold cycle.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ergorl.embedded import kinematics as kin
from ergorl.embedded.schedule import Phase, jitter
from ergorl.embedded.stance import (
    ActivityPlan, Stance, cyclic_schedule, neutral_channels, sample_stance, schedule_plan, shoulder_positions,
    solve_posture,
)
from ergorl.embedded.subject import BodyMetrics, SubjectHabits

REACH_FRACTION = 0.92  # target distance / arm reach for reaches and overhead work
REACH_PELVIS_PITCH_DEG = (10.0, 30.0)  # forward reach: leaning over a bench or into a low shelf
REACH_SPINE_FLEXION_DEG = (15.0, 40.0)
REACH_NECK_DEG = (-10.0, 25.0)  # neck flexion (< 0: looking ahead, > 0: down at the hands)
REACH_DOWN_DEG = (10.0, 45.0)  # the reach's direction below the horizontal
REACH_BEARING_DEG = 40.0  # the reach's direction up to this far to either side (the trunk twists half)
UP = np.array([0.0, 0.0, 1.0])
POSTURE_REST = ("knee", "pelvis_pitch", "spine", "neck", "hand_weight")  # channels a hold task returns to neutral
MANIPULATION_AMPLITUDE = 0.015  # m, small hand motion while holding a forward reach
WORK_FREQUENCY = 1.2  # Hz at tempo 1


def working_arms(habits: SubjectHabits, rng: np.random.Generator) -> np.ndarray:
    """(2,) weight per arm: the dominant arm, or both arms half of the time."""
    weights = np.ones(2) if rng.random() < 0.5 else np.zeros(2)
    weights[habits.dominant] = 1.0
    return weights


def oscillation(t: np.ndarray, lateral: np.ndarray, up: np.ndarray, amplitude: float, frequency: float,
                 phase: float, vertical_share: float) -> np.ndarray:
    """(N, 2, 3) figure-of-eight hand offsets (same for both hands)."""
    w = 2.0 * np.pi * frequency * t + phase
    offset = amplitude * (np.sin(w)[:, None] * lateral + vertical_share * np.sin(2.0 * w)[:, None] * up)
    return np.repeat(offset[:, None], 2, axis=1)


@dataclass(frozen=True)
class HoldTiming:
    """Durations (s at tempo 1, jittered) of a task-hold cycle and the labels of its phases.

    The cycle moves to the task pose (``move``), ramps the work motion in (``ramp``, not
    jittered), holds (``hold``, stretchable, +-``hold_spread``), ramps it out, moves back
    (``back``, labelled ``back_action``, by default the move's label) and stands (``rest``, +-30 %).
    """

    move_action: str
    hold_action: str
    move: float
    hold: float
    back: float
    rest: float
    ramp: float = 0.3
    hold_spread: float = 0.15
    back_action: str | None = None


def hold_cycle(rng: np.random.Generator, tempo: float, timing: HoldTiming, pose: Mapping[str, object],
               rest: Mapping[str, object]) -> list[Phase]:
    """The phases of one task-hold cycle: to ``pose``, work there, back to ``rest``, stand."""
    return [
        Phase(timing.move_action, jitter(rng, timing.move, tempo), {**pose, "work": 0.0}),
        Phase(timing.hold_action, timing.ramp, {"work": 1.0}),
        Phase(timing.hold_action, jitter(rng, timing.hold, tempo, timing.hold_spread), {"work": 1.0},
              stretchable=True),
        Phase(timing.hold_action, timing.ramp, {"work": 0.0}),
        Phase(timing.back_action or timing.move_action, jitter(rng, timing.back, tempo), rest),
        Phase("stand", jitter(rng, timing.rest, tempo, 0.3), rest),
    ]


def hold_task_plan(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator, t: np.ndarray,
                   total: float, stance: Stance, timing: HoldTiming, pose: Callable[[], Mapping[str, object]],
                   rest_channels: tuple[str, ...], amplitude: float, vertical_share: float,
                   params: Mapping[str, float]) -> ActivityPlan:
    """A task-hold activity: quiet standing, cycles of :func:`hold_cycle` to ``pose()`` (called once
    per cycle) and back to the neutral ``rest_channels``, with the figure-of-eight work motion of
    ``amplitude`` (m) during the holds, then quiet standing; ``params`` are recorded after the
    number of cycles."""
    neutral = neutral_channels(stance)
    rest = {k: neutral[k] for k in rest_channels}

    def cycle() -> list[Phase]:
        return hold_cycle(rng, habits.tempo, timing, pose(), rest)

    schedule, cycles = cyclic_schedule(stance, rng, cycle, total)
    phase = float(rng.uniform(0.0, 2.0 * np.pi))
    work = functools.partial(oscillation, lateral=stance.left, up=UP, amplitude=amplitude,
                             frequency=WORK_FREQUENCY * habits.tempo, phase=phase, vertical_share=vertical_share)
    return schedule_plan(metrics, stance, schedule, t, {"cycles": cycles, **params}, work)


REACH_TIMING = HoldTiming("reach_forward", "reach_forward", move=1.0, hold=3.0, back=0.9, rest=0.6, hold_spread=0.3)


def plan_forward_reach(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
                        t: np.ndarray, total: float) -> ActivityPlan:
    """Reach forward and down (to one side, twisting) with the working arm(s), hold with small motions, return."""
    stance = sample_stance(metrics, habits, rng)
    arms = working_arms(habits, rng)

    def reach_pose() -> dict[str, object]:
        bearing = np.deg2rad(rng.uniform(-REACH_BEARING_DEG, REACH_BEARING_DEG))
        posture = {"pelvis_pitch": np.deg2rad(rng.uniform(*REACH_PELVIS_PITCH_DEG)),
                   "spine": np.array([np.deg2rad(rng.uniform(*REACH_SPINE_FLEXION_DEG)), 0.5 * bearing, 0.0]),
                   "knee": np.deg2rad(rng.uniform(6.0, 20.0)), "neck": np.deg2rad(rng.uniform(*REACH_NECK_DEG))}
        down = np.deg2rad(rng.uniform(*REACH_DOWN_DEG))
        ahead = np.cos(bearing) * stance.forward + np.sin(bearing) * stance.left
        direction = np.cos(down) * ahead - np.sin(down) * UP
        medial = np.stack([-stance.left, stance.left]) * (0.15 if arms.all() else 0.0)
        targets = np.zeros((2, 3))
        shoulders = shoulder_positions(solve_posture(metrics, stance, **posture))
        for _ in range(2):  # the balance shift moves the shoulders a little once the arms reach out
            targets = shoulders + REACH_FRACTION * metrics.arm_length * kin.normalize(direction + medial)
            shoulders = shoulder_positions(solve_posture(metrics, stance, hand_weight=arms, hand_target=targets,
                                                         **posture))
        return {**posture, "hand_weight": arms, "hand_target": targets}

    return hold_task_plan(metrics, habits, rng, t, total, stance, REACH_TIMING, reach_pose, POSTURE_REST,
                          MANIPULATION_AMPLITUDE, 0.5, {"both_arms": float(arms.all())})
