"""Rule evaluate_risk: held-out evaluation of the risk teacher and student."""
from ergorl.jobs import workflow_job
from ergorl.risk.evaluation import evaluate_risk
from ergorl.risk.training import write_json

with workflow_job(snakemake.log[0], snakemake.threads):
    report = evaluate_risk(
        teacher_path=snakemake.input.teacher, calibration_path=snakemake.input.calibration,
        student_path=snakemake.input.student, windows_path=snakemake.input.windows,
        targets_path=snakemake.input.targets, arrays_path=snakemake.output.arrays,
        eval_samples=snakemake.params.evaluation["teacher_samples"],
        target_samples=snakemake.params.teacher["target_samples"],
        timing_repeats=snakemake.params.evaluation["timing_repeats"], seed=snakemake.params.seed,
    )
    write_json(snakemake.output.report, report)
