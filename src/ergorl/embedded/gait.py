"""Gait styles (walking, crouch-walking) and the walking path: a corridor centre line with one turn."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ergorl.embedded.profiles import minimum_jerk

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
    carry: bool = False  # both hands hold the load in front of the body (no arm swing)


WALK = GaitStyle(
    action="walk", step_length_factor=1.0, max_step_length=0.86, step_time=0.55, width_factor=1.0,
    knee_top=np.deg2rad(15.0), pelvis_pitch=np.deg2rad(4.0), spine_flexion=np.deg2rad(3.0), neck=0.0,
    landing_lead=0.48, swing_fraction=0.80, roll_fraction=0.60, toe_off_pitch=np.deg2rad(60.0),
    swing_pitch=np.deg2rad(62.0), swing_lift=0.09, arm_swing=np.deg2rad(18.0), lateral_sway=0.20,
    pelvic_rotation=np.deg2rad(4.0), bob=0.012, carry=True,
)
CROUCH_WALK = GaitStyle(
    action="crouch_walk", step_length_factor=0.65, max_step_length=0.55, step_time=0.75, width_factor=1.5,
    knee_top=np.deg2rad(55.0), pelvis_pitch=np.deg2rad(24.0), spine_flexion=np.deg2rad(20.0), neck=np.deg2rad(-25.0),
    landing_lead=0.5, swing_fraction=0.66, roll_fraction=0.30, toe_off_pitch=np.deg2rad(25.0),
    swing_pitch=np.deg2rad(30.0), swing_lift=0.08, arm_swing=np.deg2rad(10.0), lateral_sway=0.25,
    pelvic_rotation=np.deg2rad(3.0), bob=0.012,
)
CARRY_FORWARD = 0.40  # x arm reach: carried load ahead of the shoulders
CARRY_DROP = 0.65  # x arm reach: carried load below the shoulders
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
        """A path of ``length`` m from ``origin`` at ``heading0``, turning by ``turn_angle`` over
        ``turn_length`` m midway."""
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
        """Path heading (rad) at arclengths ``s``."""
        return self._heading_at(s, self.heading0, self.turn_start, self.turn_length, self.turn_angle)

    def position(self, s: np.ndarray) -> np.ndarray:
        """Horizontal positions (..., 2) at arclengths ``s``."""
        return np.stack([self._x(s), self._y(s)], axis=-1)


@dataclass(frozen=True)
class Footstep:
    """Where a foot lands (its foot joint and yaw) and when."""

    land_time: float
    pivot: np.ndarray  # (3,) foot joint
    yaw: float
