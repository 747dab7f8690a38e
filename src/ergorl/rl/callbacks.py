"""SB3 callbacks of the correction env's training."""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback


class CurriculumCallback(BaseCallback):
    """Pushes the reward curriculum at every rollout start (``set_timestep(num_timesteps)`` on the
    training env, found through VecMonitor/VecNormalize), so each rollout is reward-homogeneous
    and a resumed run continues the schedule from its timestep."""

    def _on_rollout_start(self) -> None:
        self.training_env.set_timestep(self.num_timesteps)

    def _on_step(self) -> bool:
        return True


class CriticWarmupCallback(BaseCallback):
    """Holds the actor still (its parameters get no gradient) for the first ``timesteps`` steps,
    so the first policy updates use advantages of a value function fitted to the demonstration's
    own returns instead of an untrained one. Needs an actor that shares no parameters with the
    critic (``share_features_extractor=False``); ``log_std`` is held too."""

    def __init__(self, timesteps: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.timesteps = timesteps

    def _actor_parameters(self):
        policy = self.model.policy
        if getattr(policy, "share_features_extractor", False):
            raise ValueError("CriticWarmupCallback needs policy_kwargs share_features_extractor=False")
        modules = [policy.pi_features_extractor, policy.mlp_extractor.policy_net, policy.action_net]
        return [p for m in modules for p in m.parameters()] + [policy.log_std]

    def _on_rollout_end(self) -> None:
        frozen = self.num_timesteps < self.timesteps
        for parameter in self._actor_parameters():
            parameter.requires_grad_(not frozen)

    def _on_step(self) -> bool:
        return True
