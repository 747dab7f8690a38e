"""Rule risk_calibration_figure: the teacher's calibration and student-vs-teacher agreement."""
from ergorl.jobs import workflow_job
from ergorl.report.risk_calibration import write_risk_calibration

with workflow_job(snakemake.log[0], snakemake.threads):
    write_risk_calibration(snakemake.input.calibration, snakemake.input.arrays, snakemake.output.figure)
