"""The policy network's input encoder: a per-frame encoder shared over the history.

The observation's ``history`` block (H frames x 41, :mod:`ergorl.rl.observation`) is 79 % of its
1660 dims; fed flat to two [256, 256] MLPs (actor and critic) it made a PPO update cost more than
collecting its rollout. :class:`HistoryEncoder` (an SB3 features extractor) maps every history
frame through one shared linear layer (41 -> ``frame_features``, tanh), keeps the order
(flattened, H x ``frame_features``) and passes the other blocks through unchanged, so the MLPs see
H x 8 + 348 = 604 inputs at the defaults. Use it through :func:`policy_kwargs`.

:func:`set_initial_residual` starts the policy's mean at a constant residual
(``rl.train.initial_residual``, named anatomical motions: :func:`anatomical_residual`) instead of
the demonstration (README, "Learnability").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from ergorl.errors import ConfigError
from ergorl.rl.state import COMPACT_FRAME_SIZE
from ergorl.sim.tables import ANATOMICAL_MOTIONS, JOINT_NAMES, motion_hinges


class HistoryEncoder(BaseFeaturesExtractor):
    """Shared per-frame encoding of the leading ``history_frames x frame_size`` observation dims."""

    def __init__(self, observation_space: gym.spaces.Box, history_frames: int, frame_size: int = COMPACT_FRAME_SIZE,
                 frame_features: int = 8) -> None:
        history = history_frames * frame_size
        rest = int(observation_space.shape[0]) - history
        if rest < 0:
            raise ValueError(f"the observation has {observation_space.shape[0]} dims, fewer than the history's {history}")
        super().__init__(observation_space, history_frames * frame_features + rest)
        self.history_frames, self.frame_size, self.history = history_frames, frame_size, history
        self.frame = nn.Sequential(nn.Linear(frame_size, frame_features), nn.Tanh())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        batch = observations.shape[0]
        frames = observations[:, : self.history].reshape(batch, self.history_frames, self.frame_size)
        return torch.cat([self.frame(frames).reshape(batch, -1), observations[:, self.history:]], dim=1)


def policy_kwargs(history_frames: int, net_arch: list[int], log_std_init: float, frame_features: int = 8) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` of the correction policy (history encoder, MLP heads, initial log std)."""
    return {"features_extractor_class": HistoryEncoder,
            "features_extractor_kwargs": {"history_frames": history_frames, "frame_features": frame_features},
            "net_arch": list(net_arch), "log_std_init": log_std_init}


def anatomical_residual(motions: Mapping[str, float]) -> np.ndarray:
    """The joint residual (28,) of named anatomical motions in rad (``{"elbow_flexion": 0.2}``:
    both elbows 0.2 rad more flexed); an unknown motion fails by name."""
    unknown = sorted(set(motions) - set(ANATOMICAL_MOTIONS))
    if unknown:
        raise ConfigError(f"rl.train.initial_residual: unknown motions {unknown}; known: {sorted(ANATOMICAL_MOTIONS)}")
    residual = np.zeros(len(JOINT_NAMES))
    for motion, radians in motions.items():
        for hinge, sign in motion_hinges(motion):
            residual[JOINT_NAMES.index(hinge)] += (sign or 1) * float(radians)
    return residual


def set_initial_residual(policy: Any, residual: np.ndarray, bounds: np.ndarray) -> None:
    """Start the policy's mean action at the u whose residual is ``residual`` (clipped inside the
    bounds): the action net's bias (its weights start near zero, so the mean is this everywhere)."""
    u = np.arctanh(np.clip(residual / bounds, -0.999, 0.999))
    with torch.no_grad():
        policy.action_net.bias.copy_(torch.as_tensor(u, dtype=policy.action_net.bias.dtype))
