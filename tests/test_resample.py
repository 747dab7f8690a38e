"""Resampling to 30 Hz: timing, translation interpolation, rotation slerp."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from ergorl.smpl.motion import BodyMotion
from ergorl.data.resample import output_times, resample_motion


def known_signal(t: np.ndarray) -> dict[str, np.ndarray]:
    """Root translation and a joint rotation that are smooth functions of time."""
    trans = np.stack([0.8 * t, 0.2 * np.sin(2 * np.pi * 0.3 * t), 0.9 + 0.05 * np.cos(2 * np.pi * 0.5 * t)], axis=1)
    angle = 0.6 * np.sin(2 * np.pi * 0.4 * t)  # rotation about a fixed axis: slerp is exact for constant rate
    axis = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    rot = angle[:, None] * axis
    return {"trans": trans, "rot": rot}


def motion_at(fps: float, seconds: float) -> BodyMotion:
    n = int(round(seconds * fps))
    t = np.arange(n) / fps
    sig = known_signal(t)
    pose = np.tile(sig["rot"], (1, 21))
    return BodyMotion(root_orient=sig["rot"].copy(), pose_body=pose, trans=sig["trans"], betas=np.zeros(16),
                      gender="neutral", fps=fps, source=Path("x"), flavour="smplh")


@pytest.mark.parametrize("fps", [120.0, 59.94, 100.0, 250.0, 60.0])
def test_resampled_signal_matches_truth_at_30hz(fps):
    m = motion_at(fps, 10.0)
    r = resample_motion(m, 30.0)
    t = np.arange(r.n_frames) / 30.0
    assert r.fps == 30.0
    assert t[-1] <= (m.n_frames - 1) / fps + 1e-9
    assert (m.n_frames - 1) / fps - t[-1] < 1 / 30.0
    truth = known_signal(t)
    # linear interpolation error of a smooth signal: < 1 mm at these rates
    assert np.abs(r.trans - truth["trans"]).max() < 1e-3
    # slerp: geodesic error tiny
    err = (Rotation.from_rotvec(r.root_orient).inv() * Rotation.from_rotvec(truth["rot"])).magnitude()
    assert err.max() < 1e-3
    np.testing.assert_allclose(r.pose_body[:, 3:6], r.root_orient, atol=1e-12)


def test_59_94_keeps_clock_no_drift():
    # 59.94 Hz for 60 s: naive frame dropping (every 2nd frame) would drift by 60 ms.
    m = motion_at(59.94, 60.0)
    r = resample_motion(m, 30.0)
    truth = known_signal(np.arange(r.n_frames) / 30.0)
    assert np.abs(r.trans[:, 0] - truth["trans"][:, 0]).max() < 1e-3
    assert r.n_frames == int(np.floor((m.n_frames - 1) / 59.94 * 30 + 1e-9)) + 1


def test_slerp_takes_short_path_across_pi():
    fps = 60.0
    angles = np.linspace(np.pi - 0.2, np.pi + 0.2, 25)  # crosses pi: rotvec flips sign
    rot = Rotation.from_rotvec(angles[:, None] * np.array([0, 0, 1.0])).as_rotvec()
    m = BodyMotion(root_orient=rot, pose_body=np.zeros((25, 63)), trans=np.zeros((25, 3)), betas=np.zeros(16),
                   gender="male", fps=fps, source=Path("x"), flavour="smplh")
    r = resample_motion(m, 30.0)
    yaw = np.unwrap(Rotation.from_rotvec(r.root_orient).as_euler("xyz")[:, 2])
    assert np.all(np.diff(yaw) > 0) and np.allclose(np.diff(yaw), np.diff(yaw)[0], atol=1e-6)


def test_same_rate_is_identity():
    m = motion_at(30.0, 2.0)
    assert resample_motion(m, 30.0) is m


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 5000), fps=st.sampled_from([24.0, 50.0, 59.94, 60.0, 100.0, 120.0, 250.0]))
def test_output_times_never_extrapolate(n, fps):
    t = output_times(n, fps, 30.0)
    assert t[0] == 0.0
    assert t[-1] <= (n - 1) / fps + 1e-9
    assert np.allclose(np.diff(t), 1 / 30.0)
