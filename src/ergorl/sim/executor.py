"""Reference-tracking executor: PD targets in, 30 Hz physics + safety + records out.

It is the inner loop of the RL environment, so the per-step work is kept small: ids and views
into ``MjData`` (contact arrays and sole poses included) are resolved once, the few contacts are
handled with plain Python floats (cheaper than numpy calls on arrays this small), the sole
footprints and the support polygon are reused while the soles stay put, ``qpos`` is read once
for the divergence and joint-limit checks, the per-step scalars are packed straight into one row
of the record table, and MuJoCo's step is split so that no stage runs twice
(``scripts/bench_executor.py`` measures the cost against a bare ``mj_step`` loop). The records
themselves are :mod:`ergorl.sim.records`.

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

Frame records (:mod:`ergorl.sim.frames`): :meth:`Executor.read_frame` copies the current state
into one row of a caller's :class:`~ergorl.sim.frames.FrameTable` (hinge angles and velocities,
origins and orientations of the table's bodies, soles on the floor, L5/S1 compression, flexion
moment and axial force, COM margin), the public per-step record a window-level consumer (the
risk features) reads instead of ``data`` and the safety reading; call it after each ``step``
(after ``reset`` only the kinematic columns are meaningful: no step, no loads, they read NaN,
feet False). It writes into preallocated arrays with no allocation (a few microseconds), whether
or not ``record`` is set. :meth:`Executor.reference_frames` fills rows with frames of a kinematic
reference (:class:`~ergorl.sim.frames.ReferenceFrames`) at this executor's payload: the pre-roll
before an episode's first step.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ergorl.rates import CONTROL_SUBSTEPS
from ergorl.sim.arena import SceneLike, add_scene
from ergorl.sim.balance import BalanceSettings, SingleSlotFeedback
from ergorl.sim.contacts import reference_static_support
from ergorl.sim.frames import JOINT_MOMENTS, NAN_MOMENTS, BodyIds, FrameTable, ReferenceFrames, lumbar_scalars
from ergorl.sim.joint_loads import JointMoments
from ergorl.sim.lumbar import LumbarLoad
from ergorl.sim.records import SCALAR_ROW, Rollout, StepInfo, summarise
from ergorl.sim.safety import DIVERGED_READING, PHYSICS_DIVERGENCE, SafetyLimits, SafetyMonitor
from ergorl.sim.tables import FOOT_BODIES, HAND_BODIES, HINGE_QPOS, HINGE_QVEL, KEY_SITES, ROOT_BODY

log = logging.getLogger(__name__)

DEFAULT_CAPACITY = 240  # control steps of one reference clip (8 s at 30 Hz)


@dataclass(frozen=True)
class _RecordViews:
    """Views into the executor's MjData read every step (MjData arrays never move)."""

    ctrl: np.ndarray
    qvel: np.ndarray
    actuator_force: np.ndarray
    hinges: np.ndarray
    site_xpos: np.ndarray
    pelvis: np.ndarray
    right_foot_force: np.ndarray  # external force on the foot body (world axes) from cfrc_ext
    left_foot_force: np.ndarray
    foot_velocity: tuple[np.ndarray, ...]  # cvel rows of the feet
    hinge_velocities: np.ndarray  # qvel of the hinges
    xpos: np.ndarray  # (nbody, 3) body origins
    xmat: np.ndarray  # (nbody, 3, 3) body rotations

    @classmethod
    def of(cls, data: mujoco.MjData, feet: np.ndarray, pelvis: int, hinges: slice) -> "_RecordViews":
        right, left = (int(b) for b in feet)
        return cls(ctrl=data.ctrl, qvel=data.qvel, actuator_force=data.actuator_force, hinges=data.qpos[hinges],
                   site_xpos=data.site_xpos, pelvis=data.xpos[pelvis],
                   right_foot_force=data.cfrc_ext[right, 3:], left_foot_force=data.cfrc_ext[left, 3:],
                   foot_velocity=tuple(data.cvel[int(b)] for b in feet), hinge_velocities=data.qvel[HINGE_QVEL],
                   xpos=data.xpos, xmat=data.xmat.reshape(-1, 3, 3))


