# Data stage: the embedded stand-in dataset (only when no external paths are configured)
# and BABEL-selected, 30 Hz, fixed-length clips.

if USE_EMBEDDED_SMPL:

    rule embedded_smpl:
        """Format-faithful SMPL model pickles that smplx.SMPL loads unmodified."""
        input:
            code=code_inputs("embedded_smpl"),
        output:
            models=smpl_model_files(),
        params:
            smpl_dir=smpl_dir(),
            genders=SMPL_GENDERS,
            seed=config["seed"],
        log:
            "logs/data/embedded_smpl.log",
        benchmark:
            "benchmarks/data/embedded_smpl.tsv"
        threads: 1
        resources:
            mem_mb=2000,
            runtime=5,  # minutes: 3x the 2 s of benchmarks/data/embedded_smpl.tsv (default config, a loaded 2-core machine), at least 5
        script:
            "../scripts/embedded_smpl.py"


if USE_EMBEDDED_DATA:

    rule embedded_dataset:
        """Procedural construction-like motions written as AMASS (SMPL+H and SMPL-X) and BABEL files."""
        input:
            smpl=smpl_model_files(),
            code=code_inputs("embedded_dataset"),
        output:
            amass=directory(f"{EMBEDDED}/amass"),
            babel=expand(f"{EMBEDDED}/babel/{{split}}.json", split=["train", "val"]),
            overrides=f"{EMBEDDED}/subject_overrides.tsv",
            manifest=f"{EMBEDDED}/manifest.tsv",
            demo_loads=f"{EMBEDDED}/demo_loads.tsv",
        params:
            smpl_dir=smpl_dir(),
            babel_dir=f"{EMBEDDED}/babel",
            seed=config["seed"],
            embedded=config["embedded"],
        log:
            "logs/data/embedded_dataset.log",
        benchmark:
            "benchmarks/data/embedded_dataset.tsv"
        threads: 1
        resources:
            mem_mb=4000,
            runtime=5,  # minutes: 3x the 93 s of benchmarks/data/embedded_dataset.tsv (default config, a loaded 2-core machine), at least 5
        script:
            "../scripts/embedded_dataset.py"


rule clips:
    """Select BABEL clips of the study's categories, resample to 30 Hz, segment, compute SMPL joints."""
    input:
        amass=amass_root(),
        babel=babel_files(),
        smpl=smpl_model_files(),
        demo_loads=demo_loads(),
        code=code_inputs("clips"),
    output:
        index="results/clips/index.parquet",
        skipped="results/clips/skipped.tsv",
        data=directory("results/clips/data"),
    params:
        # the configured sources themselves: switching datasets reruns this rule and all after it
        amass_root=amass_root(),
        demo_loads=demo_loads(),
        smpl_dir=smpl_dir(),
        babel_dir=babel_dir(),
        splits=config["data"]["splits"],
        clips=config["clips"],
        categories=config["selection"]["categories"],
        # the workers held out of everything (the split new_workers; Table 4)
        heldout={key: config["evaluation"][key] for key in ("heldout_subjects", "heldout_fraction")},
        seed=config["seed"],
    log:
        "logs/data/clips.log",
    benchmark:
        "benchmarks/data/clips.tsv"
    threads: 1
    resources:
        mem_mb=6000,
        runtime=5,  # minutes: 3x the 72 s of benchmarks/data/clips.tsv (default config, a loaded 2-core machine), at least 5
    script:
        "../scripts/clips.py"
