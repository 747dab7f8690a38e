"""Training one policy (one method x seed) as a resumable job: rule ``train_policy``.

The algorithm is :class:`~ergorl.rl.kl_ppo.PriorKLPPO` (SB3 PPO + the method's ``kl_beta`` x KL
to the prior: with ``rl.train.prior: diffusion`` the motion prior's Gaussian head in u,
:class:`~ergorl.rl.prior_kl.ActionSpacePrior`; with ``demonstration``, N(0, ``rl.train.prior_std``^2)
in u; with ``product``, the product of the two) on :func:`~ergorl.rl.build.make_vec_env`'s batched env,
inside ``VecNormalize`` on the reward only (the env normalises its observations; ``clip_reward``
so large that P_term is never clipped away). The curriculum is pushed at every rollout start.

Checkpoints: every ``rl.train.checkpoint_every`` rollouts the model and the VecNormalize
statistics are written (atomically: a temporary file, then a rename) to a checkpoint folder
outside the job's declared outputs, so that Snakemake, which deletes a failed job's outputs, keeps
them. A job killed at any point and started again (``snakemake --rerun-incomplete ...``) loads
the last checkpoint and trains the remaining steps (``reset_num_timesteps=False``: the timestep,
hence the curriculum, continues); the envs are reseeded with the entropy ``(seed, timestep)``
(``SeedSequence((seed, timestep)).spawn(n_envs)``) so a resumed run does not replay its first
episodes. The training log of each segment is a CSV and a TensorBoard
event file in the checkpoint folder; at the end the CSVs are joined into ``progress.csv``, the
event files moved into ``tensorboard/`` (``tensorboard --logdir results/rl``), and the checkpoint
folder is removed.
A resumed run is not bit-identical to an uninterrupted one (SB3 checkpoints hold no RNG state).

The model carries its policy contract (:class:`~ergorl.rl.trained.PolicyContract`: residual
bounds, filter, clips, observation layout, a hash of the observation statistics, the risk feature
spec, the method's switches) in ``model.zip`` and in every checkpoint; a job resumed under another
config than its checkpoint's fails, naming the fields.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import pandas as pd
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from ergorl.errors import ConfigError
from ergorl.rl.build import make_vec_env
from ergorl.rl.callbacks import CurriculumCallback, EpisodeStatsCallback
from ergorl.rl.kl_ppo import PriorKLPPO
from ergorl.rl.policy import anatomical_residual, policy_kwargs, set_initial_residual
from ergorl.rl.prior_kl import load_action_space_prior
from ergorl.rl.observation import ObservationStats
from ergorl.rl.settings import EnvArtifacts, EnvConfig
from ergorl.rl.trained import PolicyContract, check_contract, recorded_contract
from ergorl.rl.warm_start import WARM_STARTS, BehaviourCloning, warm_start
from ergorl.static_optimisation.files import load_offsets

log = logging.getLogger(__name__)

MODEL_FILE, NORMALISER_FILE = "model.zip", "vecnormalize.pkl"
PRIORS = ("diffusion", "product", "demonstration")


@dataclass(frozen=True)
class TrainSettings:
    """``rl.train``: the PPO budget and hyperparameters (the default config's; README, "The gate") and the checkpoints."""

    total_timesteps: int = 300_000
    n_envs: int = 16
    n_steps: int = 512
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 1e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    target_kl: float | None = 0.01
    log_std_init: float = -1.0
    net_arch: tuple[int, ...] = (256, 256)
    frame_features: int = 8
    prior: str = "product"  # "product" (diffusion x demonstration), "diffusion" or "demonstration"
    prior_std: float = 0.37
    prior_u_std_floor: float = 0.05
    prior_samples: int = 16
    initial_residual: tuple[tuple[str, float], ...] = ()  # (anatomical motion, rad): the policy's starting mean
    warm_start: str = "none"  # none | so: behaviour cloning of the static optimisation first (ergorl.rl.warm_start)
    bc: tuple[tuple[str, Any], ...] = ()  # rl.train.bc: the warm start's budget (BehaviourCloning)
    checkpoint_every: int = 5  # rollouts

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "TrainSettings":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"rl.train: unknown keys {unknown}; known: {sorted(known)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()}
        values["initial_residual"] = tuple(sorted(dict(cfg.get("initial_residual") or {}).items()))
        values["bc"] = tuple(sorted(dict(cfg.get("bc") or {}).items()))
        settings = cls(**values)
        BehaviourCloning.from_config(dict(settings.bc))  # unknown keys fail here, by name
        if settings.warm_start not in WARM_STARTS:
            raise ConfigError(f"rl.train.warm_start must be one of {WARM_STARTS}, got {settings.warm_start!r}")
        anatomical_residual(dict(settings.initial_residual))  # unknown motion names fail here, by name
        if settings.prior not in PRIORS:
            raise ConfigError(f"rl.train.prior must be one of {PRIORS}, got {settings.prior!r}")
        if (settings.n_envs * settings.n_steps) % settings.batch_size:
            raise ConfigError(f"rl.train.batch_size {settings.batch_size} must divide n_envs x n_steps "
                              f"= {settings.n_envs * settings.n_steps}")
        return settings


@dataclass(frozen=True)
class PolicyOutputs:
    """What one training job writes (``results/rl/<method>/seed_<seed>/``) and where it checkpoints."""

    model: Path
    normaliser: Path
    progress: Path
    checkpoints: Path  # outside the declared outputs
    tensorboard: Path | None = None  # the event files' folder (None: next to the model)

    @classmethod
    def under(cls, results: str | Path, method: str, seed: int) -> "PolicyOutputs":
        root = Path(results) / "rl"
        folder = root / method / f"seed_{seed}"
        return cls(folder / MODEL_FILE, folder / NORMALISER_FILE, folder / "progress.csv",
                   root / "checkpoints" / method / f"seed_{seed}", folder / "tensorboard")


class CheckpointEveryRollouts(BaseCallback):
    """Writes the model and the reward normaliser every ``every`` rollouts, at a rollout's start
    (after the previous update), atomically; logs the progress."""

    def __init__(self, folder: Path, every: int, total: int) -> None:
        super().__init__()
        self.folder, self.every, self.total = folder, max(every, 1), total
        self._rollouts = 0
        self._clock = time.perf_counter()
        self._steps_at_clock = 0

    def _on_rollout_start(self) -> None:
        if self._rollouts and self._rollouts % self.every == 0:
            save_checkpoint(self.model, self.folder)
            now = time.perf_counter()
            rate = (self.num_timesteps - self._steps_at_clock) / max(now - self._clock, 1e-9)
            self._clock, self._steps_at_clock = now, self.num_timesteps
            log.info("steps %d / %d (%.0f %%, %.0f steps/s); checkpoint written", self.num_timesteps, self.total,
                     100.0 * self.num_timesteps / self.total, rate)
        self._rollouts += 1

    def _on_step(self) -> bool:
        return True


def save_checkpoint(model: PriorKLPPO, folder: Path) -> None:
    """The model and its VecNormalize, each written to a temporary file and renamed into place."""
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / "model.tmp.zip")
    model.get_vec_normalize_env().save(str(folder / "vecnormalize.tmp.pkl"))
    os.replace(folder / "model.tmp.zip", folder / MODEL_FILE)
    os.replace(folder / "vecnormalize.tmp.pkl", folder / NORMALISER_FILE)


