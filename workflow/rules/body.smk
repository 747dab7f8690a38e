# Body stage: per-subject descriptors (later: per-subject humanoids).


rule subjects:
    """One row per subject: stature, segment lengths, mass, ROM and strength descriptors."""
    input:
        index=rules.clips.output.index,
        smpl=smpl_model_files(),
        overrides=subject_overrides(),
        code=package_files("body"),
    output:
        table="results/subjects/subjects.parquet",
        tsv="results/subjects/subjects.tsv",
    params:
        smpl_dir=smpl_dir(),
    log:
        "logs/body/subjects.log",
    threads: 1
    resources:
        mem_mb=2000,
    script:
        "../scripts/subjects.py"
