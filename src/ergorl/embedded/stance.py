"""Standing postures: feet fixed flat on the floor, balanced posture channels and scheduled plans.

:class:`Stance` (the two flat feet), the neutral posture channels, single solved postures
(:func:`solve_posture`), and :class:`ActivityPlan`, what an activity planner hands to the
solver, built from a phase schedule (:func:`schedule_plan`, :func:`cyclic_schedule`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ergorl.embedded import kinematics as kin
from ergorl.embedded.plan import CONTACT_FLAT, BodyPlan, FootTracks, HandPlan
from ergorl.embedded.schedule import FINAL_STAND_S, INITIAL_STAND_S, MotionSegment, Phase, Schedule, fill_with_cycles
from ergorl.embedded.solver import PoseState, solve_body_plan
from ergorl.embedded.subject import LEFT, RIGHT, BodyMetrics, SubjectHabits

KNEE_STAND = np.deg2rad(5.0)  # quiet standing: knees just off full extension


@dataclass(frozen=True)
class Stance:
    """Feet fixed flat on the floor, ``width`` apart (ankle centres), centred on ``centre``."""

    heading: float
    centre: np.ndarray  # (2,)
    width: float

    @property
    def forward(self) -> np.ndarray:
        """World unit vector (3,) of the facing direction."""
        return np.array([np.cos(self.heading), np.sin(self.heading), 0.0])

    @property
    def left(self) -> np.ndarray:
        """World unit vector (3,) to the subject's left."""
        return np.array([-np.sin(self.heading), np.cos(self.heading), 0.0])

    def feet(self, metrics: BodyMetrics, n: int) -> FootTracks:
        """Both feet flat on the floor at the stance for ``n`` frames."""
        centre = np.array([*self.centre, 0.0])
        ankles = np.stack([centre + sign * self.width / 2.0 * self.left + [0.0, 0.0, metrics.ankle_height[s]]
                           for s, sign in ((LEFT, 1.0), (RIGHT, -1.0))])
        flat = kin.world_orientation(np.full(2, self.heading))
        offsets = np.stack([metrics.skeleton.ankle_to_foot(s) for s in kin.SIDES])
        pivots = ankles + np.einsum("sij,sj->si", flat, offsets)
        return FootTracks(
            pivot=np.broadcast_to(pivots, (n, 2, 3)).copy(),
            yaw=np.full((n, 2), self.heading),
            pitch=np.zeros((n, 2)),
            contact=np.full((n, 2), CONTACT_FLAT, dtype=np.int8),
        )


HAND_TARGET_GATE = MappingProxyType({"hand_target": "hand_weight"})  # a hand's target matters only when weighted


def neutral_channels(stance: Stance) -> dict[str, object]:
    """Quiet standing, arms relaxed: the initial value of every posture channel."""
    return {
        "knee": KNEE_STAND, "pelvis_pitch": 0.0, "spine": np.zeros(3), "neck": 0.0, "collar": np.zeros(2),
        "hand_weight": np.zeros(2), "hand_target": np.tile(np.array([*stance.centre, 1.0]), (2, 1)),
        "work": 0.0,
    }


def _posture_plan(metrics: BodyMetrics, stance: Stance, channels: Mapping[str, np.ndarray],
                  work_offset: np.ndarray | None = None) -> BodyPlan:
    """A double-support, balanced plan from evaluated posture channels (N, ...)."""
    n = np.asarray(channels["knee"]).shape[0]
    target = np.asarray(channels["hand_target"], dtype=float)
    if work_offset is not None:
        target = target + np.asarray(channels["work"])[:, None, None] * work_offset
    return BodyPlan(
        pelvis_xy=np.broadcast_to(stance.centre, (n, 2)).copy(),
        heading=np.full(n, stance.heading),
        pelvis_pitch=np.asarray(channels["pelvis_pitch"], dtype=float),
        spine=np.asarray(channels["spine"], dtype=float),
        neck=np.asarray(channels["neck"], dtype=float),
        collar=np.asarray(channels["collar"], dtype=float),
        feet=stance.feet(metrics, n),
        hands=HandPlan(np.zeros((n, 2)), np.asarray(channels["hand_weight"], dtype=float), target),
        balance=np.ones(n),
        knee=np.asarray(channels["knee"], dtype=float),
    )


def solve_posture(metrics: BodyMetrics, stance: Stance, **overrides: object) -> PoseState:
    """Solve one balanced frame of the neutral posture with some channels overridden."""
    channels = {**neutral_channels(stance), **overrides}
    return solve_body_plan(metrics, _posture_plan(metrics, stance, {k: np.asarray(v, dtype=float)[None]
                                                                    for k, v in channels.items()}))


def shoulder_positions(state: PoseState) -> np.ndarray:
    """World (2, 3) left / right shoulder positions of the first frame of ``state``."""
    j = kin.JOINT_INDEX
    return state.joints[0, [j["left_shoulder"], j["right_shoulder"]]]


def sample_stance(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator) -> Stance:
    """A random heading and place, and the habitual stance width kept within the body's limits."""
    heading = float(rng.uniform(-np.pi, np.pi))
    centre = rng.uniform(-0.5, 0.5, 2)
    width = float(np.clip(habits.stance_width, 0.9 * metrics.hip_width, 0.35 * metrics.stature))
    return Stance(heading, centre, width)


@dataclass(frozen=True)
class ActivityPlan:
    """What an activity planner hands to the solver."""

    plan: BodyPlan
    segments: list[MotionSegment]
    params: dict[str, float]


def schedule_plan(metrics: BodyMetrics, stance: Stance, schedule: Schedule, t: np.ndarray,
                   params: dict[str, float],
                   work_offset: Callable[[np.ndarray], np.ndarray] | None = None) -> ActivityPlan:
    """The activity plan of a schedule evaluated at times ``t``, with an optional work-motion offset of the hands."""
    channels = schedule.evaluate(t)
    offset = None if work_offset is None else work_offset(t)
    return ActivityPlan(_posture_plan(metrics, stance, channels, offset), schedule.segments(), params)


def cyclic_schedule(stance: Stance, rng: np.random.Generator, cycle: Callable[[], list[Phase]],
                     total: float) -> tuple[Schedule, int]:
    """Quiet standing, then cycles of ``cycle()`` phases filling ``total`` s, then quiet standing."""
    schedule = Schedule(neutral_channels(stance), gated=HAND_TARGET_GATE)
    schedule.add("stand", rng.uniform(*INITIAL_STAND_S))
    cycles = fill_with_cycles(schedule, cycle, total, final_stand=FINAL_STAND_S)
    return schedule, cycles


def hand_pair(centre: np.ndarray, lateral: np.ndarray, half_width: float) -> np.ndarray:
    """(2, 3) left / right hand targets ``half_width`` either side of ``centre``."""
    return np.stack([centre + half_width * lateral, centre - half_width * lateral])
