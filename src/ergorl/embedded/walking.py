"""Locomotion: walking with a turn and crouch-walking, planned as footsteps along a path.

:class:`GaitPlanner` times the steps, places the feet (flat, heel-off, swing), and designs the
pelvis progression, sway, bob and height (always within the legs' reach) and the arm swing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

from ergorl.embedded import balance as body_balance
from ergorl.embedded import kinematics as kin
from ergorl.embedded.gait import (
    CARRY_DROP, CARRY_FORWARD, CROUCH_WALK, GAIT_ENVELOPE_WINDOW, GAIT_REACH_MARGIN, MIN_STEPS, SWING_LIFT_KEYS,
    SWING_PITCH_TIMES, TIME_GRID_DT, TRUNK_COUNTER_ROTATION, TURN_ANGLE_DEG, TURN_PROFILE_STRETCH, TURN_RADIUS, WALK,
    Footstep, GaitStyle, WalkPath,
)
from ergorl.embedded.plan import CONTACT_FLAT, CONTACT_SWING, CONTACT_TOE, BodyPlan, FootTracks, HandPlan
from ergorl.embedded.profiles import Keyframes, minimum_jerk, minimum_jerk_integral, window_bump, wrap_angle
from ergorl.embedded.schedule import FINAL_STAND_S, INITIAL_STAND_S, MotionSegment, jitter
from ergorl.embedded.solver import PoseState, reach_limited_height, solve_body_plan
from ergorl.embedded.stance import KNEE_STAND, ActivityPlan, Stance, solve_posture
from ergorl.embedded.subject import LEFT, RIGHT, BodyMetrics, SubjectHabits, heading_frame
from ergorl.embedded.zmp import lipm_com, multibody_zmp

ZMP_GRID_DT = 0.01  # s: grid of the COM plan (frame-rate independent; splined to the frames)
ZMP_PAD_S = 1.0  # s of standing before and after the motion on that grid (the COM ends pinned there)
ZMP_CORRECTIONS = 0  # multi-body corrections of the cart-table plan (Kajita's two-stage scheme)
PELVIS_OFFSET_ROUNDS = 2  # rounds of matching the nominal pelvis (and its reach-limited height) to the solved one
ZMP_CORRECTION_CLIP = 0.05  # m: largest multi-body ZMP error corrected per round (landing spikes)
ZMP_SMOOTH_S = 0.04  # s: Gaussian smoothing of the ZMP reference and of each correction
TOE_ZMP_BACK = 0.03  # m: during heel-off the stance ZMP lies this far behind the foot joint (inside the sole)
WEIGHT_SHIFT_LEAD = 0.3  # s: the weight moves onto the first stance foot from this long before ``t_walk0 + ...``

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
        self.pelvis_offset: CubicSpline | None = None  # horizontal pelvis shift towards a planned COM
        self.height = self._design_height(total)

    def _time_steps(self, rng: np.random.Generator, tempo: float, total: float) -> None:
        """Standing, posture change (crouch) and step times; shorter stands if the duration is tight."""
        T = self.step_time
        stand = float(rng.uniform(*INITIAL_STAND_S))
        posture = 0.0 if self.style.action == "walk" else jitter(rng, 1.0, tempo)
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
        state = solve_posture(self.metrics, stance)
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
                yaw[swing, side] = prev.yaw + along[:, 0] * wrap_angle(nxt.yaw - prev.yaw)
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
        forward, left = heading_frame(heading)
        xy = self.path.position(s) + self.balance_lead * forward[:, :2] + self.lateral_sway(t)[:, None] * left[:, :2]
        if self.pelvis_offset is not None:
            xy = xy + self.pelvis_offset(t)
        return xy, heading + self.pelvic_rotation(t)

    def _reach_limit(self, t: np.ndarray, posture: Mapping[str, Keyframes]) -> np.ndarray:
        xy, heading = self.pelvis_xy_heading(t)
        rotation = kin.world_orientation(heading, posture["pelvis_pitch"](t))
        ankles = self.feet(t).ankles(self.metrics.skeleton)
        return reach_limited_height(self.metrics, xy, rotation, ankles)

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
        smooth = gaussian_filter1d(eroded, sigma=GAIT_ENVELOPE_WINDOW / 4.0 / dt, mode="nearest", radius=half)
        return CubicSpline(t, smooth)

    def pelvis_height(self, t: np.ndarray) -> np.ndarray:
        """Pelvis height (N,) at any times (see :meth:`_design_height`)."""
        return self.height(t)

    def arm_swing(self, t: np.ndarray) -> np.ndarray:
        """Forward swing (N, 2) of the relaxed arms, opposite to the legs."""
        left = -self.style.arm_swing * self.leg_phase(t)
        return np.stack([left, -left], axis=1)

    def balance(self, t: np.ndarray) -> np.ndarray:
        """1 while standing before and after the walk, 0 while walking (ramps: 0.3 s or the crouch)."""
        ramp = max(0.3, self.posture_time)
        return 1.0 - minimum_jerk((t - self.t_walk0 + ramp) / ramp) + minimum_jerk((t - self.t_walk1) / ramp)

    def segments(self, total: float) -> list[MotionSegment]:
        """The labelled segments of the walk (standing, walking, turning or crouching phases)."""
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

    def plan(self, t: np.ndarray, com_target: np.ndarray | None = None) -> BodyPlan:
        """The body plan of the walk at times ``t`` (N,); with ``com_target`` (N, 2) the solver
        puts the COM there in every frame (a dynamically planned COM), else it balances the
        standing phases over the feet as before."""
        posture = self.posture()
        xy, heading = self.pelvis_xy_heading(t)
        n = t.shape[0]
        spine = posture["spine"](t)
        spine[:, 1] -= TRUNK_COUNTER_ROTATION * self.pelvic_rotation(t)  # the shoulders keep facing the path
        return BodyPlan(
            pelvis_xy=xy, heading=heading, pelvis_pitch=posture["pelvis_pitch"](t), spine=spine,
            neck=posture["neck"](t), collar=np.zeros((n, 2)), feet=self.feet(t),
            hands=self.hands(t, xy, heading), pelvis_height=self.pelvis_height(t),
            balance=self.balance(t) if com_target is None else np.ones(n), com_target=com_target,
        )

    # ---------------------------------------------------------------- dynamically feasible COM

    def support_weight(self, t: np.ndarray) -> np.ndarray:
        """Share (N,) of the weight on the left foot: 1/2 standing, all on the stance foot in each
        swing, handed over linearly in each double support (the first shift starts
        ``WEIGHT_SHIFT_LEAD`` before the walk's weight shift, the last ends a step after the last landing)."""
        def share(side: int) -> float:
            return 1.0 if side == LEFT else 0.0

        toe_off = self.land - self.t_swing
        times = [self.t_walk0 - WEIGHT_SHIFT_LEAD, float(toe_off[0])]
        values = [0.5, share(1 - int(self.sides[1]))]
        for k in range(1, self.n_steps + 1):
            landed = int(self.sides[k])
            end = float(toe_off[k]) if k < self.n_steps else float(self.land[k - 1] + self.step_time)
            times += [float(self.land[k - 1]), end]
            values += [share(1 - landed), share(landed) if k < self.n_steps else 0.5]
        return np.interp(t, times, values)

    def zmp_reference(self, t: np.ndarray) -> np.ndarray:
        """Where the ZMP should be (N, 2): each foot's point (its sole centre while flat,
        ``TOE_ZMP_BACK`` behind the foot joint during heel-off) weighted by :meth:`support_weight`."""
        feet = self.feet(t)
        ankles = feet.ankles(self.metrics.skeleton)
        rotations = feet.rotations()
        points = np.empty((t.shape[0], 2, 2))
        for side in (LEFT, RIGHT):
            centre = body_balance.foot_corners(ankles[:, side], feet.pivot[:, side], rotations[:, side],
                                               self.metrics.footprint).mean(axis=1)
            forward, _ = heading_frame(feet.yaw[:, side])
            toe = feet.pivot[:, side, :2] - TOE_ZMP_BACK * forward[:, :2]
            points[:, side] = np.where((feet.contact[:, side] == CONTACT_TOE)[:, None], toe, centre)
        w = self.support_weight(t)[:, None]
        return w * points[:, LEFT] + (1.0 - w) * points[:, RIGHT]

    def feasible_com(self, total: float, load_fraction: float) -> CubicSpline:
        """The horizontal COM (a spline of time) whose ZMP follows :meth:`zmp_reference`.

        On a ``ZMP_GRID_DT`` grid padded by ``ZMP_PAD_S`` of standing: the cart-table COM
        (:func:`~ergorl.embedded.zmp.lipm_com`, COM height of the solved standing-balanced
        plan), then ``ZMP_CORRECTIONS`` times: solve the body on the grid, take the ZMP of its
        segments and load (:func:`~ergorl.embedded.zmp.multibody_zmp`) and move the cart-table
        reference by the (smoothed) error.
        """
        dt = ZMP_GRID_DT
        grid = np.arange(-ZMP_PAD_S, total + ZMP_PAD_S + dt / 2.0, dt)
        sigma = ZMP_SMOOTH_S / dt
        reference = gaussian_filter1d(self.zmp_reference(grid), sigma, axis=0, mode="nearest")
        state = solve_body_plan(self.metrics, self.plan(grid), load_fraction)
        height = gaussian_filter1d(state.com[:, 2], sigma, mode="nearest")
        target = reference.copy()
        com = lipm_com(target, dt, height)
        # The nominal pelvis follows the planned COM, and its height is redesigned for the legs'
        # reach there (else the solver's shift would overstretch a leg and drop the pelvis).
        offset = com - state.com[:, :2]
        for _ in range(PELVIS_OFFSET_ROUNDS):
            self.pelvis_offset = CubicSpline(grid, offset, axis=0)
            self.height = self._design_height(total)
            solved = solve_body_plan(self.metrics, self.plan(grid, com), load_fraction)
            pelvis = solved.trans[:, :2] + self.metrics.skeleton.rest[0, :2]
            offset = offset + pelvis - self.pelvis_xy_heading(grid)[0]
        self.pelvis_offset = CubicSpline(grid, offset, axis=0)
        self.height = self._design_height(total)
        for _ in range(ZMP_CORRECTIONS):
            state = solve_body_plan(self.metrics, self.plan(grid, com), load_fraction)
            error = np.clip(reference - self._body_zmp(state, load_fraction, dt), -ZMP_CORRECTION_CLIP, ZMP_CORRECTION_CLIP)
            target += gaussian_filter1d(error, sigma, axis=0, mode="nearest")
            com = lipm_com(target, dt, height)
        return CubicSpline(grid, com, axis=0)

    @staticmethod
    def _body_zmp(state: PoseState, load_fraction: float, dt: float) -> np.ndarray:
        """ZMP (N, 2) of the solved body's segments and the load (half at each hand joint)."""
        centres, masses = body_balance.segment_centres(state.joints)
        hands = state.joints[:, [kin.JOINT_INDEX["left_hand"], kin.JOINT_INDEX["right_hand"]]].mean(axis=1)
        points = np.concatenate([centres, hands[:, None]], axis=1)
        return multibody_zmp(points, np.append(masses, load_fraction), dt)

    def hands(self, t: np.ndarray, pelvis_xy: np.ndarray, heading: np.ndarray) -> HandPlan:
        """Swinging relaxed arms, or (``style.carry``) both hands holding the load in front of the
        body, at a fixed place relative to the pelvis and heading."""
        n = t.shape[0]
        if not self.style.carry:
            return HandPlan(self.arm_swing(t), np.zeros((n, 2)), np.zeros((n, 2, 3)))
        forward, left = heading_frame(heading)
        skeleton, arm = self.metrics.skeleton, self.metrics.arm_length
        shoulder_rise = float(np.mean([skeleton.offset(kin.JOINT_INDEX[f"{s}_shoulder"])[1] for s in kin.SIDES]))
        centre = np.concatenate([pelvis_xy, self.pelvis_height(t)[:, None]], axis=1)
        centre = centre + CARRY_FORWARD * arm * forward
        centre[:, 2] += shoulder_rise - CARRY_DROP * arm
        half_width = 0.4 * self.metrics.shoulder_width
        target = np.stack([centre + half_width * left, centre - half_width * left], axis=1)
        return HandPlan(np.zeros((n, 2)), np.ones((n, 2)), target)

    def params(self) -> dict[str, float]:
        """Sampled parameters of the walk (turn angle, step length and time, steps, path length, heading)."""
        return {"turn_angle_deg": float(np.rad2deg(self.path.turn_angle)), "step_length": self.step_length,
                "step_time": self.step_time, "n_steps": float(self.n_steps), "path_length": self.path.length,
                "initial_heading": self.path.heading0}


PLAN_COM_WITH_ZMP = False  # opt-in (issue 24): measured, it does not yet make RTO execute the walks (README)


def plan_gait(activity: str, metrics: BodyMetrics, habits: SubjectHabits, rng: np.random.Generator,
              t: np.ndarray, total: float, load_fraction: float = 0.0) -> ActivityPlan:
    """Walk with a turn (``walk_turn``) or crouch-walk straight (``crouch_walk``), standing before
    and after; with :data:`PLAN_COM_WITH_ZMP` the COM is planned so that the ZMP stays in the
    support (:meth:`GaitPlanner.feasible_com`; ``load_fraction``: the load at the hands / body mass)."""
    style = WALK if activity == "walk_turn" else CROUCH_WALK
    planner = GaitPlanner(style, metrics, habits, rng, total, turn=activity == "walk_turn")
    if not PLAN_COM_WITH_ZMP:
        return ActivityPlan(planner.plan(t), planner.segments(total), planner.params())
    com = planner.feasible_com(total, load_fraction)
    return ActivityPlan(planner.plan(t, com(t)), planner.segments(total), planner.params())
