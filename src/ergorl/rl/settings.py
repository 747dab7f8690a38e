"""The RL stage's config (``rl.env``, ``rl.reward``, ``rl.curriculum``, ``rl.methods``) as records
(``rl.train`` is :class:`ergorl.rl.training.TrainSettings`).

Methods are switches, not code branches: a :class:`Method` says whether the risk term is in the
reward, its tail weight ``alpha_tail``, whether the subject descriptors are observed and the
weight ``kl_beta`` of the prior KL in training; the environment and the trainer read only these
fields (``config/README.md`` lists them; a user adds an ablation by
adding an entry to ``rl.methods``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ergorl.errors import ConfigError
from ergorl.risk.features import FeatureSpec
from ergorl.rl.library import ClipLibrary
from ergorl.sim.balance import BalanceSettings
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings
from ergorl.sim.tables import HINGE_DEFS

REWARD_TERMS: tuple[str, ...] = ("task", "risk", "smooth", "energy", "physics")
JOINT_GROUPS: tuple[str, ...] = tuple(dict.fromkeys(h.group for h in HINGE_DEFS))


@dataclass(frozen=True)
class Method:
    """One trained method's switches (an entry of ``rl.methods``)."""

    name: str
    risk: bool = True  # the risk term R_risk is in the reward
    alpha_tail: float = 1.0  # weight of the tail probability rho_hat inside R_risk
    subject: bool = True  # subject descriptors in the observation
    kl_beta: float = 0.02  # weight of KL(pi || prior) in the PPO loss (0 = plain PPO)

    @classmethod
    def from_config(cls, name: str, cfg: Mapping[str, Any]) -> "Method":
        known = {f.name for f in fields(cls)} - {"name"}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"rl.methods.{name}: unknown switches {unknown}; known: {sorted(known)}")
        method = cls(name, **dict(cfg))
        if method.alpha_tail < 0 or method.kl_beta < 0:
            raise ConfigError(f"rl.methods.{name}: alpha_tail and kl_beta must be >= 0, got {method.alpha_tail} "
                              f"and {method.kl_beta}")
        return method


def methods_from_config(cfg: Mapping[str, Mapping[str, Any]]) -> dict[str, Method]:
    """``rl.methods`` as :class:`Method` records, in config order."""
    if not cfg:
        raise ConfigError("rl.methods is empty: declare at least one method (see config/README.md)")
    return {name: Method.from_config(name, switches or {}) for name, switches in cfg.items()}


@dataclass(frozen=True)
class EnvSettings:
    """``rl.env``: observation and action layout of :class:`~ergorl.rl.env.CorrectionEnv`."""

    residual_bound_rad: Mapping[str, float]  # bound_j per joint group (JOINT_GROUPS)
    history_frames: int = 32  # H (= risk.window_frames)
    snippet_offsets: tuple[int, ...] = (1, 2, 4, 8)  # reference frames ahead in the snippet
    phase_tokens: int = 8  # one-hot slots of the stage token (later stages share the last slot)
    action_clip: float = 3.0  # PPO acts on u in [-action_clip, action_clip]; a = bound * tanh(u)
    residual_filter: float = 0.8  # applied residual = f * previous + (1 - f) * new (0 = no filter)
    max_start_frame: int = 0  # training episodes start at a frame uniform in 0..this (0 = frame 0)
    obs_clip: float = 10.0  # normalised observations are clipped to +-this
    split: str = "train"  # the clips training episodes come from

    def __post_init__(self) -> None:
        missing = sorted(set(JOINT_GROUPS) - set(self.residual_bound_rad))
        unknown = sorted(set(self.residual_bound_rad) - set(JOINT_GROUPS))
        if missing or unknown:
            raise ConfigError(f"rl.env.residual_bound_rad needs exactly the joint groups {list(JOINT_GROUPS)}; "
                              f"missing {missing}, unknown {unknown}")
        if any(not 0 < float(v) <= 1.0 for v in self.residual_bound_rad.values()):
            raise ConfigError(f"rl.env.residual_bound_rad values must be in (0, 1] rad, got {dict(self.residual_bound_rad)}")
        if not 0 <= self.residual_filter < 1:
            raise ConfigError(f"rl.env.residual_filter must be in [0, 1), got {self.residual_filter}")
        if not self.snippet_offsets or min(self.snippet_offsets) < 1:
            raise ConfigError(f"rl.env.snippet_offsets must be positive frame offsets, got {list(self.snippet_offsets)}")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], history_frames: int) -> "EnvSettings":
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()}
        return cls(history_frames=history_frames, **values)

    def bounds(self) -> np.ndarray:
        """bound_j (28,) in JOINT_NAMES order."""
        return np.array([float(self.residual_bound_rad[h.group]) for h in HINGE_DEFS])


