"""Reference-tracking executor: PD targets in, 30 Hz physics + safety + records out.

It is the inner loop of the RL environment, so the per-step work is kept small: ids and views
into ``MjData`` are resolved once, the few contacts are handled with plain Python floats (cheaper
than numpy calls on arrays this small), the support polygon is reused while the contacts stay
put, per-step scalars go into one table row, and MuJoCo's step is split so that no stage runs
twice (``scripts/bench_executor.py`` measures the cost against a bare ``mj_step`` loop).

One control step (:meth:`Executor.step`)
----------------------------------------
``ctrl`` = target clipped to ``ctrlrange``; ``CONTROL_SUBSTEPS`` physics steps, the first one as
``mj_step2`` (its position/velocity stages were computed at the end of the previous step, or by
``mj_forward`` at reset); ``mj_rnePostConstraint`` once for the L5/S1 wrench and the foot forces;
then ``mj_step1`` on the new state, whose positions/velocities the safety check and the records
read and the next step's ``mj_step2`` reuses. So per step:

* kinematic records (joint angles, COM, key sites, pelvis, contacts, support polygon, foot slip)
  describe the state **at the end** of the step, like ``qpos``/``qvel``;
* force records (actuator torques, foot forces, lumbar wrench) are those **of the last substep**
  (MuJoCo computes forces with the accelerations, i.e. for the state at that substep's start);
  ``mj_rnePostConstraint`` runs with that substep's start velocity, so the lumbar wrench equals
  what force/torque sensors on ``l5s1`` would report.

Foot forces come from ``cfrc_ext`` of the foot bodies (normal = world z, tangential = horizontal
magnitude): the floor force, plus any contact of the foot with a scene geom.

Reference playback (:meth:`Executor.play_reference`): reference-state initialisation from frame
0, then one control step per frame; step ``k`` targets frame ``k + 1`` (the pose the step should
reach; the last step holds the last frame), so record row ``k`` is compared with reference frame
``Rollout.frame[k] = min(k + 1, n - 1)``.

Payload: ``scene.payload_kg * 9.81 / 2`` N downwards on each hand body (``xfrc_applied``, at the
body's COM), part of the dynamics and so of the lumbar wrench.
"""

from __future__ import annotations

import logging
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from ergorl.rates import CONTROL_SUBSTEPS
from ergorl.sim.humanoid import FOOT_BODIES, KEY_SITES
from ergorl.sim.lumbar import LumbarLoad
from ergorl.sim.safety import (
    DIVERGED_READING, PHYSICS_DIVERGENCE, ROOT_BODY, SafetyLimits, SafetyMonitor, reference_static_support,
)

log = logging.getLogger(__name__)

HAND_BODIES: tuple[str, ...] = ("right_hand", "left_hand")
FREE_JOINT_QPOS = 7  # root position (3) + quaternion (4) precede the hinges in qpos
DEFAULT_CAPACITY = 240  # control steps of one reference clip (8 s at 30 Hz)


class SceneLike(Protocol):
    """What the executor needs of :class:`ergorl.sim.scenes.Scene`."""

    payload_kg: float
    params: dict
    clearance_geoms: tuple[str, ...]

    def apply(self, spec: mujoco.MjSpec) -> None: ...


@dataclass(slots=True)
class StepInfo:
    """Outcome of one control step (a fresh one per step, treat as read-only)."""

    step: int  # index of this step since reset
    termination: str | None  # safety reason code, None = safe
    l5s1_compression_n: float
    above_action_limit: bool  # compression above the NIOSH action limit (a flag, not a termination)

    @property
    def done(self) -> bool:
        return self.termination is not None


@dataclass(frozen=True)
class RolloutSummary:
    """Episode-level numbers of a rollout (tracking errors NaN without a reference)."""

    success: bool
    termination_reason: str | None
    steps: int
    peak_l5s1_n: float
    time_above_action_limit_s: float
    mean_squared_torque: float  # (N m)^2 over steps and actuators
    mean_foot_slip_m_s: float  # horizontal contact-point speed of soles in contact
    root_position_error_m: float  # mean pelvis position error
    key_body_error_mean_m: float
    key_body_error_max_m: float
    joint_angle_rmse_rad: float


