"""Rule observation_stats: the policy's observation normalisation from the training references."""
from pathlib import Path

from ergorl.jobs import workflow_job
from ergorl.rl.observation import write_observation_stats
from ergorl.rl.settings import EnvArtifacts

with workflow_job(snakemake.log[0], snakemake.threads):
    artifacts = EnvArtifacts(retarget_index=Path(snakemake.input.retarget), subjects=Path(snakemake.input.subjects),
                             humanoid_dir=Path("results/humanoids"),  # not read: no physics in this rule
                             observation_stats=Path(snakemake.output.stats), student=Path("results/risk/student.pt"))
    write_observation_stats(snakemake.params.config, artifacts, snakemake.output.spec)
