"""Static ergonomic optimisation of one clip: a lower-risk posture per keyframe, interpolated.

The baseline the paper's introduction argues against, and the warm start of the policies
(README, "Static optimisation"): it lowers the fused rule risk of the reference's postures one
keyframe at a time, as static postures, ignoring dynamics (the first keyframe keeps the
reference's posture: an episode starts on the reference, and the offsets ramp in from there); whether the result can be executed is
left to the tracking controller.

Per keyframe (every ``keyframe_stride`` frames, and the last) of a clip whose reference has static
support there, :class:`~ergorl.risk.headroom.StaticRisk` scores candidate postures of the
reference plus hinge offsets: feet planted, the arms re-solved by damped least squares to keep the
hands where the reference has them (holding the load), the centre of gravity over the support
by ``balance_margin_m`` (or by the reference posture's margin where that is less), every hinge within its bound and its
joint range. The search is seeded and local: it starts from the previous keyframe's solution
(temporal continuity), draws ``samples`` Gaussian steps around the best so far for ``rounds``
rounds with a shrinking spread, and minimises

    fused risk + smoothness_weight x mean_j ((offset_j - previous_j) / bound_j)^2,

over the hinges of ``joint_groups`` (the upper body by default: leg offsets move the feet of the
planted static model off the floor's plane, which the physics corrects by tipping the body; they
made 94 % of the episodes fail),

where ``previous`` is the previous keyframe's offset. The reference posture itself (zero offset)
and the previous solution are always candidates, so a keyframe never gets a posture the model
scores riskier than the reference, unless the previous solution's continuity cost wins. Keyframes
without static support (a step) get zero. Between keyframes the offsets are interpolated
monotonically (PCHIP: no overshoot, so every frame stays inside the box).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from ergorl.errors import ConfigError
from ergorl.risk.headroom import StaticRisk, feasible
from ergorl.sim.tables import HINGE_QPOS

STATIONARY_CATEGORIES = ("stoop_bend", "crouch", "reach", "overhead")
UPPER_BODY = ("abdomen", "neck", "shoulder", "elbow")


@dataclass(frozen=True)
class OptimisationSettings:
    """``static_optimisation`` in config (config/README.md)."""

    enabled: bool = True
    keyframe_stride: int = 16  # frames between optimised keyframes (0.53 s at 30 Hz)
    rounds: int = 4
    samples: int = 24  # Gaussian candidates per round
    spread: float = 0.5  # first round's step SD as a fraction of each hinge's bound
    shrink: float = 0.6  # spread factor per round
    smoothness_weight: float = 0.5  # risk points per mean squared normalised change between keyframes
    bound_scale: float = 1.0  # the box: this x rl.env.residual_bound_rad (the policy's bounds at 1)
    hand_tolerance_m: float = 0.05
    balance_margin_m: float = 0.03  # centre of gravity this far inside the support (or the reference's margin, if less)
    categories: tuple[str, ...] = STATIONARY_CATEGORIES
    joint_groups: tuple[str, ...] = UPPER_BODY  # residual-bound groups searched; the others keep the reference

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "OptimisationSettings":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"static_optimisation: unknown keys {unknown}; known: {sorted(known)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()}
        settings = cls(**values)
        if settings.keyframe_stride < 1 or settings.rounds < 1 or settings.samples < 1:
            raise ConfigError("static_optimisation: keyframe_stride, rounds and samples must be >= 1")
        if not 0.0 < settings.bound_scale:
            raise ConfigError(f"static_optimisation.bound_scale must be > 0, got {settings.bound_scale}")
        return settings


@dataclass(frozen=True)
class ClipOptimisation:
    """One clip's result: the offsets of every frame and the static risks at the keyframes."""

    offsets: np.ndarray  # (frames, n_hinges) rad, added to the reference's hinge targets
    keyframes: np.ndarray  # (k,) frame indices
    optimised: np.ndarray  # (k,) bool: the keyframe had static support and was searched
    reference_risk: np.ndarray  # (k,) fused static risk of the reference posture
    optimised_risk: np.ndarray  # (k,) fused static risk of the chosen posture
    evaluations: int  # postures scored


