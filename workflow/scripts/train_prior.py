"""Rule train_prior: the motion diffusion prior and its Gaussian head."""
from pathlib import Path

from ergorl.jobs import workflow_job
from ergorl.prior.training import PriorInputs, train_prior

with workflow_job(snakemake.log[0], snakemake.threads):
    inputs = PriorInputs(Path(snakemake.input.retarget), Path(snakemake.input.rollouts), Path(snakemake.params.episodes))
    train_prior(snakemake.params.config, inputs, snakemake.output.prior)
