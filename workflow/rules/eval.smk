# Evaluation stage: every method x seed and RTO on fixed randomised initialisations, teacher-scored.

from ergorl.data.workers import NEW_WORKERS, heldout_enabled

EVALUATION = config["evaluation"]
# rto: the zero-residual baseline; so: the static optimisation tracked (static_optimisation.enabled);
# both evaluated per seed on the same episodes as the methods
BASELINES = ["rto", *(["so"] if config["static_optimisation"]["enabled"] else [])]
EVAL_METHODS = [*BASELINES, *METHODS]
SPLITS = list(EVALUATION["splits"])  # the seen workers' splits (Tables 1-3)
# evaluation.heldout_subjects: the workers held out of every training stage are evaluated as the split
# new_workers (their clips' split from the clips rule on), into Table 4 (rule new_worker_table)
HELDOUT = heldout_enabled(EVALUATION)
EVAL_SPLITS = [*SPLITS, NEW_WORKERS] if HELDOUT else SPLITS


rule evaluation_initialisations:
    """The episodes of every seed and split: clip x scene index (layout and payload), the same for every method."""
    input:
        retarget=rules.retarget.output.index,
        code=code_inputs("evaluation_initialisations"),
    output:
        table="results/eval/initialisations.parquet",
    params:
        evaluation={key: EVALUATION[key] for key in ("episodes_per_seed", "splits", "scene_pool")},
        new_workers=HELDOUT,
        seeds=SEEDS,
        seed=config["seed"],
    log:
        "logs/eval/evaluation_initialisations.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,  # minutes: a second (no benchmark: light rule)
    script:
        "../scripts/evaluation_initialisations.py"


# minutes per evaluation job: 18-29 s measured on the default config with two jobs on 2 cores
# (benchmarks/eval/evaluate_policy/); 3x a 1.3 s-per-episode bound, at least 5
# the evaluation keys a job's numbers depend on (the episodes come from the initialisations table;
# the tables' layout, labels and the figure's example do not rerun the jobs)
EVALUATION_JOB_KEYS = ("splits", "teacher_samples", "teacher_stride", "parallel_envs", "high_risk_rho",
                       "deviation_scale_m", "path_scale_m", "goal_tolerance_m", "path_tolerance_m")
EVAL_MINUTES = max(5, int(3 * EVALUATION["episodes_per_seed"] * 1.3 / 60) + 1)


rule evaluate_policy:
    """One method (or RTO) x seed x split: deterministic episodes recorded step by step, windows scored by the teacher."""
    input:
        initialisations=rules.evaluation_initialisations.output.table,
        teacher=rules.train_teacher.output.teacher,
        calibration=rules.calibrate_teacher.output.calibration,
        student=rules.distill_student.output.student,
        stats=rules.observation_stats.output.stats,
        retarget=rules.retarget.output.index,
        subjects=rules.subjects.output.table,
        humanoids=rules.humanoids.output.models,
        model=evaluated_model,
        offsets=lambda wildcards: rules.static_optimisation.output.offsets if wildcards.method == "so" else [],
        code=code_inputs("evaluate_policy"),
    output:
        episodes="results/eval/{method}/seed_{seed}/{split}/episodes.parquet",
        steps="results/eval/{method}/seed_{seed}/{split}/steps.npz",
        summary="results/eval/{method}/seed_{seed}/{split}/summary.json",
    wildcard_constraints:
        method="|".join(EVAL_METHODS),
        seed=r"\d+",
        split="|".join(EVAL_SPLITS),
    params:
        config={**{key: config[key] for key in ("rl", "risk", "safety", "scenes", "seed")},
                "evaluation": {key: EVALUATION[key] for key in EVALUATION_JOB_KEYS}},
    log:
        "logs/eval/evaluate_policy/{method}_seed_{seed}_{split}.log",
    benchmark:
        "benchmarks/eval/evaluate_policy/{method}_seed_{seed}_{split}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=EVAL_MINUTES,  # from evaluation.episodes_per_seed (above)
    script:
        "../scripts/evaluate_policy.py"


for _method in EVAL_METHODS:  # one target per method: `snakemake --cores 2 evaluate_<method>`

    rule:
        name:
            f"evaluate_{_method}"
        input:
            evaluations("summary", [_method], EVAL_SPLITS),
