"""Building correction environments from a workflow config and its results.

* :func:`make_env`: one :class:`~ergorl.rl.env.CorrectionEnv` (the ``ergorl/Correction-v0``
  entry point: ``gymnasium.make("ergorl/Correction-v0", method="proposed")``);
* :func:`make_vec_env`: ``n_envs`` of them in a ``DummyVecEnv`` sharing one clip library, wrapped
  in :class:`~ergorl.rl.risk_shaping.RiskShaping` (the student once per vector step), env ``i``
  seeded ``seed + i`` at its first reset.

Artifacts (:class:`EnvArtifacts`, the workflow's layout under ``results/`` by default): the
retarget index and its references, the subject table, the humanoids, the observation statistics
(rule ``observation_stats``) and the risk student (rule ``distill_student``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from stable_baselines3.common.vec_env import DummyVecEnv

from ergorl.configfile import DEFAULT_CONFIG, load_config
from ergorl.errors import ConfigError
from ergorl.risk.features import FeatureSpec
from ergorl.rl.env import CorrectionEnv
from ergorl.rl.library import ClipLibrary
from ergorl.rl.observation import ObservationStats
from ergorl.rl.risk_shaping import RiskScorer, RiskShaping
from ergorl.rl.settings import Curriculum, EnvSettings, Method, RewardSettings, methods_from_config
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings


@dataclass(frozen=True)
class EnvArtifacts:
    """The workflow files an environment is built from."""

    retarget_index: Path
    subjects: Path
    humanoid_dir: Path
    observation_stats: Path
    student: Path

    @classmethod
    def under(cls, results: str | Path = "results") -> "EnvArtifacts":
        r = Path(results)
        return cls(r / "retarget" / "index.parquet", r / "subjects" / "subjects.parquet", r / "humanoids",
                   r / "rl" / "observation_stats.npz", r / "risk" / "student.pt")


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

    @classmethod
    def of(cls, config: Mapping[str, Any]) -> "EnvConfig":
        rl = config["rl"]
        return cls(EnvSettings.from_config(rl["env"], int(config["risk"]["window_frames"])),
                   RewardSettings.from_config(rl["reward"]), Curriculum.from_config(rl["curriculum"]),
                   methods_from_config(rl["methods"]), SafetyLimits.from_config(config["safety"]),
                   SceneSettings.from_config(config["scenes"]), FeatureSpec.from_config(config),
                   int(config["seed"]))

    def method(self, name: str) -> Method:
        if name not in self.methods:
            raise ConfigError(f"method {name!r} is not in rl.methods ({sorted(self.methods)})")
        return self.methods[name]


def _config(config: Mapping[str, Any] | str | Path | None) -> dict[str, Any]:
    if config is None:
        return load_config(DEFAULT_CONFIG)
    if isinstance(config, (str, Path)):
        return load_config(config)
    return dict(config)


def make_library(cfg: EnvConfig, artifacts: EnvArtifacts, split: str | None = None,
                 categories: tuple[str, ...] | None = None) -> ClipLibrary:
    """The clips of ``split`` (default ``rl.env.split``) as a library."""
    return ClipLibrary(artifacts.retarget_index, artifacts.subjects, artifacts.humanoid_dir, cfg.scenes, cfg.seed,
                       split=cfg.env.split if split is None else split, categories=categories)


def make_env(method: str = "proposed", config: Mapping[str, Any] | str | Path | None = None,
             artifacts: EnvArtifacts | None = None, split: str | None = None,
             library: ClipLibrary | None = None, inline_risk: bool = False,
             categories: tuple[str, ...] | None = None, **overrides: Any) -> CorrectionEnv:
    """One environment of ``method`` (an entry of ``rl.methods``) for the config (default
    ``config/config.yaml``) and the artifacts (default ``results/``). ``inline_risk``: the env
    runs the risk student itself (a single env; vector envs use :func:`make_vec_env`).
    ``overrides``: keys of ``rl.env`` replaced for this env (e.g. ``max_start_frame=0``)."""
    cfg = EnvConfig.of(_config(config))
    if overrides:
        cfg = replace(cfg, env=replace(cfg.env, **overrides))
    artifacts = artifacts or EnvArtifacts.under()
    library = library or make_library(cfg, artifacts, split, categories)
    stats = ObservationStats.load(artifacts.observation_stats)
    return CorrectionEnv(library, stats, cfg.env, cfg.reward, cfg.curriculum, cfg.method(method), cfg.limits,
                         risk_spec=cfg.risk_spec, student=artifacts.student, inline_risk=inline_risk)


def make_vec_env(method: str, n_envs: int, seed: int, config: Mapping[str, Any] | str | Path | None = None,
                 artifacts: EnvArtifacts | None = None, split: str | None = None,
                 categories: tuple[str, ...] | None = None, **overrides: Any) -> RiskShaping:
    """``n_envs`` environments of ``method`` in a DummyVecEnv (one shared clip library), seeded
    ``seed + i``, with the batched risk term (:class:`RiskShaping`)."""
    config = _config(config)
    cfg = EnvConfig.of(config)
    artifacts = artifacts or EnvArtifacts.under()
    library = make_library(cfg, artifacts, split, categories)
    venv = DummyVecEnv([lambda: make_env(method, config, artifacts, library=library, **overrides)
                        for _ in range(n_envs)])
    venv.seed(seed)
    scorer = RiskScorer(artifacts.student, cfg.risk_spec, n_envs)
    return RiskShaping(venv, scorer, cfg.method(method), cfg.curriculum)
