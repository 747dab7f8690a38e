"""Rule calibrate_teacher: monotone calibration of the teacher's raw samples to [0, 1]."""
from ergorl.jobs import workflow_job
from ergorl.risk.training import calibrate_teacher

with workflow_job(snakemake.log[0], snakemake.threads):
    calibrate_teacher(snakemake.input.teacher, snakemake.input.windows, snakemake.output.calibration,
                      snakemake.params.teacher["target_samples"], snakemake.params.seed,
                      snakemake.params.teacher["calibration_knots"], snakemake.params.teacher["calibration"],
                      snakemake.params.teacher["label_noise_reba"])
