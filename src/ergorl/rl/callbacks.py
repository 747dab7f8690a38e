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
