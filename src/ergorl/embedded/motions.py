"""Deterministic, physically plausible construction-like activities in SMPL pose space.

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
* Floor contact: a foot in contact has its SMPL foot joint at ``FOOT_JOINT_FLOOR_HEIGHT``
  (2.5 cm, the sole thickness under the foot joint); a flat foot has the rest orientation of
  the foot turned to its yaw, so its ankle sits at the rest-skeleton ankle height above that.
  During heel-off ("toe" contact) the foot pivots about the fixed foot joint.
* Contacts per frame and foot: :data:`CONTACT_SWING`, :data:`CONTACT_FLAT`, :data:`CONTACT_TOE`.
* Quasi-static frames (``GeneratedMotion.quasi_static``): both feet flat and the pelvis placed
  so that the whole-body centre of mass lies over the centre of the support polygon.
* Sequences start and end with quiet standing; an activity's cycle repeats to fill the duration
  (at least :data:`MIN_DURATION_S`), its holds lengthened rather than padding with standing.

Action vocabulary of the segments (:data:`ACTION_VOCABULARY`):
``stand`` quiet standing; ``bend`` stooping down (also to put an object down); ``pick_up``
grasping at the bottom; ``straighten`` rising from a stoop; ``squat`` squatting down;
``stand_up`` rising from a squat, a crouch or a chair; ``crouch`` lowering into a crouch (also
the countermovement of a jump); ``reach_forward`` reaching out, holding and returning;
``reach_overhead`` raising / lowering the arms; ``overhead_work`` working with raised hands;
``walk``; ``turn`` walking through a corner; ``crouch_walk``; ``wave``; ``jump`` push-off
and flight; ``land`` landing and absorbing; ``sit_down`` lowering onto and sitting on a chair.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import minimum_filter1d
from scipy.optimize import brentq
from scipy.special import logsumexp

from ergorl.embedded import kinematics as kin

log = logging.getLogger(__name__)

ACTIVITIES: tuple[str, ...] = ("stoop_pick", "squat_pick", "forward_reach", "overhead_work", "walk_turn", "crouch_walk")
DISTRACTORS: tuple[str, ...] = ("wave", "jump", "sit_down")
ACTION_VOCABULARY: tuple[str, ...] = (
    "stand", "bend", "pick_up", "straighten", "squat", "crouch", "reach_forward", "reach_overhead",
    "overhead_work", "walk", "turn", "crouch_walk", "wave", "jump", "land", "sit_down", "stand_up",
)

CONTACT_SWING, CONTACT_FLAT, CONTACT_TOE = 0, 1, 2
LEFT, RIGHT = 0, 1

GRAVITY = 9.81  # m/s^2
FOOT_JOINT_FLOOR_HEIGHT = 0.025  # m: SMPL foot joint above the floor for a foot in contact
STATURE_PER_HEAD_JOINT_HEIGHT = 1.066  # crown of the head above the floor / head joint height
MIN_DURATION_S = 8.0  # every activity fits one (if need be, quicker) cycle between its standing phases
MIN_CYCLE_SPEEDUP = 0.4  # a first cycle may be compressed to this fraction of its duration to fit
MAX_HOLD_STRETCH = 3.0  # holds may last up to this many times their planned duration to fill a sequence
INITIAL_STAND_S = (1.0, 1.6)  # quiet standing before the activity (uniform range)
FINAL_STAND_S = 1.0  # at least this much quiet standing after it

KNEE_STAND = np.deg2rad(5.0)  # quiet standing: knees just off full extension
KNEE_REACH_MIN = np.deg2rad(2.5)  # the pelvis never rises beyond legs this straight
PELVIS_SOFTMIN_TAU = 0.0015  # m: smoothness of the pelvis-height reach limit
SPINE_SPLIT = (0.40, 0.35, 0.25)  # share of trunk rotation taken by spine1, spine2, spine3
NECK_SPLIT = (0.6, 0.4)  # share of neck rotation taken by neck, head
BALANCE_TOLERANCE = 1e-5  # m: COM-over-support convergence
BALANCE_MAX_ITERATIONS = 12
BALANCE_GAIN = 1.25  # pelvis shift per metre of COM error: the COM follows the pelvis with a gain ~0.8
IK_RESIDUAL_WARN = 1e-4  # m

# Relaxed (hanging) arms and elbow orientation, in the heading frame (forward, outward, up).
RELAXED_ARM_REACH = 0.96  # hand at this fraction of the straight-arm reach: elbow ~ 25 deg
RELAXED_ARM_TILT = (0.10, 0.12)  # forward, outward tilt of the hanging arm direction
ARM_SAFE_REACH = 0.97  # blended hand targets stay within this fraction of the arm's reach
ARM_SAFE_TAU = 0.01  # m, softness of that limit
RELAXED_ELBOW_POLE = (-1.0, 0.25, 0.0)  # a hanging arm's elbow points backwards
TASK_ELBOW_POLE = (0.0, 1.0, -0.5)  # a working arm's elbow points outwards and down


# ============================================================================ public types


@dataclass(frozen=True)
class SubjectHabits:
    """Individual movement habits of a synthetic worker."""

    lift_strategy: float  # 0 = stoop (trunk flexion, near-straight knees) ... 1 = squat (deep knees, upright trunk)
    reach_height: float  # preferred reach/overhead hand height as a fraction of stature, e.g. 0.6..1.25
    tempo: float  # speed multiplier, 0.8 (slow) .. 1.25 (fast)
    stance_width: float  # metres between feet, 0.15..0.40
    step_length: float  # metres, 0.55..0.80
    arm_dominance: str  # "right" | "left"

    def __post_init__(self) -> None:
        if self.arm_dominance not in kin.SIDES:
            raise ValueError(f"arm_dominance must be 'left' or 'right', got {self.arm_dominance!r}")
        for name in ("reach_height", "tempo", "stance_width", "step_length"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"SubjectHabits.{name} must be positive, got {getattr(self, name)!r}")

    @property
    def dominant(self) -> int:
        return LEFT if self.arm_dominance == "left" else RIGHT


@dataclass(frozen=True)
class MotionSegment:
    """A labelled phase [start_t, end_t) in seconds."""

    start_t: float
    end_t: float
    action: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_t", float(self.start_t))
        object.__setattr__(self, "end_t", float(self.end_t))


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


# ============================================================================ time profiles


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk 0 -> 1 transition on u in [0, 1] (clamped): zero velocity and acceleration at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def minimum_jerk_integral(u: np.ndarray) -> np.ndarray:
    """Integral of :func:`minimum_jerk` from 0 to u, continued linearly beyond u = 1."""
    u = np.asarray(u, dtype=float)
    inside = np.clip(u, 0.0, 1.0)
    return 2.5 * inside**4 - 3.0 * inside**5 + inside**6 + np.maximum(u - 1.0, 0.0)


def window_bump(x: np.ndarray) -> np.ndarray:
    """cos^2(pi x / 2) on |x| < 1, else 0: C1 bump; unit-spaced copies sum to a constant."""
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) < 1.0, np.cos(np.pi * x / 2.0) ** 2, 0.0)


def smooth_ramp(x: np.ndarray, width: float) -> np.ndarray:
    """0 for x <= 0, x^2 / (2 width) up to ``width``, then x - width / 2 (C1 soft plus)."""
    x = np.asarray(x, dtype=float)
    return np.where(x <= 0.0, 0.0, np.where(x < width, x**2 / (2.0 * width), x - width / 2.0))


def softmin(a: np.ndarray, b: np.ndarray, tau: float) -> np.ndarray:
    """Smooth minimum ``-tau log(exp(-a/tau) + exp(-b/tau))`` (never above min(a, b))."""
    return -tau * np.logaddexp(-np.asarray(a) / tau, -np.asarray(b) / tau)


def softmin_along(values: np.ndarray, tau: float, axis: int = -1) -> np.ndarray:
    """Smooth minimum over one axis (never above the minimum)."""
    return -tau * logsumexp(-np.asarray(values) / tau, axis=axis)


def quintic_hermite(t: np.ndarray, t0: float, t1: float, start: Sequence[float], end: Sequence[float]) -> np.ndarray:
    """Quintic on [t0, t1] matching (position, velocity, acceleration) at both ends."""
    h = t1 - t0
    u = np.clip((np.asarray(t, dtype=float) - t0) / h, 0.0, 1.0)
    p0, v0, a0 = start[0], start[1] * h, start[2] * h * h
    p1, v1, a1 = end[0], end[1] * h, end[2] * h * h
    basis = (
        (1 - 10 * u**3 + 15 * u**4 - 6 * u**5, p0), (u - 6 * u**3 + 8 * u**4 - 3 * u**5, v0),
        ((u**2 - 3 * u**3 + 3 * u**4 - u**5) / 2, a0), (10 * u**3 - 15 * u**4 + 6 * u**5, p1),
        (-4 * u**3 + 7 * u**4 - 3 * u**5, v1), ((u**3 - 2 * u**4 + u**5) / 2, a1),
    )
    return sum(b * c for b, c in basis)


def _wrap_angle(a: np.ndarray | float) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class Keyframes:
    """Values (K, ...) at strictly increasing times (K,), minimum-jerk in between, held outside."""

    times: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        if len(self.times) > 1 and np.any(np.diff(self.times) <= 0.0):
            raise ValueError("keyframe times must be strictly increasing")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if len(self.times) == 1:
            return np.broadcast_to(values[0], t.shape + values.shape[1:]).copy()
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        u = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
        s = minimum_jerk(u).reshape(u.shape + (1,) * (values.ndim - 1))
        return values[i] + (values[i + 1] - values[i]) * s


# ============================================================================ phase schedules


@dataclass(frozen=True)
class Phase:
    """A labelled phase; ``pose`` holds the channel values reached at its end.

    A ``stretchable`` phase (a hold: grasping, working, waving) may be lengthened to fill a
    sequence rather than padding its end with quiet standing.
    """

    action: str
    duration: float
    pose: Mapping[str, object] = field(default_factory=dict)
    stretchable: bool = False


class Schedule:
    """Consecutive phases; each channel moves with minimum jerk to the value its phase sets.

    A *gated* channel (e.g. a hand target gated by the hand's task weight) only matters while
    its gate is open: wherever the gate is shut at a phase boundary it already holds the value
    it will have when the gate next opens, so it never moves while it matters without a phase
    asking for it.
    """

    def __init__(self, initial: Mapping[str, object], gated: Mapping[str, str] | None = None) -> None:
        self.initial = {k: np.asarray(v, dtype=float) for k, v in initial.items()}
        self.gated = dict(gated or {})
        self.phases: list[Phase] = []

    @property
    def end(self) -> float:
        return float(sum(p.duration for p in self.phases))

    def add(self, action: str, duration: float, **pose: object) -> None:
        self.append(Phase(action, float(duration), pose))

    def append(self, phase: Phase) -> None:
        if phase.action not in ACTION_VOCABULARY:
            raise ValueError(f"unknown action {phase.action!r}")
        if not phase.duration > 0.0:
            raise ValueError(f"phase {phase.action!r} needs a positive duration, got {phase.duration}")
        self.phases.append(phase)

    def extend(self, phases: Sequence[Phase]) -> None:
        for phase in phases:
            self.append(phase)

    def stretch(self, extra: float) -> float:
        """Lengthen the stretchable phases by up to ``extra`` seconds in all; returns the time added."""
        stretchable = [i for i, p in enumerate(self.phases) if p.stretchable]
        capacity = sum((MAX_HOLD_STRETCH - 1.0) * self.phases[i].duration for i in stretchable)
        if capacity <= 0.0 or extra <= 0.0:
            return 0.0
        factor = min(extra / capacity, 1.0) * (MAX_HOLD_STRETCH - 1.0)
        for i in stretchable:
            self.phases[i] = dataclasses.replace(self.phases[i], duration=self.phases[i].duration * (1.0 + factor))
        return min(extra, capacity)

    def phase_bounds(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum([p.duration for p in self.phases])])

    def _values(self, name: str) -> np.ndarray:
        values = [self.initial[name]]
        for phase in self.phases:
            values.append(np.asarray(phase.pose.get(name, values[-1]), dtype=float))
        return np.stack(values)

    def track(self, name: str) -> Keyframes:
        values = self._values(name)
        if name in self.gated:
            shut = self._values(self.gated[name]) == 0.0  # (K, ...) per gated component
            upcoming = values[-1].copy()
            for i in range(len(values) - 1, -1, -1):
                values[i] = np.where(shut[i][..., None], upcoming, values[i])
                upcoming = values[i]
        return Keyframes(self.phase_bounds(), values)

    def evaluate(self, t: np.ndarray) -> dict[str, np.ndarray]:
        return {name: self.track(name)(t) for name in self.initial}

    def segments(self) -> list[MotionSegment]:
        bounds = self.phase_bounds()
        return _merge_segments([MotionSegment(float(bounds[i]), float(bounds[i + 1]), p.action)
                                for i, p in enumerate(self.phases)])


def _merge_segments(segments: Sequence[MotionSegment]) -> list[MotionSegment]:
    """Merge consecutive segments with the same action."""
    merged: list[MotionSegment] = []
    for seg in segments:
        if merged and merged[-1].action == seg.action:
            merged[-1] = MotionSegment(merged[-1].start_t, seg.end_t, seg.action)
        else:
            merged.append(seg)
    return merged


def _fill_with_cycles(schedule: Schedule, make_cycle: Callable[[], list[Phase]], total: float,
                      final_stand: float) -> int:
    """Append cycles while they fit, then a final stand up to ``total``; returns the cycle count.

    The first cycle is time-compressed if needed (a sequence always holds one cycle); time
    left over lengthens the holds of the cycles before it pads the final stand.
    """
    cycles = 0
    while True:
        phases = make_cycle()
        room = total - schedule.end - final_stand
        length = sum(p.duration for p in phases)
        if length > room:
            if cycles > 0:
                break
            if room < MIN_CYCLE_SPEEDUP * length:
                raise ValueError(f"duration too short for one cycle ({length:.1f} s needed)")
            phases = [dataclasses.replace(p, duration=p.duration * room / length) for p in phases]
        schedule.extend(phases)
        cycles += 1
    schedule.stretch(total - schedule.end - final_stand)
    schedule.add("stand", total - schedule.end)
    return cycles


def _jitter(rng: np.random.Generator, base: float, tempo: float, spread: float = 0.15) -> float:
    """A phase duration: ``base`` seconds at tempo 1, scaled by 1/tempo, +-spread random."""
    return base / tempo * float(rng.uniform(1.0 - spread, 1.0 + spread))


# ============================================================================ body metrics


@dataclass(frozen=True)
class BodyMetrics:
    """Subject-dependent distances derived from the rest skeleton (metres)."""

    skeleton: kin.Skeleton
    footprint: kin.Footprint
    stature: float
    leg_length: float  # hip -> ankle at full stretch
    thigh_length: float
    arm_length: float  # shoulder -> hand at full stretch
    hip_width: float
    shoulder_width: float
    ankle_height: np.ndarray  # (2,) ankle above the floor for a flat foot
    knee_height: float  # knee above the floor standing

    @classmethod
    def from_rest(cls, rest_joints: np.ndarray) -> "BodyMetrics":
        skel = kin.Skeleton.from_rest(rest_joints)
        rest = skel.rest
        j = kin.JOINT_INDEX
        ankle_height = np.array([FOOT_JOINT_FLOOR_HEIGHT + rest[j[f"{s}_ankle"], 1] - rest[j[f"{s}_foot"], 1]
                                 for s in kin.SIDES])
        floor_y = np.mean([rest[j[f"{s}_foot"], 1] for s in kin.SIDES]) - FOOT_JOINT_FLOOR_HEIGHT
        knee_y = np.mean([rest[j[f"{s}_knee"], 1] for s in kin.SIDES])
        return cls(
            skeleton=skel,
            footprint=kin.Footprint.from_rest(rest),
            stature=estimate_stature(rest),
            leg_length=float(np.mean([skel.leg(s).chain.max_reach for s in kin.SIDES])),
            thigh_length=float(np.mean([np.linalg.norm(skel.leg(s).chain.upper) for s in kin.SIDES])),
            arm_length=float(np.mean([skel.arm(s).chain.max_reach for s in kin.SIDES])),
            hip_width=float(np.linalg.norm(rest[j["left_hip"]] - rest[j["right_hip"]])),
            shoulder_width=float(np.linalg.norm(rest[j["left_shoulder"]] - rest[j["right_shoulder"]])),
            ankle_height=ankle_height,
            knee_height=float(knee_y - floor_y),
        )

    def leg_reach(self, knee: np.ndarray | float) -> np.ndarray:
        """(..., 2) hip -> ankle distance of the left / right leg at knee flexion ``knee``."""
        knee = np.asarray(knee, dtype=float)
        return np.stack([self.skeleton.leg(s).chain.length(knee) for s in kin.SIDES], axis=-1)

    def hip_offsets(self, pelvis_rotation: np.ndarray) -> np.ndarray:
        """(N, 2, 3) world vectors pelvis -> left / right hip."""
        offsets = np.stack([self.skeleton.offset(kin.JOINT_INDEX[f"{s}_hip"]) for s in kin.SIDES])
        return np.einsum("nij,sj->nsi", pelvis_rotation, offsets)

    def standing_pelvis_height(self, knee: float, pitch: float = 0.0) -> float:
        """Pelvis height with the legs vertical under the hips at knee flexion ``knee``."""
        offsets = self.hip_offsets(kin.world_orientation(np.zeros(1), pitch))[0]
        return float(np.mean(self.ankle_height + self.leg_reach(knee) - offsets[:, 2]))


def estimate_stature(rest_joints: np.ndarray) -> float:
    """Floor-to-crown height (m) of a rest skeleton standing with its feet on the floor."""
    rest = np.asarray(rest_joints, dtype=float)
    j = kin.JOINT_INDEX
    floor_y = np.mean([rest[j[f"{s}_foot"], 1] for s in kin.SIDES]) - FOOT_JOINT_FLOOR_HEIGHT
    return float((rest[j["head"], 1] - floor_y) * STATURE_PER_HEAD_JOINT_HEIGHT)


def _heading_frame(heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward and left unit vectors (N, 3) of headings (N,)."""
    heading = np.asarray(heading, dtype=float)
    zero = np.zeros_like(heading)
    forward = np.stack([np.cos(heading), np.sin(heading), zero], axis=-1)
    left = np.stack([-np.sin(heading), np.cos(heading), zero], axis=-1)
    return forward, left


def _rotate(vectors: np.ndarray, axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotate vectors (N, 3) about unit axes (N, 3) by angles (N,)."""
    return np.einsum("nij,nj->ni", kin.axis_angle_to_matrix(axes * angles[:, None]), vectors)


# ============================================================================ body plans


@dataclass(frozen=True)
class FootTracks:
    """Planned feet (N, 2, ...): foot-joint position, yaw, pitch (plantarflexion) and contact."""

    pivot: np.ndarray  # (N, 2, 3) world position of the foot joint
    yaw: np.ndarray  # (N, 2) heading of the foot
    pitch: np.ndarray  # (N, 2) rotation about the foot's lateral axis, > 0 heel up
    contact: np.ndarray  # (N, 2) CONTACT_*

    def rotations(self) -> np.ndarray:
        return kin.world_orientation(self.yaw, self.pitch)

    def ankles(self, skeleton: kin.Skeleton) -> np.ndarray:
        offsets = np.stack([skeleton.ankle_to_foot(s) for s in kin.SIDES])
        return self.pivot - np.einsum("nsij,sj->nsi", self.rotations(), offsets)


@dataclass(frozen=True)
class HandPlan:
    """Hand targets: relaxed arms (swinging by ``swing``) blended towards task targets by ``weight``."""

    swing: np.ndarray  # (N, 2) forward swing of the relaxed arm (rad)
    weight: np.ndarray  # (N, 2) 0 relaxed .. 1 at the task target
    target: np.ndarray  # (N, 2, 3) world task target of each hand joint

    def targets(self, shoulders: np.ndarray, heading: np.ndarray, arm_length: float) -> tuple[np.ndarray, np.ndarray]:
        """World hand targets and elbow poles (N, 2, 3) for given shoulder positions (N, 2, 3)."""
        forward, left = _heading_frame(heading)
        up = np.broadcast_to([0.0, 0.0, 1.0], forward.shape)
        targets, poles = np.empty_like(shoulders), np.empty_like(shoulders)
        for s, sign in ((LEFT, 1.0), (RIGHT, -1.0)):
            outward = sign * left
            hang = -up + RELAXED_ARM_TILT[0] * forward + RELAXED_ARM_TILT[1] * outward
            hang = _rotate(kin.normalize(hang), -left, self.swing[:, s])
            relaxed = shoulders[:, s] + RELAXED_ARM_REACH * arm_length * hang
            w = self.weight[:, s]
            targets[:, s] = _arc_blend(shoulders[:, s], relaxed, self.target[:, s], w, forward,
                                       ARM_SAFE_REACH * arm_length)
            pole_relaxed = sum(c * v for c, v in zip(RELAXED_ELBOW_POLE, (forward, outward, up)))
            pole_task = sum(c * v for c, v in zip(TASK_ELBOW_POLE, (forward, outward, up)))
            poles[:, s] = (1.0 - w)[:, None] * pole_relaxed + w[:, None] * pole_task
        return targets, poles


def _slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit vectors a, b (N, 3) by w (N,)."""
    omega = np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))
    sin_omega = np.sin(omega)
    small = sin_omega < 1e-6
    safe = np.where(small, 1.0, sin_omega)
    ca = np.where(small, 1.0 - w, np.sin((1.0 - w) * omega) / safe)
    cb = np.where(small, w, np.sin(w * omega) / safe)
    return kin.normalize(ca[:, None] * a + cb[:, None] * b)


