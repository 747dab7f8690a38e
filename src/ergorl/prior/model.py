"""The motion prior: a conditional DDPM over the next joint target, and its distilled Gaussian head.

* **Conditioning** (:func:`conditioning`): the H-frame history (pelvis height + 28 hinge angles
  per frame, :mod:`ergorl.prior.data`) as the earlier frames relative to the current one, then the
  current frame itself ((H - 1) * 29 + 29 numbers), standardised with the training set's
  statistics.
* **Target**: the next joint target minus the current hinge angles (28, rad), standardised.
* **Denoiser** eps_theta(y_t, t, c): an MLP on [y_t, sinusoidal t, encoder(c)] (the risk
  teacher's layout, :mod:`ergorl.risk.models`), trained with the DDPM epsilon loss on the cosine
  schedule; sampled with deterministic DDIM on ``ddim_steps`` evenly spaced steps (the clean
  estimate clipped to +-6 SD).
* **Gaussian head** g_psi(c) -> (mean, log std) of the next target: distilled from K diffusion
  samples per history by the Gaussian NLL (moment matching in expectation), std floored at
  ``sigma_floor_rad``. One MLP call per step: what the KL term of PPO uses
  (:mod:`ergorl.rl.prior_kl` maps it into the policy's action space).

The file (``results/prior/prior.pt``) records its :class:`PriorSpec`; loading it for another spec
fails by the fields that differ.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ergorl.errors import ConfigError
from ergorl.prior.data import FRAME_SIZE, N_JOINTS
from ergorl.rates import CONTROL_DT_S
from ergorl.nn import cosine_alpha_bar, mlp, timestep_embedding
from ergorl.sim.tables import JOINT_NAMES

X0_CLIP = 6.0
KIND = "motion_prior"


class PriorSpecMismatch(ConfigError):
    """A prior file made for another history or joint layout than the caller's."""


@dataclass(frozen=True)
class PriorSpec:
    """What the prior's input and output mean; recorded in the file and checked on load."""

    history_frames: int
    frame_size: int = FRAME_SIZE
    joint_names: tuple[str, ...] = tuple(JOINT_NAMES)
    control_dt_s: float = CONTROL_DT_S

    def differences(self, other: "PriorSpec") -> list[str]:
        return [f"{f.name}: {getattr(other, f.name)!r} in the file, {getattr(self, f.name)!r} expected"
                for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)]

    def require(self, recorded: "PriorSpec", source: str) -> None:
        differences = self.differences(recorded)
        if differences:
            raise PriorSpecMismatch(f"{source} was made for another prior spec: " + "; ".join(differences)
                                    + " (rerun the train_prior rule with this config)")


@dataclass(frozen=True)
class PriorArchitecture:
    """``prior`` config keys stored with the model."""

    hidden: int = 256
    layers: int = 3
    cond_hidden: int = 256
    diffusion_steps: int = 100
    ddim_steps: int = 10
    head_hidden: int = 256
    head_layers: int = 2
    sigma_floor_rad: float = 0.003

    def __post_init__(self) -> None:
        if not 1 <= self.ddim_steps <= self.diffusion_steps:
            raise ConfigError(f"prior.ddim_steps must be in 1..diffusion_steps, got {self.ddim_steps}")
        if self.sigma_floor_rad <= 0:
            raise ConfigError(f"prior.sigma_floor_rad must be > 0, got {self.sigma_floor_rad}")


def conditioning(history: torch.Tensor) -> torch.Tensor:
    """Raw conditioning features (B, H * 29) of histories (B, H, 29): earlier frames minus the
    current one, then the current one."""
    current = history[:, -1]
    return torch.cat([(history[:, :-1] - current[:, None]).flatten(1), current], dim=1)


class PriorDenoiser(nn.Module):
    """eps_theta(y_t, t, c) for the 28-dim next-target delta."""

    def __init__(self, n_cond: int, arch: PriorArchitecture, time_dim: int = 32) -> None:
        super().__init__()
        self.time_dim = time_dim
        self.encoder = mlp(n_cond, arch.cond_hidden, 1, arch.cond_hidden)
        self.net = mlp(N_JOINTS + time_dim + arch.cond_hidden, arch.hidden, arch.layers, N_JOINTS)

    def forward(self, y_t: torch.Tensor, t: torch.Tensor, encoded: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([y_t, timestep_embedding(t, self.time_dim), encoded], dim=1))