@dataclass(frozen=True)
class RewardSettings:
    """``rl.reward``: error scales of the normalised terms, the task sub-weights, P_term."""

    terminal_penalty: float = 100.0  # P_term, once on the terminating step
    joint_pose_rad: float = 0.15  # scale sigma of each exp(-(e / sigma)^2) - 1 term
    key_body_m: float = 0.10
    root_m: float = 0.10
    goal_m: float = 0.10
    action_rate_rad: float = 0.02  # change of the applied residual per step
    joint_accel_rad_s2: float = 60.0
    foot_slip_m_s: float = 0.10
    com_margin_m: float = 0.03  # balance: COM margin below this costs (physics term)
    task_parts: Mapping[str, float] = field(default_factory=lambda: {"pose": 1.0, "key_bodies": 1.0, "root": 1.0,
                                                                      "goal": 1.0})
    physics_parts: Mapping[str, float] = field(default_factory=lambda: {"slip": 1.0, "balance": 1.0})
    risk_centre: float = 0.0  # c of R_risk = clip((c - (mu + alpha rho)) / s, +-(1 + alpha)) (ergorl.rl.risk_shaping)
    risk_scale: float = 1.0  # s (c = 0, s = 1: -(mu + alpha rho), the paper's term)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "RewardSettings":
        return cls(**dict(cfg))


@dataclass(frozen=True)
class CurriculumPoint:
    """One schedule point: the weights w_k and the payload scale from global timestep ``step`` on."""

    step: int
    weights: Mapping[str, float]
    payload_scale: float = 1.0


@dataclass(frozen=True)
class Curriculum:
    """``rl.curriculum``: points of a piecewise-linear schedule (see :mod:`ergorl.rl.curriculum`)."""

    points: tuple[CurriculumPoint, ...]

    @classmethod
    def from_config(cls, cfg: list[Mapping[str, Any]]) -> "Curriculum":
        points = []
        for i, entry in enumerate(cfg):
            entry = dict(entry)
            step = int(entry.pop("step"))
            scale = float(entry.pop("payload_scale", 1.0))
            unknown = sorted(set(entry) - set(REWARD_TERMS))
            if unknown:
                raise ConfigError(f"rl.curriculum[{i}]: unknown keys {unknown}; a point has step, payload_scale and "
                                  f"the weights {list(REWARD_TERMS)}")
            points.append(CurriculumPoint(step, {k: float(entry.get(k, 0.0)) for k in REWARD_TERMS}, scale))
        if not points:
            raise ConfigError("rl.curriculum needs at least one point")
        if any(b.step <= a.step for a, b in zip(points, points[1:])):
            raise ConfigError(f"rl.curriculum steps must increase, got {[p.step for p in points]}")
        if any(w < 0 for p in points for w in p.weights.values()):
            raise ConfigError("rl.curriculum weights must be >= 0")
        return cls(tuple(points))


@dataclass(frozen=True)
class EnvArtifacts:
    """The workflow files an environment is built from."""

    retarget_index: Path
    subjects: Path
    humanoid_dir: Path
    observation_stats: Path
    student: Path
    root: Path = Path(".")  # the workflow directory (the retarget index's paths are relative to it)

    @classmethod
    def under(cls, root: str | Path = ".") -> "EnvArtifacts":
        """The workflow's layout in the workflow directory ``root`` (``root/results/...``)."""
        root = Path(root)
        r = root / "results"
        return cls(r / "retarget" / "index.parquet", r / "subjects" / "subjects.parquet", r / "humanoids",
                   r / "rl" / "observation_stats.npz", r / "risk" / "student.pt", root)


@dataclass(frozen=True)
class EnvConfig:
    """The records of a workflow config that an environment needs."""

    env: EnvSettings
    reward: RewardSettings
    curriculum: Curriculum
    methods: Mapping[str, Method]
    limits: SafetyLimits
    scenes: SceneSettings
    risk_spec: FeatureSpec
    seed: int
    balance: BalanceSettings = BalanceSettings()  # humanoid.balance_feedback

    @classmethod
    def of(cls, config: Mapping[str, Any]) -> "EnvConfig":
        rl = config["rl"]
        return cls(EnvSettings.from_config(rl["env"], int(config["risk"]["window_frames"])),
                   RewardSettings.from_config(rl["reward"]), Curriculum.from_config(rl["curriculum"]),
                   methods_from_config(rl["methods"]), SafetyLimits.from_config(config["safety"]),
                   SceneSettings.from_config(config["scenes"]), FeatureSpec.from_config(config),
                   int(config["seed"]), BalanceSettings.from_config(config.get("humanoid", {}).get("balance_feedback")))

    def method(self, name: str) -> Method:
        if name not in self.methods:
            raise ConfigError(f"method {name!r} is not in rl.methods ({sorted(self.methods)})")
        return self.methods[name]


def make_library(cfg: EnvConfig, artifacts: EnvArtifacts, split: str | None = None,
                 categories: tuple[str, ...] | None = None) -> ClipLibrary:
    """The clips of ``split`` (default ``rl.env.split``) as a library."""
    return ClipLibrary(artifacts.retarget_index, artifacts.subjects, artifacts.humanoid_dir, cfg.scenes, cfg.seed,
                       split=cfg.env.split if split is None else split, categories=categories, root=artifacts.root)
