# RL stage: the correction environment's artifacts (observation normalisation; later: policies per method x seed).


rule observation_stats:
    """Per-dimension mean/std of the policy's observation over the training references, and the env spec."""
    input:
        retarget=rules.retarget.output.index,
        subjects=rules.subjects.output.table,
        code=code_inputs("observation_stats"),
    output:
        stats="results/rl/observation_stats.npz",
        spec="results/rl/env_spec.json",
    params:
        config={key: config[key] for key in ("rl", "risk", "safety", "scenes", "seed")},
    log:
        "logs/rl/observation_stats.log",
    threads: 1
    resources:
        mem_mb=3000,
        runtime=5,  # minutes: 11 s on the default config (no benchmark: light rule)
    script:
        "../scripts/observation_stats.py"
