# RL stage: the correction environment's artifacts (observation normalisation) and the policies per method x seed.


rule observation_stats:
    """Per-dimension mean/std of the policy's observation over the training references, and the env spec."""
    input:
        retarget=rules.retarget.output.index,
        subjects=rules.subjects.output.table,
        code=code_inputs("observation_stats"),
    output:
        stats="results/rl/observation_stats.npz",
        spec="results/rl/env_spec.json",
    params:  # the env's config; not rl.train or rl.seeds, so a new training budget keeps the statistics
        config={"rl": {key: config["rl"][key] for key in ("env", "reward", "curriculum", "methods")},
                **{key: config[key] for key in ("risk", "safety", "scenes", "seed")}},
    log:
        "logs/rl/observation_stats.log",
    threads: 1
    resources:
        mem_mb=3000,
        runtime=5,  # minutes: 11 s on the default config (no benchmark: light rule)
    script:
        "../scripts/observation_stats.py"


METHODS = list(config["rl"]["methods"])
SEEDS = list(range(config["rl"]["seeds"]))


def policies(methods=METHODS):
    """The trained policies (model files) of ``methods`` x every seed."""
    return expand("results/rl/{method}/seed_{seed}/model.zip", method=methods, seed=SEEDS)


# minutes per training job: 1230 env steps/s, the slowest rate measured with two jobs on 2 cores (the default
# recipe: 181-216 s for 300k steps, about 1500 steps/s, benchmarks/rl/train_policy/), x3 margin, at least 5
TRAIN_MINUTES = max(5, int(3 * config["rl"]["train"]["total_timesteps"] / 1230 / 60) + 1)


rule train_policy:
    """PPO (+ the method's prior KL) for one method and seed, resumable from its checkpoints."""
    input:
        retarget=rules.retarget.output.index,
        subjects=rules.subjects.output.table,
        humanoids=rules.humanoids.output.models,
        stats=rules.observation_stats.output.stats,
        student=rules.distill_student.output.student,
        prior=rules.train_prior.output.prior if config["rl"]["train"]["prior"] != "demonstration" else [],
        offsets=rules.static_optimisation.output.offsets if config["rl"]["train"]["warm_start"] == "so" else [],
        code=code_inputs("train_policy"),
    output:
        model="results/rl/{method}/seed_{seed}/model.zip",
        normaliser="results/rl/{method}/seed_{seed}/vecnormalize.pkl",
        progress="results/rl/{method}/seed_{seed}/progress.csv",
        tensorboard=directory("results/rl/{method}/seed_{seed}/tensorboard"),
    wildcard_constraints:
        method="|".join(METHODS),
        seed=r"\d+",
    params:
        config={key: config[key] for key in ("rl", "risk", "safety", "scenes", "seed")},
        checkpoints=lambda wildcards: f"results/rl/checkpoints/{wildcards.method}/seed_{wildcards.seed}",
    log:
        "logs/rl/train_policy/{method}_seed_{seed}.log",
    benchmark:
        "benchmarks/rl/train_policy/{method}_seed_{seed}.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=TRAIN_MINUTES,  # from rl.train.total_timesteps (above)
    script:
        "../scripts/train_policy.py"


for _method in METHODS:  # one target per method: `snakemake --cores 2 train_<method>` trains its seeds

    rule:
        name:
            f"train_{_method}"
        input:
            policies([_method]),