# Per-step scalars share one float table written with a single row assignment per step (the
# cheapest way to record ~20 numbers from Python); the named Rollout arrays are column views of it.
SCALAR_LAYOUT: tuple[tuple[str, int], ...] = (
    ("pelvis_position", 3), ("com", 3), ("balance_com", 3), ("lumbar_force", 3), ("lumbar_torque", 3),
    ("l5s1_compression", 1), ("support_area", 1), ("com_margin", 1), ("foot_normal_force", 2),
    ("foot_tangential_force", 2), ("foot_slip", 2),
)
SCALAR_WIDTH = sum(width for _, width in SCALAR_LAYOUT)
_SCALAR_ROW = struct.Struct(f"{SCALAR_WIDTH}d")  # one row of the scalar table (native float64)


@dataclass
class Rollout:
    """Per-control-step records (row ``k`` = after step ``k``) and the episode outcome.

    Column views of ``scalars`` (world frame unless noted): ``pelvis_position`` (n, 3), ``com``
    (n, 3) whole-body COM, ``balance_com`` (n, 3) body + payload centre of gravity (what the
    support check uses; = ``com`` without payload), ``lumbar_force`` / ``lumbar_torque`` (n, 3) upper body on pelvis at
    L5/S1 in the torso frame (N, N m), ``l5s1_compression`` (n,) N, ``support_area`` (n,) m^2 (0
    without support), ``com_margin`` (n,) signed COM distance to the support boundary (+ inside,
    -inf without support; of ``balance_com``), ``foot_normal_force`` / ``foot_tangential_force`` (n, 2) floor force
    per foot (right, left), N, ``foot_slip`` (n, 2) horizontal speed of a sole's contact centroid
    while in contact (0 off the floor), m/s. Rows of a diverged step are NaN but for the pelvis.
    """

    targets: np.ndarray  # (n, nu) applied joint targets (clipped ctrl), rad
    actuator_force: np.ndarray  # (n, nu) actuator torques, N m
    joint_angles: np.ndarray  # (n, nu) hinge angles, rad
    key_positions: np.ndarray  # (n, len(KEY_SITES), 3) key-site positions
    foot_contact: np.ndarray  # (n, 2) bool: sole touches the floor
    frame: np.ndarray  # (n,) reference frame each row is compared with (-1: none)
    scalars: np.ndarray  # (n, SCALAR_WIDTH), laid out by SCALAR_LAYOUT
    steps: int = 0
    termination_reason: str | None = None
    termination_step: int | None = None  # row of the terminating step
    summary: RolloutSummary | None = None
    scene: dict[str, Any] = field(default_factory=dict)
    pelvis_position: np.ndarray = field(init=False, repr=False)
    com: np.ndarray = field(init=False, repr=False)
    balance_com: np.ndarray = field(init=False, repr=False)
    lumbar_force: np.ndarray = field(init=False, repr=False)
    lumbar_torque: np.ndarray = field(init=False, repr=False)
    l5s1_compression: np.ndarray = field(init=False, repr=False)
    support_area: np.ndarray = field(init=False, repr=False)
    com_margin: np.ndarray = field(init=False, repr=False)
    foot_normal_force: np.ndarray = field(init=False, repr=False)
    foot_tangential_force: np.ndarray = field(init=False, repr=False)
    foot_slip: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = 0
        for name, width in SCALAR_LAYOUT:
            setattr(self, name, self.scalars[:, start] if width == 1 else self.scalars[:, start:start + width])
            start += width

    @classmethod
    def allocate(cls, capacity: int, n_joints: int, n_keys: int = len(KEY_SITES)) -> "Rollout":
        n, nan = capacity, np.nan
        return cls(targets=np.full((n, n_joints), nan), actuator_force=np.full((n, n_joints), nan),
                   joint_angles=np.full((n, n_joints), nan), key_positions=np.full((n, n_keys, 3), nan),
                   foot_contact=np.zeros((n, 2), dtype=bool), frame=np.full(n, -1, dtype=np.int64),
                   scalars=np.full((n, SCALAR_WIDTH), nan))

    @property
    def capacity(self) -> int:
        return len(self.targets)

    def clear(self) -> None:
        """Forget all rows (for reuse in the next episode)."""
        for array in (self.targets, self.actuator_force, self.joint_angles, self.key_positions, self.scalars):
            array.fill(np.nan)
        self.foot_contact.fill(False)
        self.frame.fill(-1)
        self.steps, self.termination_reason, self.termination_step, self.summary = 0, None, None, None

    def resized(self, capacity: int) -> "Rollout":
        """A copy with the per-step arrays cut or padded (NaN / False / -1) to ``capacity`` rows."""
        fresh = Rollout.allocate(capacity, self.targets.shape[1], self.key_positions.shape[1])
        keep = min(capacity, self.capacity)
        for name in _PRIMARY_ARRAYS:
            getattr(fresh, name)[:keep] = getattr(self, name)[:keep]
        fresh.steps, fresh.termination_reason = self.steps, self.termination_reason
        fresh.termination_step, fresh.summary, fresh.scene = self.termination_step, self.summary, dict(self.scene)
        return fresh


