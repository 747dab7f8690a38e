"""Rule static_optimisation: every clip's lower-risk static offsets and their summary."""
from ergorl.jobs import workflow_job
from ergorl.static_optimisation.stage import static_optimisation

with workflow_job(snakemake.log[0], snakemake.threads):
    static_optimisation(snakemake.params.config, snakemake.input.retarget, snakemake.input.subjects,
                        snakemake.input.humanoids, snakemake.output.offsets, snakemake.output.summary,
                        threads=snakemake.threads)
