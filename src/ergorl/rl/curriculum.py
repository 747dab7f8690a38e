"""The reward curriculum: the weights w_k(t) as a pure function of the global timestep.

The schedule is piecewise linear between the points of ``rl.curriculum`` (constant before the
first and after the last), so it is deterministic, reproducible after a resume (it depends on
``num_timesteps`` only) and the same for every method. A training loop pushes it to the
environments at every rollout start (``CorrectionEnv.set_timestep`` through ``env_method``, and
:meth:`ergorl.rl.vec_env.CorrectionVecEnv.set_timestep`), so each rollout is reward-homogeneous.

Every term R_k lies in [-1, 0] except R_risk in [-(1 + alpha_tail), 0]
(:mod:`ergorl.rl.reward`), so a step's reward is at least ``-max_step_cost``; a safety
termination costs P_term once. :func:`check_terminal_penalty` refuses a schedule under which
surviving could cost more than terminating (``max_step_cost / (1 - gamma) > P_term``): "die early"
must never pay.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ergorl.errors import ConfigError
from ergorl.rl.settings import REWARD_TERMS, Curriculum


@dataclass(frozen=True)
class ScheduleState:
    """The curriculum at one timestep."""

    timestep: int
    weights: Mapping[str, float]
    payload_scale: float


def curriculum_at(curriculum: Curriculum, timestep: int) -> ScheduleState:
    """w_k and the payload scale at global ``timestep`` (linear between points)."""
    steps = np.array([p.step for p in curriculum.points], dtype=float)
    t = float(max(timestep, 0))

    def interpolate(values: list[float]) -> float:
        return float(np.interp(t, steps, values))

    weights = {k: interpolate([p.weights[k] for p in curriculum.points]) for k in REWARD_TERMS}
    return ScheduleState(int(timestep), weights, interpolate([p.payload_scale for p in curriculum.points]))


def max_step_cost(weights: Mapping[str, float], alpha_tail: float, risk: bool = True) -> float:
    """The largest cost one step can have under ``weights`` (every term at its worst)."""
    cost = sum(weights[k] for k in REWARD_TERMS if k != "risk")
    return cost + (weights["risk"] * (1.0 + alpha_tail) if risk else 0.0)


def check_terminal_penalty(curriculum: Curriculum, terminal_penalty: float, alpha_tail: float,
                           gamma: float = 0.99) -> None:
    """Raise ConfigError if at some schedule point surviving could cost more than P_term."""
    for point in curriculum.points:
        worst = max_step_cost(point.weights, alpha_tail) / (1.0 - gamma)
        if worst > terminal_penalty:
            raise ConfigError(
                f"rl.curriculum at step {point.step}: the weights {dict(point.weights)} let a surviving episode cost up "
                f"to {worst:.0f} (sum of w_k x max|R_k| / (1 - gamma)), more than rl.reward.terminal_penalty = "
                f"{terminal_penalty:g}: a policy would learn to end episodes early; lower the weights or raise the penalty")
