"""The policies' warm start: behaviour cloning of the static optimisation before PPO.

``rl.train.warm_start: so`` (README, "Warm start"): before PPO's first update, the training env
plays the static optimisation's offsets (:class:`~ergorl.rl.static_targets.StaticOffsetPolicy`,
``u = artanh(offset / bound)``, through the residual filter) for ``rl.train.bc.steps`` env steps;
each observation is paired with that ``u``, and the policy's mean action is fitted to it by mean squared error (Adam,
``bc.epochs`` passes over the pairs in seeded minibatches; the log std and the value head are
left as they are; the pairs of a held-out tenth of the episodes measure the fit: pairs of one
episode are near-duplicates, so a random tenth of the pairs would measure memorisation). Every method gets the same
warm start; PPO then makes the correction executable and individual (the risk term) or lets it
go (SPO has no risk term, the KL pulls toward the demonstration).

``none`` starts from the demonstration (u = 0 everywhere), as before.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch

from ergorl.errors import ConfigError
from ergorl.rl.static_targets import StaticOffsetPolicy
from ergorl.rl.vec_env import CorrectionVecEnv
from ergorl.static_optimisation.files import StaticOffsets

log = logging.getLogger(__name__)

WARM_STARTS = ("none", "so")
BC_STREAM = 31


@dataclass(frozen=True)
class BehaviourCloning:
    """``rl.train.bc``: the warm start's budget."""

    steps: int = 16384  # env steps of the static optimisation played (all envs together)
    epochs: int = 20
    batch_size: int = 256
    learning_rate: float = 1e-3

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> "BehaviourCloning":
        cfg = dict(cfg or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"rl.train.bc: unknown keys {unknown}; known: {sorted(known)}")
        return cls(**cfg)


@dataclass(frozen=True)
class Demonstrations:
    """Observation and action pairs of the static optimisation played in the training env."""

    obs: np.ndarray  # (n, obs_dim) float32, as the policy sees it
    actions: np.ndarray  # (n, 28) float32 u
    survived_share: float  # episodes that reached their clip's end during the collection
    episodes: np.ndarray | None = None  # (n,) the episode each pair belongs to (held-out pairs: whole episodes)


def collect(venv: CorrectionVecEnv, offsets: StaticOffsets, steps: int) -> Demonstrations:
    """Play ``offsets`` in ``venv`` (the bare batched env) for ``steps`` env steps (module docstring)."""
    policy = StaticOffsetPolicy(venv.batch, offsets, invert_filter=False)  # a smooth target (static_targets)
    obs = venv.reset()
    rows_obs, rows_u, rows_episode = [], [], []
    episode = np.arange(venv.num_envs)  # a running episode number per env
    ended = survived = 0
    for _ in range(max(1, -(-steps // venv.num_envs))):
        u = policy(obs)
        rows_obs.append(obs.copy())
        rows_u.append(u)
        rows_episode.append(episode.copy())
        obs, _, dones, infos = venv.step(u)
        for i in np.flatnonzero(dones):
            ended += 1
            survived += bool(infos[i]["episode_summary"]["survived"])
            episode[i] = venv.num_envs + ended - 1
    return Demonstrations(np.concatenate(rows_obs).astype(np.float32), np.concatenate(rows_u).astype(np.float32),
                          survived / ended if ended else float("nan"), np.concatenate(rows_episode))


def mean_action(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """The SB3 Gaussian policy's mean action (u) for ``obs`` (float32 Box observations: SB3's
    preprocessing is the identity; the actor's own features extractor, shared or not)."""
    features = policy.pi_features_extractor(obs)
    latent = policy.mlp_extractor.forward_actor(features)
    return policy.action_net(latent)


def clone(policy: Any, demonstrations: Demonstrations, settings: BehaviourCloning, seed: int) -> dict[str, float]:
    """Fit ``policy``'s mean action to the demonstrations (module docstring); returns the held-out
    and training mean squared errors (in u) before and after."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), BC_STREAM]))
    n = len(demonstrations.obs)
    episodes = demonstrations.episodes if demonstrations.episodes is not None else np.arange(n)
    unique = np.unique(episodes)
    held_episodes = rng.permutation(unique)[: max(1, len(unique) // 10)] if len(unique) > 1 else unique[:0]
    mask = np.isin(episodes, held_episodes)  # whole episodes held out: a fit that generalises, not memorises
    held, train = np.flatnonzero(mask), np.flatnonzero(~mask)
    if not len(held):
        held = train
    obs = torch.as_tensor(demonstrations.obs)
    target = torch.as_tensor(demonstrations.actions)
    parameters = [p for name, p in policy.named_parameters() if name != "log_std" and not name.startswith("value_net")]
    optimiser = torch.optim.Adam(parameters, lr=settings.learning_rate)

    def error(rows: np.ndarray) -> float:
        with torch.no_grad():
            return float(torch.mean((mean_action(policy, obs[rows]) - target[rows]) ** 2))

    before = error(held)
    policy.set_training_mode(True)
    for _ in range(settings.epochs):
        shuffled = rng.permutation(train)
        for start in range(0, len(shuffled), settings.batch_size):
            rows = shuffled[start:start + settings.batch_size]
            loss = torch.mean((mean_action(policy, obs[rows]) - target[rows]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    policy.set_training_mode(False)
    return {"held_out_mse_before": before, "held_out_mse": error(held), "train_mse": error(train),
            "target_mean_sq": float(torch.mean(target[held] ** 2))}


def warm_start(model: Any, venv: CorrectionVecEnv, offsets: StaticOffsets, settings: BehaviourCloning,
               seed: int) -> dict[str, float]:
    """Collect the static optimisation's demonstrations in ``venv`` and clone them into
    ``model.policy``; returns the fit and the cost (seconds), also logged."""
    t0 = time.perf_counter()
    demonstrations = collect(venv, offsets, settings.steps)
    t_collect = time.perf_counter() - t0
    fit = clone(model.policy, demonstrations, settings, seed)
    report = {**fit, "pairs": int(len(demonstrations.obs)), "survived_share": demonstrations.survived_share,
              "collect_s": round(t_collect, 1), "clone_s": round(time.perf_counter() - t0 - t_collect, 1)}
    log.info("warm start (static optimisation): %d pairs (SO episodes survived %.2f), held-out MSE in u %.4f -> %.4f "
             "(target mean square %.4f); %.0f s collecting, %.0f s cloning", report["pairs"], report["survived_share"],
             fit["held_out_mse_before"], fit["held_out_mse"], fit["target_mean_sq"], report["collect_s"],
             report["clone_s"])
    return report
