"""Rule distill_student: teacher targets and the risk student."""
from ergorl.jobs import workflow_job
from ergorl.risk.training import distill_student, write_json

with workflow_job(snakemake.log[0], snakemake.threads):
    history = distill_student(snakemake.input.teacher, snakemake.input.calibration, snakemake.input.windows,
                              snakemake.output.student, snakemake.output.targets,
                              snakemake.params.teacher["target_samples"], snakemake.params.student,
                              snakemake.params.seed)
    write_json(snakemake.output.history, history)
