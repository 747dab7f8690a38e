"""Rule ``evaluate_prior``: the prior against two baselines on the held-out (val) clips.

Each model predicts the next joint target of held-out pairs (references and RTO episodes of the
val split), in rad:

* **constant velocity**: target = current + (current - previous) hinge angles, with a Gaussian of
  the per-joint residual SD on the training pairs for its likelihood;
* **Gaussian MLP**: an MLP regressor of (mean, log std) on the prior's conditioning, fitted by the
  Gaussian NLL on the training pairs (same epochs and augmentation as the prior);
* **diffusion**: ``eval.samples`` DDIM samples per pair; its point prediction is their mean, its
  likelihood that of the Gaussian moment-matched to the samples (std floored at
  ``sigma_floor_rad``: a sample-based proxy for the NLL);
* **Gaussian head**: the distilled head (what PPO's KL uses), exact Gaussian NLL.

Metrics: RMSE of the point prediction (rad, over joints and pairs), mean NLL per joint (nats),
the share of samples inside the joint ranges (table ranges), and for the RTO pairs alone the same
error (how well the lag between realised state and command is predicted). The arrays of the
figure (autoregressive continuations of a few val clips) go to ``eval_arrays.npz``.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ergorl.prior.data import N_JOINTS, PriorPairs
from ergorl.prior.model import MotionPrior, load_prior
from ergorl.prior.training import PriorInputs, augment, minibatch_fit, prior_settings, training_pairs
from ergorl.nn import mlp
from ergorl.sim.tables import HINGE_QPOS, JOINT_NAMES, REFERENCE_RANGES_DEG, ROOT_Z

log = logging.getLogger(__name__)

FIGURE_JOINTS = ("abdomen_y", "right_knee", "right_shoulder_y")
LOG_2PI = math.log(2 * math.pi)


def gaussian_nll(truth: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> float:
    """Mean NLL per joint (nats) of ``truth`` under independent Gaussians."""
    z = (truth - mean) / std
    return float(torch.mean(0.5 * z ** 2 + torch.log(std) + 0.5 * LOG_2PI))


def rmse(truth: torch.Tensor, prediction: torch.Tensor) -> float:
    return float(torch.sqrt(torch.mean((truth - prediction) ** 2)))


def constant_velocity(history: torch.Tensor) -> torch.Tensor:
    """The constant-velocity next target of histories (B, H, 29)."""
    return 2 * history[:, -1, 1:] - history[:, -2, 1:]


def fit_gaussian_mlp(prior: MotionPrior, pairs: PriorPairs, config: Mapping[str, Any], seed: int) -> torch.nn.Module:
    """The Gaussian MLP baseline on the prior's standardised conditioning (its scaling reused)."""
    arch, settings = prior_settings(config)
    torch.manual_seed(seed)
    net = mlp(prior.cond_mean.numel(), arch.head_hidden, arch.head_layers, 2 * N_JOINTS)
    generator = torch.Generator().manual_seed(seed + 1)
    history, target = torch.from_numpy(pairs.history), torch.from_numpy(pairs.target)

    def batch_loss(idx: torch.Tensor) -> torch.Tensor:
        h, y = augment(history[idx], target[idx], settings, generator)
        mean, std = _mlp_gaussian(net, prior, h)
        return torch.mean(0.5 * ((y - mean) / std) ** 2 + torch.log(std))

    minibatch_fit(list(net.parameters()), len(pairs), settings.epochs, settings, generator, "prior: Gaussian MLP baseline",
                  batch_loss)
    return net.eval()


