# Report stage: figures and tables (Figure 2, the retargeting check, the RTO outcomes, the risk calibration, the prior,
# Tables 1-4 and the evaluation figures), each registered for `snakemake --report` with a caption (workflow/report/).


rule postures:
    """Representative retargeted postures rendered offscreen (the paper's Figure 2) and a check image."""
    input:
        retarget=rules.retarget.output.index,
        humanoids=rules.humanoids.output.models,
        code=code_inputs("postures"),
    output:
        postures=report("results/figures/postures.png", caption="../report/postures.rst", category="Data and physics"),
        check=report("results/figures/retarget_check.png", caption="../report/retarget_check.rst",
                     category="Data and physics"),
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
        figure=report("results/figures/rto_terminations.png", caption="../report/rto_terminations.rst",
                      category="Data and physics"),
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


rule risk_terms_figure:
    """The fused risk's parts: graded vs exact REBA, terms per category, worker terms per worker."""
    input:
        windows=rules.risk_windows.output.windows,
        code=code_inputs("risk_terms_figure"),
    output:
        figure=report("results/figures/risk_terms.png", caption="../report/risk_terms.rst", category="Risk"),
    log:
        "logs/report/risk_terms_figure.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,  # minutes: a few seconds on the default (no benchmark: light rule)
    script:
        "../scripts/risk_terms_figure.py"


rule risk_calibration_figure:
    """Teacher calibration and held-out student-vs-teacher agreement (2-D histograms)."""
    input:
        calibration=rules.calibrate_teacher.output.calibration,
        arrays=rules.evaluate_risk.output.arrays,
        code=code_inputs("risk_calibration_figure"),
    output:
        figure=report("results/figures/risk_calibration.png", caption="../report/risk_calibration.rst", category="Risk"),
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
        figure=report("results/figures/prior_continuations.png", caption="../report/prior_continuations.rst",
                      category="Motion prior"),
    log:
        "logs/report/prior_figure.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,  # minutes: a few seconds (no benchmark: light rule)
    script:
        "../scripts/prior_figure.py"


rule tables:
    """The paper's Tables 1-3 (mean +- SD across seeds), per-category and termination tables, the paper comparison."""
    input:
        summaries=evaluations("summary"),
        episodes=evaluations("episodes"),
        code=code_inputs("tables"),
    output:
        **table_outputs(),
    params:
        evaluation=EVALUATION,
    log:
        "logs/report/tables.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,  # minutes: seconds (no benchmark: light rule)
    script:
        "../scripts/tables.py"


if HELDOUT:

    rule new_worker_table:
        """Table 4: every method on the workers held out of everything, beside the seen workers' val split (Table 1's)."""
        input:
            summaries=evaluations("summary", splits=["val", NEW_WORKERS]),
            code=code_inputs("new_worker_table"),
        output:
            csv="results/tables/table4_new_workers.csv",
            md=report("results/tables/table4_new_workers.md", caption="../report/table4_new_workers.rst",
                      category="Evaluation", subcategory="Tables (new workers)"),
            tex="results/tables/table4_new_workers.tex",
        params:
            evaluation={key: EVALUATION[key] for key in ("tables", "labels")},
        log:
            "logs/report/new_worker_table.log",
        threads: 1
        resources:
            mem_mb=1000,
            runtime=5,  # minutes: a second (no benchmark: light rule)
        script:
            "../scripts/new_worker_table.py"


def new_worker_table():
    """Table 4's files (none when evaluation.heldout_subjects is off)."""
    return list(rules.new_worker_table.output) if HELDOUT else []


rule evaluation_figures:
    """Risk distributions, method bars, learning curves, a before/after render and its risk timeline."""
    input:
        summaries=evaluations("summary"),
        steps=evaluations("steps", splits=["val"]),
        episodes=evaluations("episodes", splits=["val"]),
        progress=expand("results/rl/{method}/seed_{seed}/progress.csv", method=METHODS, seed=SEEDS),
        humanoids=rules.humanoids.output.models,
        code=code_inputs("evaluation_figures"),
    output:
        risk_distributions=report("results/figures/risk_distributions.png", caption="../report/risk_distributions.rst",
                                  category="Evaluation", subcategory="Figures"),
        method_bars=report("results/figures/method_bars.png", caption="../report/method_bars.rst",
                           category="Evaluation", subcategory="Figures"),
        learning_curves=report("results/figures/learning_curves.png", caption="../report/learning_curves.rst",
                               category="RL", subcategory="Training"),
        before_after=report("results/figures/before_after.png", caption="../report/before_after.rst",
                            category="Evaluation", subcategory="Figures"),
        risk_timeline=report("results/figures/risk_timeline.png", caption="../report/risk_timeline.rst",
                             category="Evaluation", subcategory="Figures"),
    params:
        evaluation=EVALUATION,
        methods=METHODS,
        seeds=SEEDS,
        tail_threshold=config["risk"]["tail_threshold"],
    log:
        "logs/report/evaluation_figures.log",
    threads: 1
    resources:
        mem_mb=3000,
        runtime=5,  # minutes: seconds (no benchmark: light rule)
    script:
        "../scripts/evaluation_figures.py"
