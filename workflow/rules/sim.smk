# Simulation stage: the reference-tracking (RTO) executor over all clips and randomised scenes.


rule reference_rollouts:
    """PD tracking of every retargeted clip from reference-state init, in randomised scenes with payload."""
    input:
        retarget=rules.retarget.output.index,
        humanoids=rules.humanoids.output.models,
        code=code_inputs("reference_rollouts"),
    output:
        rollouts="results/rto/rollouts.parquet",
        summary="results/rto/summary.json",
        episodes=directory("results/rto/episodes"),
        failed="results/rto/failed.tsv",
    params:
        scenes=config["scenes"],
        episodes_per_clip=config["rto"]["episodes_per_clip"],
        safety=config["safety"],
        balance=config["humanoid"]["balance_feedback"],
        seed=config["seed"],
    log:
        "logs/sim/reference_rollouts.log",
    benchmark:
        "benchmarks/sim/reference_rollouts.tsv"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=5,  # minutes: 3x the 79 s of benchmarks/sim/reference_rollouts.tsv (default config, a loaded 2-core machine), at least 5
    script:
        "../scripts/reference_rollouts.py"