_PRIMARY_ARRAYS = ("targets", "actuator_force", "joint_angles", "key_positions", "foot_contact", "frame", "scalars")


@dataclass(frozen=True)
class _RecordViews:
    """Views into the executor's MjData read every step (MjData arrays never move)."""

    ctrl: np.ndarray
    qvel: np.ndarray
    actuator_force: np.ndarray
    hinges: np.ndarray
    site_xpos: np.ndarray
    pelvis: np.ndarray
    root_com: np.ndarray
    right_foot_force: np.ndarray  # external force on the foot body (world axes) from cfrc_ext
    left_foot_force: np.ndarray
    foot_velocity: tuple[np.ndarray, ...]  # cvel rows of the feet

    @classmethod
    def of(cls, data: mujoco.MjData, feet: np.ndarray, root: int, pelvis: int, hinges: slice) -> "_RecordViews":
        right, left = (int(b) for b in feet)
        return cls(ctrl=data.ctrl, qvel=data.qvel, actuator_force=data.actuator_force, hinges=data.qpos[hinges],
                   site_xpos=data.site_xpos, pelvis=data.xpos[pelvis], root_com=data.subtree_com[root],
                   right_foot_force=data.cfrc_ext[right, 3:], left_foot_force=data.cfrc_ext[left, 3:],
                   foot_velocity=tuple(data.cvel[int(b)] for b in feet))


