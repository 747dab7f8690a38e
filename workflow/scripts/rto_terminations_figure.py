"""Rule rto_terminations_figure: outcomes and peak L5/S1 load of the RTO baseline's episodes."""
from ergorl.jobs import workflow_job
from ergorl.report.rto_terminations import write_rto_terminations

with workflow_job(snakemake.log[0], snakemake.threads):
    write_rto_terminations(snakemake.input.rollouts, snakemake.output.figure, snakemake.params.safety)
