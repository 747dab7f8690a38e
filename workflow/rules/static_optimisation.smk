# Static optimisation stage (SO): a lower-risk static version of every clip, the SO baseline's
# targets and the policies' warm start.


rule static_optimisation:
    """Per clip, per keyframe: the lowest fused static risk found with the hands held and the body balanced."""
    input:
        retarget=rules.retarget.output.index,
        subjects=rules.subjects.output.table,
        humanoids=rules.humanoids.output.models,
        code=code_inputs("static_optimisation"),
    output:
        offsets="results/so/offsets.npz",
        summary="results/so/summary.json",
    params:
        config={key: config[key] for key in ("static_optimisation", "risk", "safety", "seed")}
        | {"rl": {"env": {"residual_bound_rad": config["rl"]["env"]["residual_bound_rad"]}}},
    log:
        "logs/so/static_optimisation.log",
    benchmark:
        "benchmarks/so/static_optimisation.tsv"
    threads: 2
    resources:
        mem_mb=3000,
        runtime=20,  # minutes: about 3x the default's 1.7 s per clip x 348 stationary clips on 2 cores
    script:
        "../scripts/static_optimisation.py"