def _arc_blend(centre: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray, forward: np.ndarray,
               max_length: float) -> np.ndarray:
    """Blend points a -> b (N, 3) by w (N,) along an arc about ``centre``.

    Directions follow a spherical quadratic Bezier curve whose control direction leans
    ``forward`` the more a and b diverge (so an arm rises from hanging to overhead through the
    front); the distance from ``centre`` is interpolated linearly but kept (softly) below
    ``max_length``: a hand cannot yet reach a target the body has not bent towards.
    """
    da, db = a - centre, b - centre
    la, lb = np.linalg.norm(da, axis=-1), np.linalg.norm(db, axis=-1)
    ua, ub = da / la[:, None], db / lb[:, None]
    spread = 1.0 - np.sum(ua * ub, axis=-1)
    via = kin.normalize(ua + ub + spread[:, None] * forward)
    direction = _slerp(_slerp(ua, via, w), _slerp(via, ub, w), w)
    length = softmin(la + w * (lb - la), max_length, ARM_SAFE_TAU)
    return centre + length[:, None] * direction


@dataclass(frozen=True)
class BodyPlan:
    """Everything that defines a motion, per frame; :func:`solve_body_plan` turns it into poses.

    The pelvis height is either explicit (``pelvis_height``) or follows from the planned knee
    flexion (``knee``) with the feet where they are; either way it never exceeds the legs' reach.
    ``balance`` (0..1) blends in the horizontal pelvis shift that puts the COM over the centre
    of the support polygon.
    """

    pelvis_xy: np.ndarray  # (N, 2) nominal horizontal pelvis position
    heading: np.ndarray  # (N,)
    pelvis_pitch: np.ndarray  # (N,) forward tilt of the pelvis
    spine: np.ndarray  # (N, 3) total trunk flexion, twist (left), side bend over spine1..3
    neck: np.ndarray  # (N,) neck + head flexion (< 0: extension, looking up)
    collar: np.ndarray  # (N, 2) shoulder-girdle elevation of the left / right collar
    feet: FootTracks
    hands: HandPlan
    balance: np.ndarray  # (N,)
    pelvis_height: np.ndarray | None = None  # (N,)
    knee: np.ndarray | None = None  # (N,) knee flexion when pelvis_height is None

    @property
    def n_frames(self) -> int:
        return self.heading.shape[0]


