"""Loading a trained policy file (``results/rl/<method>/seed_<k>/model.zip``) for inference.

One loader for every reader of a trained policy (the evaluation jobs, ``ergorl correct``, the
measurement scripts): it refuses a damaged or foreign zip by its path, and a policy whose
observation size is not the environment's (another method's layout, another config) by both sizes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ergorl.errors import ConfigError, DataFormatError


def load_trained_policy(model: str | Path | None, method: str, observation_dim: int | None = None) -> Any:
    """The :class:`~ergorl.rl.kl_ppo.PriorKLPPO` in ``model`` on the CPU (no prior attached: enough
    to act, not to train on). ``observation_dim``: the size the env of ``method`` gives, checked
    against the policy's observation space when given."""
    if model is None or not Path(model).is_file():
        raise ConfigError(f"no trained policy for method {method!r} at {model}: run its train_policy job first")
    from ergorl.rl.kl_ppo import PriorKLPPO  # heavy (torch, SB3): only when a policy runs

    try:
        policy = PriorKLPPO.load(model, device="cpu")
    except Exception as exc:  # SB3 raises many kinds for a damaged or foreign zip
        raise DataFormatError(model, f"not a loadable policy ({type(exc).__name__}: {exc})",
                              "retrain it with the workflow's train_policy rule") from exc
    expected = int(np.prod(policy.observation_space.shape))
    if observation_dim is not None and expected != observation_dim:
        raise ConfigError(f"{model}: the policy observes {expected} values but method {method!r} of this config "
                          f"gives {observation_dim}; use the config the policy was trained with (--config)")
    return policy
