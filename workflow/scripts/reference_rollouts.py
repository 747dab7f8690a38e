"""Rule reference_rollouts: the RTO baseline's episodes and their summary."""
import pandas as pd

from ergorl.jobs import workflow_job
from ergorl.sim.balance import BalanceSettings
from ergorl.sim.rollouts import RolloutOutputs, run_reference_rollouts
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings

with workflow_job(snakemake.log[0], snakemake.threads):
    run_reference_rollouts(
        retarget_index=pd.read_parquet(snakemake.input.retarget),
        humanoid_dir=snakemake.input.humanoids,
        outputs=RolloutOutputs(rollouts=snakemake.output.rollouts, summary=snakemake.output.summary,
                               episodes_dir=snakemake.output.episodes, failed=snakemake.output.failed),
        scene_settings=SceneSettings.from_config(snakemake.params.scenes),
        limits=SafetyLimits.from_config(snakemake.params.safety),
        per_clip=snakemake.params.episodes_per_clip,
        seed=snakemake.params.seed,
        balance=BalanceSettings.from_config(snakemake.params.balance),
        threads=snakemake.threads,
    )
