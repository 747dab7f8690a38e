"""Checks the schema cannot express, run by the Snakefile before any job is scheduled.

The JSON schema checks types and single-key ranges. These check what spans keys or touches the
file system: the configured data files exist and are usable (otherwise Snakemake would quietly
reuse earlier results whose inputs are missing), and ranges and sizes agree with each other.
Every problem is collected, so one run names all of them; each message names the key and the fix.
Standard library only: the Snakefile imports this at parse time.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ergorl.errors import ConfigError

SMPL_MODEL_FILE = "SMPL_NEUTRAL.pkl"
AMASS_SUFFIXES = ("_poses.npz", "_stageii.npz")
# Ranges given as [low, high] lists, by their dotted config key.
RANGE_KEYS: tuple[str, ...] = (
    "embedded.duration_s", "embedded.demo_load_kg", "scenes.payload_kg", "scenes.payload_jitter", "scenes.corridor_width_m", "scenes.ceiling_margin_m",
    "scenes.goal_radius_m",
)


def _get(config: Mapping[str, Any], dotted: str) -> Any:
    value: Any = config
    for part in dotted.split("."):
        if not isinstance(value, Mapping) or part not in value:
            return None
        value = value[part]
    return value


def _has_amass_file(root: Path) -> bool:
    return any(path.name.endswith(AMASS_SUFFIXES) for path in root.rglob("*.npz"))


def data_path_problems(config: Mapping[str, Any]) -> list[str]:
    """Problems with ``data.*``, ``body_model.smpl_dir`` and ``subjects.overrides_tsv``."""
    problems: list[str] = []
    data = config.get("data", {})
    amass_root, babel_dir = data.get("amass_root"), data.get("babel_dir")
    if bool(amass_root) != bool(babel_dir):
        given, missing = ("amass_root", "babel_dir") if amass_root else ("babel_dir", "amass_root")
        problems.append(f"data.{given} is set but data.{missing} is null: give both AMASS and BABEL paths "
                        "for real data, or leave both null for the embedded stand-in")
    if amass_root:
        root = Path(amass_root)
        if not root.is_dir():
            problems.append(f"data.amass_root: {root} is not a directory; point it at the folder holding the "
                            "AMASS datasets (e.g. CMU/CMU/...)")
        elif not _has_amass_file(root):
            problems.append(f"data.amass_root: {root} holds no AMASS motion file (*_poses.npz or *_stageii.npz); "
                            "point it at the unpacked AMASS tree")
    if babel_dir:
        folder = Path(babel_dir)
        if not folder.is_dir():
            problems.append(f"data.babel_dir: {folder} is not a directory; point it at babel_v1.0_release")
        else:
            for split in data.get("splits", ["train", "val"]):
                if not (folder / f"{split}.json").is_file():
                    problems.append(f"data.babel_dir: {folder / f'{split}.json'} not found; put BABEL's "
                                    f"{split}.json there or drop {split!r} from data.splits")
    smpl_dir = _get(config, "body_model.smpl_dir")
    if smpl_dir:
        model = Path(smpl_dir) / SMPL_MODEL_FILE
        if not Path(smpl_dir).is_dir() or not model.is_file():
            problems.append(f"body_model.smpl_dir: {model} not found; put SMPL_NEUTRAL.pkl (and SMPL_MALE.pkl / "
                            "SMPL_FEMALE.pkl) from https://smpl.is.tue.mpg.de there, or set it to null for the "
                            "embedded stand-in")
    loads = data.get("demo_loads_tsv")
    if loads and not Path(loads).is_file():
        problems.append(f"data.demo_loads_tsv: {loads} not found; give an existing TSV (columns feat_p, demo_load_kg) "
                        "or null")
    if amass_root and not loads and _get(config, "scenes.payload_mode") == "demo":
        problems.append("scenes.payload_mode: demo needs the load of each recording, and AMASS records none: set "
                        "scenes.payload_mode: range (payloads from scenes.payload_kg) or give data.demo_loads_tsv")
    overrides = _get(config, "subjects.overrides_tsv")
    if overrides and not Path(overrides).is_file():
        problems.append(f"subjects.overrides_tsv: {overrides} not found; give an existing TSV "
                        "(columns subject_id + descriptors to override) or null for none")
    return problems


def consistency_problems(config: Mapping[str, Any]) -> list[str]:
    """Cross-key problems: ranges ``low <= high``, window and sampler sizes."""
    problems: list[str] = []
    for key in RANGE_KEYS:
        value = _get(config, key)
        if value is not None and value[0] > value[1]:
            problems.append(f"{key}: {list(value)} has low > high; write it as [{value[1]}, {value[0]}]")
    window = _get(config, "risk.window_frames")
    steps = _get(config, "risk.windows.episode_steps")
    if window is not None and steps is not None and steps < window:
        problems.append(f"risk.windows.episode_steps ({steps}) < risk.window_frames ({window}): an episode could "
                        f"never fill one window; raise episode_steps to at least {window}")
    clip_frames = _get(config, "clips.clip_frames")
    if window is not None and clip_frames is not None and clip_frames < window:
        problems.append(f"clips.clip_frames ({clip_frames}) < risk.window_frames ({window}): a clip is shorter "
                        "than the policy's history")
    ddim, diffusion = _get(config, "risk.teacher.ddim_steps"), _get(config, "risk.teacher.diffusion_steps")
    if ddim is not None and diffusion is not None and ddim > diffusion:
        problems.append(f"risk.teacher.ddim_steps ({ddim}) > risk.teacher.diffusion_steps ({diffusion}): DDIM "
                        "takes a subset of the training steps; lower ddim_steps")
    action, limit = _get(config, "safety.lumbar_action_limit_n"), _get(config, "safety.lumbar_limit_n")
    if action is not None and limit is not None and action > limit:
        problems.append(f"safety.lumbar_action_limit_n ({action}) > safety.lumbar_limit_n ({limit}): the action "
                        "limit (NIOSH 3400 N) must not exceed the termination limit (6400 N)")
    heldout = _get(config, "evaluation.heldout_subjects")
    splits = _get(config, "evaluation.splits")
    if heldout and splits is not None and "val" not in splits:
        problems.append(f"evaluation.heldout_subjects is {heldout!r} but evaluation.splits ({list(splits)}) has no val: "
                        "Table 4 compares the new workers with the seen workers' val split; add val to "
                        "evaluation.splits or set evaluation.heldout_subjects: []")
    return problems


def check_config(config: Mapping[str, Any]) -> None:
    """Raise :class:`ConfigError` listing every problem of a schema-validated config."""
    problems = data_path_problems(config) + consistency_problems(config)
    if problems:
        raise ConfigError("invalid configuration:\n  - " + "\n  - ".join(problems))
