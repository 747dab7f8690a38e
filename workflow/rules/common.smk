# Helpers shared by the stage rule files: input locations and code tracking.
import os
from pathlib import Path

from ergorl.codedeps import package_dependencies

EMBEDDED = "results/data"
EXTERNAL_DATA_KEYS = ("amass_root", "babel_dir")


def _check_data_paths():
    given = [k for k in EXTERNAL_DATA_KEYS if config["data"][k]]
    if len(given) == 1:
        missing = next(k for k in EXTERNAL_DATA_KEYS if k not in given)
        raise ValueError(
            f"config data.{given[0]} is set but data.{missing} is null: give both AMASS and BABEL "
            "paths for real data, or leave both null for the embedded stand-in"
        )
    for key in given:
        if not Path(config["data"][key]).is_dir():
            raise ValueError(f"config data.{key}: {config['data'][key]} is not a directory")
    smpl_dir = config["body_model"]["smpl_dir"]
    if smpl_dir and not Path(smpl_dir).is_dir():
        raise ValueError(
            f"config body_model.smpl_dir: {smpl_dir} is not a directory; put SMPL_NEUTRAL.pkl "
            "(and SMPL_MALE.pkl / SMPL_FEMALE.pkl) there or set it to null for the embedded stand-in"
        )


_check_data_paths()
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


def smpl_model_files():
    return [f"{smpl_dir()}/SMPL_{g}.pkl" for g in ("NEUTRAL", "MALE", "FEMALE")] if USE_EMBEDDED_SMPL else [smpl_dir()]


def amass_root():
    return f"{EMBEDDED}/amass" if USE_EMBEDDED_DATA else config["data"]["amass_root"]


def babel_dir():
    return f"{EMBEDDED}/babel" if USE_EMBEDDED_DATA else config["data"]["babel_dir"]


def babel_files():
    return [f"{babel_dir()}/{split}.json" for split in config["data"]["splits"]]


def subject_overrides():
    if config["subjects"]["overrides_tsv"]:
        return config["subjects"]["overrides_tsv"]
    return f"{EMBEDDED}/subject_overrides.tsv" if USE_EMBEDDED_DATA else []
