"""Rule evaluate_prior: the prior against constant velocity and a Gaussian MLP on the val clips."""
from pathlib import Path

from ergorl.jobs import workflow_job
from ergorl.prior.evaluation import evaluate_prior
from ergorl.prior.training import PriorInputs

with workflow_job(snakemake.log[0], snakemake.threads):
    inputs = PriorInputs(Path(snakemake.input.retarget), Path(snakemake.input.rollouts), Path(snakemake.params.episodes))
    evaluate_prior(snakemake.params.config, inputs, snakemake.input.prior, snakemake.output.report,
                   snakemake.output.arrays)
