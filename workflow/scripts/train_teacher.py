"""Rule train_teacher: the diffusion risk teacher."""
from ergorl.jobs import workflow_job
from ergorl.risk.training import train_teacher, write_json

with workflow_job(snakemake.log[0], snakemake.threads):
    history = train_teacher(windows_path=snakemake.input.windows, out_path=snakemake.output.teacher,
                            config=snakemake.params.teacher, seed=snakemake.params.seed)
    write_json(snakemake.output.history, history)
