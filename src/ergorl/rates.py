"""The study's one clock: physics step, control substeps and the control (= clip) rate.

Every stage derives its rate from here: clips are resampled to ``CONTROL_FPS``, retargeted
references and risk windows advance by ``CONTROL_DT_S``, and the humanoid's MJCF takes
``PHYSICS_TIMESTEP_S``. Not a config key: the PD gains and the safety graces are tuned at it.
"""

from __future__ import annotations

PHYSICS_TIMESTEP_S = 1.0 / 120.0  # IsaacGymEnvs HumanoidAMP physics step (reference/humanoid.md section 2)
CONTROL_SUBSTEPS = 4  # physics steps per action
CONTROL_DT_S = PHYSICS_TIMESTEP_S * CONTROL_SUBSTEPS
CONTROL_FPS = 1.0 / CONTROL_DT_S  # 30 Hz: the clip rate, one reference frame per action
