"""Time resampling of body motion to the control rate (30 Hz) from any source rate.

Output frame k sits exactly at t = k / target_fps on the source clock (no frame dropping
or nearest-frame picking that would shift time): translations are interpolated linearly,
joint rotations by spherical linear interpolation (scipy ``Slerp``) per joint.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ergorl.rates import CONTROL_FPS
from ergorl.smpl.motion import BodyMotion

_TIME_EPS = 1e-9


def output_times(n_frames: int, source_fps: float, target_fps: float) -> np.ndarray:
    """Sample times (s) of the resampled sequence: k / target_fps up to the last source frame."""
    duration = (n_frames - 1) / source_fps
    n_out = int(np.floor(duration * target_fps + _TIME_EPS)) + 1
    return np.arange(n_out) / target_fps


def slerp_axis_angle(axis_angle: np.ndarray, source_fps: float, times: np.ndarray) -> np.ndarray:
    """Slerp a (N, J*3) axis-angle sequence at ``times``; returns (len(times), J*3)."""
    n = axis_angle.shape[0]
    joints = axis_angle.reshape(n, -1, 3)
    if n == 1:
        return np.repeat(axis_angle, len(times), axis=0)
    source_times = np.arange(n) / source_fps
    out = np.empty((len(times), joints.shape[1], 3))
    for j in range(joints.shape[1]):
        out[:, j] = Slerp(source_times, Rotation.from_rotvec(joints[:, j]))(times).as_rotvec()
    return out.reshape(len(times), -1)


def interpolate_linear(values: np.ndarray, source_fps: float, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of a (N, D) signal at ``times``."""
    source_times = np.arange(values.shape[0]) / source_fps
    return np.stack([np.interp(times, source_times, values[:, d]) for d in range(values.shape[1])], axis=1)


def resample_motion(motion: BodyMotion, target_fps: float = CONTROL_FPS) -> BodyMotion:
    """Resample ``motion`` to ``target_fps``; returns a new record (``fps = target_fps``)."""
    if np.isclose(motion.fps, target_fps):
        return motion
    times = output_times(motion.n_frames, motion.fps, target_fps)
    return BodyMotion(
        root_orient=slerp_axis_angle(motion.root_orient, motion.fps, times),
        pose_body=slerp_axis_angle(motion.pose_body, motion.fps, times),
        trans=interpolate_linear(motion.trans, motion.fps, times),
        betas=motion.betas,
        gender=motion.gender,
        fps=float(target_fps),
        source=motion.source,
        flavour=motion.flavour,
    )
