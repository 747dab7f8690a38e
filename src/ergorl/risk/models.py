"""Risk models: the diffusion teacher, its monotone calibration, and the distilled student.

Teacher (:class:`RiskTeacher`): a conditional DDPM (Ho et al. 2020) over one scalar, the risk on
the REBA-like 1..15 scale (standardised), given the window features. Its denoiser
``eps(y_t, t, x)`` is an MLP on ``[y_t, sinusoidal(t), encoder(x)]``; sampling runs the
ancestral DDPM chain (all ``diffusion_steps``, cosine noise schedule) or DDIM with fewer steps.
Raw samples are mapped to the normalised intensity u in [0, 1] by :class:`Calibration`, a
monotone map fitted on the teacher's training set and read through a PCHIP interpolant, so it is
smooth and stays monotone: by default quantile mapping of the raw samples onto the noisy rule
labels, optionally isotonic regression of the rule intensity on raw samples (:meth:`Calibration.fit`).
``sample(x, n)`` returns calibrated samples (batch, n); ``stats(x, n)`` their mean ``mu`` and the
tail probability ``rho = P(u >= tail_threshold)`` (the fraction of samples at or above it).

Student (:class:`RiskStudent`): a small MLP from the same features to ``(mu_hat, rho_hat)``
(sigmoid outputs), trained by MSE on the teacher's targets; ``predict(x)`` takes a whole batch
of environments in one forward call and returns numpy arrays.

Both standardise the features with the training windows' mean and std stored in their files;
inputs are raw feature arrays (``ergorl.risk.features``). Files are plain ``torch.save`` dicts of
tensors and numbers, loaded with ``weights_only=True``; each records the
:class:`~ergorl.risk.features.FeatureSpec` it was trained on, and the loaders refuse a caller's
different spec by the fields that differ.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.interpolate import PchipInterpolator
from torch import nn

from ergorl.nn import cosine_alpha_bar, mlp, timestep_embedding
from ergorl.risk.features import FeatureSpec, FeatureSpecMismatch, to_reba, to_unit

__all__ = ["Calibration", "Denoiser", "RiskStudent", "RiskTeacher", "StudentNet", "TeacherConfig", "cosine_alpha_bar",
           "load_student", "load_teacher", "mlp", "new_teacher", "timestep_embedding"]

Y0_CLIP = 6.0  # samplers clip the clean-target estimate to +-6 SD of the standardised risk (1/sqrt(a_bar) amplifies eps errors)


# ================================================================================ networks


class Denoiser(nn.Module):
    """eps_theta(y_t, t, x) for a scalar y."""

    def __init__(self, n_features: int, hidden: int, layers: int, time_dim: int = 32) -> None:
        super().__init__()
        self.time_dim = time_dim
        self.encoder = mlp(n_features, hidden, 1, hidden)
        self.net = mlp(1 + time_dim + hidden, hidden, layers, 1)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder(x)

    def forward(self, y_t: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """``cond`` = :meth:`encode` of the features (computed once per sampling chain)."""
        return self.net(torch.cat([y_t, timestep_embedding(t, self.time_dim), cond], dim=1))


@dataclass(frozen=True)
class TeacherConfig:
    """Architecture and diffusion settings (config ``risk.teacher``, the part stored with the model)."""

    hidden: int = 128
    layers: int = 3
    diffusion_steps: int = 100
    sampler: str = "ddpm"  # "ddpm" (ancestral, every step) or "ddim"
    ddim_steps: int = 20

    def __post_init__(self) -> None:
        if self.sampler not in ("ddpm", "ddim"):
            raise ValueError(f"risk.teacher.sampler must be 'ddpm' or 'ddim', got {self.sampler!r}")
        if not 1 <= self.ddim_steps <= self.diffusion_steps:
            raise ValueError(f"risk.teacher.ddim_steps must be in 1..diffusion_steps, got {self.ddim_steps}")


# ============================================================================= calibration


@dataclass(frozen=True)
class Calibration:
    """Monotone map from raw teacher risk (REBA-like units) to u in [0, 1]: PCHIP through knots."""

    raw_knots: tuple[float, ...]
    u_knots: tuple[float, ...]
    fitted_on: int = 0  # number of (raw sample, target) pairs
    method: str = "quantile"

    def __post_init__(self) -> None:
        raw, u = np.asarray(self.raw_knots), np.asarray(self.u_knots)
        if len(raw) < 2 or len(raw) != len(u) or np.any(np.diff(raw) <= 0) or np.any(np.diff(u) < -1e-12):
            raise ValueError("calibration knots must be >= 2 strictly increasing raw values with non-decreasing u")

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        raw_knots = np.asarray(self.raw_knots)
        x = np.clip(np.asarray(raw, dtype=float), raw_knots[0], raw_knots[-1])
        return np.clip(PchipInterpolator(raw_knots, np.asarray(self.u_knots))(x), 0.0, 1.0)

    @classmethod
    def fit(cls, raw: np.ndarray, target_u: np.ndarray, n_knots: int = 64, method: str = "quantile") -> "Calibration":
        """A monotone map from ``raw`` samples to targets in [0, 1], read at ``n_knots``
        quantiles of ``raw``.

        ``"quantile"``: quantile mapping, the raw samples' distribution onto the targets'
        (``target_u`` then holds noisy labels: rule risk plus rater noise, i.e. what the teacher
        was trained to sample); it keeps the teacher's spread, so tail probabilities are not
        shrunk. ``"isotonic"``: isotonic regression of ``target_u`` on ``raw``, i.e. E[target | raw]
        (with clean targets); it pulls samples towards the window's mean and so lowers rho.
        """
        raw, target_u = np.asarray(raw, dtype=float).ravel(), np.clip(np.asarray(target_u, dtype=float).ravel(), 0, 1)
        if raw.size < 2 or np.ptp(raw) <= 0:
            raise ValueError("cannot calibrate: the teacher's raw samples are all equal (did training fail?)")
        levels = np.linspace(0.0, 1.0, n_knots)
        knots = np.quantile(raw, levels)
        if method == "quantile":
            values = np.quantile(target_u, levels)
        elif method == "isotonic":
            from sklearn.isotonic import IsotonicRegression

            iso = IsotonicRegression(y_min=0.0, y_max=1.0, increasing=True, out_of_bounds="clip").fit(raw, target_u)
            values = iso.predict(knots)
        else:
            raise ValueError(f"calibration method must be 'quantile' or 'isotonic', got {method!r}")
        knots, first = np.unique(knots, return_index=True)  # strictly increasing raw knots
        values = np.maximum.accumulate(np.asarray(values)[first])
        return cls(tuple(knots.tolist()), tuple(values.tolist()), len(raw), method)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(asdict(self), indent=2))

    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        data = json.loads(Path(path).read_text())
        return cls(tuple(data["raw_knots"]), tuple(data["u_knots"]), int(data.get("fitted_on", 0)),
                   str(data.get("method", "quantile")))


# ================================================================================= teacher


class Standardiser:
    """Feature standardisation with stored mean and std (std floored for constant features)."""

    def __init__(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.where(np.asarray(std) > 1e-6, std, 1.0).astype(np.float32)

    @classmethod
    def fit(cls, x: np.ndarray) -> "Standardiser":
        return cls(x.mean(0), x.std(0))

    def __call__(self, x: np.ndarray) -> torch.Tensor:
        x = np.asarray(x, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != len(self.mean):
            raise ValueError(f"features must be (batch, {len(self.mean)}), got {x.shape}")
        return torch.from_numpy((x - self.mean) / self.std)


class RiskTeacher:
    """The diffusion teacher with its feature/target scaling and (optionally) its calibration."""

    def __init__(self, denoiser: Denoiser, config: TeacherConfig, features: Standardiser, y_mean: float,
                 y_std: float, spec: FeatureSpec, calibration: Calibration | None = None) -> None:
        _check_width(features, spec)
        self.denoiser = denoiser.eval()
        self.config = config
        self.features = features
        self.spec = spec
        self.y_mean, self.y_std = float(y_mean), float(y_std)
        self.calibration = calibration
        alpha_bar = cosine_alpha_bar(config.diffusion_steps)
        self.alpha_bar = torch.tensor(alpha_bar, dtype=torch.float32)
        self.betas = torch.tensor(1 - alpha_bar / np.r_[1.0, alpha_bar[:-1]], dtype=torch.float32)

    # -------------------------------------------------------------------------------- sampling

    @torch.inference_mode()
    def sample_raw(self, x: np.ndarray, n_samples: int, generator: torch.Generator | None = None) -> np.ndarray:
        """Uncalibrated samples in REBA-like units, (batch, n_samples)."""
        xt = self.features(x)
        batch = len(xt)
        cond = self.denoiser.encode(xt).repeat_interleave(n_samples, dim=0)
        y = torch.randn(batch * n_samples, 1, generator=generator)
        steps = self.config.diffusion_steps
        if self.config.sampler == "ddpm":  # ancestral steps through the posterior q(y_{t-1} | y_t, y0_hat)
            for t in range(steps - 1, -1, -1):
                tt = torch.full((len(y),), t, dtype=torch.long)
                eps = self.denoiser(y, tt, cond)
                a_bar, beta = self.alpha_bar[t], self.betas[t]
                y0 = ((y - torch.sqrt(1 - a_bar) * eps) / torch.sqrt(a_bar)).clamp(-Y0_CLIP, Y0_CLIP)
                if t == 0:
                    y = y0
                    break
                a_prev = self.alpha_bar[t - 1]
                mean = (torch.sqrt(a_prev) * beta * y0 + torch.sqrt(1 - beta) * (1 - a_prev) * y) / (1 - a_bar)
                var = beta * (1 - a_prev) / (1 - a_bar)
                y = mean + torch.sqrt(var) * torch.randn(y.shape, generator=generator)
        else:  # deterministic DDIM (eta = 0) on an evenly spaced sub-sequence
            ts = np.linspace(steps - 1, 0, self.config.ddim_steps).round().astype(int)
            for i, t in enumerate(ts):
                tt = torch.full((len(y),), int(t), dtype=torch.long)
                eps = self.denoiser(y, tt, cond)
                a_bar = self.alpha_bar[t]
                y0 = ((y - torch.sqrt(1 - a_bar) * eps) / torch.sqrt(a_bar)).clamp(-Y0_CLIP, Y0_CLIP)
                eps = (y - torch.sqrt(a_bar) * y0) / torch.sqrt(1 - a_bar)  # consistent with the clipped y0
                a_prev = self.alpha_bar[ts[i + 1]] if i + 1 < len(ts) else torch.tensor(1.0)
                y = torch.sqrt(a_prev) * y0 + torch.sqrt(1 - a_prev) * eps
        raw = y.reshape(batch, n_samples).numpy().astype(float)
        return raw * self.y_std + self.y_mean

    def calibrate(self, raw: np.ndarray) -> np.ndarray:
        """Raw REBA-like values -> u in [0, 1] (the fitted calibration, else the linear scale)."""
        return self.calibration(raw) if self.calibration is not None else to_unit(raw)

    def sample(self, x: np.ndarray, n_samples: int, generator: torch.Generator | None = None) -> np.ndarray:
        """Calibrated samples u in [0, 1], (batch, n_samples)."""
        return self.calibrate(self.sample_raw(x, n_samples, generator))

    def stats(self, x: np.ndarray, n_samples: int = 8, generator: torch.Generator | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """(mu, rho): mean of the calibrated samples and the fraction at or above the tail threshold."""
        u = self.sample(x, n_samples, generator)
        return u.mean(1), (u >= self.spec.tail_threshold).mean(1)

    @property
    def tail_threshold(self) -> float:
        return self.spec.tail_threshold

    @staticmethod
    def reba_scale(u: np.ndarray) -> np.ndarray:
        """u -> the 1..15 REBA-like scale of the paper's tables."""
        return to_reba(u)

    # ------------------------------------------------------------------------------ training loss

    def loss(self, x: torch.Tensor, y: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """DDPM epsilon-prediction loss for standardised features ``x`` and standardised targets ``y`` (B, 1)."""
        t = torch.randint(0, self.config.diffusion_steps, (len(y),), generator=generator)
        noise = torch.randn(y.shape, generator=generator)
        a_bar = self.alpha_bar[t][:, None]
        y_t = torch.sqrt(a_bar) * y + torch.sqrt(1 - a_bar) * noise
        eps = self.denoiser(y_t, t, self.denoiser.encode(x))
        return torch.mean((eps - noise) ** 2)

    # ------------------------------------------------------------------------------------ files

    def save(self, path: str | Path) -> None:
        torch.save({"kind": "risk_teacher", "state_dict": self.denoiser.state_dict(), "config": asdict(self.config),
                    "n_features": len(self.features.mean), "x_mean": torch.from_numpy(self.features.mean),
                    "x_std": torch.from_numpy(self.features.std), "y_mean": self.y_mean, "y_std": self.y_std,
                    "feature_spec": self.spec.to_dict()}, path)


def new_teacher(spec: FeatureSpec, config: TeacherConfig, features: Standardiser, y_mean: float, y_std: float,
                seed: int) -> RiskTeacher:
    """An untrained teacher for features of ``spec`` (weights seeded by ``seed``)."""
    torch.manual_seed(seed)
    return RiskTeacher(Denoiser(len(spec.feature_names), config.hidden, config.layers), config, features, y_mean, y_std,
                       spec)


def _check_width(features: Standardiser, spec: FeatureSpec) -> None:
    if len(features.mean) != len(spec.feature_names):
        raise ValueError(f"standardiser of {len(features.mean)} features for a spec of {len(spec.feature_names)}")


def _recorded_spec(blob: dict[str, Any], path: str | Path, expected: FeatureSpec | None) -> FeatureSpec:
    """The spec a model file records, checked against the caller's ``expected`` spec (``None``:
    accept the file's own, e.g. for inspection)."""
    if "feature_spec" not in blob:
        raise FeatureSpecMismatch(f"{path}: no feature spec recorded; it was written by an older version: "
                                  "rerun the risk rules (risk_windows and after)")
    recorded = FeatureSpec.from_dict(blob["feature_spec"], str(path))
    if expected is not None:
        expected.require(recorded, str(path))
    return recorded


def _load(path: str | Path, kind: str) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such {kind.replace('_', ' ')} file; run the workflow's risk rules first")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("kind") != kind:
        raise ValueError(f"{path}: not a {kind.replace('_', ' ')} file (kind {blob.get('kind') if isinstance(blob, dict) else None!r})")
    return blob


def load_teacher(path: str | Path, spec: FeatureSpec | None, calibration: str | Path | None = "auto") -> RiskTeacher:
    """The teacher in ``path``, refused (:class:`~ergorl.risk.features.FeatureSpecMismatch`) when
    it was trained on another feature spec than ``spec`` (``None``: take the file's own).
    ``calibration``: a calibration.json, ``"auto"`` (the one next to ``path`` if present) or
    ``None`` (uncalibrated: the linear REBA scale)."""
    blob = _load(path, "risk_teacher")
    recorded = _recorded_spec(blob, path, spec)
    config = TeacherConfig(**blob["config"])
    denoiser = Denoiser(int(blob["n_features"]), config.hidden, config.layers)
    denoiser.load_state_dict(blob["state_dict"])
    if calibration == "auto":
        sibling = Path(path).with_name("calibration.json")
        calibration = sibling if sibling.is_file() else None
    cal = Calibration.load(calibration) if calibration is not None else None
    return RiskTeacher(denoiser, config, Standardiser(blob["x_mean"].numpy(), blob["x_std"].numpy()),
                       blob["y_mean"], blob["y_std"], recorded, cal)


# ================================================================================= student


class StudentNet(nn.Module):
    def __init__(self, n_features: int, hidden: int, layers: int) -> None:
        super().__init__()
        self.body = mlp(n_features, hidden, layers, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.body(x))


class RiskStudent:
    """(mu_hat, rho_hat) from window features, one forward call per batch of environments."""

    def __init__(self, net: StudentNet, features: Standardiser, hidden: int, layers: int, spec: FeatureSpec) -> None:
        _check_width(features, spec)
        self.net = net.eval()
        self.features = features
        self.spec = spec
        self.hidden, self.layers = hidden, layers

    @torch.inference_mode()
    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mu_hat, rho_hat), each (batch,), for raw features ``x`` (batch, n_features)."""
        out = self.net(self.features(x)).numpy()
        return out[:, 0].astype(float), out[:, 1].astype(float)

    def save(self, path: str | Path) -> None:
        torch.save({"kind": "risk_student", "state_dict": self.net.state_dict(), "hidden": self.hidden,
                    "layers": self.layers, "n_features": len(self.features.mean),
                    "x_mean": torch.from_numpy(self.features.mean), "x_std": torch.from_numpy(self.features.std),
                    "feature_spec": self.spec.to_dict()}, path)


def load_student(path: str | Path, spec: FeatureSpec | None) -> RiskStudent:
    """The student in ``path``, refused (:class:`~ergorl.risk.features.FeatureSpecMismatch`) when
    it was distilled on another feature spec than ``spec`` (``None``: take the file's own)."""
    blob = _load(path, "risk_student")
    recorded = _recorded_spec(blob, path, spec)
    net = StudentNet(int(blob["n_features"]), int(blob["hidden"]), int(blob["layers"]))
    net.load_state_dict(blob["state_dict"])
    return RiskStudent(net, Standardiser(blob["x_mean"].numpy(), blob["x_std"].numpy()), int(blob["hidden"]),
                       int(blob["layers"]), recorded)
