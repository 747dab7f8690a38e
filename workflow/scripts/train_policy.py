"""Rule train_policy: one method x seed, resumable from its checkpoint folder."""
from pathlib import Path

from ergorl.jobs import workflow_job
from ergorl.rl.training import PolicyOutputs, train_policy

with workflow_job(snakemake.log[0], snakemake.threads):
    outputs = PolicyOutputs(Path(snakemake.output.model), Path(snakemake.output.normaliser),
                            Path(snakemake.output.progress), Path(snakemake.params.checkpoints),
                            Path(snakemake.output.tensorboard))
    train_policy(snakemake.params.config, snakemake.wildcards.method, int(snakemake.wildcards.seed), outputs,
                 prior_path=snakemake.input.get("prior") or None,
                 static_offsets_path=snakemake.input.get("offsets") or None)
