# Report stage: figures and tables (Figure 2 and the retargeting check so far).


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
    script:
        "../scripts/postures.py"
