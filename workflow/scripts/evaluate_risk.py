"""Rule evaluate_risk: held-out evaluation of the risk teacher and student."""
from ergorl.jobs import workflow_job
from ergorl.risk.evaluation import evaluate_risk
from ergorl.risk.training import write_json

with workflow_job(snakemake.log[0], snakemake.threads):
    report = evaluate_risk(snakemake.input.teacher, snakemake.input.calibration, snakemake.input.student,
                           snakemake.input.windows, snakemake.input.targets, snakemake.output.arrays,
                           snakemake.params.evaluation["teacher_samples"], snakemake.params.teacher["target_samples"],
                           snakemake.params.evaluation["timing_repeats"], snakemake.params.seed)
    write_json(snakemake.output.report, report)
