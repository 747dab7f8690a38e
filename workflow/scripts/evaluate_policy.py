"""Rule evaluate_policy: one method (or RTO) x seed x split, recorded and teacher-scored."""
from pathlib import Path

from ergorl.evaluation.job import EvaluationInputs, EvaluationOutputs, evaluate_policy
from ergorl.jobs import workflow_job
from ergorl.rl.settings import EnvArtifacts

with workflow_job(snakemake.log[0], snakemake.threads):
    i = snakemake.input
    artifacts = EnvArtifacts(Path(i.retarget), Path(i.subjects), Path(i.humanoids), Path(i.stats), Path(i.student))
    inputs = EvaluationInputs(Path(i.initialisations), Path(i.teacher), Path(i.calibration), artifacts,
                              Path(i.model) if i.get("model") else None,
                              Path(i.offsets) if i.get("offsets") else None)
    outputs = EvaluationOutputs(Path(snakemake.output.episodes), Path(snakemake.output.steps),
                                Path(snakemake.output.summary))
    evaluate_policy(snakemake.params.config, snakemake.wildcards.method, int(snakemake.wildcards.seed),
                    snakemake.wildcards.split, inputs, outputs)
