# ErgoRL: physics-constrained, individualised RL for ergonomic task-motion correction.
# Stages live in workflow/rules/<stage>.smk; configuration is documented in config/README.md.
from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "config/config.yaml"


validate(config, "workflow/schemas/config.schema.yaml")


include: "workflow/rules/common.smk"
include: "workflow/rules/data.smk"
include: "workflow/rules/body.smk"
include: "workflow/rules/sim.smk"
include: "workflow/rules/risk.smk"
include: "workflow/rules/static_optimisation.smk"
include: "workflow/rules/prior.smk"
include: "workflow/rules/rl.smk"
include: "workflow/rules/eval.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        rules.clips.output.index,
        rules.subjects.output.table,
        rules.retarget.output.index,
        rules.postures.output.postures,
        rules.reference_rollouts.output.summary,
        rules.rto_terminations_figure.output.figure,
        rules.evaluate_risk.output.report,
        rules.risk_calibration_figure.output.figure,
        rules.risk_terms_figure.output.figure,
        rules.static_optimisation.output.summary,
        rules.observation_stats.output.stats,
        rules.evaluate_prior.output.report,
        rules.prior_figure.output.figure,
        policies(),
        rules.tables.output,
        new_worker_table(),
        rules.evaluation_figures.output,
