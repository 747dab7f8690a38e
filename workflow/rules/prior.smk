# Prior stage: the motion diffusion prior (next joint target | realised history) and its evaluation.


rule train_prior:
    """Conditional DDPM over the next joint target given 32 realised frames, then its distilled Gaussian head."""
    input:
        retarget=rules.retarget.output.index,
        rollouts=rules.reference_rollouts.output.rollouts,
        code=code_inputs("train_prior"),
    output:
        prior="results/prior/prior.pt",
    params:
        config={key: config[key] for key in ("prior", "risk", "seed")},
        episodes=rules.reference_rollouts.output.episodes,
    log:
        "logs/prior/train_prior.log",
    benchmark:
        "benchmarks/prior/train_prior.tsv"
    threads: 1
    resources:
        mem_mb=6000,
        runtime=15,  # minutes: about 3x the default config's run on a loaded 2-core machine (benchmarks/prior/train_prior.tsv)
    script:
        "../scripts/train_prior.py"


rule evaluate_prior:
    """Held-out next-target error and NLL of the prior against constant velocity and a Gaussian MLP."""
    input:
        prior=rules.train_prior.output.prior,
        retarget=rules.retarget.output.index,
        rollouts=rules.reference_rollouts.output.rollouts,
        code=code_inputs("evaluate_prior"),
    output:
        report="results/prior/eval.json",
        arrays="results/prior/eval_arrays.npz",
    params:
        config={key: config[key] for key in ("prior", "risk", "seed")},
        episodes=rules.reference_rollouts.output.episodes,
    log:
        "logs/prior/evaluate_prior.log",
    benchmark:
        "benchmarks/prior/evaluate_prior.tsv"
    threads: 1
    resources:
        mem_mb=6000,
        runtime=15,  # minutes: about 3x the default config's run on a loaded 2-core machine (benchmarks/prior/evaluate_prior.tsv)
    script:
        "../scripts/evaluate_prior.py"
