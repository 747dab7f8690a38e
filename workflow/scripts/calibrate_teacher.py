"""Rule calibrate_teacher: monotone calibration of the teacher's raw samples to [0, 1]."""
from ergorl.jobs import workflow_job
from ergorl.risk.training import calibrate_teacher

with workflow_job(snakemake.log[0], snakemake.threads):
    teacher = snakemake.params.teacher
    calibrate_teacher(teacher_path=snakemake.input.teacher, windows_path=snakemake.input.windows,
                      out_path=snakemake.output.calibration, samples=teacher["target_samples"],
                      seed=snakemake.params.seed, n_knots=teacher["calibration_knots"], method=teacher["calibration"],
                      label_noise_reba=teacher["label_noise_reba"])
