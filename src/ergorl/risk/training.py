"""Training of the risk teacher, its calibration, and the student's distillation.

* :func:`train_teacher`: DDPM on the training windows. Targets are the rule-based risk (REBA-like
  units) plus fresh Gaussian label noise every epoch (``label_noise_reba``, about one REBA point:
  rater variability, ../shared/reference/ergonomics.md section 5), so the teacher learns a
  distribution, not a point.
* :func:`calibrate_teacher`: ``samples`` raw teacher samples per training window, and a monotone
  map from them to the rule-based intensity u (:meth:`Calibration.fit`: quantile mapping onto
  the noisy labels by default, or isotonic regression on the clean ones).
* :func:`distill_student`: teacher targets (mu, rho) from ``samples`` (S = 8) calibrated samples
  per window, for every window; the student regresses them (MSE) on the training windows.

Every stochastic step is seeded from the config's ``seed``; the same config gives the same files on CPU.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from ergorl.risk.features import FeatureSpec, FeatureSpecMismatch, to_unit
from ergorl.risk.models import (
    Calibration, RiskStudent, Standardiser, StudentNet, TeacherConfig, load_teacher, new_teacher,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TeacherTraining:
    """Config ``risk.teacher`` (training part)."""

    label_noise_reba: float = 1.0
    epochs: int = 200
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4


@dataclass(frozen=True)
class StudentTraining:
    """Config ``risk.student``."""

    hidden: int = 64
    layers: int = 2
    epochs: int = 300
    batch_size: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-5


def load_windows(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of ``windows.npz`` (see ergorl.risk.windows)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no risk windows; run the rule risk_windows first")
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def windows_spec(windows: dict[str, np.ndarray], source: str = "windows.npz") -> FeatureSpec:
    """The feature spec recorded in a loaded ``windows.npz``."""
    if "feature_spec" not in windows:
        raise FeatureSpecMismatch(f"{source}: no feature spec recorded; it was written by an older version: "
                                  "rerun the rule risk_windows")
    return FeatureSpec.from_json(str(windows["feature_spec"]), source)


def _split(windows: dict[str, np.ndarray], name: str) -> np.ndarray:
    mask = windows["split"] == name
    if not mask.any():
        raise ValueError(f"no {name} windows in the risk dataset: the clip split has no {name!r} clips")
    return mask


def _teacher_parts(config: dict[str, Any]) -> tuple[TeacherConfig, TeacherTraining]:
    arch = {k: config[k] for k in ("hidden", "layers", "diffusion_steps", "sampler", "ddim_steps") if k in config}
    train = {k: config[k] for k in ("label_noise_reba", "epochs", "batch_size", "lr", "weight_decay") if k in config}
    return TeacherConfig(**arch), TeacherTraining(**train)


def _cosine_schedule(optimizer: torch.optim.Optimizer, total_steps: int) -> torch.optim.lr_scheduler.LRScheduler:
    return torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: 0.5 * (1 + np.cos(np.pi * min(step, total_steps) / total_steps)))


def _fit(parameters: Iterable[torch.nn.Parameter], n: int, epochs: int, batch_size: int, lr: float,
         weight_decay: float, generator: torch.Generator, desc: str,
         epoch_loss: Callable[[], Callable[[torch.Tensor], torch.Tensor]]) -> list[float]:
    """AdamW with cosine decay over shuffled minibatches of ``n`` rows; ``epoch_loss()`` is
    called once per epoch (after the shuffle) and returns the loss of a batch of row indices.
    Returns the mean loss per epoch."""
    parameters = list(parameters)
    optimizer = torch.optim.AdamW(parameters, lr=lr, weight_decay=weight_decay)
    batches = max(1, int(np.ceil(n / batch_size)))
    scheduler = _cosine_schedule(optimizer, epochs * batches)
    history = []
    for _ in tqdm(range(epochs), desc=desc, unit="epoch", mininterval=5.0):
        order = torch.randperm(n, generator=generator)
        batch_loss = epoch_loss()
        total = 0.0
        for b in range(batches):
            idx = order[b * batch_size:(b + 1) * batch_size]
            loss = batch_loss(idx)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            scheduler.step()
            total += float(loss.detach()) * len(idx)
        history.append(total / n)
    return history


def train_teacher(windows_path: str | Path, out_path: str | Path, config: dict[str, Any], seed: int) -> dict:
    """Train the diffusion teacher on the windows' feature spec (recorded in the file); writes
    ``out_path`` and returns the loss history."""
    arch, train = _teacher_parts(config)
    windows = load_windows(windows_path)
    spec = windows_spec(windows, str(windows_path))
    mask = _split(windows, "train")
    x, y = windows["X"][mask], windows["rule_risk"][mask].astype(np.float32)
    features = Standardiser.fit(x)
    y_mean, y_std = float(y.mean()), float(y.std() + 1e-6)
    teacher = new_teacher(spec, arch, features, y_mean, y_std, seed)
    net = teacher.denoiser.train()
    generator = torch.Generator().manual_seed(seed)
    xt, yt = features(x), torch.from_numpy(y)[:, None]

    def epoch_loss() -> Callable[[torch.Tensor], torch.Tensor]:
        noisy = yt + train.label_noise_reba * torch.randn(yt.shape, generator=generator)  # rater noise, fresh per epoch
        target = (noisy - y_mean) / y_std
        return lambda idx: teacher.loss(xt[idx], target[idx], generator)

    history = _fit(net.parameters(), len(xt), train.epochs, train.batch_size, train.lr, train.weight_decay,
                   generator, "teacher", epoch_loss)
    teacher.denoiser.eval()
    Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    teacher.save(out_path)
    log.info("teacher: %d training windows, %d epochs, final loss %.4f", len(xt), train.epochs, history[-1])
    return {"train_windows": int(len(xt)), "loss": history}


def calibrate_teacher(teacher_path: str | Path, windows_path: str | Path, out_path: str | Path, samples: int,
                      seed: int, n_knots: int = 64, method: str = "quantile", label_noise_reba: float = 1.0
                      ) -> Calibration:
    """Fit and write the monotone calibration on the teacher's training windows: ``samples`` raw
    samples per window against that window's rule target, with the training label noise for
    ``method="quantile"`` (noisy labels are what the teacher samples), clean for ``"isotonic"``."""
    windows = load_windows(windows_path)
    teacher = load_teacher(teacher_path, windows_spec(windows, str(windows_path)), calibration=None)
    mask = _split(windows, "train")
    generator = torch.Generator().manual_seed(seed + 1)
    raw = teacher.sample_raw(windows["X"][mask], samples, generator)
    risk = np.repeat(windows["rule_risk"][mask][:, None], samples, axis=1)
    if method == "quantile":
        noise = np.random.default_rng(seed + 1).normal(0.0, label_noise_reba, risk.shape)
        risk = risk + noise
    calibration = Calibration.fit(raw, to_unit(risk), n_knots, method)
    calibration.save(out_path)
    log.info("calibration: %d pairs, raw %.2f..%.2f -> u %.3f..%.3f", calibration.fitted_on, calibration.raw_knots[0],
             calibration.raw_knots[-1], calibration.u_knots[0], calibration.u_knots[-1])
    return calibration


def teacher_targets(teacher_path: str | Path, calibration_path: str | Path, x: np.ndarray, spec: FeatureSpec,
                    samples: int, seed: int, batch: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Teacher (mu, rho) from ``samples`` calibrated samples per row of ``x`` (features of ``spec``)."""
    teacher = load_teacher(teacher_path, spec, calibration_path)
    generator = torch.Generator().manual_seed(seed)
    mu, rho = [], []
    for start in tqdm(range(0, len(x), batch), desc="teacher targets", unit="batch", mininterval=5.0):
        m, r = teacher.stats(x[start:start + batch], samples, generator)
        mu.append(m)
        rho.append(r)
    return np.concatenate(mu), np.concatenate(rho)


