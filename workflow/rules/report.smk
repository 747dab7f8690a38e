# Report stage: figures and tables (Figure 2, the retargeting check, the RTO outcomes and the risk calibration).


rule postures:
    """Representative retargeted postures rendered offscreen (the paper's Figure 2) and a check image."""
    input:
        retarget=rules.retarget.output.index,
        humanoids=rules.humanoids.output.models,
        code=code_inputs("postures"),
    output:
        postures="results/figures/postures.png",
        check="results/figures/retarget_check.png",
    log:
        "logs/report/postures.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,  # minutes: a few seconds on the smoke config (no benchmark: light rule)
    script:
        "../scripts/postures.py"


rule rto_terminations_figure:
    """Outcome shares per category and peak L5/S1 compression of the RTO episodes, NIOSH limits from config."""
    input:
        rollouts=rules.reference_rollouts.output.rollouts,
        code=code_inputs("rto_terminations_figure"),
    output:
        figure="results/figures/rto_terminations.png",
    params:
        safety=config["safety"],
    log:
        "logs/report/rto_terminations_figure.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,  # minutes: a few seconds on the smoke config (no benchmark: light rule)
    script:
        "../scripts/rto_terminations_figure.py"


rule risk_calibration_figure:
    """Teacher calibration and held-out student-vs-teacher agreement (2-D histograms)."""
    input:
        calibration=rules.calibrate_teacher.output.calibration,
        arrays=rules.evaluate_risk.output.arrays,
        code=code_inputs("risk_calibration_figure"),
    output:
        figure="results/figures/risk_calibration.png",
    log:
        "logs/report/risk_calibration_figure.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,  # minutes: a few seconds on the smoke config (no benchmark: light rule)
    script:
        "../scripts/risk_calibration_figure.py"


rule prior_figure:
    """Sampled vs true continuations of held-out clips and the prior's held-out error against its baselines."""
    input:
        arrays=rules.evaluate_prior.output.arrays,
        report=rules.evaluate_prior.output.report,
        code=code_inputs("prior_figure"),
    output:
        figure="results/figures/prior_continuations.png",
    log:
        "logs/report/prior_figure.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,  # minutes: a few seconds (no benchmark: light rule)
    script:
        "../scripts/prior_figure.py"
