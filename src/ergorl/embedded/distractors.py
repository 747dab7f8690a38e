"""Distractor activities that selection must reject: waving a hand, jumping in place, sitting down."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ergorl.embedded import kinematics as kin
from ergorl.embedded.plan import CONTACT_FLAT, CONTACT_SWING, CONTACT_TOE, BodyPlan, FootTracks, HandPlan
from ergorl.embedded.profiles import Keyframes, minimum_jerk, quintic_hermite, smooth_ramp
from ergorl.embedded.reaching import HoldTiming, hold_cycle, oscillation
from ergorl.embedded.schedule import (
    FINAL_STAND_S, INITIAL_STAND_S, MIN_CYCLE_SPEEDUP, MotionSegment, Phase, jitter, merge_segments,
)
from ergorl.embedded.solver import pelvis_heights_for_reach
from ergorl.embedded.stance import (
    KNEE_STAND, ActivityPlan, cyclic_schedule, sample_stance, schedule_plan, shoulder_positions, solve_posture,
)
from ergorl.embedded.subject import LEFT, BodyMetrics, SubjectHabits

WAVE_AMPLITUDE = 0.22  # x arm reach, side-to-side
WAVE_FREQUENCY = 1.8  # Hz at tempo 1
WAVE_TIMING = HoldTiming("wave", "wave", move=1.1, hold=2.5, back=1.0, rest=2.0, ramp=0.25, hold_spread=0.3)


def plan_wave(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
               t: np.ndarray, total: float) -> ActivityPlan:
    """Raise the dominant arm to the side and wave it side to side, then lower it; repeated to fill ``total``."""
    stance = sample_stance(metrics, habits, rng)
    arm = habits.dominant
    arms = np.zeros(2)
    arms[arm] = 1.0
    up = np.array([0.0, 0.0, 1.0])
    outward = stance.left if arm == LEFT else -stance.left
    shoulders = shoulder_positions(solve_posture(metrics, stance, collar=np.deg2rad(10.0) * arms))
    raise_dir = kin.normalize(0.45 * outward + 0.75 * up + 0.25 * stance.forward)
    targets = shoulders + rng.uniform(0.60, 0.70) * metrics.arm_length * raise_dir
    raised = {"collar": np.deg2rad(10.0) * arms, "hand_weight": arms, "hand_target": targets, "work": 0.0}
    lowered = {"collar": np.zeros(2), "hand_weight": np.zeros(2)}

    def cycle() -> list[Phase]:
        return hold_cycle(rng, habits.tempo, WAVE_TIMING, raised, lowered)

    schedule, cycles = cyclic_schedule(stance, rng, cycle, total)
    waving = functools.partial(oscillation, lateral=stance.left, up=up, amplitude=WAVE_AMPLITUDE * metrics.arm_length,
                               frequency=WAVE_FREQUENCY * habits.tempo, phase=0.0, vertical_share=0.15)
    return schedule_plan(metrics, stance, schedule, t, {"cycles": cycles}, waving)


GRAVITY = 9.81  # m/s^2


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
        self.stance = sample_stance(metrics, habits, rng)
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
        state = solve_posture(self.metrics, self.stance, **posture)
        pelvis_xy = state.trans[0, :2] + self.metrics.skeleton.rest[0, :2]
        return float((pelvis_xy - self.stance.centre) @ self.stance.forward[:2])

    def _takeoff_height(self) -> float:
        feet = self.stance.feet(self.metrics, 1)
        feet = dataclasses.replace(feet, pitch=np.full((1, 2), JUMP_TOE_PITCH))
        xy = self._nominal_xy(np.full(1, self.lead))
        rotation = kin.world_orientation(np.array([self.stance.heading]), np.zeros(1))
        reach = self.metrics.leg_reach(JUMP_TAKEOFF_KNEE)[None]
        heights = pelvis_heights_for_reach(self.metrics, xy, rotation, feet.ankles(self.metrics.skeleton), reach)
        return float(np.mean(heights))

    def _lead_for(self, height: float) -> float:
        """Pelvis lead over the feet centre of a balanced posture at pelvis ``height``."""
        crouched = (self.stand_height - height) / (self.stand_height - self.crouch_height)
        return self.lead + crouched * (self.crouch_lead - self.lead)

    def _nominal_xy(self, lead: np.ndarray) -> np.ndarray:
        """The pelvis ``lead`` (N,) ahead of the feet centre."""
        return self.stance.centre + np.asarray(lead)[:, None] * self.stance.forward[:2]

    def schedule_events(self, rng: np.random.Generator, total: float) -> None:
        """Sample the jumps (at least one) that fit ``total`` s, with their labelled segments."""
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
            durations = [jitter(rng, 0.7, tempo), JUMP_CROUCH_HOLD_S, push, 2.0 * v0 / GRAVITY, absorb,
                         jitter(rng, 0.8, tempo), jitter(rng, 1.5, tempo, 0.3)]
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
        self.segments = merge_segments(self.segments)

    def pelvis_height(self, t: np.ndarray) -> np.ndarray:
        """Pelvis height (N,): crouch, push-off, ballistic flight, landing and rise of every jump."""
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
        """The body plan of the jumps at times ``t`` (N,)."""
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
        """Sampled parameters: the number of jumps and their mean apex rise (m)."""
        rises = [e.apex_velocity**2 / (2.0 * GRAVITY) for e in self.events]
        return {"jumps": float(len(self.events)), "apex_rise_mean": float(np.mean(rises))}


def plan_jump(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator, t: np.ndarray,
               total: float) -> ActivityPlan:
    """Countermovement jumps in place, repeated to fill ``total``."""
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
        down, hold, up, rest = (jitter(rng, 1.5, tempo), float(rng.uniform(1.5, 2.5)), jitter(rng, 1.4, tempo),
                                jitter(rng, 1.5, tempo, 0.3))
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
    return bounds, merge_segments(segments)


def plan_sit(metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator, t: np.ndarray,
              total: float) -> ActivityPlan:
    """Lower the pelvis back and down onto a seat at ~knee height, sit, lean forward and stand up."""
    stance = sample_stance(metrics, habits, rng)
    standing = solve_posture(metrics, stance)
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
