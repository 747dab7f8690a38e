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
    The centre of gravity projected on the floor outside the support polygon for longer than
    ``com_outside_grace_s`` **of quasi-static time**: steps checked with ``static_balance=False``
    (frames where the demonstration itself has its COM outside its own footprint, i.e. walking
    steps and other dynamic phases, see :func:`static_support_frames`) interrupt the count, since
    a static criterion says nothing there; a fall in such a phase ends as ``fall`` or
    ``non_foot_contact``. Centre of gravity: the
    whole-body COM (``subtree_com`` of the root body) combined with the payload, i.e. the downward
    ``xfrc_applied`` forces present at :meth:`SafetyMonitor.reset` as point weights.
    Support polygon: convex hull of the sole-floor contact points; fewer than three distinct or
    collinear points are widened by a square of ``support_buffer_m`` around each point. Without
    any support contact the COM counts as outside.

The quantities measured on the way (lumbar load, COM, support polygon and COM margin, feet in
contact) are kept in :attr:`SafetyMonitor.reading` for recording, so they are computed once per step.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import mujoco
import numpy as np

from ergorl.errors import ConfigError
from ergorl.sim.humanoid import FLOOR_GEOM, SOLE_GEOMS
from ergorl.sim.lumbar import ACTION_LIMIT_N, MAX_PERMISSIBLE_LIMIT_N, LumbarLoad, LumbarWrench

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
_DEGENERATE_AREA_M2 = 1e-8
_MIN_BUFFER_M = 1e-6
SUPPORT_REUSE_TOLERANCE_M = 1e-4  # contact points moving less than this keep the last support polygon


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
# Pure-Python geometry: with the handful of contact points of one step (8 when both soles are
# flat), float arithmetic on lists is several times faster than numpy calls or
# ``scipy.spatial.ConvexHull`` (~30 us per call); the tests compare both.

Point = tuple[float, float]


@dataclass(frozen=True)
class SupportPolygon:
    """A convex polygon on the floor: counter-clockwise vertices and area."""

    vertices: tuple[Point, ...]
    area_m2: float
    # (x0, y0, ex, ey, |e|) per edge, computed once: a polygon is reused over many steps
    _edge_terms: tuple[tuple[float, float, float, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        terms = []
        for (x0, y0), (x1, y1) in self.edges():
            ex, ey = x1 - x0, y1 - y0
            terms.append((x0, y0, ex, ey, math.hypot(ex, ey)))
        object.__setattr__(self, "_edge_terms", tuple(terms))

    def edges(self) -> Iterator[tuple[Point, Point]]:
        """The (start, end) vertex pairs of the counter-clockwise edges."""
        v = self.vertices
        return zip(v, v[1:] + v[:1])

    def margin(self, x: float, y: float) -> float:
        """Signed distance of the point (x, y) to the polygon boundary: positive inside, negative outside."""
        nearest = math.inf
        for x0, y0, ex, ey, length in self._edge_terms:
            distance = (ex * (y - y0) - ey * (x - x0)) / length  # to the edge's line, + on its left
            if distance < nearest:
                nearest = distance
        if nearest >= 0.0:
            return nearest
        return -min(_segment_distance(x, y, a, b) for a, b in self.edges())


def _segment_distance(x: float, y: float, a: Point, b: Point) -> float:
    ex, ey = b[0] - a[0], b[1] - a[1]
    rx, ry = x - a[0], y - a[1]
    t = min(1.0, max(0.0, (rx * ex + ry * ey) / (ex * ex + ey * ey)))
    return math.hypot(rx - t * ex, ry - t * ey)


def _half_hull(points: list[Point]) -> list[Point]:
    """One monotone chain: drops every point that does not make a strict left turn."""
    chain: list[Point] = []
    for p in points:
        px, py = p
        while len(chain) >= 2:
            (ox, oy), (ax, ay) = chain[-2], chain[-1]
            if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > 0.0:  # exact sign: no tolerance, which
                break  # would drop the wrong one of three nearly collinear points
            chain.pop()
        chain.append(p)
    return chain


def convex_hull(points: list[Point]) -> list[Point]:
    """Counter-clockwise hull vertices (Andrew's monotone chain); collinear and repeated points are
    dropped, so one or two distinct (or only collinear) points give fewer than three vertices."""
    pts = sorted(points)
    if len(pts) < 3:
        return pts
    return _half_hull(pts)[:-1] + _half_hull(pts[::-1])[:-1]


def polygon_area(vertices: list[Point] | tuple[Point, ...]) -> float:
    """Shoelace area of counter-clockwise vertices."""
    twice = 0.0
    for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1]):
        twice += x0 * y1 - x1 * y0
    return 0.5 * twice


