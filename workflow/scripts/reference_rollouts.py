"""Rule reference_rollouts: the RTO baseline's episodes and their summary."""
from pathlib import Path

import pandas as pd

from ergorl.jobs import workflow_job
from ergorl.sim.rollouts import run_reference_rollouts
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings

with workflow_job(snakemake.log[0], snakemake.threads):
    run_reference_rollouts(
        pd.read_parquet(snakemake.input.retarget), snakemake.input.humanoids, Path(snakemake.output.rollouts).parent,
        SceneSettings.from_config(snakemake.params.scenes), SafetyLimits.from_config(snakemake.params.safety),
        per_clip=snakemake.params.episodes_per_clip, seed=snakemake.params.seed, threads=snakemake.threads,
    )
