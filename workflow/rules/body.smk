# Body stage: per-subject descriptors (later: per-subject humanoids).


rule subjects:
    """One row per subject: stature, segment lengths, mass, ROM and strength descriptors."""
    input:
        index=rules.clips.output.index,
        smpl=smpl_model_files(),
        overrides=subject_overrides(),
        code=code_inputs("subjects"),
    output:
        table="results/subjects/subjects.parquet",
        tsv="results/subjects/subjects.tsv",
    params:
        smpl_dir=smpl_dir(),
        overrides=subject_overrides(),  # a switched or removed overrides file reruns the table
    log:
        "logs/body/subjects.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,  # minutes: a few seconds on the smoke config (no benchmark: light rule)
    script:
        "../scripts/subjects.py"


rule humanoids:
    """Per-subject 28-DoF MuJoCo humanoids (results/humanoids/<subject_id>.xml)."""
    input:
        subjects=rules.subjects.output.table,
        code=code_inputs("humanoids"),
    output:
        models=directory("results/humanoids"),
    params:
        humanoid={k: v for k, v in config["humanoid"].items() if k != "balance_feedback"},  # the body, not the controller
    log:
        "logs/body/humanoids.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,  # minutes: a few seconds on the smoke config (no benchmark: light rule)
    script:
        "../scripts/humanoids.py"


rule retarget:
    """Offline constrained IK (mink) of every clip onto its subject's humanoid."""
    input:
        clips=rules.clips.output.index,
        subjects=rules.subjects.output.table,
        humanoids=rules.humanoids.output.models,
        code=code_inputs("retarget"),
    output:
        index="results/retarget/index.parquet",
        skipped="results/retarget/skipped.tsv",
        data=directory("results/retarget/data"),
    log:
        "logs/body/retarget.log",
    benchmark:
        "benchmarks/body/retarget.tsv"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=15,  # minutes: 3x the 210 s of benchmarks/body/retarget.tsv (default config, a loaded 2-core machine), at least 5
    script:
        "../scripts/retarget.py"
