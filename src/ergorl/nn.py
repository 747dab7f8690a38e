"""Network pieces shared by the diffusion models (the risk teacher, the motion prior): an MLP,
the sinusoidal diffusion-step embedding and the cosine noise schedule."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn


def mlp(n_in: int, hidden: int, layers: int, n_out: int) -> nn.Sequential:
    """``layers`` hidden SiLU layers of width ``hidden``."""
    mods: list[nn.Module] = []
    width = n_in
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), nn.SiLU()]
        width = hidden
    mods.append(nn.Linear(width, n_out))
    return nn.Sequential(*mods)


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of integer diffusion steps ``t`` (B,) -> (B, dim)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / half)
    args = t.float()[:, None] * freqs[None]
    return torch.cat([torch.sin(args), torch.cos(args)], dim=1)


def cosine_alpha_bar(steps: int, s: float = 0.008) -> np.ndarray:
    """Cumulative signal fractions of the cosine schedule (Nichol & Dhariwal 2021), (steps,)."""
    t = np.arange(steps + 1) / steps
    f = np.cos((t + s) / (1 + s) * np.pi / 2) ** 2
    alpha_bar = f / f[0]
    betas = np.clip(1 - alpha_bar[1:] / alpha_bar[:-1], 1e-5, 0.999)
    return np.cumprod(1 - betas)