def distill_student(teacher_path: str | Path, calibration_path: str | Path, windows_path: str | Path,
                    out_path: str | Path, targets_path: str | Path, samples: int, config: dict[str, Any],
                    seed: int) -> dict:
    """Teacher targets for every window (written to ``targets_path``) and the student trained on
    the training windows' targets (written to ``out_path``)."""
    settings = StudentTraining(**config)
    windows = load_windows(windows_path)
    spec = windows_spec(windows, str(windows_path))
    mu, rho = teacher_targets(teacher_path, calibration_path, windows["X"], spec, samples, seed + 2)
    np.savez_compressed(targets_path, mu=mu, rho=rho, samples=np.array(samples))
    mask = _split(windows, "train")
    x = windows["X"][mask]
    features = Standardiser.fit(x)
    torch.manual_seed(seed + 3)
    net = StudentNet(x.shape[1], settings.hidden, settings.layers)
    xt = features(x)
    yt = torch.from_numpy(np.stack([mu[mask], rho[mask]], axis=1).astype(np.float32))
    generator = torch.Generator().manual_seed(seed + 4)
    history = _fit(net.parameters(), len(xt), settings.epochs, settings.batch_size, settings.lr,
                   settings.weight_decay, generator, "student",
                   lambda: lambda idx: torch.mean((net(xt[idx]) - yt[idx]) ** 2))
    student = RiskStudent(net, features, settings.hidden, settings.layers, spec)
    student.save(out_path)
    log.info("student: %d training windows, final MSE %.5f", len(xt), history[-1])
    return {"train_windows": int(len(xt)), "loss": history}


def write_json(path: str | Path, payload: dict) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(payload, indent=2))
