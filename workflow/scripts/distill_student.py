"""Rule distill_student: teacher targets and the risk student."""
from ergorl.jobs import workflow_job
from ergorl.risk.training import distill_student, write_json

with workflow_job(snakemake.log[0], snakemake.threads):
    history = distill_student(teacher_path=snakemake.input.teacher, calibration_path=snakemake.input.calibration,
                              windows_path=snakemake.input.windows, out_path=snakemake.output.student,
                              targets_path=snakemake.output.targets,
                              samples=snakemake.params.teacher["target_samples"], config=snakemake.params.student,
                              seed=snakemake.params.seed)
    write_json(snakemake.output.history, history)
