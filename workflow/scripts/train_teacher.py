"""Rule train_teacher: the diffusion risk teacher."""
from ergorl.jobs import workflow_job
from ergorl.risk.training import train_teacher, write_json

with workflow_job(snakemake.log[0], snakemake.threads):
    history = train_teacher(snakemake.input.windows, snakemake.output.teacher, snakemake.params.teacher,
                            snakemake.params.seed, snakemake.params.tail_threshold)
    write_json(snakemake.output.history, history)