_BUFFER_CORNERS = ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0))


def support_polygon(points_xy: list[Point], buffer_m: float = SafetyLimits.support_buffer_m) -> SupportPolygon | None:
    """Convex hull of floor contact points (``None`` without points). Degenerate sets (one or two
    distinct points, collinear points) get a square of half-width ``buffer_m`` around each point."""
    if not points_xy:
        return None
    vertices = convex_hull(points_xy)
    area = polygon_area(vertices) if len(vertices) >= 3 else 0.0
    if area <= _DEGENERATE_AREA_M2:
        b = max(buffer_m, _MIN_BUFFER_M)
        vertices = convex_hull([(x + b * cx, y + b * cy) for x, y in points_xy for cx, cy in _BUFFER_CORNERS])
        area = polygon_area(vertices)
    return SupportPolygon(tuple(vertices), area)


# ================================================================================ floor contacts

# Contact classes of a (geom1, geom2) pair, looked up in a nested-list table by both geom ids.
_NOT_FLOOR, _OTHER_ON_FLOOR = -1, -2  # else: the foot index of the sole on the floor


class FloorContacts:
    """The floor contacts of one state: one Python pass over the (few) contacts, no numpy calls."""

    def __init__(self, model: mujoco.MjModel) -> None:
        floor = model.geom(FLOOR_GEOM).id
        self.n_feet = len(SOLE_GEOMS)
        table = np.full((model.ngeom, model.ngeom), _NOT_FLOOR, dtype=np.int64)
        table[floor, :] = table[:, floor] = _OTHER_ON_FLOOR
        for foot, name in enumerate(SOLE_GEOMS):
            sole = model.geom(name).id
            table[floor, sole] = table[sole, floor] = foot
        table[floor, floor] = _NOT_FLOOR
        self._table: list[list[int]] = table.tolist()
        self.non_foot = False  # a non-sole geom touches the floor
        self.feet_in_contact: tuple[bool, ...] = (False,) * self.n_feet
        self._foot_points: list[list[list[float]]] = [[] for _ in range(self.n_feet)]
        self._data: mujoco.MjData | None = None
        self._views: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # ncon -> (contact.geom, contact.pos) views

    def update(self, data: mujoco.MjData) -> None:
        """Classify this state's contacts."""
        table = self._table
        non_foot = False
        foot_points: list[list[list[float]]] = [[] for _ in range(self.n_feet)]
        ncon = data.ncon
        if ncon:
            views = self._views.get(ncon) if data is self._data else None
            if views is None:
                views = self._contact_views(data, ncon)
            geoms, positions = views
            for (g1, g2), position in zip(geoms.tolist(), positions.tolist()):
                foot = table[g1][g2]
                if foot >= 0:
                    foot_points[foot].append(position)
                elif foot == _OTHER_ON_FLOOR:
                    non_foot = True
        self.non_foot = non_foot
        self._foot_points = foot_points
        self.feet_in_contact = tuple(map(bool, foot_points))

    def _contact_views(self, data: mujoco.MjData, ncon: int) -> tuple[np.ndarray, np.ndarray]:
        """Views of the first ``ncon`` contacts' geom pairs and positions. MuJoCo keeps the
        contact array at a fixed place in ``data``'s arena, so the views of one contact count stay
        valid while ``data`` lives (``data.contact`` itself builds a wrapper on every access)."""
        if data is not self._data:
            self._data, self._views = data, {}
        contact = data.contact
        views = (contact.geom, contact.pos)
        self._views[ncon] = views
        return views

    @property
    def points(self) -> list[Point]:
        """The sole-floor contact points (x, y) of the last update, foot by foot."""
        return [(x, y) for mine in self._foot_points for x, y, _ in mine]

    def centroid(self, foot: int) -> tuple[float, float, float]:
        """Mean position of one foot's floor contact points (that foot must be in contact)."""
        mine = self._foot_points[foot]
        n = len(mine)
        xs, ys, zs = zip(*mine)
        return sum(xs) / n, sum(ys) / n, sum(zs) / n