def train_policy(config: Mapping[str, Any], method: str, seed: int, outputs: PolicyOutputs,
                 artifacts: EnvArtifacts | None = None, prior_path: str | Path | None = None,
                 static_offsets_path: str | Path | None = None) -> PriorKLPPO:
    """Train (or resume training) ``method`` with ``seed`` to ``rl.train.total_timesteps``;
    ``prior_path``: the motion prior (``results/prior/prior.pt``), needed with ``rl.train.prior: diffusion``;
    ``static_offsets_path``: the static optimisation (``results/so/offsets.npz``), needed with
    ``rl.train.warm_start: so``."""
    settings = TrainSettings.from_config(config["rl"]["train"])
    cfg = EnvConfig.of(config)
    switches = cfg.method(method)
    artifacts = artifacts or EnvArtifacts.under()
    torch.set_num_threads(1)
    prior = None
    if settings.prior != "demonstration":
        if prior_path is None:
            raise ConfigError(f"rl.train.prior is {settings.prior!r} but no motion prior file was given "
                              "(run the train_prior rule, or set rl.train.prior: demonstration)")
        prior = load_action_space_prior(prior_path, artifacts.observation_stats, cfg.env, switches,
                                        settings.prior_u_std_floor, settings.prior_samples, seed,
                                        anchor_std=settings.prior_std if settings.prior == "product" else None)
    contract = PolicyContract.of(cfg.env, switches, ObservationStats.load(artifacts.observation_stats), cfg.risk_spec)
    folder = outputs.checkpoints
    checkpoint = folder / MODEL_FILE
    resumed_at = 0
    if checkpoint.exists() and (folder / NORMALISER_FILE).exists():
        model = PriorKLPPO.load(checkpoint, device="cpu", prior=prior)
        check_contract(recorded_contract(model, checkpoint), contract, checkpoint, method)
        resumed_at = model.num_timesteps
        venv = make_vec_env(method, settings.n_envs, (seed, resumed_at), config, artifacts)
        venv = VecNormalize.load(str(folder / NORMALISER_FILE), venv)
        model.set_env(venv)
        log.info("%s seed %d: resumed from the checkpoint at %d steps (%s)", method, seed, resumed_at, checkpoint)
    else:
        venv = VecNormalize(make_vec_env(method, settings.n_envs, seed, config, artifacts), norm_obs=False,
                            norm_reward=True, clip_reward=1e6, gamma=settings.gamma)
        model = PriorKLPPO(
            "MlpPolicy", venv, kl_beta=switches.kl_beta, prior_std=settings.prior_std, prior=prior,
            n_steps=settings.n_steps,
            batch_size=settings.batch_size, n_epochs=settings.n_epochs, learning_rate=settings.learning_rate,
            gamma=settings.gamma, gae_lambda=settings.gae_lambda, clip_range=settings.clip_range,
            target_kl=settings.target_kl, seed=seed, device="cpu", verbose=0, policy_contract=contract.to_dict(),
            policy_kwargs=policy_kwargs(cfg.env.history_frames, list(settings.net_arch), settings.log_std_init,
                                        settings.frame_features))
        if settings.initial_residual:
            set_initial_residual(model.policy, anatomical_residual(dict(settings.initial_residual)), cfg.env.bounds())
        if settings.warm_start == "so":
            if static_offsets_path is None:
                raise ConfigError("rl.train.warm_start is 'so' but no static optimisation file was given (run the "
                                  "static_optimisation rule, or set rl.train.warm_start: none)")
            warm_start(model, venv.unwrapped, load_offsets(static_offsets_path),
                       BehaviourCloning.from_config(dict(settings.bc)), seed)
        log.info("%s seed %d: training %d steps from scratch (initial residual %s, warm start %s)", method, seed,
                 settings.total_timesteps, dict(settings.initial_residual) or "none: the demonstration",
                 settings.warm_start)
    folder.mkdir(parents=True, exist_ok=True)
    model.set_logger(configure(str(folder / f"segment_{resumed_at:09d}"), ["csv", "tensorboard"]))
    remaining = settings.total_timesteps - model.num_timesteps
    if remaining > 0:
        callbacks = CallbackList([CurriculumCallback(), EpisodeStatsCallback(),
                                  CheckpointEveryRollouts(folder, settings.checkpoint_every, settings.total_timesteps)])
        model.learn(remaining, callback=callbacks, reset_num_timesteps=False)
    outputs.model.parent.mkdir(parents=True, exist_ok=True)
    model.save(outputs.model)
    model.get_vec_normalize_env().save(str(outputs.normaliser))
    model.logger.close()
    _join_progress(folder, outputs.progress)
    _move_event_files(folder, outputs.tensorboard or outputs.model.parent / "tensorboard")
    shutil.rmtree(folder)
    log.info("%s seed %d: %d steps done -> %s", method, seed, model.num_timesteps, outputs.model)
    return model


def _move_event_files(folder: Path, out: Path) -> None:
    """Every segment's TensorBoard event files into ``out`` (one run: TensorBoard merges them by step)."""
    out.mkdir(parents=True, exist_ok=True)
    for event in sorted(folder.glob("segment_*/events.out.tfevents.*")):
        shutil.move(str(event), out / event.name)


def _join_progress(folder: Path, out: Path) -> None:
    """The CSV logs of every training segment, in order, as one table."""
    tables = []
    for segment in sorted(folder.glob("segment_*/progress.csv")):
        try:
            tables.append(pd.read_csv(segment))
        except pd.errors.EmptyDataError:
            continue
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    if "time/total_timesteps" in table:
        table = table.sort_values("time/total_timesteps", kind="stable").drop_duplicates("time/total_timesteps", keep="last")
    table.to_csv(out, index=False)