class MotionPrior(nn.Module):
    """The diffusion prior and its Gaussian head, with the data scaling (see the module docstring)."""

    def __init__(self, spec: PriorSpec, arch: PriorArchitecture) -> None:
        super().__init__()
        self.spec, self.arch = spec, arch
        n_cond = spec.history_frames * spec.frame_size
        self.denoiser = PriorDenoiser(n_cond, arch)
        self.head = mlp(n_cond, arch.head_hidden, arch.head_layers, 2 * N_JOINTS)
        for name, size in (("cond_mean", n_cond), ("cond_std", n_cond), ("delta_mean", N_JOINTS), ("delta_std", N_JOINTS)):
            self.register_buffer(name, torch.zeros(size) if "mean" in name else torch.ones(size))
        alpha_bar = torch.tensor(cosine_alpha_bar(arch.diffusion_steps), dtype=torch.float32)
        self.register_buffer("alpha_bar", alpha_bar, persistent=False)

    # --------------------------------------------------------------------------------- scaling

    def fit_scaling(self, history: torch.Tensor, target: torch.Tensor) -> None:
        """Standardisation of the conditioning and of the target delta from training pairs."""
        cond = conditioning(history)
        delta = target - history[:, -1, 1:]
        self.cond_mean.copy_(cond.mean(0))
        self.cond_std.copy_(cond.std(0).clamp_min(1e-4))
        self.delta_mean.copy_(delta.mean(0))
        self.delta_std.copy_(delta.std(0).clamp_min(1e-4))

    def features(self, history: torch.Tensor) -> torch.Tensor:
        """Standardised conditioning (B, n_cond) of histories (B, H, 29)."""
        return (conditioning(history) - self.cond_mean) / self.cond_std

    def standardised_delta(self, history: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return (target - history[:, -1, 1:] - self.delta_mean) / self.delta_std

    def to_target(self, history: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Standardised deltas (B, ..., 28) -> joint targets in rad."""
        current = history[:, -1, 1:]
        shape = (len(current),) + (1,) * (y.dim() - 2) + (N_JOINTS,)
        return current.reshape(shape) + self.delta_mean + self.delta_std * y

    # -------------------------------------------------------------------------------- training

    def diffusion_loss(self, history: torch.Tensor, target: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """DDPM epsilon-prediction loss of a minibatch of pairs."""
        y0 = self.standardised_delta(history, target)
        t = torch.randint(0, self.arch.diffusion_steps, (len(y0),), generator=generator)
        noise = torch.randn(y0.shape, generator=generator)
        a_bar = self.alpha_bar[t][:, None]
        y_t = torch.sqrt(a_bar) * y0 + torch.sqrt(1 - a_bar) * noise
        eps = self.denoiser(y_t, t, self.denoiser.encoder(self.features(history)))
        return torch.mean((eps - noise) ** 2)

    def head_loss(self, history: torch.Tensor, samples: torch.Tensor) -> torch.Tensor:
        """Gaussian NLL of diffusion samples (B, K, 28) under the head (moment matching)."""
        mean, std = self.gaussian(history)
        z = (samples - mean[:, None]) / std[:, None]
        return torch.mean(0.5 * z ** 2 + torch.log(std)[:, None])

    # -------------------------------------------------------------------------------- sampling

    @torch.no_grad()
    def sample(self, history: torch.Tensor, n_samples: int, generator: torch.Generator | None = None,
               ddim_steps: int | None = None) -> torch.Tensor:
        """Next-target samples (B, K, 28) in rad: DDIM (eta 0) from seeded noise."""
        batch = len(history)
        encoded = self.denoiser.encoder(self.features(history)).repeat_interleave(n_samples, dim=0)
        y = torch.randn(batch * n_samples, N_JOINTS, generator=generator)
        steps = self.arch.diffusion_steps
        ts = np.linspace(steps - 1, 0, ddim_steps or self.arch.ddim_steps).round().astype(int)
        for i, t in enumerate(ts):
            eps = self.denoiser(y, torch.full((len(y),), int(t), dtype=torch.long), encoded)
            a_bar = self.alpha_bar[t]
            y0 = ((y - torch.sqrt(1 - a_bar) * eps) / torch.sqrt(a_bar)).clamp(-X0_CLIP, X0_CLIP)
            eps = (y - torch.sqrt(a_bar) * y0) / torch.sqrt(1 - a_bar)
            a_prev = self.alpha_bar[ts[i + 1]] if i + 1 < len(ts) else torch.tensor(1.0)
            y = torch.sqrt(a_prev) * y0 + torch.sqrt(1 - a_prev) * eps
        return self.to_target(history, y.reshape(batch, n_samples, N_JOINTS))

    def gaussian(self, history: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The head's (mean, std) of the next target in rad, (B, 28) each; std >= the floor."""
        out = self.head(self.features(history))
        mean = self.to_target(history, out[:, :N_JOINTS])
        std = self.delta_std * torch.exp(out[:, N_JOINTS:].clamp(-12.0, 4.0))
        return mean, torch.sqrt(std ** 2 + self.arch.sigma_floor_rad ** 2)

    # ----------------------------------------------------------------------------------- files

    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> None:
        torch.save({"kind": KIND, "spec": {**asdict(self.spec), "joint_names": list(self.spec.joint_names)},
                    "arch": asdict(self.arch), "state_dict": self.state_dict(), "extra": extra or {}}, path)


def load_prior(path: str | Path, spec: PriorSpec | None = None) -> MotionPrior:
    """The prior in ``path``; refused (:class:`PriorSpecMismatch`) when made for another ``spec``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such motion prior file; run the workflow's train_prior rule first")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("kind") != KIND:
        raise ValueError(f"{path}: not a motion prior file (kind {blob.get('kind') if isinstance(blob, dict) else None!r})")
    recorded = PriorSpec(**{**blob["spec"], "joint_names": tuple(blob["spec"]["joint_names"])})
    if spec is not None:
        spec.require(recorded, str(path))
    prior = MotionPrior(recorded, PriorArchitecture(**blob["arch"]))
    prior.load_state_dict(blob["state_dict"])
    return prior.eval()