class SoleFootprints:
    """Ground footprints of the soles in contact: the four bottom corners of each contacting sole
    box, projected on the floor. The support polygon is their convex hull (the standard
    footprint-based support area); raw contact points would shrink it to an edge whenever a
    loaded sole tilts by a fraction of a degree under PD sag, although the foot is still flat.
    A foot's corners are recomputed only when its sole moved by more than ``tolerance_m``."""

    def __init__(self, model: mujoco.MjModel, tolerance_m: float = 1e-4) -> None:
        self._ids = [model.geom(name).id for name in SOLE_GEOMS]
        self._corners = [np.array([[sx, sy, -1.0] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)]) * model.geom_size[g]
                         for g in self._ids]
        self.geom_ids: tuple[int, ...] = tuple(self._ids)  # per foot (SOLE_GEOMS order)
        self.corners: tuple[np.ndarray, ...] = tuple(self._corners)  # (4, 3) bottom corners, sole frame
        self._tolerance = tolerance_m
        self._cache: list[tuple[tuple[float, float, float], list[Point]] | None] = [None] * len(self._ids)
        self._data: mujoco.MjData | None = None
        self._positions: list[np.ndarray] = []  # geom_xpos rows of the soles in self._data

    def clear(self) -> None:
        """Forget the cached footprints (at the start of an episode)."""
        self._cache = [None] * len(self._ids)

    def points(self, data: mujoco.MjData, feet_in_contact: tuple[bool, ...]) -> list[Point]:
        """Footprint corners (x, y) of the feet in contact, foot by foot."""
        if data is not self._data:
            self._data, self._positions = data, [data.geom_xpos[g] for g in self._ids]
        out: list[Point] = []
        for foot, touching in enumerate(feet_in_contact):
            if touching:
                out += self._foot(data, foot)
        return out

    def _foot(self, data: mujoco.MjData, foot: int) -> list[Point]:
        geom = self._ids[foot]
        x, y, z = self._positions[foot].tolist()
        cached = self._cache[foot]
        tol = self._tolerance
        if cached is not None:
            (cx, cy, cz), points = cached
            if abs(x - cx) < tol and abs(y - cy) < tol and abs(z - cz) < tol:
                return points
        world = data.geom_xpos[geom] + self._corners[foot] @ data.geom_xmat[geom].reshape(3, 3).T
        points = [(px, py) for px, py in world[:, :2].tolist()]
        self._cache[foot] = ((x, y, z), points)
        return points


def sole_floor_points(model: mujoco.MjModel, data: mujoco.MjData, footprints: SoleFootprints,
                      floor_tolerance_m: float) -> list[Point]:
    """Footprint corners of the soles whose lowest corner is within ``floor_tolerance_m`` of the
    floor (z = 0): the support of a kinematic pose, which has no contacts computed."""
    feet = []
    for foot, geom in enumerate(footprints.geom_ids):
        corners_z = data.geom_xpos[geom, 2] + footprints.corners[foot] @ data.geom_xmat[geom].reshape(3, 3)[2]
        feet.append(bool(corners_z.min() < floor_tolerance_m))
    return footprints.points(data, tuple(feet))