class Executor:
    """Runs PD targets on one subject's humanoid (optionally in a scene, with its payload)."""

    def __init__(self, model_xml: str | Path, scene: SceneLike | None = None,
                 limits: SafetyLimits = SafetyLimits(), record: bool = True) -> None:
        spec = mujoco.MjSpec.from_file(str(model_xml))
        if scene is not None:
            scene.apply(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.scene = scene
        self.record = record
        self.monitor = SafetyMonitor(self.model, limits)
        self.control_dt_s = self.model.opt.timestep * CONTROL_SUBSTEPS
        m = self.model
        self.ctrl_low, self.ctrl_high = m.actuator_ctrlrange.T.copy()
        self.payload_kg = 0.0 if scene is None else float(scene.payload_kg)  # applied at every reset
        self._hands = np.array([m.body(name).id for name in HAND_BODIES])
        self._feet = np.array([m.body(name).id for name in FOOT_BODIES])
        self._key_sites = np.array([m.site(name).id for name in KEY_SITES])
        self._hinge_qpos = slice(FREE_JOINT_QPOS, m.nq)
        self._views = _RecordViews.of(self.data, self._feet, int(m.body_rootid[m.body(ROOT_BODY).id]),
                                      m.body(ROOT_BODY).id, self._hinge_qpos)
        self._qvel_last_start = np.zeros(m.nv)
        self._qvel_end = np.zeros(m.nv)
        self._step = 0
        self._use_rollout(Rollout.allocate(DEFAULT_CAPACITY, m.nu))

    # ------------------------------------------------------------------------------- episode API

    def reset(self, qpos: np.ndarray, qvel: np.ndarray, capacity: int = DEFAULT_CAPACITY,
              payload_kg: float | None = None) -> None:
        """Reference-state initialisation: set qpos/qvel (e.g. a reference frame), hold the hinge
        angles as targets, apply the payload (``payload_kg`` replaces the scene's from this episode
        on) and run ``mj_forward``."""
        m, d = self.model, self.data
        if payload_kg is not None:
            self.payload_kg = float(payload_kg)
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        if qpos.shape != (m.nq,) or qvel.shape != (m.nv,):
            raise ValueError(f"reset needs qpos ({m.nq},) and qvel ({m.nv},), got {qpos.shape} and {qvel.shape}")
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        np.clip(qpos[self._hinge_qpos], self.ctrl_low, self.ctrl_high, out=d.ctrl)
        payload_weight_n = self.payload_kg * -m.opt.gravity[2]
        d.xfrc_applied[self._hands, 2] = -payload_weight_n / len(self._hands)
        self.monitor.reset(d)  # before mj_forward: a warning it raises (NaN state) counts
        mujoco.mj_forward(m, d)
        self._step = 0
        if self.record:
            if self._rollout.capacity != capacity:
                self._use_rollout(Rollout.allocate(capacity, m.nu))
            else:
                self._rollout.clear()

    def step(self, target: np.ndarray, static_balance: bool = True) -> StepInfo:
        """One control step towards the joint targets ``target`` (nu,), then the safety check;
        ``static_balance=False`` in a dynamic phase of the demonstration (see
        :meth:`SafetyMonitor.check`)."""
        m, d = self.model, self.data
        ctrl = self._views.ctrl
        np.minimum(np.maximum(target, self.ctrl_low, out=ctrl), self.ctrl_high, out=ctrl)
        lumbar = None
        try:
            self._substeps()
            lumbar = self._last_substep_lumbar()
            mujoco.mj_step1(m, d)  # positions/velocities of the new state, reused by the next mj_step2
            reason = self.monitor.check(d, (self._step + 1) * self.control_dt_s, lumbar, static_balance)
        except mujoco.FatalError as exc:  # MuJoCo gave up on the state: end the episode cleanly
            log.warning("MuJoCo error at control step %d: %s", self._step, exc)
            reason = PHYSICS_DIVERGENCE
            self.monitor.reading = DIVERGED_READING
        if reason == PHYSICS_DIVERGENCE:
            lumbar = None
        if self.record:
            self._write_row(reason)
        reading = self.monitor.reading
        info = StepInfo(self._step, reason, math.nan if lumbar is None else lumbar.compression_n,
                        reading.above_action_limit)
        self._step += 1
        return info

    def play_reference(self, reference: dict[str, np.ndarray], residuals: np.ndarray | None = None) -> Rollout:
        """Track a reference clip (``qpos`` (n, nq), ``qvel`` (n, nv), optional ``key_positions``
        (n, 5, 3), optional ``static_support`` (n,) bool) from reference-state init, one control
        step per frame, joint targets = the next frame's hinge angles (+ ``residuals`` (n, nu), row
        k for step k); stops at the first termination. The COM-over-support check runs in the
        target frames that hold ``static_support`` (computed from ``qpos`` when absent, see
        :func:`ergorl.sim.safety.reference_static_support`). Always records, whatever ``record`` says."""
        qpos, qvel = np.asarray(reference["qpos"], dtype=float), np.asarray(reference["qvel"], dtype=float)
        n = len(qpos)
        static = reference_static_support(self.model, reference)
        targets = qpos[:, self._hinge_qpos]
        frames = np.minimum(np.arange(n) + 1, n - 1)
        if residuals is not None:
            residuals = np.asarray(residuals, dtype=float)
            if residuals.shape != (n, self.model.nu):
                raise ValueError(f"residuals must be ({n}, {self.model.nu}), got {residuals.shape}")
        targets = targets[frames] if residuals is None else targets[frames] + residuals
        record, self.record = self.record, True
        try:
            self.reset(qpos[0], qvel[0], capacity=n)
            for target, static_balance in zip(targets, static[frames].tolist()):
                if self.step(target, static_balance).done:
                    break
            self._rollout.frame[: self._step] = frames[: self._step]
            return self.rollout(reference)
        finally:
            self.record = record

    def rollout(self, reference: dict[str, np.ndarray] | None = None) -> Rollout:
        """The records since the last reset (trimmed to the steps taken) with their summary;
        tracking errors against ``reference`` rows ``Rollout.frame`` (NaN without one)."""
        if not self.record:
            raise RuntimeError("this executor does not record (record=False); use play_reference or record=True")
        out = self._rollout.resized(self._step)
        out.steps = self._step
        out.scene = {} if self.scene is None else {"payload_kg": self.payload_kg, **dict(self.scene.params)}
        out.summary = summarise(out, self._reference_arrays(reference, out),
                                self.monitor.limits.lumbar_action_limit_n, self.control_dt_s)
        return out

    # ------------------------------------------------------------------------------- internals

    def _substeps(self) -> None:
        """``CONTROL_SUBSTEPS`` physics steps, the first as ``mj_step2`` (its position/velocity
        stages are current); keeps the velocity at the start of the last one."""
        m, d = self.model, self.data
        if CONTROL_SUBSTEPS == 1:
            np.copyto(self._qvel_last_start, self._views.qvel)
            mujoco.mj_step2(m, d)
            return
        mujoco.mj_step2(m, d)
        for _ in range(CONTROL_SUBSTEPS - 2):
            mujoco.mj_step(m, d)
        np.copyto(self._qvel_last_start, self._views.qvel)
        mujoco.mj_step(m, d)

    def _last_substep_lumbar(self) -> LumbarLoad:
        """The L5/S1 wrench (and ``cfrc_ext``) of the last substep, exactly as MuJoCo's force/torque
        sensors report it: ``mj_rnePostConstraint`` on that substep's kinematics, accelerations and
        contact forces, which ``data`` still holds, with its start velocity (integration has
        already advanced ``qvel``)."""
        qvel = self._views.qvel
        np.copyto(self._qvel_end, qvel)
        np.copyto(qvel, self._qvel_last_start)
        lumbar = self.monitor.lumbar(self.data)
        np.copyto(qvel, self._qvel_end)
        return lumbar

    def _use_rollout(self, rollout: Rollout) -> Rollout:
        """Record into ``rollout`` from now on (its scalar table is written through its bytes)."""
        self._rollout = rollout
        self._scalar_bytes = memoryview(rollout.scalars).cast("B")  # C-contiguous (allocate)
        return rollout

    def _write_row(self, reason: str | None) -> None:
        r, v, i = self._rollout, self._views, self._step
        if i >= len(r.frame):
            r = self._use_rollout(r.resized(2 * r.capacity))
        if reason is not None and r.termination_reason is None:
            r.termination_reason, r.termination_step = reason, i
        r.targets[i] = v.ctrl
        r.actuator_force[i] = v.actuator_force
        r.joint_angles[i] = v.hinges
        v.site_xpos.take(self._key_sites, axis=0, out=r.key_positions[i])
        reading = self.monitor.reading
        lumbar = reading.lumbar
        if lumbar is None:  # diverged: forces and contacts are meaningless, left NaN
            r.scalars[i, :3] = v.pelvis
            return
        (rx, ry, rz), (lx, ly, lz) = v.right_foot_force.tolist(), v.left_foot_force.tolist()
        feet = reading.feet_in_contact
        right_slip, left_slip = self._foot_slip(feet) if True in feet else (0.0, 0.0)
        support = reading.support
        _SCALAR_ROW.pack_into(  # SCALAR_LAYOUT order, straight into the row's bytes
            self._scalar_bytes, i * _SCALAR_ROW.size,
            *v.pelvis.tolist(), *reading.com, *reading.balance_com, *lumbar.force_local.tolist(),
            *lumbar.torque_local.tolist(), lumbar.compression_n, 0.0 if support is None else support.area_m2,
            reading.com_margin_m, rz, lz, math.hypot(rx, ry), math.hypot(lx, ly), right_slip, left_slip)
        r.foot_contact[i] = feet

    def _foot_slip(self, in_contact: tuple[bool, ...]) -> list[float]:
        """Horizontal speed of each sole's contact-point centroid (0 for a foot off the floor):
        the foot body's velocity (``cvel``: [angular, linear] about the root subtree COM) moved to
        that point, v + w x r."""
        slip = [0.0] * len(in_contact)
        if not any(in_contact):
            return slip
        views, centroid = self._views, self.monitor.contacts.centroid
        cx, cy, cz = views.root_com.tolist()
        for k, touching in enumerate(in_contact):
            if touching:
                wx, wy, wz, vx, vy, _ = views.foot_velocity[k].tolist()
                px, py, pz = centroid(k)
                rx, ry, rz = px - cx, py - cy, pz - cz
                slip[k] = math.hypot(vx + wy * rz - wz * ry, vy + wz * rx - wx * rz)
        return slip

    def _reference_arrays(self, reference: dict[str, np.ndarray] | None,
                          rollout: Rollout) -> dict[str, np.ndarray] | None:
        """Reference qpos and key-site positions at the rows' frames (None without a reference)."""
        if reference is None or rollout.steps == 0 or (rollout.frame[: rollout.steps] < 0).any():
            return None
        frames = rollout.frame[: rollout.steps]
        qpos = np.asarray(reference["qpos"], dtype=float)
        keys = reference.get("key_positions")
        keys = reference_key_positions(self.model, qpos) if keys is None else np.asarray(keys, dtype=float)
        return {"qpos": qpos[frames], "key_positions": keys[frames]}


def reference_key_positions(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """(n, len(KEY_SITES), 3) key-site positions of reference frames by forward kinematics."""
    data = mujoco.MjData(model)
    sites = [model.site(name).id for name in KEY_SITES]
    out = np.empty((len(qpos), len(sites), 3))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[i] = data.site_xpos[sites]
    return out


def summarise(rollout: Rollout, reference: dict[str, np.ndarray] | None, action_limit_n: float,
              control_dt_s: float) -> RolloutSummary:
    """Episode numbers of the first ``rollout.steps`` rows (``reference``: rows already aligned)."""
    n = rollout.steps
    compression = rollout.l5s1_compression[:n]
    finite = compression[np.isfinite(compression)]
    in_contact = rollout.foot_contact[:n]
    slip = rollout.foot_slip[:n][in_contact]
    torque = rollout.actuator_force[:n]
    nan = math.nan
    if reference is None:
        root_err = key_mean = key_max = rmse = nan
    else:
        root_err = float(np.linalg.norm(rollout.pelvis_position[:n] - reference["qpos"][:, :3], axis=1).mean())
        key_err = np.linalg.norm(rollout.key_positions[:n] - reference["key_positions"], axis=2)
        key_mean, key_max = float(key_err.mean()), float(key_err.max())
        rmse = float(np.sqrt(np.mean((rollout.joint_angles[:n] - reference["qpos"][:, FREE_JOINT_QPOS:]) ** 2)))
    return RolloutSummary(
        success=rollout.termination_reason is None, termination_reason=rollout.termination_reason, steps=n,
        peak_l5s1_n=float(finite.max()) if len(finite) else nan,
        time_above_action_limit_s=float(np.sum(finite > action_limit_n) * control_dt_s),
        mean_squared_torque=float(np.nanmean(torque**2)) if n else nan,
        mean_foot_slip_m_s=float(slip.mean()) if len(slip) else 0.0,
        root_position_error_m=root_err, key_body_error_mean_m=key_mean, key_body_error_max_m=key_max,
        joint_angle_rmse_rad=rmse)
