"""Training throughput: the project's PPO against a plain SB3 PPO on the same correction env.

Side by side, in one run, each for the same number of env steps (whole rollouts of 8 x 512 with
their updates: 10 epochs, minibatch 256), one torch thread:

* **project**: :class:`~ergorl.rl.vec_env.CorrectionVecEnv` (8 episode slots stepped in lockstep,
  the observation, reward and risk student batched), the history encoder
  (:func:`~ergorl.rl.policy.policy_kwargs`), :class:`~ergorl.rl.kl_ppo.PriorKLPPO` with the
  motion prior's KL (computed once per rollout);
* **plain**: 8 gymnasium :class:`~ergorl.rl.env.CorrectionEnv` in SB3's ``DummyVecEnv`` (one
  observation, reward and student call per env per step), ``PPO("MlpPolicy")`` with [256, 256]
  on the flat observation (the 32-frame history stacked flat, as frame stacking gives it).

Prints env steps/s (collection + updates) of each and their ratio. Usage (after ``make all``)::

    python scripts/bench_ppo.py [--rollouts 3] [--method proposed]
"""

from __future__ import annotations

import argparse
import logging
import time

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from ergorl.configfile import load_config
from ergorl.rl.build import env_config, make_env, make_vec_env
from ergorl.rl.kl_ppo import PriorKLPPO
from ergorl.rl.policy import policy_kwargs
from ergorl.rl.prior_kl import load_action_space_prior
from ergorl.rl.settings import EnvArtifacts, make_library

log = logging.getLogger("bench_ppo")
PPO_KW = {"n_steps": 512, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4, "gamma": 0.99, "gae_lambda": 0.95,
          "clip_range": 0.2, "seed": 0, "device": "cpu", "verbose": 0}


def _rate(model, steps: int) -> float:
    t = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="config/config.yaml")
    parser.add_argument("--method", default="proposed")
    parser.add_argument("--rollouts", type=int, default=3)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    torch.set_num_threads(1)
    config = load_config(args.config)
    cfg = env_config(config)
    artifacts = EnvArtifacts.under()
    library = make_library(cfg, artifacts)
    steps = args.rollouts * 8 * 512

    prior = load_action_space_prior("results/prior/prior.pt", artifacts.observation_stats, cfg.env,
                                    cfg.method(args.method), config["rl"]["train"]["prior_u_std_floor"])
    venv = VecNormalize(make_vec_env(args.method, 8, 0, config, artifacts, library=library), norm_obs=False,
                        clip_reward=1e6)
    project = PriorKLPPO("MlpPolicy", venv, kl_beta=0.2, prior=prior,
                         policy_kwargs=policy_kwargs(cfg.env.history_frames, [256, 256], -2.5), **PPO_KW)
    project_rate = _rate(project, steps)
    log.info("project: %.0f env steps/s", project_rate)

    plain_env = VecNormalize(VecMonitor(DummyVecEnv([lambda: make_env(args.method, config, artifacts, library=library)
                                                     for _ in range(8)])), norm_obs=False, clip_reward=1e6)
    plain_env.seed(0)
    plain = PPO("MlpPolicy", plain_env, policy_kwargs={"net_arch": [256, 256], "log_std_init": -2.5}, **PPO_KW)
    plain_rate = _rate(plain, steps)
    log.info("plain: %.0f env steps/s", plain_rate)
    print(f"env steps/s over {steps} steps (collection + updates), one thread:")
    print(f"  project (batched env, history encoder, PriorKLPPO + prior): {project_rate:7.0f}")
    print(f"  plain SB3 (DummyVecEnv of 8 envs, PPO MlpPolicy, flat obs): {plain_rate:7.0f}")
    print(f"  ratio project / plain: {project_rate / plain_rate:.2f}x")


if __name__ == "__main__":
    main()
