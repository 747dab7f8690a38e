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
    steps and other dynamic phases, see :func:`ergorl.sim.contacts.static_support_frames`)
    interrupt the count, since a static criterion says nothing there; a fall in such a phase ends
    as ``fall`` or ``non_foot_contact``. Centre of gravity: the whole-body COM (``subtree_com``
    of the root body) combined with the payload, i.e. the downward ``xfrc_applied`` forces
    present at :meth:`SafetyMonitor.reset` as point weights.
    Support polygon: convex hull of the sole-floor contact points; fewer than three distinct or
    collinear points are widened by a square of ``support_buffer_m`` around each point. Without
    any support contact the COM counts as outside.

Support geometry: :mod:`ergorl.sim.support`; floor contacts and sole footprints:
:mod:`ergorl.sim.contacts`. The quantities measured on the way (lumbar load, COM, support
polygon and COM margin, feet in contact) are kept in :attr:`SafetyMonitor.reading` for
recording, so they are computed once per step.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import mujoco
import numpy as np

from ergorl.errors import ConfigError
from ergorl.sim.contacts import FloorContacts, SoleFootprints
from ergorl.sim.lumbar import ACTION_LIMIT_N, MAX_PERMISSIBLE_LIMIT_N, LumbarLoad, LumbarWrench
from ergorl.sim.support import DEFAULT_SUPPORT_BUFFER_M, SupportCache, SupportPolygon
from ergorl.sim.tables import HEAD_SITE, ROOT_BODY, SOLE_GEOMS

PHYSICS_DIVERGENCE = "physics_divergence"
JOINT_LIMIT = "joint_limit"
FALL = "fall"
NON_FOOT_CONTACT = "non_foot_contact"
LUMBAR_OVERLOAD = "lumbar_overload"
SUPPORT_LOST = "support_lost"
COM_OUTSIDE_SUPPORT = "com_outside_support"
REASONS: tuple[str, ...] = (PHYSICS_DIVERGENCE, JOINT_LIMIT, FALL, NON_FOOT_CONTACT, LUMBAR_OVERLOAD,
                            SUPPORT_LOST, COM_OUTSIDE_SUPPORT)  # checking order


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
    support_buffer_m: float = DEFAULT_SUPPORT_BUFFER_M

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
        self._loads = downward_loads(data)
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
        """:func:`centre_of_gravity` of the body and the payload found at :meth:`reset`."""
        return centre_of_gravity(com, self._body_weight_n, self._loads)

    def _diverged(self, views: _StateViews, qpos: list[float]) -> bool:
        """NaN/inf in the state (a sum is finite only if every term is) or a MuJoCo warning since
        reset; ``qpos``: ``views.qpos`` as floats."""
        finite = math.isfinite(sum(qpos) + sum(views.qvel.tolist()) + sum(views.qacc.tolist()))
        return not finite or sum(views.warnings.tolist()) > self._warnings_at_reset

    def _beyond_joint_limit(self, hinges: list[float]) -> bool:
        """Any hinge angle (floats, qpos order) below its lower or above its upper limit
        (tolerance included)."""
        return any(map(operator.lt, hinges, self._low_list)) or any(map(operator.gt, hinges, self._high_list))


def downward_loads(data: mujoco.MjData) -> list[tuple[np.ndarray, float]]:
    """The downward ``xfrc_applied`` forces of ``data`` (the payload at the hands) as (view of the
    loaded body's COM ``xipos`` row, force N) pairs; the views stay current while ``data`` lives."""
    downward = -data.xfrc_applied[:, 2]
    return [(data.xipos[b], float(downward[b])) for b in np.flatnonzero(downward > 0)]


def centre_of_gravity(com: tuple[float, float, float], body_weight_n: float,
                      loads: list[tuple[np.ndarray, float]]) -> tuple[float, float, float]:
    """Centre of gravity of the body (whole-body COM ``com``, weight ``body_weight_n``) plus its
    payload, the downward forces ``loads`` (:func:`downward_loads`) taken as point weights at the
    bodies' COMs (where ``xfrc_applied`` acts). Carrying a load in front, a balanced body leans
    back: its own COM may leave the feet while this stays inside."""
    w = body_weight_n
    x, y, z = com[0] * w, com[1] * w, com[2] * w
    total = w
    for position, force in loads:
        px, py, pz = position.tolist()
        x, y, z, total = x + px * force, y + py * force, z + pz * force, total + force
    return x / total, y / total, z / total


def _as_slice(addresses: np.ndarray) -> slice:
    """The hinge qpos addresses as a slice (a view of qpos that stays current)."""
    start = int(addresses[0])
    if not np.array_equal(addresses, np.arange(start, start + len(addresses))):
        raise ValueError("the model's hinge coordinates must be contiguous in qpos")
    return slice(start, start + len(addresses))
