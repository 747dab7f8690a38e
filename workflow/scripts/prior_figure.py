"""Rule prior_figure: sampled vs true continuations of held-out clips."""
from ergorl.jobs import workflow_job
from ergorl.report.prior_continuations import write_prior_continuations

with workflow_job(snakemake.log[0], snakemake.threads):
    write_prior_continuations(snakemake.input.arrays, snakemake.input.report, snakemake.output.figure)
