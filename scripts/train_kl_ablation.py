"""The KL ablation of README "Training jobs": the proposed method with kl_beta 0, trained like a
workflow job (``train_policy``) into ``results/ablation/rl/proposed_kl0/seed_<seed>/``.

Run outside the workflow because a new entry of ``rl.methods`` changes ``observation_stats``'s
env spec and so every policy's inputs. Usage (after ``make all``)::

    python scripts/train_kl_ablation.py --seed 0 & python scripts/train_kl_ablation.py --seed 1
    python scripts/evaluate_policies.py --ablation results/ablation --out kl.json
"""

from __future__ import annotations

import argparse
import copy
import logging

from ergorl.configfile import load_config
from ergorl.rl.training import PolicyOutputs, train_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", default="config/config.yaml")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    config = copy.deepcopy(load_config(args.config))
    config["rl"]["methods"]["proposed_kl0"] = {**config["rl"]["methods"]["proposed"], "kl_beta": 0.0}
    train_policy(config, "proposed_kl0", args.seed, PolicyOutputs.under("results/ablation", "proposed_kl0", args.seed),
                 prior_path="results/prior/prior.pt")


if __name__ == "__main__":
    main()
