# Helpers shared by the stage rule files: config checks, input locations and code tracking.
import os
from pathlib import Path

from ergorl.codedeps import package_dependencies
from ergorl.configcheck import check_config

EMBEDDED = "results/data"

# Data paths that exist but are empty, missing BABEL files, a missing overrides TSV, ranges with
# low > high...: refused here, before any job, so no stale result is ever silently reused.
check_config(config)
USE_EMBEDDED_DATA = not config["data"]["amass_root"]
USE_EMBEDDED_SMPL = not config["body_model"]["smpl_dir"]


def code_inputs(script):
    """The package modules ``workflow/scripts/<script>.py`` runs (its ``ergorl`` imports, transitively),
    as paths relative to the working directory: inputs, so editing a module reruns exactly the rules
    that import it, and a moved checkout or a fresh clone sees the same inputs."""
    base = Path(workflow.basedir)
    files = package_dependencies(base / "workflow" / "scripts" / f"{script}.py", base / "src")
    return [os.path.relpath(f) for f in files]


def smpl_dir():
    return f"{EMBEDDED}/body_models/smpl" if USE_EMBEDDED_SMPL else config["body_model"]["smpl_dir"]


SMPL_GENDERS = ("neutral", "male", "female")


def smpl_model_files():
    """The embedded stand-in's pickles (rule outputs), or the configured model folder."""
    return [f"{smpl_dir()}/SMPL_{g.upper()}.pkl" for g in SMPL_GENDERS] if USE_EMBEDDED_SMPL else [smpl_dir()]


def amass_root():
    return f"{EMBEDDED}/amass" if USE_EMBEDDED_DATA else config["data"]["amass_root"]


def babel_dir():
    return f"{EMBEDDED}/babel" if USE_EMBEDDED_DATA else config["data"]["babel_dir"]


def babel_files():
    return [f"{babel_dir()}/{split}.json" for split in config["data"]["splits"]]


def demo_loads():
    """The table of the load carried in each recording: configured, generated (embedded) or none."""
    if config["data"]["demo_loads_tsv"]:
        return config["data"]["demo_loads_tsv"]
    return f"{EMBEDDED}/demo_loads.tsv" if USE_EMBEDDED_DATA else []


def subject_overrides():
    if config["subjects"]["overrides_tsv"]:
        return config["subjects"]["overrides_tsv"]
    return f"{EMBEDDED}/subject_overrides.tsv" if USE_EMBEDDED_DATA else []


def evaluated_model(wildcards):
    """The policy file an evaluation job plays (none for RTO and SO)."""
    if wildcards.method in ("rto", "so"):
        return []
    return f"results/rl/{wildcards.method}/seed_{wildcards.seed}/model.zip"


def evaluations(kind="summary", methods=None, splits=None):
    """The evaluation files of ``kind`` (summary, episodes, steps) of ``methods`` (default: RTO and every
    method) x every seed x ``splits`` (default: evaluation.splits); EVAL_METHODS, SEEDS, SPLITS: the rule files'."""
    methods, splits = methods or EVAL_METHODS, splits or SPLITS
    extension = {"summary": "json", "episodes": "parquet", "steps": "npz"}[kind]
    return expand(f"results/eval/{{method}}/seed_{{seed}}/{{split}}/{kind}.{extension}", method=methods, seed=SEEDS,
                  split=splits)


def table_outputs():
    """Every file of the tables rule, by name: ``<table><_split>_<ext>`` (the val split has no suffix)."""
    outputs = {}
    for split in SPLITS:
        suffix = "" if split == "val" else f"_{split}"
        for name in ("table1", "table2", "table3", "extra", "risk_terms"):  # ergorl.evaluation.tables.TABLE_NAMES
            for ext in ("csv", "md", "tex"):
                path = f"results/tables/{name}{suffix}.{ext}"
                caption = f"../report/{name}.rst"
                outputs[f"{name}{suffix}_{ext}"] = (report(path, caption=caption, category="Evaluation",
                                                           subcategory=f"Tables ({split} split)")
                                                    if ext == "md" else path)
        for name in ("categories", "terminations"):
            outputs[f"{name}{suffix}"] = report(f"results/tables/{name}{suffix}.md", caption=f"../report/{name}.rst",
                                                category="Evaluation", subcategory=f"Tables ({split} split)")
    if "val" in SPLITS:
        outputs["paper_comparison"] = report("results/tables/paper_comparison.md",
                                             caption="../report/paper_comparison.rst", category="Evaluation",
                                             subcategory="Tables (val split)")
    return outputs
