"""Building correction environments from a workflow config and its results.

* :func:`make_env`: one :class:`~ergorl.rl.env.CorrectionEnv` (the ``ergorl/Correction-v0``
  entry point: ``gymnasium.make("ergorl/Correction-v0", method="proposed")``), the risk term
  computed in the env;
* :func:`make_vec_env`: ``n_envs`` episodes in one :class:`~ergorl.rl.vec_env.CorrectionVecEnv`
  (observation, reward and the risk student batched over the envs) inside ``VecMonitor`` (SB3's
  episode statistics), env ``i`` seeded with ``numpy.random.SeedSequence(seed).spawn(n_envs)[i]``
  (independent streams across envs and across seeds; :func:`~ergorl.rl.vec_env.env_streams`).

Artifacts (:class:`~ergorl.rl.settings.EnvArtifacts`, the workflow's layout under ``results/`` by
default): the retarget index and its references, the subject table, the humanoids, the
observation statistics (rule ``observation_stats``) and the risk student (rule ``distill_student``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from stable_baselines3.common.vec_env import VecMonitor

from ergorl.configfile import DEFAULT_CONFIG, load_config
from ergorl.rl.env import CorrectionBatch, CorrectionEnv
from ergorl.rl.library import ClipLibrary
from ergorl.rl.observation import ObservationStats
from ergorl.rl.risk_shaping import RiskScorer
from ergorl.rl.settings import EnvArtifacts, EnvConfig, make_library
from ergorl.rl.vec_env import CorrectionVecEnv, SeedLike

ConfigLike = Mapping[str, Any] | str | Path | None


def env_config(config: ConfigLike = None, **overrides: Any) -> EnvConfig:
    """The env records of a config (a mapping, a YAML path, or ``config/config.yaml``);
    ``overrides`` replace keys of ``rl.env``."""
    if config is None or isinstance(config, (str, Path)):
        config = load_config(DEFAULT_CONFIG if config is None else config)
    cfg = EnvConfig.of(config)
    return replace(cfg, env=replace(cfg.env, **overrides)) if overrides else cfg


def make_env(method: str = "proposed", config: ConfigLike = None, artifacts: EnvArtifacts | None = None,
             split: str | None = None, library: ClipLibrary | None = None, risk: bool = True,
             categories: tuple[str, ...] | None = None, **overrides: Any) -> CorrectionEnv:
    """One environment of ``method`` (an entry of ``rl.methods``) for the config and the artifacts
    (default ``results/``); ``risk=False`` leaves the student out (R_risk not computed);
    ``overrides``: keys of ``rl.env`` replaced for this env (e.g. ``max_start_frame=0``)."""
    cfg = env_config(config, **overrides)
    artifacts = artifacts or EnvArtifacts.under()
    library = library or make_library(cfg, artifacts, split, categories)
    return CorrectionEnv(library, ObservationStats.load(artifacts.observation_stats), cfg.env, cfg.reward,
                         cfg.curriculum, cfg.method(method), cfg.limits, risk_spec=cfg.risk_spec,
                         student=artifacts.student if risk else None, balance=cfg.balance)


def make_batch(method: str, n: int, config: ConfigLike = None, artifacts: EnvArtifacts | None = None,
               split: str | None = None, categories: tuple[str, ...] | None = None,
               library: ClipLibrary | None = None, risk: bool = True, **overrides: Any) -> CorrectionBatch:
    """``n`` episode slots of ``method`` stepped in lockstep, with the risk student unless
    ``risk=False`` (evaluation: :func:`ergorl.rl.rollout.run_episodes`)."""
    cfg = env_config(config, **overrides)
    artifacts = artifacts or EnvArtifacts.under()
    library = library or make_library(cfg, artifacts, split, categories)
    return CorrectionBatch(library, ObservationStats.load(artifacts.observation_stats), cfg.env, cfg.reward,
                           cfg.curriculum, cfg.method(method), n, cfg.limits,
                           RiskScorer(artifacts.student, cfg.risk_spec, n) if risk else None, cfg.balance)


def make_vec_env(method: str, n_envs: int, seed: SeedLike, config: ConfigLike = None,
                 artifacts: EnvArtifacts | None = None, split: str | None = None,
                 categories: tuple[str, ...] | None = None, library: ClipLibrary | None = None,
                 monitor: bool = True, **overrides: Any) -> VecMonitor | CorrectionVecEnv:
    """``n_envs`` environments of ``method`` batched in a CorrectionVecEnv with the risk student,
    env ``i`` seeded ``SeedSequence(seed).spawn(n_envs)[i]`` (``seed``: an int, or ints such as
    ``(seed, timestep)``), inside VecMonitor (``monitor=False``: bare)."""
    venv = CorrectionVecEnv(make_batch(method, n_envs, config, artifacts, split, categories, library, **overrides))
    venv.seed(seed)
    return VecMonitor(venv) if monitor else venv