class Executor:
    """Runs PD targets on one subject's humanoid (optionally in a scene, with its payload)."""

    def __init__(self, model_xml: str | Path, scene: SceneLike | None = None,
                 limits: SafetyLimits = SafetyLimits(), record: bool = True,
                 balance: BalanceSettings | None = None) -> None:
        """``model_xml``: a humanoid MJCF (walker + arena, as
        :func:`ergorl.sim.humanoid.write_humanoid_xml` writes it); ``scene``: its geoms are added
        (:func:`ergorl.sim.arena.add_scene`) and its payload hangs at the hands; ``balance``: the
        walking feedback :meth:`play_reference` adds to its targets (:mod:`ergorl.sim.balance`;
        None or not enabled: none)."""
        spec = mujoco.MjSpec.from_file(str(model_xml))
        if scene is not None:
            add_scene(spec, scene)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.scene = scene
        self.record = record
        self.balance = balance if balance is not None and balance.enabled else None
        self.monitor = SafetyMonitor(self.model, limits)
        self.control_dt_s = self.model.opt.timestep * CONTROL_SUBSTEPS
        m = self.model
        self.ctrl_low, self.ctrl_high = m.actuator_ctrlrange.T.copy()
        self.payload_kg = 0.0 if scene is None else float(scene.payload_kg)  # applied at every reset
        self._hands = np.array([m.body(name).id for name in HAND_BODIES])
        self._feet = np.array([m.body(name).id for name in FOOT_BODIES])
        self._key_sites = np.array([m.site(name).id for name in KEY_SITES])
        self._hinge_qpos = HINGE_QPOS
        pelvis = m.body(ROOT_BODY).id
        if int(m.body_rootid[pelvis]) != pelvis:  # foot slip takes cvel's reference point from the reading's COM
            raise ValueError(f"{ROOT_BODY!r} must be the root body of the model")
        self._views = _RecordViews.of(self.data, self._feet, pelvis, self._hinge_qpos)
        self._qvel_last_start = np.zeros(m.nv)
        self._qvel_end = np.zeros(m.nv)
        self._step = 0
        self._use_rollout(Rollout.allocate(DEFAULT_CAPACITY, m.nu))
        self._frame_ids: BodyIds | None = None  # of the last table read_frame wrote
        self._reference_frames: ReferenceFrames | None = None
        self._joint_moments = JointMoments(self.model)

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
        :func:`ergorl.sim.contacts.reference_static_support`). With ``balance`` on, each step's
        target adds the feedback correction (before the residual: the sum is the same). Always
        records, whatever ``record`` says."""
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
            feedback = None if self.balance is None else SingleSlotFeedback(self.model, reference, self.payload_kg,
                                                                             self.balance)
            for frame, target, static_balance in zip(frames.tolist(), targets, static[frames].tolist()):
                correction = None if feedback is None else feedback(self.data, frame)
                if self.step(target if correction is None else target + correction, static_balance).done:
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

    def read_frame(self, out: FrameTable, row: int = 0, moments: bool = True) -> None:
        """Copy the current frame into row ``row`` of ``out`` (see the module docstring: after
        ``step``, the state at the end of the step and the lumbar wrench and COM margin of its
        safety check). The table's body names are resolved to ids once and kept while the next
        tables name the same bodies. ``moments=False`` leaves the joint moments' columns alone
        (:func:`read_frames` computes them for many executors at once)."""
        ids = self._frame_ids
        if ids is None or not ids.matches(out):
            ids = self._frame_ids = BodyIds.of(self.model, out.bodies, out.frames)
        v = self._views
        out.joint_angles[row] = v.hinges
        out.joint_velocities[row] = v.hinge_velocities
        v.xpos.take(ids.positions, axis=0, out=out.xpos[row])
        v.xmat.take(ids.orientations, axis=0, out=out.xmat[row])
        reading = self.monitor.reading
        out.feet_on_floor[row] = reading.feet_in_contact
        if not moments:
            out.scalars[row, :JOINT_MOMENTS.start] = (*lumbar_scalars(reading.lumbar), reading.com_margin_m)
            return
        values = NAN_MOMENTS if reading.lumbar is None else self._joint_moments(self.data).tolist()
        out.scalars[row] = (*lumbar_scalars(reading.lumbar), reading.com_margin_m, *values)

    def reference_frames(self, reference: dict[str, np.ndarray], indices: np.ndarray, out: FrameTable,
                         first_row: int = 0) -> FrameTable:
        """Frames ``indices`` of a kinematic ``reference`` (``qpos``, ``qvel``) with this executor's
        payload (the one of its last ``reset``) into rows ``first_row ..`` of ``out``
        (:class:`~ergorl.sim.frames.ReferenceFrames`, on a scratch ``MjData``)."""
        if self._reference_frames is None:
            self._reference_frames = ReferenceFrames(self.model, self.monitor.limits.support_buffer_m)
        return self._reference_frames(reference, indices, self.payload_kg, out, first_row)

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
        right_slip, left_slip = self._foot_slip(feet, reading.com) if True in feet else (0.0, 0.0)
        support = reading.support
        SCALAR_ROW.pack_into(  # SCALAR_LAYOUT order, straight into the row's bytes
            self._scalar_bytes, i * SCALAR_ROW.size,
            *v.pelvis.tolist(), *reading.com, *reading.balance_com, *lumbar.force_local.tolist(),
            *lumbar.torque_local.tolist(), lumbar.compression_n, 0.0 if support is None else support.area_m2,
            reading.com_margin_m, rz, lz, math.hypot(rx, ry), math.hypot(lx, ly), right_slip, left_slip)
        r.foot_contact[i] = feet

    def _foot_slip(self, in_contact: tuple[bool, ...], root_com: tuple[float, float, float]) -> list[float]:
        """Horizontal speed of each sole's contact-point centroid (0 for a foot off the floor):
        the foot body's velocity (``cvel``: [angular, linear] about the root subtree COM
        ``root_com``, which the safety reading holds) moved to that point, v + w x r."""
        slip = [0.0] * len(in_contact)
        views, centroid = self._views, self.monitor.contacts.centroid
        cx, cy, cz = root_com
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


def read_frames(executors: Sequence[Executor], out: FrameTable) -> None:
    """``executors[i].read_frame(out, i)`` for every executor (rows ``0 .. len - 1``), with the
    joint moments of all of them in one vectorised computation (:meth:`JointMoments.batch`: the
    same values as executor by executor)."""
    for i, executor in enumerate(executors):
        executor.read_frame(out, i, moments=False)
    n = len(executors)
    out.scalars[:n, JOINT_MOMENTS] = JointMoments.batch([e._joint_moments for e in executors],
                                                        [e.data for e in executors])
    for i, executor in enumerate(executors):
        if executor.monitor.reading.lumbar is None:  # diverged: no loads (as read_frame)
            out.scalars[i, JOINT_MOMENTS] = NAN_MOMENTS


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
