"""Rule ``train_prior``: the diffusion prior on the training split, then its Gaussian head.

1. Pairs of the training split (:func:`ergorl.prior.data.build_pairs`: references, and the RTO
   episodes when ``prior.rto_episodes``), every ``pair_stride``-th kept.
2. **Augmentation**, drawn afresh for every minibatch: a per-pair constant joint offset
   N(0, ``augment.offset_rad``^2) added to the whole history *and* the target (the same motion
   in another posture stays natural, as a policy's sustained correction would be), and per-frame
   jitter N(0, ``augment.jitter_rad``^2) on the history only (tracking noise).
3. DDPM training of the denoiser (AdamW, cosine learning-rate decay).
4. The Gaussian head: ``head_histories`` training histories (augmented once), ``head_samples``
   DDIM samples each, fitted by the Gaussian NLL.

Every draw is seeded from ``seed`` (the workflow seed); the same config gives the same file.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from ergorl.errors import ConfigError
from ergorl.prior.data import PriorPairs, build_pairs
from ergorl.prior.model import MotionPrior, PriorArchitecture, PriorSpec

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PriorTraining:
    """``prior`` config keys of the training run (not stored with the model)."""

    epochs: int = 20
    batch_size: int = 512
    lr: float = 1e-3
    weight_decay: float = 1e-4
    rto_episodes: bool = True
    pair_stride: int = 1
    offset_rad: float = 0.05
    jitter_rad: float = 0.005
    head_histories: int = 20000
    head_samples: int = 16
    head_epochs: int = 30


def prior_settings(cfg: Mapping[str, Any]) -> tuple[PriorArchitecture, PriorTraining]:
    """The ``prior`` config section split into the stored architecture and the training run
    (``augment`` and ``head`` flattened); unknown keys fail by name."""
    flat = {k: v for k, v in cfg.items() if k not in ("augment", "head", "eval")}
    flat.update({f"{k}_rad" if not k.endswith("_rad") else k: v for k, v in cfg.get("augment", {}).items()})
    flat.update({f"head_{k}" if k != "sigma_floor_rad" else k: v for k, v in cfg.get("head", {}).items()})
    arch_keys = {f.name for f in fields(PriorArchitecture)}
    train_keys = {f.name for f in fields(PriorTraining)}
    unknown = sorted(set(flat) - arch_keys - train_keys)
    if unknown:
        raise ConfigError(f"prior: unknown keys {unknown} (see config/README.md, 'prior')")
    return (PriorArchitecture(**{k: v for k, v in flat.items() if k in arch_keys}),
            PriorTraining(**{k: v for k, v in flat.items() if k in train_keys}))


def augment(history: torch.Tensor, target: torch.Tensor, settings: PriorTraining,
            generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """A constant joint offset on history and target, jitter on the history (see the module docstring)."""
    offset = settings.offset_rad * torch.randn(len(target), target.shape[1], generator=generator)
    jitter = settings.jitter_rad * torch.randn(history[..., 1:].shape, generator=generator)
    history = history.clone()
    history[..., 1:] += offset[:, None] + jitter
    return history, target + offset


def minibatch_fit(parameters: list[torch.nn.Parameter], n: int, epochs: int, settings: PriorTraining,
                  generator: torch.Generator, desc: str, batch_loss: Callable[[torch.Tensor], torch.Tensor]) -> list[float]:
    """AdamW with cosine decay over shuffled minibatches of ``n`` rows; returns the mean loss per epoch."""
    optimizer = torch.optim.AdamW(parameters, lr=settings.lr, weight_decay=settings.weight_decay)
    batches = max(1, int(np.ceil(n / settings.batch_size)))
    total_steps = epochs * batches
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda step: 0.5 * (1 + np.cos(np.pi * min(step, total_steps) / total_steps)))
    losses = []
    for epoch in tqdm(range(epochs), desc=desc, unit="epoch", mininterval=5.0):
        order = torch.randperm(n, generator=generator)
        total = 0.0
        for b in range(batches):
            idx = order[b * settings.batch_size:(b + 1) * settings.batch_size]
            loss = batch_loss(idx)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            scheduler.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / n)
        log.info("%s: epoch %d / %d, loss %.4f", desc, epoch + 1, epochs, losses[-1])
    return losses


@dataclass(frozen=True)
class PriorInputs:
    """The workflow files the prior is trained from."""

    retarget_index: Path
    rollouts: Path | None  # results/rto/rollouts.parquet (None: references only)
    episodes_dir: Path | None
    root: Path = Path(".")


def training_pairs(inputs: PriorInputs, split: str, history_frames: int, use_rto: bool, stride: int = 1) -> PriorPairs:
    """The pairs of ``split`` from the inputs (every ``stride``-th)."""
    index = pd.read_parquet(inputs.retarget_index)
    rollouts = pd.read_parquet(inputs.rollouts) if use_rto and inputs.rollouts is not None else None
    pairs = build_pairs(index, rollouts, inputs.episodes_dir if use_rto else None, split, history_frames, inputs.root)
    return pairs.subset(np.arange(len(pairs)) % max(stride, 1) == 0) if stride > 1 else pairs


def train_prior(config: Mapping[str, Any], inputs: PriorInputs, out: str | Path) -> dict[str, Any]:
    """Train the prior of ``config['prior']`` (history length ``risk.window_frames``, seed
    ``seed``) and write it to ``out``; returns the training record (also stored in the file)."""
    arch, settings = prior_settings(config["prior"])
    spec = PriorSpec(history_frames=int(config["risk"]["window_frames"]))
    seed = int(config["seed"])
    started = time.perf_counter()
    pairs = training_pairs(inputs, "train", spec.history_frames, settings.rto_episodes, settings.pair_stride)
    history, target = torch.from_numpy(pairs.history), torch.from_numpy(pairs.target)
    torch.manual_seed(seed)
    prior = MotionPrior(spec, arch)
    prior.fit_scaling(history, target)
    generator = torch.Generator().manual_seed(seed)

    def diffusion_batch(idx: torch.Tensor) -> torch.Tensor:
        h, y = augment(history[idx], target[idx], settings, generator)
        return prior.diffusion_loss(h, y, generator)

    diffusion_losses = minibatch_fit(list(prior.denoiser.parameters()), len(pairs), settings.epochs, settings, generator,
                                     "prior: diffusion", diffusion_batch)
    chosen = torch.randperm(len(pairs), generator=generator)[:settings.head_histories]
    head_history, _ = augment(history[chosen], target[chosen], settings, generator)
    prior.eval()
    samples = torch.cat([prior.sample(head_history[i:i + 1024], settings.head_samples, generator)
                         for i in range(0, len(head_history), 1024)])
    prior.train()
    head_losses = minibatch_fit(list(prior.head.parameters()), len(head_history), settings.head_epochs, settings,
                                generator, "prior: Gaussian head",
                                lambda idx: prior.head_loss(head_history[idx], samples[idx]))
    record = {"pairs": len(pairs), "reference_pairs": int((pairs.source == 0).sum()),
              "rto_pairs": int((pairs.source == 1).sum()), "diffusion_loss": diffusion_losses,
              "head_loss": head_losses, "head_histories": len(head_history)}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    prior.eval().save(out, record)  # no wall time in the file: the same config gives the same bytes
    log.info("prior: %d pairs, final diffusion loss %.4f, head NLL %.4f, %.0f s -> %s", len(pairs),
             diffusion_losses[-1], head_losses[-1], time.perf_counter() - started, out)
    return record
