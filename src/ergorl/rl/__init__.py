"""RL stage: the residual correction environment (``ergorl/Correction-v0``), its observation,
reward, curriculum and risk shaping, and the methods as config switches."""

from gymnasium.envs.registration import register, registry

ENV_ID = "ergorl/Correction-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="ergorl.rl.build:make_env")
