"""Smooth time profiles of the embedded motions: minimum-jerk easing, bumps, soft limits and keyframes.

Pure functions of time (or of a normalised phase) that every planner composes; nothing here
knows about bodies or activities.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk 0 -> 1 transition on u in [0, 1] (clamped): zero velocity and acceleration at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def minimum_jerk_integral(u: np.ndarray) -> np.ndarray:
    """Integral of :func:`minimum_jerk` from 0 to u, continued linearly beyond u = 1."""
    u = np.asarray(u, dtype=float)
    inside = np.clip(u, 0.0, 1.0)
    return 2.5 * inside**4 - 3.0 * inside**5 + inside**6 + np.maximum(u - 1.0, 0.0)


def window_bump(x: np.ndarray) -> np.ndarray:
    """cos^2(pi x / 2) on |x| < 1, else 0: C1 bump; unit-spaced copies sum to a constant."""
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) < 1.0, np.cos(np.pi * x / 2.0) ** 2, 0.0)


def smooth_ramp(x: np.ndarray, width: float) -> np.ndarray:
    """0 for x <= 0, x^2 / (2 width) up to ``width``, then x - width / 2 (C1 soft plus)."""
    x = np.asarray(x, dtype=float)
    return np.where(x <= 0.0, 0.0, np.where(x < width, x**2 / (2.0 * width), x - width / 2.0))


def softmin(a: np.ndarray, b: np.ndarray, tau: float) -> np.ndarray:
    """Smooth minimum ``-tau log(exp(-a/tau) + exp(-b/tau))`` (never above min(a, b))."""
    return -tau * np.logaddexp(-np.asarray(a) / tau, -np.asarray(b) / tau)


def softmin_along(values: np.ndarray, tau: float, axis: int = -1) -> np.ndarray:
    """Smooth minimum over one axis (never above the minimum)."""
    return -tau * logsumexp(-np.asarray(values) / tau, axis=axis)


def quintic_hermite(t: np.ndarray, t0: float, t1: float, start: Sequence[float], end: Sequence[float]) -> np.ndarray:
    """Quintic on [t0, t1] matching (position, velocity, acceleration) at both ends."""
    h = t1 - t0
    u = np.clip((np.asarray(t, dtype=float) - t0) / h, 0.0, 1.0)
    p0, v0, a0 = start[0], start[1] * h, start[2] * h * h
    p1, v1, a1 = end[0], end[1] * h, end[2] * h * h
    basis = (
        (1 - 10 * u**3 + 15 * u**4 - 6 * u**5, p0), (u - 6 * u**3 + 8 * u**4 - 3 * u**5, v0),
        ((u**2 - 3 * u**3 + 3 * u**4 - u**5) / 2, a0), (10 * u**3 - 15 * u**4 + 6 * u**5, p1),
        (-4 * u**3 + 7 * u**4 - 3 * u**5, v1), ((u**3 - 2 * u**4 + u**5) / 2, a1),
    )
    return sum(b * c for b, c in basis)


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class Keyframes:
    """Values (K, ...) at strictly increasing times (K,), minimum-jerk in between, held outside."""

    times: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        if len(self.times) > 1 and np.any(np.diff(self.times) <= 0.0):
            raise ValueError("keyframe times must be strictly increasing")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if len(self.times) == 1:
            return np.broadcast_to(values[0], t.shape + values.shape[1:]).copy()
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        u = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
        s = minimum_jerk(u).reshape(u.shape + (1,) * (values.ndim - 1))
        return values[i] + (values[i + 1] - values[i]) * s