def _mlp_gaussian(net: torch.nn.Module, prior: MotionPrior, history: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    out = net(prior.features(history))
    mean = prior.to_target(history, out[:, :N_JOINTS])
    return mean, prior.delta_std * torch.exp(out[:, N_JOINTS:].clamp(-12.0, 4.0)) + 1e-6


def in_range_share(samples: torch.Tensor) -> float:
    """Share of sampled joint targets (..., 28) inside the table's joint ranges."""
    lo = torch.tensor([math.radians(REFERENCE_RANGES_DEG[j][0]) for j in JOINT_NAMES])
    hi = torch.tensor([math.radians(REFERENCE_RANGES_DEG[j][1]) for j in JOINT_NAMES])
    return float(((samples >= lo) & (samples <= hi)).float().mean())


def continuations(prior: MotionPrior, qpos_frames: np.ndarray, start: int, steps: int, n_samples: int,
                  generator: torch.Generator) -> np.ndarray:
    """Autoregressive continuations (n_samples, steps, 28) of one clip's frames (T, 29) from
    ``start``: each sampled target becomes the next history frame (the pelvis height follows the clip)."""
    h = prior.spec.history_frames
    padded = np.concatenate([np.repeat(qpos_frames[:1], h - 1, axis=0), qpos_frames], axis=0)
    history = torch.from_numpy(np.repeat(padded[start:start + h][None], n_samples, axis=0).astype(np.float32))
    out = np.zeros((n_samples, steps, N_JOINTS), dtype=np.float32)
    for k in range(steps):
        # one sample per chain: the n_samples chains are the batch
        nxt = prior.sample(history, 1, generator)[:, 0]
        out[:, k] = nxt.numpy()
        frame = torch.cat([torch.full((n_samples, 1), float(padded[min(start + h + k, len(padded) - 1), 0])), nxt], dim=1)
        history = torch.cat([history[:, 1:], frame[:, None]], dim=1)
    return out


def evaluate_prior(config: Mapping[str, Any], inputs: PriorInputs, prior_path: str | Path, out_json: str | Path,
                   out_arrays: str | Path) -> dict[str, Any]:
    """Metrics of the prior and the baselines on the val split (see the module docstring)."""
    cfg = config["prior"]
    eval_cfg = cfg.get("eval", {})
    n_samples, max_pairs = int(eval_cfg.get("samples", 32)), int(eval_cfg.get("max_pairs", 4000))
    seed = int(config["seed"])
    prior = load_prior(prior_path)
    _, settings = prior_settings(cfg)
    h = prior.spec.history_frames
    train = training_pairs(inputs, "train", h, settings.rto_episodes, settings.pair_stride)
    val = training_pairs(inputs, "val", h, settings.rto_episodes)
    generator = torch.Generator().manual_seed(seed + 7)
    pick = torch.randperm(len(val), generator=generator)[:max_pairs].numpy()
    val = val.subset(np.sort(pick))
    history, truth = torch.from_numpy(val.history), torch.from_numpy(val.target)
    train_h, train_y = torch.from_numpy(train.history), torch.from_numpy(train.target)
    cv_std = (train_y - constant_velocity(train_h)).std(0).clamp_min(1e-4)
    baseline = fit_gaussian_mlp(prior, train, cfg, seed)
    rto = torch.from_numpy(val.source == 1)
    with torch.no_grad():
        samples = torch.cat([prior.sample(history[i:i + 512], n_samples, generator) for i in range(0, len(history), 512)])
        mlp_mean, mlp_std = _mlp_gaussian(baseline, prior, history)
        head_mean, head_std = prior.gaussian(history)
    cv = constant_velocity(history)
    diff_mean = samples.mean(1)
    diff_std = torch.sqrt(samples.var(1) + prior.arch.sigma_floor_rad ** 2)
    models = {
        "constant_velocity": (cv, cv_std.expand_as(cv)),
        "gaussian_mlp": (mlp_mean, mlp_std),
        "diffusion": (diff_mean, diff_std),
        "gaussian_head": (head_mean, head_std),
    }
    report: dict[str, Any] = {"val_pairs": len(val), "val_rto_pairs": int(rto.sum()), "samples": n_samples,
                              "ddim_steps": prior.arch.ddim_steps, "models": {}}
    for name, (mean, std) in models.items():
        report["models"][name] = {
            "rmse_rad": rmse(truth, mean), "nll_per_joint": gaussian_nll(truth, mean, std),
            "rmse_rad_rto_pairs": rmse(truth[rto], mean[rto]) if bool(rto.any()) else None,
            "rmse_rad_reference_pairs": rmse(truth[~rto], mean[~rto]) if bool((~rto).any()) else None,
            "mean_std_rad": float(std.mean()),
        }
    report["samples_in_joint_range"] = in_range_share(samples)
    report["truth_in_joint_range"] = in_range_share(truth)
    report["diffusion_beats_constant_velocity"] = (report["models"]["diffusion"]["rmse_rad"]
                                                   < report["models"]["constant_velocity"]["rmse_rad"])
    report["timing"] = _timing(prior, history[:512], n_samples)
    arrays = _figure_arrays(prior, inputs, eval_cfg, generator)
    Path(out_json).parent.mkdir(parents=True, exist_ok=True)
    Path(out_json).write_text(json.dumps(report, indent=2))
    np.savez(out_arrays, **arrays)
    log.info("prior eval: RMSE diffusion %.4f, Gaussian MLP %.4f, constant velocity %.4f rad",
             report["models"]["diffusion"]["rmse_rad"], report["models"]["gaussian_mlp"]["rmse_rad"],
             report["models"]["constant_velocity"]["rmse_rad"])
    return report


def _timing(prior: MotionPrior, history: torch.Tensor, n_samples: int) -> dict[str, float]:
    """Seconds per history of one DDIM sample set and of one head call (single thread, this machine)."""
    import time

    with torch.no_grad():
        t0 = time.perf_counter()
        prior.sample(history, n_samples, torch.Generator().manual_seed(0))
        t1 = time.perf_counter()
        prior.gaussian(history)
        t2 = time.perf_counter()
    return {"diffusion_s_per_history": (t1 - t0) / len(history), "head_s_per_history": (t2 - t1) / len(history)}


def _figure_arrays(prior: MotionPrior, inputs: PriorInputs, eval_cfg: Mapping[str, Any],
                   generator: torch.Generator) -> dict[str, np.ndarray]:
    """Continuations of the first val clip of a few categories, with the truth."""
    import pandas as pd

    index = pd.read_parquet(inputs.retarget_index)
    val = index[index["split"] == "val"].sort_values("clip_id")
    clips = val.groupby("category", sort=True).head(1).head(int(eval_cfg.get("figure_clips", 3)))
    steps, start, n = int(eval_cfg.get("figure_steps", 30)), int(eval_cfg.get("figure_start", 60)), 8
    out: dict[str, np.ndarray] = {"joints": np.array(FIGURE_JOINTS), "clip_ids": clips["clip_id"].to_numpy().astype(str),
                                  "categories": clips["category"].to_numpy().astype(str),
                                  "start": np.array(start), "history_frames": np.array(prior.spec.history_frames)}
    cols = [JOINT_NAMES.index(j) for j in FIGURE_JOINTS]
    truth, sampled = [], []
    for row in clips.itertuples(index=False):
        with np.load(inputs.root / row.path) as npz:
            qpos = np.asarray(npz["qpos"], dtype=np.float32)
        frames = np.concatenate([qpos[:, ROOT_Z:ROOT_Z + 1], qpos[:, HINGE_QPOS]], axis=1)
        s = min(start, len(frames) - steps - 1)
        truth.append(frames[max(0, s - 30):s + steps + 1, 1:][:, cols])
        sampled.append(continuations(prior, frames, s, steps, n, generator)[:, :, cols])
    out["truth"] = np.stack(truth)  # (clips, 30 + 1 + steps, joints): 30 frames of past, the start, then the steps
    out["samples"] = np.stack(sampled)  # (clips, n, steps, joints)
    return out
