"""Balance feedback for walking: corrections of the joint targets from the COM state (config
``humanoid.balance_feedback``).

The reference tracker plays the demonstration's hinge angles through PD servos; in a walk that is
open loop (README, "Reference-tracking rollouts"). This module adds a controller in front of the
policy's residual, identical for every method: ``target = reference + correction + residual``.
It is SIMBICON's feedback (Yin, Loken, van de Panne 2007) written relative to the reference, as in
data-driven biped control (Lee, Kim, Lee 2010), plus a feedforward through the targets:

* **torso by the stance hip**: the pelvis tilt error (pitch, roll, yaw in the heading frame,
  with a rate term ``torso_rate_s``) goes to the stance hip(s), ``dq_hip = torso_gain * e``
  (with the stance foot fixed, +dq on a hip hinge turns the pelvis by -dq about that axis);
* **swing hip in the world frame and foot placement**: the swing hip removes the pelvis error
  (share ``swing_world_frame``) and places the foot by ``c_d d + c_v v`` (sagittal:
  ``placement_cd``, ``placement_cv``; lateral: ``*_lateral``), where ``d`` is the COM's offset
  from the stance foot minus the reference's and ``v`` the COM velocity minus the reference's,
  both in the pelvis heading frame;
* **stance ankle**: ``dq_ankle_y = ankle_kd d_x + ankle_kv v_x`` and
  ``dq_ankle_x = -(ankle_kd_lateral d_y + ankle_kv_lateral v_y)`` lean the body over the foot
  towards the reference COM;
* **feedforward** (per reference frame, computed once per clip): ``feedforward_torque`` x the
  contact-consistent inverse-dynamics torque of the reference (``mj_inverse`` with the payload, the
  root wrench carried by the reference's stance feet) over kp, plus ``feedforward_velocity`` x
  kv q_dot_ref / kp (the damping lag of the position servo).

Phases: the stance foot is the reference's (soles on the floor in its frame, 2 cm); the whole
correction is multiplied by a gait gate that is 1 within ``gait_window_s`` of a reference frame
with a sole off the floor and 0 elsewhere, so quiet standing, stoops, squats and reaches with both
feet down get exactly zero (bit for bit the targets without feedback). Every term is clipped to
``max_correction_rad`` per hinge.

Batched: :class:`BalanceTracks` holds the per-frame reference quantities of ``n`` slots,
:func:`read_balance_state` gathers the slots' states (one small copy per MuJoCo data, which the
physics needs anyway) and :meth:`BalanceTracks.corrections` is numpy over the slots.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import mujoco
import numpy as np

from ergorl.errors import ConfigError
from ergorl.rates import CONTROL_DT_S
from ergorl.sim.contacts import FLOOR_TOLERANCE_M, SoleFootprints, soles_on_floor
from ergorl.sim.tables import FOOT_BODIES, FREE_JOINT_NV, HAND_BODIES, JOINT_NAMES, ROOT_BODY

log = logging.getLogger(__name__)

_J = {name: i for i, name in enumerate(JOINT_NAMES)}
HIP_Y = np.array([_J["right_hip_y"], _J["left_hip_y"]])
HIP_X = np.array([_J["right_hip_x"], _J["left_hip_x"]])
HIP_Z = np.array([_J["right_hip_z"], _J["left_hip_z"]])
ANKLE_Y = np.array([_J["right_ankle_y"], _J["left_ankle_y"]])
ANKLE_X = np.array([_J["right_ankle_x"], _J["left_ankle_x"]])
N_FEET = len(FOOT_BODIES)


@dataclass(frozen=True)
class BalanceSettings:
    """Config section ``humanoid.balance_feedback`` (config/README.md); gains in rad per unit."""

    enabled: bool = False
    torso_gain: float = 1.0  # stance hip, rad per rad of pelvis tilt error
    torso_rate_s: float = 0.05  # tilt-rate error weight (s)
    yaw_gain: float = 0.0  # stance hip_z per rad of heading error
    swing_world_frame: float = 1.0  # share of the pelvis error the swing hip removes
    placement_cd: float = 0.5  # swing hip, rad per m of sagittal COM offset error
    placement_cv: float = 0.2  # rad per m/s of sagittal COM velocity error
    placement_cd_lateral: float = 0.5
    placement_cv_lateral: float = 0.2
    ankle_kd: float = 1.0  # stance ankle, rad per m of sagittal COM offset error
    ankle_kv: float = 0.2
    ankle_kd_lateral: float = 1.0
    ankle_kv_lateral: float = 0.2
    feedforward_torque: float = 0.0  # share of the reference's inverse-dynamics torque (through tau / kp)
    feedforward_velocity: float = 0.0  # share of kv q_dot_ref / kp
    max_correction_rad: float = 0.5
    gait_window_s: float = 0.5

    def __post_init__(self) -> None:
        if self.max_correction_rad <= 0 or self.gait_window_s < 0 or self.torso_rate_s < 0:
            raise ConfigError("humanoid.balance_feedback: max_correction_rad must be > 0, gait_window_s and "
                              "torso_rate_s >= 0")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> "BalanceSettings":
        """From the config section (missing keys take the defaults; unknown keys are an error)."""
        cfg = dict(cfg or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"unknown humanoid.balance_feedback keys {unknown}; known: {sorted(known)}")
        return cls(**{k: (bool(v) if k == "enabled" else float(v)) for k, v in cfg.items()})


@dataclass(frozen=True)
class ReferenceGait:
    """Per-frame quantities of one reference clip (n frames) the feedback compares with."""

    com: np.ndarray  # (n, 3) whole-body COM (payload excluded)
    com_velocity: np.ndarray  # (n, 3)
    feet: np.ndarray  # (n, 2, 3) foot body origins (ankles), FOOT_BODIES order
    on_floor: np.ndarray  # (n, 2) bool: sole within FLOOR_TOLERANCE_M of the floor
    tilt: np.ndarray  # (n, 3) pelvis pitch, roll (heading frame) and unwrapped yaw
    tilt_rate: np.ndarray  # (n, 3)
    gate: np.ndarray  # (n,) 1 in gait, 0 in stationary phases
    feedforward: np.ndarray  # (n, nu) target offset of the feedforward terms (0 where the gate is)

    @property
    def frames(self) -> int:
        return len(self.com)


def heading_tilt(xmat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Yaw, pitch and roll (rad) of body rotations ``xmat`` (..., 3, 3): yaw of the forward (x)
    axis; pitch and roll of the up (z) axis in the heading frame (pitch > 0 leans forward, roll > 0
    leans right, i.e. the signs of rotations about the heading's y and x axes)."""
    yaw = np.arctan2(xmat[..., 1, 0], xmat[..., 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    zx, zy, zz = xmat[..., 0, 2], xmat[..., 1, 2], xmat[..., 2, 2]
    forward, left = zx * c + zy * s, -zx * s + zy * c
    return yaw, np.arctan2(forward, zz), -np.arctan2(left, zz)


def gait_gate(on_floor: np.ndarray, window_frames: int) -> np.ndarray:
    """1.0 at frames within ``window_frames`` of a frame with a sole off the floor, else 0.0."""
    off = ~np.asarray(on_floor, dtype=bool).all(axis=1)
    if not off.any():
        return np.zeros(len(off))
    kernel = np.ones(2 * window_frames + 1)
    return (np.convolve(off.astype(float), kernel, mode="same") > 0).astype(float)


def _inverse_dynamics(model: mujoco.MjModel, reference: Mapping[str, np.ndarray], on_floor: np.ndarray,
                      payload_kg: float, dt: float) -> np.ndarray:
    """(n, nu) hinge torques that realise the reference with the payload, the root wrench carried
    by the stance feet (least-norm split over the soles on the floor; none in flight), constraints off."""
    qpos, qvel = np.asarray(reference["qpos"], dtype=float), np.asarray(reference["qvel"], dtype=float)
    qacc = np.gradient(qvel, dt, axis=0)
    saved = model.opt.disableflags
    model.opt.disableflags = saved | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    try:
        data = mujoco.MjData(model)
        hands = [model.body(name).id for name in HAND_BODIES]
        feet = [model.body(name).id for name in FOOT_BODIES]
        weight = np.array([0.0, 0.0, payload_kg * model.opt.gravity[2] / len(hands)])
        out = np.zeros((len(qpos), model.nu))
        payload = np.zeros(model.nv)
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        for k in range(len(qpos)):
            data.qpos[:], data.qvel[:], data.qacc[:] = qpos[k], qvel[k], qacc[k]
            mujoco.mj_inverse(model, data)
            need = data.qfrc_inverse.copy()
            payload[:] = 0.0
            for h in hands:
                mujoco.mj_applyFT(model, data, weight, np.zeros(3), data.xipos[h], h, payload)
            need -= payload
            stance = [f for f in range(len(feet)) if on_floor[k, f]]
            if stance:
                rows = []
                for f in stance:
                    point = data.xpos[feet[f]].copy()
                    point[2] = 0.0
                    mujoco.mj_jac(model, data, jacp, jacr, point, feet[f])
                    rows.append(np.vstack([jacp, jacr]))
                jac = np.vstack(rows)
                wrench = np.linalg.lstsq(jac[:, :FREE_JOINT_NV].T, need[:FREE_JOINT_NV], rcond=None)[0]
                need -= jac.T @ wrench
            out[k] = need[FREE_JOINT_NV:]
        return out
    finally:
        model.opt.disableflags = saved


def reference_gait(model: mujoco.MjModel, reference: Mapping[str, np.ndarray], payload_kg: float,
                   settings: BalanceSettings, dt: float = CONTROL_DT_S) -> ReferenceGait:
    """The per-frame quantities of a reference (``qpos``, ``qvel``) on ``model`` (one clip, once)."""
    qpos = np.asarray(reference["qpos"], dtype=float)
    n = len(qpos)
    data = mujoco.MjData(model)
    footprints = SoleFootprints(model)
    root = model.body(ROOT_BODY).id
    feet_ids = [model.body(name).id for name in FOOT_BODIES]
    com, feet = np.zeros((n, 3)), np.zeros((n, N_FEET, 3))
    on_floor = np.zeros((n, N_FEET), dtype=bool)
    xmat = np.zeros((n, 3, 3))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        com[k], feet[k] = data.subtree_com[root], data.xpos[feet_ids]
        on_floor[k] = soles_on_floor(data, footprints, FLOOR_TOLERANCE_M)
        xmat[k] = data.xmat[root].reshape(3, 3)
    yaw, pitch, roll = heading_tilt(xmat)
    tilt = np.stack([pitch, roll, np.unwrap(yaw)], axis=1)
    gate = gait_gate(on_floor, int(round(settings.gait_window_s / dt)))
    feedforward = np.zeros((n, model.nu))
    if gate.any() and (settings.feedforward_torque or settings.feedforward_velocity):
        kp = model.actuator_gainprm[:, 0]
        kv = -model.actuator_biasprm[:, 2]
        if settings.feedforward_torque:
            feedforward += settings.feedforward_torque * _inverse_dynamics(model, reference, on_floor, payload_kg, dt) / kp
        if settings.feedforward_velocity:
            feedforward += settings.feedforward_velocity * kv * np.asarray(reference["qvel"])[:, FREE_JOINT_NV:] / kp
        feedforward *= gate[:, None]
    return ReferenceGait(com=com, com_velocity=np.gradient(com, dt, axis=0), feet=feet, on_floor=on_floor,
                         tilt=tilt, tilt_rate=np.gradient(tilt, dt, axis=0), gate=gate, feedforward=feedforward)


@dataclass
class BalanceState:
    """The state of ``b`` slots the feedback reads (filled by :func:`read_balance_state`)."""

    com: np.ndarray  # (b, 3)
    com_velocity: np.ndarray  # (b, 3)
    feet: np.ndarray  # (b, 2, 3)
    pelvis_xmat: np.ndarray  # (b, 3, 3)
    pelvis_angular_velocity: np.ndarray  # (b, 3) world frame

    @classmethod
    def allocate(cls, b: int) -> "BalanceState":
        return cls(np.zeros((b, 3)), np.zeros((b, 3)), np.zeros((b, N_FEET, 3)), np.zeros((b, 3, 3)), np.zeros((b, 3)))


class StateReader:
    """Reads one model's balance state from its data (ids resolved once)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.root = model.body(ROOT_BODY).id
        if int(model.body_rootid[self.root]) != self.root:
            raise ValueError(f"{ROOT_BODY!r} must be the root body of the model")
        self.feet = np.array([model.body(name).id for name in FOOT_BODIES])

    def __call__(self, data: mujoco.MjData, out: BalanceState, row: int) -> None:
        """Row ``row`` of ``out`` from ``data`` after ``mj_step1`` (positions and velocities current);
        runs ``mj_subtreeVel`` for the COM velocity."""
        mujoco.mj_subtreeVel(self.model, data)
        out.com[row] = data.subtree_com[self.root]
        out.com_velocity[row] = data.subtree_linvel[self.root]
        data.xpos.take(self.feet, axis=0, out=out.feet[row])
        xmat = out.pelvis_xmat[row]
        xmat.flat[:] = data.xmat[self.root]
        np.dot(xmat, data.qvel[3:6], out=out.pelvis_angular_velocity[row])  # free joint: local angular velocity


def read_balance_state(readers: Sequence[StateReader], datas: Sequence[mujoco.MjData], out: BalanceState) -> BalanceState:
    """Rows ``0 .. len(datas) - 1`` of ``out`` from each slot's data."""
    for i, (reader, data) in enumerate(zip(readers, datas)):
        reader(data, out, i)
    return out


class BalanceTracks:
    """The reference gaits of ``n`` slots (up to ``frames`` frames each) and the batched law."""

    def __init__(self, settings: BalanceSettings, n: int, frames: int, nu: int = len(JOINT_NAMES)) -> None:
        self.settings = settings
        self.n, self.max_frames, self.nu = n, frames, nu
        self.com = np.zeros((n, frames, 3))
        self.com_velocity = np.zeros((n, frames, 3))
        self.feet = np.zeros((n, frames, N_FEET, 3))
        self.on_floor = np.zeros((n, frames, N_FEET))
        self.tilt = np.zeros((n, frames, 3))
        self.tilt_rate = np.zeros((n, frames, 3))
        self.gate = np.zeros((n, frames))
        self.feedforward = np.zeros((n, frames, nu))

    def set(self, i: int, gait: ReferenceGait) -> None:
        """Slot ``i`` plays ``gait`` from now on."""
        k = gait.frames
        if k > self.max_frames:
            raise ValueError(f"a gait of {k} frames does not fit {self.max_frames}")
        for name in ("com", "com_velocity", "feet", "on_floor", "tilt", "tilt_rate", "gate", "feedforward"):
            array = getattr(self, name)
            array[i, :k] = getattr(gait, name)
            array[i, k:] = 0.0

    def active(self, slots: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """(b,) bool: the gate is open for these slots at these frames."""
        return self.gate[slots, frames] > 0.0

    def corrections(self, slots: np.ndarray, frames: np.ndarray, state: BalanceState) -> np.ndarray:
        """(b, nu) target corrections of slots ``slots`` aiming at reference frames ``frames``
        from their states (rows ``0 .. b - 1`` of ``state``); zero rows where the gate is closed."""
        p = self.settings
        b = len(slots)
        gate = self.gate[slots, frames]
        out = np.zeros((b, self.nu))
        if not gate.any():
            return out
        on = self.on_floor[slots, frames]  # (b, 2)
        count = on.sum(axis=1, keepdims=True)
        stance = np.where(count > 0, on / np.maximum(count, 1.0), 0.5)  # weights, sum 1
        swing = 1.0 - on
        xmat = state.pelvis_xmat[:b]
        yaw, pitch, roll = heading_tilt(xmat)
        ref_tilt, ref_rate = self.tilt[slots, frames], self.tilt_rate[slots, frames]
        yaw_error = (yaw - ref_tilt[:, 2] + np.pi) % (2 * np.pi) - np.pi
        c, s = np.cos(yaw), np.sin(yaw)
        w = state.pelvis_angular_velocity[:b]
        pitch_rate, roll_rate = -w[:, 0] * s + w[:, 1] * c, w[:, 0] * c + w[:, 1] * s
        e_pitch = pitch - ref_tilt[:, 0] + p.torso_rate_s * (pitch_rate - ref_rate[:, 0])
        e_roll = roll - ref_tilt[:, 1] + p.torso_rate_s * (roll_rate - ref_rate[:, 1])
        e_yaw = yaw_error + p.torso_rate_s * (w[:, 2] - ref_rate[:, 2])
        stance_foot = np.einsum("bf,bfk->bk", stance, state.feet[:b])
        ref_stance_foot = np.einsum("bf,bfk->bk", stance, self.feet[slots, frames])
        offset = (state.com[:b] - stance_foot) - (self.com[slots, frames] - ref_stance_foot)
        velocity = state.com_velocity[:b] - self.com_velocity[slots, frames]
        dx, dy = offset[:, 0] * c + offset[:, 1] * s, -offset[:, 0] * s + offset[:, 1] * c
        vx, vy = velocity[:, 0] * c + velocity[:, 1] * s, -velocity[:, 0] * s + velocity[:, 1] * c
        col = slice(None), None
        out[:, HIP_Y] = (p.torso_gain * stance * e_pitch[col]
                         - swing * (p.swing_world_frame * e_pitch + p.placement_cd * dx + p.placement_cv * vx)[col])
        out[:, HIP_X] = (p.torso_gain * stance * e_roll[col]
                         - swing * (p.swing_world_frame * e_roll - p.placement_cd_lateral * dy
                                    - p.placement_cv_lateral * vy)[col])
        out[:, HIP_Z] = p.yaw_gain * stance * e_yaw[col] - swing * (p.swing_world_frame * p.yaw_gain * e_yaw)[col]
        out[:, ANKLE_Y] = on * (p.ankle_kd * dx + p.ankle_kv * vx)[col]
        out[:, ANKLE_X] = -on * (p.ankle_kd_lateral * dy + p.ankle_kv_lateral * vy)[col]
        np.clip(out, -p.max_correction_rad, p.max_correction_rad, out=out)
        out += self.feedforward[slots, frames]
        out *= gate[:, None]
        return out


class SingleSlotFeedback:
    """The law for one executor (reference playback): ``feedback(data, frame)`` -> (nu,) correction."""

    def __init__(self, model: mujoco.MjModel, reference: Mapping[str, np.ndarray], payload_kg: float,
                 settings: BalanceSettings) -> None:
        gait = reference_gait(model, reference, payload_kg, settings)
        self.tracks = BalanceTracks(settings, 1, gait.frames, model.nu)
        self.tracks.set(0, gait)
        self.reader = StateReader(model)
        self.state = BalanceState.allocate(1)
        self._slot = np.zeros(1, dtype=int)
        self._frame = np.zeros(1, dtype=int)

    def __call__(self, data: mujoco.MjData, frame: int) -> np.ndarray | None:
        """The correction towards ``frame``; None where the gate is closed (target unchanged)."""
        self._frame[0] = frame
        if not self.tracks.active(self._slot, self._frame)[0]:
            return None
        self.reader(data, self.state, 0)
        return self.tracks.corrections(self._slot, self._frame, self.state)[0]