def static_support_frames(model: mujoco.MjModel, qpos: np.ndarray, floor_tolerance_m: float = 0.02,
                          buffer_m: float = SafetyLimits.support_buffer_m) -> np.ndarray:
    """Per frame of a kinematic reference ``qpos`` (n, nq): True where its whole-body COM lies over
    the footprint of the soles on (within ``floor_tolerance_m`` of) the floor. Quiet standing,
    stoops, squats and reaches hold it; walking steps leave it (the COM travels ahead of the
    stance foot), and so do demonstrations that are unbalanced for this body."""
    data = mujoco.MjData(model)
    footprints = SoleFootprints(model)
    root = model.body(ROOT_BODY).id
    out = np.zeros(len(qpos), dtype=bool)
    for k, q in enumerate(np.asarray(qpos, dtype=float)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        polygon = support_polygon(sole_floor_points(model, data, footprints, floor_tolerance_m), buffer_m)
        com = data.subtree_com[root]
        out[k] = polygon is not None and polygon.margin(float(com[0]), float(com[1])) >= 0.0
    return out


def reference_static_support(model: mujoco.MjModel, reference: Mapping[str, np.ndarray]) -> np.ndarray:
    """The reference's per-frame ``static_support`` flags (written by retargeting), computed by
    :func:`static_support_frames` from its ``qpos`` when the reference has none."""
    static = reference.get("static_support")
    return static_support_frames(model, reference["qpos"]) if static is None else np.asarray(static, dtype=bool)


class SupportCache:
    """The support polygon of the current contacts, rebuilt only when a contact point moved by
    more than ``tolerance_m`` from the points it was built from (or the contact count changed):
    in stance the sole corners stay put, so the hull is reused (error below the tolerance)."""

    def __init__(self, buffer_m: float, tolerance_m: float = SUPPORT_REUSE_TOLERANCE_M) -> None:
        self.buffer_m = buffer_m
        self.tolerance_m = tolerance_m
        self._points: list[Point] = []  # the points the polygon was built from
        self._last: list[Point] | None = None  # the points of the last call
        self._polygon: SupportPolygon | None = None

    def clear(self) -> None:
        """Forget the polygon (at the start of an episode)."""
        self._points, self._last, self._polygon = [], None, None

    def polygon(self, points: list[Point]) -> SupportPolygon | None:
        """The support polygon of these contact points (``None`` without points)."""
        # Equal to the last call's points (the footprints were reused as they were): that call
        # kept or rebuilt the polygon so that these points match it, so the answer is the same.
        if points == self._last and self.tolerance_m >= 0.0:
            return self._polygon
        self._last = points
        if not self._same(points):
            self._points = points
            self._polygon = support_polygon(points, self.buffer_m)
        return self._polygon

    def _same(self, points: list[Point]) -> bool:
        tol = self.tolerance_m
        return len(points) == len(self._points) and all(
            abs(x0 - x1) <= tol and abs(y0 - y1) <= tol for (x0, y0), (x1, y1) in zip(points, self._points))


# =================================================================================== the monitor


@dataclass(slots=True)
class SafetyReading:
    """What one check measured (world frame); a fresh one per check, treat as read-only."""

    lumbar: LumbarLoad | None
    com: tuple[float, float, float]  # whole-body COM
    balance_com: tuple[float, float, float]  # body + payload centre of gravity (what the support check uses)
    support: SupportPolygon | None
    com_margin_m: float  # signed distance of balance_com to the support boundary (+ inside; -inf: no support)
    feet_in_contact: tuple[bool, ...]  # per sole (SOLE_GEOMS order)
    above_action_limit: bool


_NAN3 = (math.nan, math.nan, math.nan)
DIVERGED_READING = SafetyReading(None, _NAN3, _NAN3, None, math.nan, (False,) * len(SOLE_GEOMS), False)


class _GraceTimer:
    """How long a condition has held without interruption."""

    def __init__(self) -> None:
        self.since: float | None = None

    def update(self, holds: bool, t_s: float) -> float:
        if not holds:
            self.since = None
            return 0.0
        if self.since is None:
            self.since = t_s
        return t_s - self.since


@dataclass(frozen=True)
class _StateViews:
    """Views into one MjData's fixed-size arrays (valid as long as that MjData lives)."""

    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    hinges: np.ndarray
    warnings: np.ndarray
    com: np.ndarray
    pelvis: np.ndarray
    head: np.ndarray


class SafetyMonitor:
    """Hard terminations of one episode; call :meth:`reset` at its start, :meth:`check` after
    every control step."""

    def __init__(self, model: mujoco.MjModel, limits: SafetyLimits = SafetyLimits()) -> None:
        self.model = model
        self.limits = limits
        self.lumbar = LumbarWrench(model)
        self.contacts = FloorContacts(model)
        self.support = SupportCache(limits.support_buffer_m)
        self.footprints = SoleFootprints(model)
        self.root = model.body(ROOT_BODY).id
        self.head_site = model.site(HEAD_SITE).id
        hinges = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
        self.hinge_qpos = _as_slice(model.jnt_qposadr[hinges])
        lo, hi = model.jnt_range[hinges].T
        self.hinge_low = lo - limits.joint_limit_tolerance_rad
        self.hinge_high = hi + limits.joint_limit_tolerance_rad
        self._low_list: list[float] = self.hinge_low.tolist()
        self._high_list: list[float] = self.hinge_high.tolist()
        self._data: mujoco.MjData | None = None
        self._views: _StateViews | None = None
        self._warnings_at_reset = 0
        self._loads: list[tuple[np.ndarray, float]] = []  # (COM view of a loaded body, downward force N)
        self._body_weight_n = 0.0
        self._com_outside = _GraceTimer()
        self._unsupported = _GraceTimer()
        self.action_limit_exceeded = False  # any check above the action limit since reset
        self.reading: SafetyReading = DIVERGED_READING

    def reset(self, data: mujoco.MjData) -> None:
        """Start an episode: remember the warning counters and the payload (downward
        ``xfrc_applied``), clear the grace timers and flags. Call it before the episode's first
        ``mj_forward`` so that warnings raised there count."""
        self._warnings_at_reset = int(data.warning.number.sum())
        downward = -data.xfrc_applied[:, 2]
        self._loads = [(data.xipos[b], float(downward[b])) for b in np.flatnonzero(downward > 0)]
        self._body_weight_n = float(self.model.body_subtreemass[self.root] * -self.model.opt.gravity[2])
        self._com_outside = _GraceTimer()
        self._unsupported = _GraceTimer()
        self.action_limit_exceeded = False
        self.support.clear()
        self.footprints.clear()
        self.reading = DIVERGED_READING

    def check(self, data: mujoco.MjData, t_s: float, lumbar: LumbarLoad | None = None,
              static_balance: bool = True) -> str | None:
        """The first termination reason that holds at time ``t_s``, else ``None``; never raises on a
        diverged state. ``lumbar``: the load already computed for this state (else computed here,
        which runs ``mj_rnePostConstraint``). ``static_balance``: whether this is a quasi-static
        moment, in which the COM must stay over the support (False in a dynamic phase of the
        demonstration; the margin is still measured). The measurements go to :attr:`reading`."""
        views = self._views if data is self._data else self._bind(data)
        qpos = views.qpos.tolist()
        if self._diverged(views, qpos):
            self.reading = DIVERGED_READING
            return PHYSICS_DIVERGENCE
        limits = self.limits
        if lumbar is None:
            lumbar = self.lumbar(data)
        contacts = self.contacts
        contacts.update(data)
        com = tuple(views.com.tolist())  # floats: the polygon code is pure Python
        balance = self._balance_com(com) if self._loads else com
        support = self.support.polygon(self.footprints.points(data, contacts.feet_in_contact))
        margin = -math.inf if support is None else support.margin(balance[0], balance[1])
        above_action = lumbar.compression_n > limits.lumbar_action_limit_n
        self.action_limit_exceeded |= above_action
        self.reading = SafetyReading(lumbar, com, balance, support, margin, contacts.feet_in_contact, above_action)
        unsupported_s = self._unsupported.update(support is None, t_s)
        outside_s = self._com_outside.update(static_balance and margin < 0.0, t_s)

        if self._beyond_joint_limit(qpos[self.hinge_qpos]):
            return JOINT_LIMIT
        if views.pelvis[2] < limits.fall_pelvis_height_m and views.head[2] < limits.fall_head_height_m:
            return FALL
        if contacts.non_foot:
            return NON_FOOT_CONTACT
        if lumbar.compression_n > limits.lumbar_limit_n:
            return LUMBAR_OVERLOAD
        if unsupported_s > limits.support_lost_grace_s:
            return SUPPORT_LOST
        if outside_s > limits.com_outside_grace_s:
            return COM_OUTSIDE_SUPPORT
        return None

    # ------------------------------------------------------------------------------- the checks

    def _bind(self, data: mujoco.MjData) -> _StateViews:
        self._data = data
        self._views = _StateViews(
            qpos=data.qpos, qvel=data.qvel, qacc=data.qacc, hinges=data.qpos[self.hinge_qpos],
            warnings=data.warning.number, com=data.subtree_com[self.root], pelvis=data.xpos[self.root],
            head=data.site_xpos[self.head_site])
        return self._views

    def _balance_com(self, com: tuple[float, float, float]) -> tuple[float, float, float]:
        """Centre of gravity of the body plus its payload, the downward forces on the hands taken
        as point weights at the bodies' COMs (where ``xfrc_applied`` acts). Carrying a load in
        front, a balanced body leans back: its own COM may leave the feet while this stays inside."""
        w = self._body_weight_n
        x, y, z = com[0] * w, com[1] * w, com[2] * w
        total = w
        for position, force in self._loads:
            px, py, pz = position.tolist()
            x, y, z, total = x + px * force, y + py * force, z + pz * force, total + force
        return x / total, y / total, z / total

    def _diverged(self, views: _StateViews, qpos: list[float]) -> bool:
        """NaN/inf in the state (a sum is finite only if every term is) or a MuJoCo warning since
        reset; ``qpos``: ``views.qpos`` as floats."""
        finite = math.isfinite(sum(qpos) + sum(views.qvel.tolist()) + sum(views.qacc.tolist()))
        return not finite or sum(views.warnings.tolist()) > self._warnings_at_reset

    def _beyond_joint_limit(self, hinges: list[float]) -> bool:
        """Any hinge angle (floats, qpos order) below its lower or above its upper limit
        (tolerance included)."""
        return any(map(operator.lt, hinges, self._low_list)) or any(map(operator.gt, hinges, self._high_list))


def _as_slice(addresses: np.ndarray) -> slice:
    """The hinge qpos addresses as a slice (a view of qpos that stays current)."""
    start = int(addresses[0])
    if not np.array_equal(addresses, np.arange(start, start + len(addresses))):
        raise ValueError("the model's hinge coordinates must be contiguous in qpos")
    return slice(start, start + len(addresses))
