"""Deterministic, physically plausible construction-like activities in SMPL pose space: the registry.

This module names the activities and distractors and generates a sequence of any of them
(:func:`generate_sequence`); the pieces live in their own modules: time profiles
(:mod:`.profiles`), phase schedules (:mod:`.schedule`), subject habits and body metrics
(:mod:`.subject`), body plans (:mod:`.plan`), the IK and balance solver (:mod:`.solver`),
standing postures (:mod:`.stance`) and one planner module per activity family
(:mod:`.lifting`, :mod:`.floorwork`, :mod:`.reaching`, :mod:`.overhead`, :mod:`.gait` /
:mod:`.walking`, :mod:`.distractors`).

A stand-in for licensed AMASS motion capture: every sequence is built in the world from a few
smooth functions of time (foot placements, pelvis path, trunk posture, hand targets), then
turned into SMPL poses with analytic leg and arm IK (:mod:`.kinematics`). Trajectories are
evaluated at ``t = n / fps``, so any source rate samples the same continuous motion.

Conventions
-----------
* World: AMASS z-up, metres, floor at z = 0. ``root_orient`` is the global pelvis rotation,
  ``trans = pelvis_world - J_0`` (smplx rotates the root about the rest pelvis ``J_0``).
* Heading ``phi``: the world angle of the facing direction from +x, counter-clockwise; an
  upright body facing ``(cos phi, sin phi, 0)`` has ``root_orient = Rz(phi + 90 deg) Rx(90 deg)``
  (:func:`.kinematics.world_orientation`).
* Floor contact: a foot in contact has its SMPL foot joint at
  :data:`.subject.FOOT_JOINT_FLOOR_HEIGHT`
  (2.5 cm, the sole thickness under the foot joint); a flat foot has the rest orientation of
  the foot turned to its yaw, so its ankle sits at the rest-skeleton ankle height above that.
  During heel-off ("toe" contact) the foot pivots about the fixed foot joint.
* Contacts per frame and foot: :data:`.plan.CONTACT_SWING`, :data:`.plan.CONTACT_FLAT`,
  :data:`.plan.CONTACT_TOE`.
* Quasi-static frames (``GeneratedMotion.quasi_static``): both feet flat and the pelvis placed
  so that the whole-body centre of mass lies over the centre of the support polygon.
* Sequences start and end with quiet standing; an activity's cycle repeats to fill the duration
  (at least :data:`MIN_DURATION_S`), its holds lengthened rather than padding with standing.

Action vocabulary of the segments (:data:`.schedule.ACTION_VOCABULARY`):
``stand`` quiet standing; ``bend`` stooping down (also to put an object down); ``pick_up``
grasping at the bottom; ``straighten`` rising from a stoop; ``squat`` squatting down;
``stand_up`` rising from a squat, a crouch or a chair; ``crouch`` lowering into a crouch (also
the countermovement of a jump); ``reach_forward`` reaching out, holding and returning;
``reach_overhead`` raising / lowering the arms; ``overhead_work`` working with raised hands; ``floor_work`` working at floor level in a crouch;
``walk``; ``turn`` walking through a corner; ``crouch_walk``; ``wave``; ``jump`` push-off
and flight; ``land`` landing and absorbing; ``sit_down`` lowering onto and sitting on a chair.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ergorl.embedded import kinematics as kin
from ergorl.embedded.distractors import plan_jump, plan_sit, plan_wave
from ergorl.embedded.floorwork import plan_floor_work
from ergorl.embedded.lifting import plan_lift
from ergorl.embedded.overhead import plan_overhead
from ergorl.embedded.plan import CONTACT_FLAT, CONTACT_SWING, BodyPlan
from ergorl.embedded.reaching import plan_forward_reach
from ergorl.embedded.schedule import MotionSegment
from ergorl.embedded.solver import PoseState, solve_body_plan
from ergorl.embedded.stance import ActivityPlan
from ergorl.embedded.subject import BodyMetrics, SubjectHabits
from ergorl.embedded.walking import plan_gait

__all__ = ["ACTIVITIES", "DISTRACTORS", "MIN_DURATION_S", "GeneratedMotion", "MotionSegment", "SubjectHabits",
           "generate_sequence"]

log = logging.getLogger(__name__)

ACTIVITIES: tuple[str, ...] = ("stoop_pick", "twist_lift", "squat_pick", "floor_work", "forward_reach", "overhead_work",
                               "walk_turn", "crouch_walk")
DISTRACTORS: tuple[str, ...] = ("wave", "jump", "sit_down")
GAIT_ACTIVITIES: frozenset[str] = frozenset({"walk_turn", "crouch_walk"})
MIN_DURATION_S = 8.0  # every activity fits one (if need be, quicker) cycle between its standing phases
IK_RESIDUAL_WARN = 1e-4  # m


@dataclass
class GeneratedMotion:
    """An AMASS-style motion with its labelled phases and per-frame contact diagnostics."""

    root_orient: np.ndarray  # (N, 3)
    pose_body: np.ndarray  # (N, 63)
    trans: np.ndarray  # (N, 3)
    fps: float
    segments: list[MotionSegment]  # consecutive labelled phases covering the motion
    contacts: np.ndarray | None = None  # (N, 2) int8, CONTACT_* of the left / right foot
    quasi_static: np.ndarray | None = None  # (N,) bool: both feet flat, COM over the support centre
    params: dict[str, float] = field(default_factory=dict)  # sampled per-sequence parameters


_PLANNERS: Mapping[str, Callable[..., ActivityPlan]] = MappingProxyType({
    "stoop_pick": functools.partial(plan_lift, "stoop_pick"),
    "twist_lift": functools.partial(plan_lift, "twist_lift"),
    "squat_pick": functools.partial(plan_lift, "squat_pick"),
    "floor_work": plan_floor_work,
    "forward_reach": plan_forward_reach,
    "overhead_work": plan_overhead,
    "walk_turn": functools.partial(plan_gait, "walk_turn"),
    "crouch_walk": functools.partial(plan_gait, "crouch_walk"),
    "wave": plan_wave,
    "jump": plan_jump,
    "sit_down": plan_sit,
})


def _to_amass(state: PoseState) -> tuple[np.ndarray, np.ndarray]:
    """Continuous axis-angle root_orient (N, 3) and pose_body (N, 63) of solved local rotations."""
    rotvecs = kin.unwrap_axis_angle(kin.matrix_to_axis_angle(state.local_rotations[:, : 1 + kin.NUM_BODY_JOINTS]))
    return rotvecs[:, 0], rotvecs[:, 1:].reshape(-1, 3 * kin.NUM_BODY_JOINTS)


def _check_contacts(activity: str, plan: BodyPlan, state: PoseState) -> None:
    grounded = plan.feet.contact != CONTACT_SWING
    worst = float(np.max(state.leg_residual[grounded], initial=0.0))
    if worst > IK_RESIDUAL_WARN:
        log.warning("%s: stance-leg IK misses its target by %.1f mm", activity, 1e3 * worst)


def generate_sequence(activity: str, rest_joints: np.ndarray, habits: SubjectHabits, fps: float,
                      duration_s: float, rng: np.random.Generator, load_fraction: float = 0.0) -> GeneratedMotion:
    """Generate one sequence of ``activity`` (an ACTIVITY or a DISTRACTOR) for one subject.

    ``rest_joints`` (24, 3) is the subject's rest skeleton in the canonical frame; all distances
    derive from it and from ``habits``. The motion is sampled at ``t = n / fps`` for
    ``n < round(duration_s * fps)``; the same ``rng`` state gives the same motion. A demonstration
    load at the hands (``load_fraction`` = load / body mass) is counterbalanced wherever the plan
    balances (quasi-static phases); it draws nothing from ``rng``.
    """
    if activity not in _PLANNERS:
        raise ValueError(f"unknown activity {activity!r}; expected one of {ACTIVITIES + DISTRACTORS}")
    if not fps > 0.0:
        raise ValueError(f"fps must be positive, got {fps}")
    if duration_s < MIN_DURATION_S:
        raise ValueError(f"duration_s must be at least {MIN_DURATION_S} s, got {duration_s}")
    metrics = BodyMetrics.from_rest(rest_joints)
    n = int(round(duration_s * fps))
    t = np.arange(n) / fps
    total = n / fps
    extra = {"load_fraction": load_fraction} if activity in GAIT_ACTIVITIES else {}  # the gait plans its COM with the load
    planned = _PLANNERS[activity](metrics, habits, rng, t, total, **extra)
    state = solve_body_plan(metrics, planned.plan, load_fraction)
    _check_contacts(activity, planned.plan, state)
    root_orient, pose_body = _to_amass(state)
    plan = planned.plan
    both_flat = np.all(plan.feet.contact == CONTACT_FLAT, axis=1)
    quasi_static = both_flat & (plan.balance >= 1.0 - 1e-9)
    log.debug("%s: %d frames at %.2f Hz, %d segments, params %s", activity, n, fps, len(planned.segments),
              planned.params)
    return GeneratedMotion(root_orient, pose_body, state.trans, float(fps), planned.segments,
                           plan.feet.contact.copy(), quasi_static, planned.params)