def keyframes_of(frames: int, stride: int) -> np.ndarray:
    """0, stride, 2 stride, ... and the last frame."""
    return np.unique(np.append(np.arange(0, frames, stride), frames - 1))


def optimise_clip(static: StaticRisk, qpos: np.ndarray, static_support: np.ndarray, bounds: np.ndarray,
                  settings: OptimisationSettings, rng: np.random.Generator) -> ClipOptimisation:
    """The static optimisation of one clip's reference ``qpos`` (frames, nq) (module docstring);
    ``static_support`` (frames,) the reference's flags, ``bounds`` (n_hinges,) the box."""
    qpos = np.asarray(qpos, dtype=float)
    bounds = np.asarray(bounds, dtype=float)
    n_hinges = len(bounds)
    scale = np.where(bounds > 0, bounds, 1.0)  # a zero bound: the hinge keeps the reference
    keys = keyframes_of(len(qpos), settings.keyframe_stride)
    solutions = np.zeros((len(keys), n_hinges))
    optimised = np.zeros(len(keys), dtype=bool)
    reference_risk, chosen_risk = np.full(len(keys), np.nan), np.full(len(keys), np.nan)
    previous = np.zeros(n_hinges)
    zero = np.zeros((1, n_hinges))
    evaluations = 0
    for k, frame in enumerate(keys):
        ref = qpos[frame]
        hands = static.hand_positions(static.planted(ref, zero)[0])
        base = static.score(static.planted(ref, zero), hands)
        reference_risk[k] = chosen_risk[k] = base.fused[0]
        evaluations += 1
        if k == 0 or not static_support[frame]:  # an episode starts on the reference; a step keeps it
            previous = np.zeros(n_hinges)
            continue
        margin = min(float(base.balance_margin_m[0]), settings.balance_margin_m)
        low, high = static.offset_box(ref, bounds)
        best, best_cost, best_risk = np.zeros(n_hinges), np.inf, base.fused[0]
        spread = settings.spread
        start = np.clip(previous, low, high)
        for _ in range(settings.rounds):
            centre = best if np.isfinite(best_cost) else start
            steps = centre + rng.normal(0.0, spread, (settings.samples, n_hinges)) * bounds
            candidates = np.concatenate([start[None], zero, np.clip(steps, low, high)])
            postures = static.hold_hands(static.planted(ref, candidates), ref, hands, bounds)
            scores = static.score(postures, hands)
            evaluations += len(candidates)
            realised = postures[:, HINGE_QPOS] - ref[HINGE_QPOS]
            continuity = np.mean(((realised - previous) / scale) ** 2, axis=1)
            ok = feasible(scores, "hands", settings.hand_tolerance_m) & (scores.balance_margin_m >= margin)
            cost = np.where(ok, scores.fused + settings.smoothness_weight * continuity, np.inf)
            j = int(np.argmin(cost))
            if cost[j] < best_cost:
                best, best_cost, best_risk = realised[j].copy(), float(cost[j]), float(scores.fused[j])
            spread *= settings.shrink
        if np.isfinite(best_cost):
            solutions[k], optimised[k], chosen_risk[k] = best, True, best_risk
        previous = solutions[k]
    offsets = interpolate(keys, solutions, len(qpos))
    return ClipOptimisation(offsets.astype(np.float32), keys, optimised, reference_risk, chosen_risk, evaluations)


def interpolate(keys: np.ndarray, values: np.ndarray, frames: int) -> np.ndarray:
    """``values`` (k, n) at frames ``keys`` onto every frame (frames, n), monotone between keys."""
    if len(keys) == 1:
        return np.repeat(values, frames, axis=0)
    return PchipInterpolator(keys, values, axis=0)(np.arange(frames))