def _take(obj: object, index: np.ndarray) -> object:
    """Index every per-frame array of a (nested) plan dataclass."""
    if dataclasses.is_dataclass(obj):
        return dataclasses.replace(obj, **{f.name: _take(getattr(obj, f.name), index)
                                           for f in dataclasses.fields(obj)})
    if isinstance(obj, np.ndarray):
        return obj[index]
    return obj


# ============================================================================ solver


@dataclass(frozen=True)
class PoseState:
    """A solved body plan."""

    local_rotations: np.ndarray  # (N, 24, 3, 3)
    trans: np.ndarray  # (N, 3)
    joints: np.ndarray  # (N, 24, 3)
    com: np.ndarray  # (N, 3)
    leg_residual: np.ndarray  # (N, 2)
    arm_residual: np.ndarray  # (N, 2)


def _pelvis_heights_for_reach(metrics: BodyMetrics, xy: np.ndarray, pelvis_rotation: np.ndarray,
                              ankles: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(N, 2) pelvis heights at which each hip is ``reach`` (N, 2) from its ankle."""
    offsets = metrics.hip_offsets(pelvis_rotation)
    horizontal = xy[:, None, :] + offsets[..., :2] - ankles[..., :2]
    squared = np.sum(horizontal**2, axis=-1)
    vertical = np.sqrt(np.maximum(reach**2 - squared, (0.05 * reach) ** 2))
    return ankles[..., 2] + vertical - offsets[..., 2]


def _leg_reach_limits(metrics: BodyMetrics, xy: np.ndarray, pelvis_rotation: np.ndarray,
                      ankles: np.ndarray) -> np.ndarray:
    """(N, 2) highest pelvis for which each knee stays flexed at least KNEE_REACH_MIN."""
    reach = np.broadcast_to(metrics.leg_reach(KNEE_REACH_MIN), (xy.shape[0], 2))
    return _pelvis_heights_for_reach(metrics, xy, pelvis_rotation, ankles, reach)


def _reach_limited_height(metrics: BodyMetrics, xy: np.ndarray, pelvis_rotation: np.ndarray,
                          ankles: np.ndarray) -> np.ndarray:
    """(N,) highest pelvis that keeps both knees flexed at least KNEE_REACH_MIN."""
    return np.min(_leg_reach_limits(metrics, xy, pelvis_rotation, ankles), axis=1)


def _pelvis_height(metrics: BodyMetrics, plan: BodyPlan, xy: np.ndarray, pelvis_rotation: np.ndarray,
                   ankles: np.ndarray) -> np.ndarray:
    if plan.pelvis_height is None:  # the straighter leg sets the height, the other bends a little more
        reach = metrics.leg_reach(plan.knee)
        return softmin_along(_pelvis_heights_for_reach(metrics, xy, pelvis_rotation, ankles, reach),
                             PELVIS_SOFTMIN_TAU, axis=1)
    limit = _reach_limited_height(metrics, xy, pelvis_rotation, ankles)
    return softmin(plan.pelvis_height, limit, PELVIS_SOFTMIN_TAU)


def _set_trunk(local: np.ndarray, plan: BodyPlan) -> None:
    """Spine, neck/head and collar local rotations of the plan."""
    j = kin.JOINT_INDEX
    for name, share in zip(("spine1", "spine2", "spine3"), SPINE_SPLIT):
        flex, twist, side = (share * plan.spine[:, k] for k in range(3))
        local[:, j[name]] = kin.axis_angle_to_matrix(np.stack([flex, twist, side], axis=-1))
    for name, share in zip(("neck", "head"), NECK_SPLIT):
        local[:, j[name]] = kin.rot_x(share * plan.neck)
    local[:, j["left_collar"]] = kin.rot_z(plan.collar[:, LEFT])
    local[:, j["right_collar"]] = kin.rot_z(-plan.collar[:, RIGHT])


def _pose_for_pelvis(metrics: BodyMetrics, plan: BodyPlan, xy: np.ndarray, pelvis_rotation: np.ndarray,
                     ankles: np.ndarray, foot_rotations: np.ndarray) -> PoseState:
    """Solve legs and arms for a given horizontal pelvis position."""
    skel, j = metrics.skeleton, kin.JOINT_INDEX
    n = plan.n_frames
    pelvis = np.concatenate([xy, _pelvis_height(metrics, plan, xy, pelvis_rotation, ankles)[:, None]], axis=1)
    trans = pelvis - skel.rest[0]
    local = np.broadcast_to(np.eye(3), (n, kin.N_SMPL_JOINTS, 3, 3)).copy()
    local[:, 0] = pelvis_rotation
    _set_trunk(local, plan)
    leg_residual = np.empty((n, 2))
    for s, side in enumerate(kin.SIDES):
        leg = skel.solve_leg(side, pelvis, pelvis_rotation, ankles[:, s], foot_rotations[:, s])
        local[:, j[f"{side}_hip"]] = leg.hip_rotation
        local[:, j[f"{side}_knee"]] = leg.knee_rotation
        local[:, j[f"{side}_ankle"]] = leg.ankle_rotation
        local[:, j[f"{side}_foot"]] = kin.rot_x(-plan.feet.pitch[:, s])  # toes stay flat on the floor
        leg_residual[:, s] = leg.residual
    joints, rotations = skel.forward_kinematics(local, trans)
    shoulders = joints[:, [j["left_shoulder"], j["right_shoulder"]]]
    targets, poles = plan.hands.targets(shoulders, plan.heading, metrics.arm_length)
    arm_residual = np.empty((n, 2))
    for s, side in enumerate(kin.SIDES):
        arm = skel.solve_arm(side, shoulders[:, s], rotations[:, j[f"{side}_collar"]], targets[:, s], poles[:, s])
        local[:, j[f"{side}_shoulder"]] = arm.shoulder_rotation
        local[:, j[f"{side}_elbow"]] = arm.elbow_rotation
        arm_residual[:, s] = arm.residual
    joints, _ = skel.forward_kinematics(local, trans)
    return PoseState(local, trans, joints, kin.center_of_mass(joints), leg_residual, arm_residual)


def support_centre(metrics: BodyMetrics, feet: FootTracks) -> np.ndarray:
    """(N, 2) centre of the two planned footprints (the balance target)."""
    rotations = feet.rotations()
    ankles = feet.ankles(metrics.skeleton)
    centres = [kin.foot_corners(ankles[:, s], feet.pivot[:, s], rotations[:, s], metrics.footprint).mean(axis=1)
               for s in (LEFT, RIGHT)]
    return (centres[0] + centres[1]) / 2.0


def solve_body_plan(metrics: BodyMetrics, plan: BodyPlan) -> PoseState:
    """IK for every frame; where ``balance`` > 0 the pelvis shifts to bring the COM over the feet.

    The shift that balances fully is found by fixed-point iteration (the COM follows the pelvis
    with a gain just below one), then applied in proportion to ``balance``.
    """
    pelvis_rotation = kin.world_orientation(plan.heading, plan.pelvis_pitch)
    foot_rotations = plan.feet.rotations()
    ankles = plan.feet.ankles(metrics.skeleton)
    offset = np.zeros_like(plan.pelvis_xy)
    active = np.flatnonzero(plan.balance > 0.0)
    if active.size:
        sub = _take(plan, active)
        target = support_centre(metrics, sub.feet)
        shift = np.zeros((active.size, 2))
        for _ in range(BALANCE_MAX_ITERATIONS):
            state = _pose_for_pelvis(metrics, sub, sub.pelvis_xy + shift, pelvis_rotation[active],
                                     ankles[active], foot_rotations[active])
            error = target - state.com[:, :2]
            if np.max(np.abs(error)) < BALANCE_TOLERANCE:
                break
            shift += BALANCE_GAIN * error
        offset[active] = shift
    xy = plan.pelvis_xy + plan.balance[:, None] * offset
    return _pose_for_pelvis(metrics, plan, xy, pelvis_rotation, ankles, foot_rotations)


# ============================================================================ standing postures


@dataclass(frozen=True)
class Stance:
    """Feet fixed flat on the floor, ``width`` apart (ankle centres), centred on ``centre``."""

    heading: float
    centre: np.ndarray  # (2,)
    width: float

    @property
    def forward(self) -> np.ndarray:
        return np.array([np.cos(self.heading), np.sin(self.heading), 0.0])

    @property
    def left(self) -> np.ndarray:
        return np.array([-np.sin(self.heading), np.cos(self.heading), 0.0])

    def feet(self, metrics: BodyMetrics, n: int) -> FootTracks:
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


def _neutral_channels(stance: Stance) -> dict[str, object]:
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


def _solve_posture(metrics: BodyMetrics, stance: Stance, **overrides: object) -> PoseState:
    """Solve one balanced frame of the neutral posture with some channels overridden."""
    channels = {**_neutral_channels(stance), **overrides}
    return solve_body_plan(metrics, _posture_plan(metrics, stance, {k: np.asarray(v, dtype=float)[None]
                                                                    for k, v in channels.items()}))


def _shoulders(state: PoseState) -> np.ndarray:
    j = kin.JOINT_INDEX
    return state.joints[0, [j["left_shoulder"], j["right_shoulder"]]]


def _sample_stance(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator) -> Stance:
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


def _schedule_plan(metrics: BodyMetrics, stance: Stance, schedule: Schedule, t: np.ndarray,
                   params: dict[str, float],
                   work_offset: Callable[[np.ndarray], np.ndarray] | None = None) -> ActivityPlan:
    channels = schedule.evaluate(t)
    offset = None if work_offset is None else work_offset(t)
    return ActivityPlan(_posture_plan(metrics, stance, channels, offset), schedule.segments(), params)


def _cyclic_schedule(stance: Stance, rng: np.random.Generator, cycle: Callable[[], list[Phase]],
                     total: float) -> tuple[Schedule, int]:
    """Quiet standing, then cycles of ``cycle()`` phases filling ``total`` s, then quiet standing."""
    schedule = Schedule(_neutral_channels(stance), gated=HAND_TARGET_GATE)
    schedule.add("stand", rng.uniform(*INITIAL_STAND_S))
    cycles = _fill_with_cycles(schedule, cycle, total, final_stand=FINAL_STAND_S)
    return schedule, cycles


def _hand_pair(centre: np.ndarray, lateral: np.ndarray, half_width: float) -> np.ndarray:
    """(2, 3) left / right hand targets ``half_width`` either side of ``centre``."""
    return np.stack([centre + half_width * lateral, centre - half_width * lateral])


# ============================================================================ lifting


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
        return _shoulders(_solve_posture(metrics, stance, hand_weight=np.ones(2), hand_target=targets,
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


def _plan_lift(activity: str, metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
               t: np.ndarray, total: float) -> ActivityPlan:
    strategy = _effective_lift_strategy(activity, habits.lift_strategy)
    down, up = ("bend", "straighten") if activity == "stoop_pick" else ("squat", "stand_up")
    stance = _sample_stance(metrics, habits, rng)
    standing = _solve_posture(metrics, stance)
    shoulders = _shoulders(standing)
    half_width = 0.4 * metrics.shoulder_width
    centre = np.array([*stance.centre, 0.0])
    carry = (shoulders.mean(axis=0) + 0.45 * metrics.arm_length * stance.forward
             - 0.65 * metrics.arm_length * np.array([0.0, 0.0, 1.0]))
    carry_hands = _hand_pair(carry, stance.left, half_width)
    depths: list[float] = []
    heights: list[float] = []

    def floor_handles() -> np.ndarray:
        forward = rng.uniform(0.30, 0.45) * metrics.leg_length
        height = rng.uniform(0.25, 0.40) * metrics.leg_length
        lateral = rng.uniform(-0.04, 0.04)
        spot = centre + forward * stance.forward + lateral * stance.left + [0.0, 0.0, height]
        return _hand_pair(spot, stance.left, half_width)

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
            Phase(down, _jitter(rng, 1.0, tempo), pick),
            Phase("pick_up", _jitter(rng, 0.4, tempo), pick, stretchable=True),
            Phase(up, _jitter(rng, 1.1, tempo), upright_carry),
            Phase("stand", _jitter(rng, 0.6, tempo), upright_carry, stretchable=True),  # holding the object
            Phase(down, _jitter(rng, 0.9, tempo), place),
            Phase(down, _jitter(rng, 0.3, tempo), place),  # putting it down
            Phase(up, _jitter(rng, 1.0, tempo), upright_free),
            Phase("stand", _jitter(rng, 0.6, tempo), upright_free),
        ]

    schedule, cycles = _cyclic_schedule(stance, rng, cycle, total)
    params = {"lift_strategy_effective": strategy, "cycles": cycles, "depth_mean": float(np.mean(depths[: 2 * cycles])),
              "hand_height_mean": float(np.mean(heights[: 2 * cycles]))}
    return _schedule_plan(metrics, stance, schedule, t, params)


# ============================================================================ reaching, overhead work, waving

REACH_FRACTION = 0.92  # target distance / arm reach for reaches and overhead work
MANIPULATION_AMPLITUDE = 0.015  # m, small hand motion while holding a forward reach
OVERHEAD_WORK_AMPLITUDE = 0.03  # m, side-to-side "work" motion of the raised hands
OVERHEAD_MIN_FORWARD = 0.12  # x arm reach: raised hands stay a little in front of the shoulders
WAVE_AMPLITUDE = 0.22  # x arm reach, side-to-side
WAVE_FREQUENCY = 1.8  # Hz at tempo 1
WORK_FREQUENCY = 1.2  # Hz at tempo 1


def _working_arms(habits: SubjectHabits, rng: np.random.Generator) -> np.ndarray:
    """(2,) weight per arm: the dominant arm, or both arms half of the time."""
    weights = np.ones(2) if rng.random() < 0.5 else np.zeros(2)
    weights[habits.dominant] = 1.0
    return weights


def _oscillation(t: np.ndarray, lateral: np.ndarray, up: np.ndarray, amplitude: float, frequency: float,
                 phase: float, vertical_share: float) -> np.ndarray:
    """(N, 2, 3) figure-of-eight hand offsets (same for both hands)."""
    w = 2.0 * np.pi * frequency * t + phase
    offset = amplitude * (np.sin(w)[:, None] * lateral + vertical_share * np.sin(2.0 * w)[:, None] * up)
    return np.repeat(offset[:, None], 2, axis=1)


def _plan_forward_reach(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
                        t: np.ndarray, total: float) -> ActivityPlan:
    stance = _sample_stance(metrics, habits, rng)
    arms = _working_arms(habits, rng)
    up = np.array([0.0, 0.0, 1.0])

    def reach_pose() -> dict[str, object]:
        posture = {"pelvis_pitch": np.deg2rad(rng.uniform(6.0, 16.0)),
                   "spine": np.array([np.deg2rad(rng.uniform(10.0, 25.0)), 0.0, 0.0]),
                   "knee": np.deg2rad(rng.uniform(6.0, 14.0)), "neck": np.deg2rad(-8.0)}
        down = np.deg2rad(rng.uniform(5.0, 30.0))
        direction = np.cos(down) * stance.forward - np.sin(down) * up
        medial = np.stack([-stance.left, stance.left]) * (0.15 if arms.all() else 0.0)
        targets = np.zeros((2, 3))
        shoulders = _shoulders(_solve_posture(metrics, stance, **posture))
        for _ in range(2):  # the balance shift moves the shoulders a little once the arms reach out
            targets = shoulders + REACH_FRACTION * metrics.arm_length * kin.normalize(direction + medial)
            shoulders = _shoulders(_solve_posture(metrics, stance, hand_weight=arms, hand_target=targets, **posture))
        return {**posture, "hand_weight": arms, "hand_target": targets}

    neutral = _neutral_channels(stance)
    rest = {k: neutral[k] for k in ("knee", "pelvis_pitch", "spine", "neck", "hand_weight")}

    def cycle() -> list[Phase]:
        pose = reach_pose()
        return [
            Phase("reach_forward", _jitter(rng, 1.0, habits.tempo), {**pose, "work": 0.0}),
            Phase("reach_forward", 0.3, {"work": 1.0}),
            Phase("reach_forward", _jitter(rng, 1.2, habits.tempo), {"work": 1.0}, stretchable=True),
            Phase("reach_forward", 0.3, {"work": 0.0}),
            Phase("reach_forward", _jitter(rng, 0.9, habits.tempo), rest),
            Phase("stand", _jitter(rng, 0.9, habits.tempo, 0.3), rest),
        ]

    schedule, cycles = _cyclic_schedule(stance, rng, cycle, total)
    phase = float(rng.uniform(0.0, 2.0 * np.pi))
    wobble = functools.partial(_oscillation, lateral=stance.left, up=up, amplitude=MANIPULATION_AMPLITUDE,
                               frequency=WORK_FREQUENCY * habits.tempo, phase=phase, vertical_share=0.5)
    return _schedule_plan(metrics, stance, schedule, t, {"cycles": cycles, "both_arms": float(arms.all())}, wobble)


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


def _plan_overhead(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
                   t: np.ndarray, total: float) -> ActivityPlan:
    stance = _sample_stance(metrics, habits, rng)
    arms = _working_arms(habits, rng)
    up = np.array([0.0, 0.0, 1.0])
    wish = habits.reach_height * metrics.stature
    posture = {"collar": np.deg2rad(12.0) * arms, "spine": np.array([np.deg2rad(-4.0), 0.0, 0.0]),
               "neck": np.deg2rad(-30.0) * float(np.clip((wish / metrics.stature - 0.7) / 0.4, 0.2, 1.0))}
    shoulders = _shoulders(_solve_posture(metrics, stance, **posture))
    targets, reached = overhead_hand_targets(shoulders, wish, stance.forward, stance.left,
                                             metrics.arm_length, bool(arms.all()))
    raised = {**posture, "hand_weight": arms, "hand_target": targets}
    neutral = _neutral_channels(stance)
    lowered = {k: neutral[k] for k in ("collar", "spine", "neck", "hand_weight")}

    def cycle() -> list[Phase]:
        return [
            Phase("reach_overhead", _jitter(rng, 0.9, habits.tempo), {**raised, "work": 0.0}),
            Phase("overhead_work", 0.3, {"work": 1.0}),
            Phase("overhead_work", _jitter(rng, 2.5, habits.tempo, 0.3), {"work": 1.0}, stretchable=True),
            Phase("overhead_work", 0.3, {"work": 0.0}),
            Phase("reach_overhead", _jitter(rng, 0.8, habits.tempo), lowered),
            Phase("stand", _jitter(rng, 1.5, habits.tempo, 0.3), lowered),
        ]

    schedule, cycles = _cyclic_schedule(stance, rng, cycle, total)
    phase = float(rng.uniform(0.0, 2.0 * np.pi))
    work = functools.partial(_oscillation, lateral=stance.left, up=up, amplitude=OVERHEAD_WORK_AMPLITUDE,
                             frequency=WORK_FREQUENCY * habits.tempo, phase=phase, vertical_share=0.6)
    params = {"cycles": cycles, "both_arms": float(arms.all()), "hand_target_height": reached,
              "hand_wish_height": wish}
    return _schedule_plan(metrics, stance, schedule, t, params, work)


def _plan_wave(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
               t: np.ndarray, total: float) -> ActivityPlan:
    stance = _sample_stance(metrics, habits, rng)
    arm = habits.dominant
    arms = np.zeros(2)
    arms[arm] = 1.0
    up = np.array([0.0, 0.0, 1.0])
    outward = stance.left if arm == LEFT else -stance.left
    shoulders = _shoulders(_solve_posture(metrics, stance, collar=np.deg2rad(10.0) * arms))
    raise_dir = kin.normalize(0.45 * outward + 0.75 * up + 0.25 * stance.forward)
    targets = shoulders + rng.uniform(0.60, 0.70) * metrics.arm_length * raise_dir
    raised = {"collar": np.deg2rad(10.0) * arms, "hand_weight": arms, "hand_target": targets, "work": 0.0}
    lowered = {"collar": np.zeros(2), "hand_weight": np.zeros(2)}

    def cycle() -> list[Phase]:
        return [
            Phase("wave", _jitter(rng, 1.1, habits.tempo), raised), Phase("wave", 0.25, {"work": 1.0}),
            Phase("wave", _jitter(rng, 2.5, habits.tempo, 0.3), {"work": 1.0}, stretchable=True),
            Phase("wave", 0.25, {"work": 0.0}),
            Phase("wave", _jitter(rng, 1.0, habits.tempo), lowered),
            Phase("stand", _jitter(rng, 2.0, habits.tempo, 0.3), lowered),
        ]

    schedule, cycles = _cyclic_schedule(stance, rng, cycle, total)
    waving = functools.partial(_oscillation, lateral=stance.left, up=up, amplitude=WAVE_AMPLITUDE * metrics.arm_length,
                               frequency=WAVE_FREQUENCY * habits.tempo, phase=0.0, vertical_share=0.15)
    return _schedule_plan(metrics, stance, schedule, t, {"cycles": cycles}, waving)


# ============================================================================ locomotion


@dataclass(frozen=True)
class GaitStyle:
    """Parameters of a gait; lengths are fractions of the leg (hip->ankle) or hip width."""

    action: str
    step_length_factor: float  # x habits.step_length
    max_step_length: float  # x leg length
    step_time: float  # s per step at tempo 1
    width_factor: float  # step width x hip width
    knee_top: float  # knee flexion at the pelvis' highest point (rad)
    pelvis_pitch: float
    spine_flexion: float
    neck: float
    landing_lead: float  # fraction of a step the landing foot is ahead of the pelvis at touchdown
    swing_fraction: float  # swing time / step time
    roll_fraction: float  # heel-off (toe-roll) time / step time, at most 1 - swing_fraction / 2
    toe_off_pitch: float
    swing_pitch: float
    swing_lift: float  # x leg length (foot-joint clearance)
    arm_swing: float
    lateral_sway: float  # x hip width
    pelvic_rotation: float
    bob: float  # x leg length: least dip of the pelvis at each double support (more where the legs need it)


WALK = GaitStyle(
    action="walk", step_length_factor=1.0, max_step_length=0.86, step_time=0.55, width_factor=1.0,
    knee_top=np.deg2rad(15.0), pelvis_pitch=np.deg2rad(4.0), spine_flexion=np.deg2rad(3.0), neck=0.0,
    landing_lead=0.48, swing_fraction=0.80, roll_fraction=0.60, toe_off_pitch=np.deg2rad(60.0),
    swing_pitch=np.deg2rad(62.0), swing_lift=0.09, arm_swing=np.deg2rad(18.0), lateral_sway=0.20,
    pelvic_rotation=np.deg2rad(4.0), bob=0.012,
)
CROUCH_WALK = GaitStyle(
    action="crouch_walk", step_length_factor=0.65, max_step_length=0.55, step_time=0.75, width_factor=1.5,
    knee_top=np.deg2rad(55.0), pelvis_pitch=np.deg2rad(24.0), spine_flexion=np.deg2rad(20.0), neck=np.deg2rad(-25.0),
    landing_lead=0.5, swing_fraction=0.66, roll_fraction=0.30, toe_off_pitch=np.deg2rad(25.0),
    swing_pitch=np.deg2rad(30.0), swing_lift=0.08, arm_swing=np.deg2rad(10.0), lateral_sway=0.25,
    pelvic_rotation=np.deg2rad(3.0), bob=0.012,
)
SWING_PITCH_TIMES = (0.0, 0.20, 0.70, 1.0)  # swing fraction: toe-off pitch, peak swing pitch, flat, flat
SWING_LIFT_KEYS = ((0.0, 0.35, 0.45, 1.0), (0.0, 1.0, 1.0, 0.0))  # swing fraction -> foot-joint lift / peak
MIN_STEPS = 3
TURN_ANGLE_DEG = (60.0, 120.0)
TURN_RADIUS = (0.9, 1.5)  # x leg length
TURN_PROFILE_STRETCH = 1.5  # the heading changes with minimum jerk over this x |angle| x radius
GAIT_REACH_MARGIN = 0.015  # m: the walking pelvis stays this far below the legs' reach limit (knees >~ 12 deg)
GAIT_ENVELOPE_WINDOW = 0.3  # s: smoothing window of the walking pelvis height
TIME_GRID_DT = 0.002  # s, the fine (frame-rate independent) grid of the pelvis-height design and segment times
TRUNK_COUNTER_ROTATION = 0.7  # share of the pelvic rotation the trunk turns back


@dataclass(frozen=True)
class WalkPath:
    """A corridor centre line: straight, a minimum-jerk change of heading, straight again."""

    origin: np.ndarray  # (2,)
    heading0: float
    turn_start: float  # arclength (m)
    turn_length: float
    turn_angle: float
    length: float
    _x: CubicSpline
    _y: CubicSpline

    @classmethod
    def build(cls, origin: np.ndarray, heading0: float, length: float, turn_angle: float,
              turn_length: float) -> "WalkPath":
        turn_length = min(turn_length, 0.6 * length) if turn_angle else 0.0
        turn_start = (length - turn_length) / 2.0
        s = np.linspace(-1.0, length + 1.0, int((length + 2.0) / 0.005) + 1)
        heading = cls._heading_at(s, heading0, turn_start, turn_length, turn_angle)
        ds = np.diff(s)
        mid = (heading[1:] + heading[:-1]) / 2.0
        steps = np.stack([np.cos(mid) * ds, np.sin(mid) * ds], axis=1)
        xy = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
        xy += origin - np.array([np.interp(0.0, s, xy[:, 0]), np.interp(0.0, s, xy[:, 1])])
        return cls(np.asarray(origin), heading0, turn_start, turn_length, turn_angle, length,
                   CubicSpline(s, xy[:, 0]), CubicSpline(s, xy[:, 1]))

    @staticmethod
    def _heading_at(s: np.ndarray, heading0: float, start: float, length: float, angle: float) -> np.ndarray:
        if length <= 0.0:
            return np.full_like(np.asarray(s, dtype=float), heading0)
        return heading0 + angle * minimum_jerk((np.asarray(s) - start) / length)

    def heading(self, s: np.ndarray) -> np.ndarray:
        return self._heading_at(s, self.heading0, self.turn_start, self.turn_length, self.turn_angle)

    def position(self, s: np.ndarray) -> np.ndarray:
        return np.stack([self._x(s), self._y(s)], axis=-1)


@dataclass(frozen=True)
class Footstep:
    land_time: float
    pivot: np.ndarray  # (3,) foot joint
    yaw: float


class GaitPlanner:
    """Footsteps along a path, pelvis progression, sway, bob and arm swing of a walk.

    Timing: the weight shifts towards the stance foot from ``t_walk0``; step k (1..K) lands at
    ``t_k = t_walk0 + T + T_swing / 2 + (k - 1) T``; the pelvis starts forward one step before
    the first landing with a minimum-jerk velocity ramp and stops likewise. Each foot lands
    where the pelvis will be ``landing_lead`` steps later, so the last two steps close the
    stance side by side where the pelvis stops.
    """

    def __init__(self, style: GaitStyle, metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
                 total: float, turn: bool) -> None:
        self.style, self.metrics = style, metrics
        self.step_time = style.step_time / habits.tempo
        self.step_length = float(np.clip(habits.step_length * style.step_length_factor, 0.4 * metrics.leg_length,
                                         style.max_step_length * metrics.leg_length))
        self.width = style.width_factor * metrics.hip_width
        self.t_swing = style.swing_fraction * self.step_time
        self.t_roll = style.roll_fraction * self.step_time
        self.speed = self.step_length / self.step_time
        self._time_steps(rng, habits.tempo, total)
        self.path = self._corridor(rng, turn)
        first = LEFT if rng.random() < 0.5 else RIGHT
        self.sides = np.array([first if k % 2 == 1 else 1 - first for k in range(self.n_steps + 1)])  # 0: initial
        self.balance_lead = self._standing_balance_lead()
        self.steps = self._footsteps()
        self.height = self._design_height(total)

    def _time_steps(self, rng: np.random.Generator, tempo: float, total: float) -> None:
        """Standing, posture change (crouch) and step times; shorter stands if the duration is tight."""
        T = self.step_time
        stand = float(rng.uniform(*INITIAL_STAND_S))
        posture = 0.0 if self.style.action == "walk" else _jitter(rng, 1.0, tempo)
        for stand, posture, final in ((stand, posture, FINAL_STAND_S), (0.8, min(posture, 0.6), 0.8)):
            first_landing = stand + posture + T + self.t_swing / 2.0  # the weight shift starts a step earlier
            n_steps = int(np.floor((total - final - posture - T - first_landing) / T)) + 1
            if n_steps >= MIN_STEPS:
                break
        else:
            raise ValueError(f"duration {total:.1f} s too short for a walk ({MIN_STEPS} steps)")
        self.t_stand, self.posture_time = stand, posture
        self.t_walk0 = stand + posture
        self.t_a = first_landing - T  # the pelvis starts moving forward
        self.n_steps = n_steps
        self.land = first_landing + np.arange(n_steps) * T
        self.t_walk1 = float(self.land[-1] + T)
        self.t_rise1 = self.t_walk1 + posture
        self.ramp = T
        self.t_b = float(self.land[-2] + T / 2.0 - self.ramp)

    def _corridor(self, rng: np.random.Generator, turn: bool) -> WalkPath:
        length = self.speed * (self.t_b - self.t_a)
        heading0 = float(rng.uniform(-np.pi, np.pi))
        origin = rng.uniform(-0.5, 0.5, 2)
        if not turn:
            return WalkPath.build(origin, heading0, length, 0.0, 0.0)
        angle = np.deg2rad(rng.uniform(*TURN_ANGLE_DEG)) * (1.0 if rng.random() < 0.5 else -1.0)
        radius = rng.uniform(*TURN_RADIUS) * self.metrics.leg_length
        return WalkPath.build(origin, heading0, length, float(angle), TURN_PROFILE_STRETCH * abs(angle) * radius)

    # ---------------------------------------------------------------- progression and footsteps

    def progress(self, t: np.ndarray) -> np.ndarray:
        """Pelvis arclength along the path."""
        up = minimum_jerk_integral((np.asarray(t) - self.t_a) / self.ramp)
        down = minimum_jerk_integral((np.asarray(t) - self.t_b) / self.ramp)
        return self.speed * self.ramp * (up - down)

    def _standing_balance_lead(self) -> float:
        """How far ahead of the ankle line a balanced standing pelvis is (m)."""
        stance = Stance(0.0, np.zeros(2), self.width)
        state = _solve_posture(self.metrics, stance)
        return float(state.trans[0, 0] + self.metrics.skeleton.rest[0, 0])

    def _foot_at(self, s: float, side: int) -> Footstep:
        sign = 1.0 if side == LEFT else -1.0
        yaw = float(self.path.heading(np.array([s]))[0])
        normal = np.array([-np.sin(yaw), np.cos(yaw)])
        xy = self.path.position(np.array([s]))[0] + sign * self.width / 2.0 * normal
        ankle = np.array([*xy, self.metrics.ankle_height[side]])
        offset = kin.world_orientation(np.array(yaw)) @ self.metrics.skeleton.ankle_to_foot(kin.SIDES[side])
        return Footstep(-np.inf, ankle + offset, yaw)

    def _footsteps(self) -> list[list[Footstep]]:
        """Per foot: the initial placement, then each landing."""
        steps: list[list[Footstep]] = [[self._foot_at(0.0, side)] for side in (LEFT, RIGHT)]
        for k in range(1, self.n_steps + 1):
            land = float(self.land[k - 1])
            s = float(self.progress(np.array([land + self.style.landing_lead * self.step_time]))[0])
            side = int(self.sides[k])
            steps[side].append(dataclasses.replace(self._foot_at(s, side), land_time=land))
        return steps

    def feet(self, t: np.ndarray) -> FootTracks:
        """Each foot: flat on its footstep, heel-off pivoting on the foot joint, then a swing to the next."""
        n = t.shape[0]
        pivot, yaw = np.zeros((n, 2, 3)), np.zeros((n, 2))
        pitch, contact = np.zeros((n, 2)), np.full((n, 2), CONTACT_FLAT, dtype=np.int8)
        style = self.style
        swing_pitch = Keyframes(np.array(SWING_PITCH_TIMES),
                                np.array([style.toe_off_pitch, style.swing_pitch, 0.0, 0.0]))
        swing_lift = Keyframes(*(np.array(k) for k in SWING_LIFT_KEYS))
        for side in (LEFT, RIGHT):
            track = self.steps[side]
            pivot[:, side], yaw[:, side] = track[0].pivot, track[0].yaw
            for prev, nxt in zip(track[:-1], track[1:]):
                toe_off = nxt.land_time - self.t_swing
                heel_off = toe_off - self.t_roll
                roll = (t >= heel_off) & (t < toe_off)
                pitch[roll, side] = style.toe_off_pitch * minimum_jerk((t[roll] - heel_off) / self.t_roll)
                contact[roll, side] = CONTACT_TOE
                swing = (t >= toe_off) & (t < nxt.land_time)
                u = (t[swing] - toe_off) / self.t_swing
                along = minimum_jerk(u)[:, None]
                pivot[swing, side] = prev.pivot + along * (nxt.pivot - prev.pivot)
                pivot[swing, side, 2] += style.swing_lift * self.metrics.leg_length * swing_lift(u)
                yaw[swing, side] = prev.yaw + along[:, 0] * _wrap_angle(nxt.yaw - prev.yaw)
                pitch[swing, side] = swing_pitch(u)
                contact[swing, side] = CONTACT_SWING
                after = t >= nxt.land_time
                pivot[after, side], yaw[after, side], pitch[after, side] = nxt.pivot, nxt.yaw, 0.0
                contact[after, side] = CONTACT_FLAT
        return FootTracks(pivot, yaw, pitch, contact)

    # ---------------------------------------------------------------- pelvis, trunk and arms

    def _alternating(self, t: np.ndarray, centres: np.ndarray, signs: np.ndarray, width: float) -> np.ndarray:
        bumps = window_bump((t[:, None] - centres[None, :]) / width)
        return bumps @ signs

    def _side_signs(self, sides: np.ndarray) -> np.ndarray:
        return np.where(sides == LEFT, 1.0, -1.0)

    def lateral_sway(self, t: np.ndarray) -> np.ndarray:
        """Towards the stance foot, centred on each swing."""
        centres = self.land - self.t_swing / 2.0
        signs = self._side_signs(self.sides[:-1])
        return self.style.lateral_sway * self.metrics.hip_width * self._alternating(t, centres, signs, self.step_time)

    def leg_phase(self, t: np.ndarray) -> np.ndarray:
        """+1 around a left landing (left foot ahead), -1 around a right landing."""
        return self._alternating(t, self.land, self._side_signs(self.sides[1:]), self.step_time)

    def posture(self) -> dict[str, Keyframes]:
        """Walking posture (pelvis top height, trunk, neck), entered and left smoothly."""
        style, m, T = self.style, self.metrics, self.step_time
        if style.action == "walk":
            times = np.array([self.t_walk0, self.t_walk0 + T, self.land[-1], self.t_walk1])
        else:
            times = np.array([self.t_stand, self.t_walk0, self.t_walk1, self.t_rise1])
        stand_height = m.standing_pelvis_height(KNEE_STAND)
        walk_height = m.standing_pelvis_height(style.knee_top, style.pelvis_pitch)

        def track(standing: object, walking: object) -> Keyframes:
            values = [np.asarray(v, dtype=float) for v in (standing, walking, walking, standing)]
            return Keyframes(times, np.stack(values))

        return {
            "height": track(stand_height, walk_height),
            "pelvis_pitch": track(0.0, style.pelvis_pitch),
            "spine": track(np.zeros(3), np.array([style.spine_flexion, 0.0, 0.0])),
            "neck": track(0.0, style.neck),
        }

    def pelvic_rotation(self, t: np.ndarray) -> np.ndarray:
        """Pelvis yaw about the path heading: the hip of the leading leg forward."""
        return -self.style.pelvic_rotation * self.leg_phase(t)

    def pelvis_xy_heading(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal pelvis position (N, 2) and heading (N,): on the path, ahead by the balance lead, swaying."""
        s = self.progress(t)
        heading = self.path.heading(s)
        forward, left = _heading_frame(heading)
        xy = self.path.position(s) + self.balance_lead * forward[:, :2] + self.lateral_sway(t)[:, None] * left[:, :2]
        return xy, heading + self.pelvic_rotation(t)

    def _reach_limit(self, t: np.ndarray, posture: Mapping[str, Keyframes]) -> np.ndarray:
        xy, heading = self.pelvis_xy_heading(t)
        rotation = kin.world_orientation(heading, posture["pelvis_pitch"](t))
        ankles = self.feet(t).ankles(self.metrics.skeleton)
        return _reach_limited_height(self.metrics, xy, rotation, ankles)

    def _design_height(self, total: float) -> CubicSpline:
        """The pelvis height: walking posture height, lowered smoothly wherever a leg would overstretch.

        On a fine, frame-rate independent grid: the lower of the posture height (with a small
        bob at each double support) and each leg's reach limit, eroded over
        ``GAIT_ENVELOPE_WINDOW`` and smoothed by a Gaussian truncated to that window, so the
        result stays below the limit everywhere; a cubic spline then samples it at any time.
        """
        posture = self.posture()
        T, dt = self.step_time, TIME_GRID_DT
        half = int(round(GAIT_ENVELOPE_WINDOW / 2.0 / dt))
        t = np.arange(-GAIT_ENVELOPE_WINDOW, total + GAIT_ENVELOPE_WINDOW, dt)
        double_support = self.land + (T - self.t_swing) / 2.0
        bob = window_bump((t[:, None] - double_support[None, :]) / (T / 2.0)).sum(axis=1)
        nominal = posture["height"](t) - self.style.bob * self.metrics.leg_length * bob
        margin = GAIT_REACH_MARGIN * (1.0 - self.balance(t))  # no margin needed while standing
        envelope = np.minimum(nominal, self._reach_limit(t, posture) - margin)
        eroded = minimum_filter1d(envelope, size=2 * half + 1, mode="nearest")
        offsets = np.arange(-half, half + 1) * dt
        kernel = np.exp(-0.5 * (offsets / (GAIT_ENVELOPE_WINDOW / 4.0)) ** 2)
        smooth = np.convolve(np.pad(eroded, half, mode="edge"), kernel / kernel.sum(), mode="valid")
        return CubicSpline(t, smooth)

    def pelvis_height(self, t: np.ndarray) -> np.ndarray:
        """Pelvis height (N,) at any times (see :meth:`_design_height`)."""
        return self.height(t)

    def arm_swing(self, t: np.ndarray) -> np.ndarray:
        left = -self.style.arm_swing * self.leg_phase(t)
        return np.stack([left, -left], axis=1)

    def balance(self, t: np.ndarray) -> np.ndarray:
        """1 while standing before and after the walk, 0 while walking (ramps: 0.3 s or the crouch)."""
        ramp = max(0.3, self.posture_time)
        return 1.0 - minimum_jerk((t - self.t_walk0 + ramp) / ramp) + minimum_jerk((t - self.t_walk1) / ramp)

    def segments(self, total: float) -> list[MotionSegment]:
        if self.style.action == "walk":
            grid = np.arange(self.t_a, self.t_walk1, TIME_GRID_DT)
            s = self.progress(grid)
            marks = [self.t_stand]
            if self.path.turn_length > 0.0:
                marks += [float(np.interp(self.path.turn_start, s, grid)),
                          float(np.interp(self.path.turn_start + self.path.turn_length, s, grid))]
            marks += [float(self.t_walk1), total]
            actions = ["stand", "walk"] + (["turn", "walk"] if self.path.turn_length > 0.0 else []) + ["stand"]
        else:
            marks = [self.t_stand, self.t_walk0, float(self.t_walk1), float(self.t_rise1), total]
            actions = ["stand", "crouch", "crouch_walk", "stand_up", "stand"]
        starts = [0.0] + marks[:-1]
        return [MotionSegment(a, b, action) for a, b, action in zip(starts, marks, actions)]

    def plan(self, t: np.ndarray) -> BodyPlan:
        posture = self.posture()
        xy, heading = self.pelvis_xy_heading(t)
        n = t.shape[0]
        spine = posture["spine"](t)
        spine[:, 1] -= TRUNK_COUNTER_ROTATION * self.pelvic_rotation(t)  # the shoulders keep facing the path
        return BodyPlan(
            pelvis_xy=xy, heading=heading, pelvis_pitch=posture["pelvis_pitch"](t), spine=spine,
            neck=posture["neck"](t), collar=np.zeros((n, 2)), feet=self.feet(t),
            hands=HandPlan(self.arm_swing(t), np.zeros((n, 2)), np.zeros((n, 2, 3))),
            balance=self.balance(t), pelvis_height=self.pelvis_height(t),
        )

    def params(self) -> dict[str, float]:
        return {"turn_angle_deg": float(np.rad2deg(self.path.turn_angle)), "step_length": self.step_length,
                "step_time": self.step_time, "n_steps": float(self.n_steps), "path_length": self.path.length,
                "initial_heading": self.path.heading0}


def _plan_gait(activity: str, metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
               t: np.ndarray, total: float) -> ActivityPlan:
    style = WALK if activity == "walk_turn" else CROUCH_WALK
    planner = GaitPlanner(style, metrics, habits, rng, total, turn=activity == "walk_turn")
    return ActivityPlan(planner.plan(t), planner.segments(total), planner.params())


# ============================================================================ jump

JUMP_HEIGHT = (0.07, 0.12)  # apex rise of the pelvis, x leg length
JUMP_CROUCH_KNEE = (55.0, 70.0)  # deg
JUMP_LAND_KNEE = (40.0, 55.0)  # deg
JUMP_TAKEOFF_KNEE = np.deg2rad(40.0)  # knees at take-off (still extending)
JUMP_LIFT_KNEE = np.deg2rad(32.0)  # feet leave the floor once the knees would straighten beyond this
JUMP_LIFT_BAND = 0.05  # m, soft onset of the foot lift
JUMP_TOE_PITCH = np.deg2rad(30.0)
JUMP_CROUCH_PITCH = np.deg2rad(25.0)
JUMP_CROUCH_SPINE = np.deg2rad(15.0)
JUMP_CROUCH_HOLD_S = 0.15
JUMP_STROKE_TIME = 2.4  # push / absorb time x (height change / take-off speed): a smooth, unhurried stroke
JUMP_PUSH_S = (0.22, 0.45)
JUMP_ABSORB_S = (0.25, 0.5)
JUMP_PHASE_ACTIONS = ("crouch", "crouch", "jump", "jump", "land", "stand_up", "stand")  # one label per event gap


@dataclass(frozen=True)
class _JumpEvents:
    crouch: float  # start of the countermovement
    bottom: float  # crouch reached
    push: float  # start of push-off
    takeoff: float
    touchdown: float
    absorbed: float  # lowest landing posture reached
    upright: float  # back to standing
    apex_velocity: float  # take-off vertical velocity
    crouch_height: float
    takeoff_height: float
    land_height: float


class JumpPlanner:
    """Countermovement, push-off on the toes, ballistic flight, landing; feet fixed except in flight."""

    def __init__(self, metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator, total: float) -> None:
        self.metrics, self.habits = metrics, habits
        self.stance = _sample_stance(metrics, habits, rng)
        self.stance = dataclasses.replace(self.stance, width=float(np.clip(self.stance.width, metrics.hip_width,
                                                                            2.2 * metrics.hip_width)))
        self.lead = self._balance_lead()
        self.crouch_lead = self._balance_lead(knee=np.deg2rad(np.mean(JUMP_CROUCH_KNEE)),
                                              pelvis_pitch=JUMP_CROUCH_PITCH,
                                              spine=np.array([JUMP_CROUCH_SPINE, 0.0, 0.0]))
        self.stand_height = metrics.standing_pelvis_height(KNEE_STAND)
        self.crouch_height = metrics.standing_pelvis_height(np.deg2rad(np.mean(JUMP_CROUCH_KNEE)), JUMP_CROUCH_PITCH)
        self.schedule_events(rng, total)

    def _balance_lead(self, **posture: object) -> float:
        """How far ahead of the feet centre a balanced pelvis is in a standing or crouched posture."""
        state = _solve_posture(self.metrics, self.stance, **posture)
        pelvis_xy = state.trans[0, :2] + self.metrics.skeleton.rest[0, :2]
        return float((pelvis_xy - self.stance.centre) @ self.stance.forward[:2])

    def _takeoff_height(self) -> float:
        feet = self.stance.feet(self.metrics, 1)
        feet = dataclasses.replace(feet, pitch=np.full((1, 2), JUMP_TOE_PITCH))
        xy = self._nominal_xy(np.full(1, self.lead))
        rotation = kin.world_orientation(np.array([self.stance.heading]), np.zeros(1))
        reach = self.metrics.leg_reach(JUMP_TAKEOFF_KNEE)[None]
        heights = _pelvis_heights_for_reach(self.metrics, xy, rotation, feet.ankles(self.metrics.skeleton), reach)
        return float(np.mean(heights))

    def _lead_for(self, height: float) -> float:
        """Pelvis lead over the feet centre of a balanced posture at pelvis ``height``."""
        crouched = (self.stand_height - height) / (self.stand_height - self.crouch_height)
        return self.lead + crouched * (self.crouch_lead - self.lead)

    def _nominal_xy(self, lead: np.ndarray) -> np.ndarray:
        """The pelvis ``lead`` (N,) ahead of the feet centre."""
        return self.stance.centre + np.asarray(lead)[:, None] * self.stance.forward[:2]

    def schedule_events(self, rng: np.random.Generator, total: float) -> None:
        m, tempo = self.metrics, self.habits.tempo
        takeoff_height = self._takeoff_height()
        self.events: list[_JumpEvents] = []
        self.segments: list[MotionSegment] = []
        clock = float(rng.uniform(*INITIAL_STAND_S))
        self.segments.append(MotionSegment(0.0, clock, "stand"))
        while True:
            crouch_h = m.standing_pelvis_height(np.deg2rad(rng.uniform(*JUMP_CROUCH_KNEE)), JUMP_CROUCH_PITCH)
            land_h = m.standing_pelvis_height(np.deg2rad(rng.uniform(*JUMP_LAND_KNEE)), np.deg2rad(20.0))
            v0 = float(np.sqrt(2.0 * GRAVITY * rng.uniform(*JUMP_HEIGHT) * m.leg_length))
            push = float(np.clip(JUMP_STROKE_TIME * (takeoff_height - crouch_h) / v0, *JUMP_PUSH_S))
            absorb = float(np.clip(JUMP_STROKE_TIME * (takeoff_height - land_h) / v0, *JUMP_ABSORB_S))
            durations = [_jitter(rng, 0.7, tempo), JUMP_CROUCH_HOLD_S, push, 2.0 * v0 / GRAVITY, absorb,
                         _jitter(rng, 0.8, tempo), _jitter(rng, 1.5, tempo, 0.3)]
            if self.events and clock + sum(durations) + FINAL_STAND_S > total:
                break
            if clock + sum(durations) + FINAL_STAND_S > total:
                raise ValueError(f"duration {total:.1f} s too short for a jump")
            times = clock + np.cumsum([0.0] + durations)
            self.events.append(_JumpEvents(*times[:7], v0, crouch_h, takeoff_height, land_h))
            for a, b, action in zip(times[:-1], times[1:], JUMP_PHASE_ACTIONS):
                self.segments.append(MotionSegment(float(a), float(b), action))
            clock = float(times[-1])
        self.segments.append(MotionSegment(clock, total, "stand"))
        self.segments = _merge_segments(self.segments)

    def pelvis_height(self, t: np.ndarray) -> np.ndarray:
        z = np.full(t.shape, self.stand_height)
        for e in self.events:
            pieces = (
                (e.crouch, e.bottom, lambda tt: self.stand_height + (e.crouch_height - self.stand_height)
                 * minimum_jerk((tt - e.crouch) / (e.bottom - e.crouch))),
                (e.bottom, e.push, lambda tt: np.full(tt.shape, e.crouch_height)),
                (e.push, e.takeoff, lambda tt: quintic_hermite(tt, e.push, e.takeoff, (e.crouch_height, 0.0, 0.0),
                                                               (e.takeoff_height, e.apex_velocity, -GRAVITY))),
                (e.takeoff, e.touchdown, lambda tt: e.takeoff_height + e.apex_velocity * (tt - e.takeoff)
                 - GRAVITY / 2.0 * (tt - e.takeoff) ** 2),
                (e.touchdown, e.absorbed, lambda tt: quintic_hermite(tt, e.touchdown, e.absorbed,
                                                                     (e.takeoff_height, -e.apex_velocity, -GRAVITY),
                                                                     (e.land_height, 0.0, 0.0))),
                (e.absorbed, e.upright, lambda tt: e.land_height + (self.stand_height - e.land_height)
                 * minimum_jerk((tt - e.absorbed) / (e.upright - e.absorbed))),
            )
            for start, end, profile in pieces:
                mask = (t >= start) & (t < end)
                z[mask] = profile(t[mask])
        return z

    def _keyframes(self, values: Callable[[_JumpEvents], Sequence[tuple[float, object]]], rest: object) -> Keyframes:
        times, vals = [-1.0], [np.asarray(rest, dtype=float)]
        for e in self.events:
            for time, value in values(e):
                times.append(time)
                vals.append(np.asarray(value, dtype=float))
        return Keyframes(np.array(times), np.stack(vals))

    def plan(self, t: np.ndarray) -> BodyPlan:
        n = t.shape[0]
        deg = np.deg2rad
        pitch = self._keyframes(lambda e: [(e.crouch, 0.0), (e.bottom, JUMP_CROUCH_PITCH), (e.push, JUMP_CROUCH_PITCH),
                                           (e.takeoff, deg(5.0)), (e.touchdown, deg(5.0)), (e.absorbed, deg(20.0)),
                                           (e.upright, 0.0)], 0.0)(t)
        spine = self._keyframes(lambda e: [(e.crouch, 0.0), (e.bottom, JUMP_CROUCH_SPINE), (e.push, JUMP_CROUCH_SPINE),
                                           (e.takeoff, 0.0), (e.touchdown, 0.0), (e.absorbed, deg(10.0)),
                                           (e.upright, 0.0)], 0.0)(t)
        arms = self._keyframes(lambda e: [(e.crouch, 0.0), (e.bottom, deg(-45.0)), (e.push, deg(-45.0)),
                                          (e.takeoff, deg(70.0)), (e.touchdown, deg(40.0)), (e.absorbed, deg(20.0)),
                                          (e.upright, 0.0)], 0.0)(t)
        toe = self._keyframes(lambda e: [(e.push + 0.35 * (e.takeoff - e.push), 0.0), (e.takeoff, JUMP_TOE_PITCH),
                                         (e.touchdown, JUMP_TOE_PITCH), (e.touchdown + 0.15, 0.0)], 0.0)(t)
        balance = self._keyframes(lambda e: [(e.crouch, 1.0), (e.bottom, 0.0), (e.absorbed, 0.0), (e.upright, 1.0)],
                                  1.0)(t)
        height = self.pelvis_height(t)
        lead = self._keyframes(lambda e: [(e.crouch, self.lead), (e.bottom, self._lead_for(e.crouch_height)),
                                          (e.push, self._lead_for(e.crouch_height)), (e.takeoff, self.lead),
                                          (e.touchdown, self.lead), (e.absorbed, self._lead_for(e.land_height)),
                                          (e.upright, self.lead)], self.lead)(t)
        xy = self._nominal_xy(lead)
        heading = np.full(n, self.stance.heading)
        feet = self._feet(t, toe, xy, heading, pitch, height)
        return BodyPlan(
            pelvis_xy=xy, heading=heading, pelvis_pitch=pitch, spine=np.stack([spine, 0 * spine, 0 * spine], axis=1),
            neck=-0.5 * (pitch + spine), collar=np.zeros((n, 2)), feet=feet,
            hands=HandPlan(np.stack([arms, arms], axis=1), np.zeros((n, 2)), np.zeros((n, 2, 3))),
            balance=balance, pelvis_height=height,
        )

    def _feet(self, t: np.ndarray, toe: np.ndarray, xy: np.ndarray, heading: np.ndarray, pitch: np.ndarray,
              height: np.ndarray) -> FootTracks:
        """Feet on the floor (pivoting on the toes as planned) until the legs would overstretch."""
        n = t.shape[0]
        grounded = self.stance.feet(self.metrics, n)
        grounded = dataclasses.replace(grounded, pitch=np.repeat(toe[:, None], 2, axis=1))
        ankles = grounded.ankles(self.metrics.skeleton)
        rotation = kin.world_orientation(heading, pitch)
        offsets = self.metrics.hip_offsets(rotation)
        hips = np.concatenate([xy, height[:, None]], axis=1)[:, None] + offsets
        reach = self.metrics.leg_reach(JUMP_LIFT_KNEE)
        horizontal = np.sum((hips[..., :2] - ankles[..., :2]) ** 2, axis=-1)
        needed = hips[..., 2] - np.sqrt(np.maximum(reach**2 - horizontal, 0.0)) - ankles[..., 2]
        airborne = np.zeros(n, dtype=bool)
        for e in self.events:
            airborne |= (t > e.push) & (t < e.absorbed)
        lift = np.where(airborne[:, None], smooth_ramp(needed, JUMP_LIFT_BAND), 0.0)
        pivot = grounded.pivot.copy()
        pivot[..., 2] += lift
        contact = np.where(lift > 0.0, CONTACT_SWING, np.where(grounded.pitch > 0.0, CONTACT_TOE, CONTACT_FLAT))
        return FootTracks(pivot, grounded.yaw, grounded.pitch, contact.astype(np.int8))

    def params(self) -> dict[str, float]:
        rises = [e.apex_velocity**2 / (2.0 * GRAVITY) for e in self.events]
        return {"jumps": float(len(self.events)), "apex_rise_mean": float(np.mean(rises))}


def _plan_jump(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator, t: np.ndarray,
               total: float) -> ActivityPlan:
    planner = JumpPlanner(metrics, habits, rng, total)
    return ActivityPlan(planner.plan(t), planner.segments, planner.params())


# ============================================================================ sitting down

SEAT_HEIGHT = 0.88  # x standing knee height
PELVIS_ABOVE_SEAT = 0.42  # x thigh length
SEAT_BACK = 0.95  # pelvis behind its standing place when seated, x thigh length
SEAT_PELVIS_PITCH = np.deg2rad(8.0)
SIT_LEAN = np.deg2rad(28.0)  # extra forward lean of pelvis + trunk halfway down / up
SIT_ARM_SWING = np.deg2rad(25.0)  # seated, the hands rest towards the thighs
SIT_BALANCE_RAMP_S = 0.3


def _sit_timeline(rng: np.random.Generator, tempo: float,
                  total: float) -> tuple[list[tuple[float, float, float, float]], list[MotionSegment]]:
    """Times (down start, seated, up start, upright) of each sit, and the labelled segments."""
    bounds: list[tuple[float, float, float, float]] = []
    clock = float(rng.uniform(*INITIAL_STAND_S))
    segments = [MotionSegment(0.0, clock, "stand")]
    while True:
        down, hold, up, rest = (_jitter(rng, 1.5, tempo), float(rng.uniform(1.5, 2.5)), _jitter(rng, 1.4, tempo),
                                _jitter(rng, 1.5, tempo, 0.3))
        room = total - clock - FINAL_STAND_S
        if down + hold + up + rest > room:
            if bounds:
                break
            scale = room / (down + hold + up + rest)  # the first sit always fits, a little faster
            if scale < MIN_CYCLE_SPEEDUP:
                raise ValueError(f"duration {total:.1f} s too short for sitting down")
            down, hold, up, rest = (d * scale for d in (down, hold, up, rest))
        seated, rising, upright = clock + down + hold, clock + down + hold + up, clock + down + hold + up + rest
        bounds.append((clock, clock + down, seated, rising))
        segments += [MotionSegment(clock, seated, "sit_down"), MotionSegment(seated, rising, "stand_up"),
                     MotionSegment(rising, upright, "stand")]
        clock = upright
    segments.append(MotionSegment(clock, total, "stand"))
    return bounds, _merge_segments(segments)


def _plan_sit(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator, t: np.ndarray,
              total: float) -> ActivityPlan:
    """Lower the pelvis back and down onto a seat at ~knee height, sit, lean forward and stand up."""
    stance = _sample_stance(metrics, habits, rng)
    standing = _solve_posture(metrics, stance)
    stand_xy = standing.trans[0, :2] + metrics.skeleton.rest[0, :2]
    stand_z = metrics.standing_pelvis_height(KNEE_STAND)
    seat_z = SEAT_HEIGHT * metrics.knee_height + PELVIS_ABOVE_SEAT * metrics.thigh_length
    bounds, segments = _sit_timeline(rng, habits.tempo, total)
    seated = np.zeros_like(t)  # 0 standing .. 1 seated
    balance = np.ones_like(t)  # balanced while standing, released as the pelvis heads for the seat
    for down, sat, up, upright in bounds:
        seated += minimum_jerk((t - down) / (sat - down)) - minimum_jerk((t - up) / (upright - up))
        balance -= minimum_jerk((t - down) / SIT_BALANCE_RAMP_S) - minimum_jerk((t - upright + SIT_BALANCE_RAMP_S)
                                                                                / SIT_BALANCE_RAMP_S)
    n = t.shape[0]
    lean = SIT_LEAN * np.sin(np.pi * seated) ** 2
    back = SEAT_BACK * metrics.thigh_length * seated**2  # the pelvis drops first, then moves back
    plan = BodyPlan(
        pelvis_xy=stand_xy - back[:, None] * stance.forward[:2], heading=np.full(n, stance.heading),
        pelvis_pitch=SEAT_PELVIS_PITCH * seated + 0.6 * lean,
        spine=np.stack([0.4 * lean, 0 * lean, 0 * lean], axis=1), neck=-0.5 * lean, collar=np.zeros((n, 2)),
        feet=stance.feet(metrics, n),
        hands=HandPlan(np.repeat((SIT_ARM_SWING * seated)[:, None], 2, axis=1), np.zeros((n, 2)), np.zeros((n, 2, 3))),
        balance=np.clip(balance, 0.0, 1.0), pelvis_height=stand_z + (seat_z - stand_z) * seated,
    )
    return ActivityPlan(plan, segments, {"sits": float(len(bounds)), "seat_pelvis_height": seat_z})


# ============================================================================ entry point

_PLANNERS: Mapping[str, Callable[..., ActivityPlan]] = MappingProxyType({
    "stoop_pick": functools.partial(_plan_lift, "stoop_pick"),
    "squat_pick": functools.partial(_plan_lift, "squat_pick"),
    "forward_reach": _plan_forward_reach,
    "overhead_work": _plan_overhead,
    "walk_turn": functools.partial(_plan_gait, "walk_turn"),
    "crouch_walk": functools.partial(_plan_gait, "crouch_walk"),
    "wave": _plan_wave,
    "jump": _plan_jump,
    "sit_down": _plan_sit,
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
                      duration_s: float, rng: np.random.Generator) -> GeneratedMotion:
    """Generate one sequence of ``activity`` (an ACTIVITY or a DISTRACTOR) for one subject.

    ``rest_joints`` (24, 3) is the subject's rest skeleton in the canonical frame; all distances
    derive from it and from ``habits``. The motion is sampled at ``t = n / fps`` for
    ``n < round(duration_s * fps)``; the same ``rng`` state gives the same motion.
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
    planned = _PLANNERS[activity](metrics, habits, rng, t, total)
    state = solve_body_plan(metrics, planned.plan)
    _check_contacts(activity, planned.plan, state)
    root_orient, pose_body = _to_amass(state)
    plan = planned.plan
    both_flat = np.all(plan.feet.contact == CONTACT_FLAT, axis=1)
    quasi_static = both_flat & (plan.balance >= 1.0 - 1e-9)
    log.debug("%s: %d frames at %.2f Hz, %d segments, params %s", activity, n, fps, len(planned.segments),
              planned.params)
    return GeneratedMotion(root_orient, pose_body, state.trans, float(fps), planned.segments,
                           plan.feet.contact.copy(), quasi_static, planned.params)
