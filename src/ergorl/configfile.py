"""The workflow config outside Snakemake: a YAML file validated against the workflow's schema
(defaults filled in exactly as the Snakefile's ``validate`` fills them) and checked by
:func:`ergorl.configcheck.check_config`, for scripts, the CLI and ``gymnasium.make``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from ergorl.configcheck import check_config
from ergorl.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
SCHEMA = REPO / "workflow" / "schemas" / "config.schema.yaml"
DEFAULT_CONFIG = REPO / "config" / "config.yaml"


def load_config(path: str | Path = DEFAULT_CONFIG, check_files: bool = False) -> dict[str, Any]:
    """The config of ``path`` with the schema's defaults; ``check_files`` also runs the checks
    that touch the file system (data paths)."""
    from snakemake.utils import validate  # heavy: only when a config is loaded

    path = Path(path)
    try:
        config = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read the config ({exc})") from exc
    try:
        validate(config, str(SCHEMA))
    except Exception as exc:  # snakemake's WorkflowError carries the schema's message
        raise ConfigError(f"{path}: {exc}") from exc
    if check_files:
        check_config(config)
    return config
