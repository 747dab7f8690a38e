"""Hard safety terminations of a humanoid episode, each with a reason code.

:class:`SafetyMonitor` checks one state (after ``mj_forward``, or after the control step of
:class:`ergorl.sim.executor.Executor`) and returns ``None`` (safe) or the first reason that holds,
in this order:

``physics_divergence``
    NaN/inf in qpos, qvel or qacc, or a MuJoCo warning counter (``data.warning[i].number``: bad
    qacc, bad qpos, full contact buffer, ...) above its value at :meth:`SafetyMonitor.reset`.
    Checked first; no other quantity is trusted after it.
``joint_limit``
    A hinge beyond the model's ``jnt_range`` (the subject's ROM) by more than
    ``joint_limit_tolerance_rad`` (the soft limit constraint lets joints overshoot slightly).
``fall``
    The pelvis (origin at hip-joint height) below ``fall_pelvis_height_m`` **and** the head site
    below ``fall_head_height_m``. Both must be low: a crouch lowers the pelvis (a parallel squat
    of a 1.55 m subject puts the hips at ~0.42 m) but keeps the head up, a stoop lowers the head
    but keeps the pelvis up; falls onto the floor are also caught by ``non_foot_contact``.
``non_foot_contact``
    Any geom other than the two soles touching the floor.
``lumbar_overload``
    L5/S1 compression (:mod:`ergorl.sim.lumbar`) above ``lumbar_limit_n`` (NIOSH maximum
    permissible limit). Compression above ``lumbar_action_limit_n`` (NIOSH action limit) is only
    flagged (:attr:`SafetyReading.above_action_limit`), never a termination.
``support_lost``
    No sole-floor contact for longer than ``support_lost_grace_s`` (walking keeps a foot down).
``com_outside_support``
    The whole-body COM (``subtree_com`` of the root body) projected on the floor outside the
    support polygon for longer than ``com_outside_grace_s`` (a walking step may leave it briefly).
    Support polygon: convex hull of the sole-floor contact points; fewer than three distinct or
    collinear points are widened by a square of ``support_buffer_m`` around each point. Without
    any support contact the COM counts as outside.

The quantities measured on the way (lumbar load, COM, support area and COM margin, contacts)
are kept in :attr:`SafetyMonitor.reading` for recording, so they are computed once per step.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import mujoco
import numpy as np

from ergorl.errors import ConfigError
from ergorl.sim.humanoid import FLOOR_GEOM, SOLE_GEOMS
from ergorl.sim.lumbar import ACTION_LIMIT_N, MAX_PERMISSIBLE_LIMIT_N, LumbarLoad, LumbarWrench

log = logging.getLogger(__name__)

PHYSICS_DIVERGENCE = "physics_divergence"
JOINT_LIMIT = "joint_limit"
FALL = "fall"
NON_FOOT_CONTACT = "non_foot_contact"
LUMBAR_OVERLOAD = "lumbar_overload"
SUPPORT_LOST = "support_lost"
COM_OUTSIDE_SUPPORT = "com_outside_support"
REASONS: tuple[str, ...] = (PHYSICS_DIVERGENCE, JOINT_LIMIT, FALL, NON_FOOT_CONTACT, LUMBAR_OVERLOAD,
                            SUPPORT_LOST, COM_OUTSIDE_SUPPORT)  # checking order

ROOT_BODY = "pelvis"
HEAD_SITE = "head"
FREE_JOINT_QPOS = 7  # hinge coordinates start after the root's position and quaternion
_DEGENERATE_AREA_M2 = 1e-8
_CROSS_EPS = 1e-12
_NO_CONTACT = np.zeros(0, dtype=np.int64)


@dataclass(frozen=True)
class SafetyLimits:
    """Termination thresholds (config section ``safety``; every key optional)."""

    joint_limit_tolerance_rad: float = 0.05
    lumbar_limit_n: float = MAX_PERMISSIBLE_LIMIT_N
    lumbar_action_limit_n: float = ACTION_LIMIT_N
    fall_pelvis_height_m: float = 0.45
    fall_head_height_m: float = 0.6
    com_outside_grace_s: float = 0.5
    support_lost_grace_s: float = 0.5
    support_buffer_m: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ConfigError(f"safety.{f.name} must be a non-negative number, got {value!r}")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> "SafetyLimits":
        """Limits from a config mapping; unknown keys are an error (typos must not pass silently)."""
        cfg = dict(cfg or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"unknown safety keys {unknown}; known: {sorted(known)}")
        return cls(**{k: float(v) for k, v in cfg.items()})


# ============================================================================== support polygon


@dataclass(frozen=True)
class SupportPolygon:
    """A convex polygon on the floor: counter-clockwise vertices (k, 2) and area."""

    vertices: np.ndarray
    area_m2: float

    def margin(self, point_xy: np.ndarray) -> float:
        """Signed distance of a point to the polygon boundary: positive inside, negative outside."""
        v = self.vertices
        edge = np.roll(v, -1, axis=0) - v
        rel = point_xy - v
        length = np.hypot(edge[:, 0], edge[:, 1])
        inside_distance = (edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]) / length  # left of CCW edges
        nearest = float(inside_distance.min())
        if nearest >= 0.0:
            return nearest
        t = np.clip((rel[:, 0] * edge[:, 0] + rel[:, 1] * edge[:, 1]) / (length * length), 0.0, 1.0)
        gap = rel - t[:, None] * edge
        return -float(np.hypot(gap[:, 0], gap[:, 1]).min())


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull vertices of 2-D points (Andrew's monotone chain; collinear points
    dropped). For the few contact points per step this beats ``scipy.spatial.ConvexHull`` by ~5x
    and, unlike Qhull, accepts 1-2 points and collinear sets (returning 1-2 vertices)."""
    pts = sorted(set(map(tuple, points.tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def half(sequence: list[tuple[float, float]]) -> list[tuple[float, float]]:
        chain: list[tuple[float, float]] = []
        for p in sequence:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= _CROSS_EPS:
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def _cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _polygon_area(vertices: np.ndarray) -> float:
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def support_polygon(points_xy: np.ndarray, buffer_m: float = SafetyLimits.support_buffer_m) -> SupportPolygon | None:
    """Convex hull of floor contact points (``None`` without points). Degenerate sets (one or two
    distinct points, collinear points) get a square of half-width ``buffer_m`` around each point."""
    if len(points_xy) == 0:
        return None
    vertices = convex_hull(points_xy)
    area = _polygon_area(vertices) if len(vertices) >= 3 else 0.0
    if area <= _DEGENERATE_AREA_M2:
        corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) * max(buffer_m, 1e-6)
        vertices = convex_hull((points_xy[:, None, :] + corners[None]).reshape(-1, 2))
        area = _polygon_area(vertices)
    return SupportPolygon(vertices, area)


# ================================================================================ floor contacts


class FloorContacts:
    """Vectorised selection of the floor contacts of one state, ids resolved once per model."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.floor = model.geom(FLOOR_GEOM).id
        sole_ids = [model.geom(name).id for name in SOLE_GEOMS]
        self.foot_of_geom = np.full(model.ngeom, -1, dtype=np.int64)  # sole geom -> foot index, else -1
        self.foot_of_geom[sole_ids] = np.arange(len(sole_ids))
        self.n_feet = len(sole_ids)
        self.index = _NO_CONTACT  # contact ids touching the floor
        self.foot = _NO_CONTACT  # per floor contact: foot index or -1

    def update(self, data: mujoco.MjData) -> None:
        """Select this state's floor contacts (``index``) and which foot each belongs to (``foot``)."""
        if data.ncon == 0:
            self.index = self.foot = _NO_CONTACT
            return
        geom = data.contact.geom
        with_floor = geom == self.floor
        touching = with_floor[:, 0] | with_floor[:, 1]
        self.index = np.flatnonzero(touching)
        other = np.where(with_floor[self.index, 0], geom[self.index, 1], geom[self.index, 0])
        self.foot = self.foot_of_geom[other]

    @property
    def non_foot(self) -> bool:
        return bool((self.foot < 0).any())

    def sole_points(self, data: mujoco.MjData) -> np.ndarray:
        """(n, 2) floor positions of the sole contacts."""
        if len(self.index) == 0:
            return np.zeros((0, 2))
        return data.contact.pos[self.index[self.foot >= 0], :2]

    def feet_in_contact(self) -> np.ndarray:
        """(n_feet,) bool: which soles touch the floor."""
        return np.bincount(self.foot[self.foot >= 0], minlength=self.n_feet) > 0


# =================================================================================== the monitor


@dataclass(frozen=True)
class SafetyReading:
    """What one check measured (all in world frame unless noted)."""

    lumbar: LumbarLoad | None
    com: np.ndarray  # (3,) whole-body COM
    support: SupportPolygon | None
    com_margin_m: float  # signed distance of the COM to the support boundary (+ inside; -inf: no support)
    feet_in_contact: np.ndarray  # (n_feet,) bool
    above_action_limit: bool


_NAN3 = np.full(3, np.nan)
DIVERGED_READING = SafetyReading(None, _NAN3, None, math.nan, np.zeros(2, dtype=bool), False)


class SafetyMonitor:
    """Hard terminations of one episode; call :meth:`reset` at its start, :meth:`check` after
    every control step."""

    def __init__(self, model: mujoco.MjModel, limits: SafetyLimits = SafetyLimits()) -> None:
        self.model = model
        self.limits = limits
        self.lumbar = LumbarWrench(model)
        self.contacts = FloorContacts(model)
        self.root = model.body(ROOT_BODY).id
        self.head_site = model.site(HEAD_SITE).id
        hinges = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
        self.hinge_qpos = model.jnt_qposadr[hinges]
        self._hinge_slice = _contiguous_slice(self.hinge_qpos)
        lo, hi = model.jnt_range[hinges].T
        self.hinge_low = lo - limits.joint_limit_tolerance_rad
        self.hinge_high = hi + limits.joint_limit_tolerance_rad
        self._warnings_at_reset = 0
        self._com_outside_since: float | None = None
        self._unsupported_since: float | None = None
        self.action_limit_exceeded = False  # any step above the action limit since reset
        self.reading: SafetyReading = DIVERGED_READING

    def reset(self, data: mujoco.MjData) -> None:
        """Start an episode: remember the warning counters, clear the grace timers and flags."""
        self._warnings_at_reset = _warning_total(data)
        self._com_outside_since = None
        self._unsupported_since = None
        self.action_limit_exceeded = False
        self.reading = DIVERGED_READING

    def check(self, data: mujoco.MjData, t_s: float, lumbar: LumbarLoad | None = None) -> str | None:
        """The first termination reason that holds at time ``t_s``, else ``None``. Never raises on
        a diverged state. ``lumbar``: a load already computed for this state (else computed here,
        which runs ``mj_rnePostConstraint``)."""
        if self._diverged(data):
            self.reading = DIVERGED_READING
            return PHYSICS_DIVERGENCE
        if lumbar is None:
            lumbar = self.lumbar(data)
        self.contacts.update(data)
        com = data.subtree_com[self.root]
        support = support_polygon(self.contacts.sole_points(data), self.limits.support_buffer_m)
        margin = -math.inf if support is None else support.margin(com[:2])
        above_action = lumbar.compression_n > self.limits.lumbar_action_limit_n
        self.action_limit_exceeded |= above_action
        self.reading = SafetyReading(lumbar, com.copy(), support, margin, self.contacts.feet_in_contact(), above_action)
        unsupported_for = self._unsupported_duration(support is None, t_s)
        outside_for = self._outside_duration(margin < 0.0, t_s)

        if self._beyond_joint_limit(data):
            return JOINT_LIMIT
        if self._fallen(data):
            return FALL
        if self.contacts.non_foot:
            return NON_FOOT_CONTACT
        if lumbar.compression_n > self.limits.lumbar_limit_n:
            return LUMBAR_OVERLOAD
        if unsupported_for > self.limits.support_lost_grace_s:
            return SUPPORT_LOST
        if outside_for > self.limits.com_outside_grace_s:
            return COM_OUTSIDE_SUPPORT
        return None

    # ------------------------------------------------------------------------------- the checks

    def _diverged(self, data: mujoco.MjData) -> bool:
        finite = math.isfinite(float(data.qpos.sum()) + float(data.qvel.sum()) + float(data.qacc.sum()))
        return not finite or _warning_total(data) > self._warnings_at_reset

    def _beyond_joint_limit(self, data: mujoco.MjData) -> bool:
        q = data.qpos[self._hinge_slice] if self._hinge_slice is not None else data.qpos[self.hinge_qpos]
        return bool((q < self.hinge_low).any() or (q > self.hinge_high).any())

    def _fallen(self, data: mujoco.MjData) -> bool:
        return bool(data.xpos[self.root, 2] < self.limits.fall_pelvis_height_m
                    and data.site_xpos[self.head_site, 2] < self.limits.fall_head_height_m)

    def _unsupported_duration(self, unsupported: bool, t_s: float) -> float:
        if not unsupported:
            self._unsupported_since = None
            return 0.0
        if self._unsupported_since is None:
            self._unsupported_since = t_s
        return t_s - self._unsupported_since

    def _outside_duration(self, outside: bool, t_s: float) -> float:
        if not outside:
            self._com_outside_since = None
            return 0.0
        if self._com_outside_since is None:
            self._com_outside_since = t_s
        return t_s - self._com_outside_since


def _warning_total(data: mujoco.MjData) -> int:
    return int(data.warning.number.sum())


def _contiguous_slice(addresses: np.ndarray) -> slice | None:
    """A slice equal to the index array when it is a contiguous run (faster indexing), else None."""
    if len(addresses) and np.array_equal(addresses, np.arange(addresses[0], addresses[0] + len(addresses))):
        return slice(int(addresses[0]), int(addresses[0]) + len(addresses))
    return None
