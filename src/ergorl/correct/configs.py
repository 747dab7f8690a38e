"""The workflow config a correction runs with, merged as Snakemake merges it.

The Snakefile reads ``config/config.yaml`` and every ``--configfile`` updates it key by key
(``snakemake.utils.update_config``); the schema's defaults fill the rest. ``ergorl correct
--config FILE`` does the same in the workflow directory, so ``--config config/smoke.yaml`` is the
config the smoke run's policies were trained with.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from ergorl.configfile import load_config
from ergorl.errors import ConfigError

BASE_CONFIG = Path("config") / "config.yaml"


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found; give --config a workflow config (e.g. config/config.yaml) "
                          "or run from the workflow directory (--workdir)")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read the config ({exc})") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a config is a YAML mapping")
    return data


def workflow_config(workdir: str | Path, overrides: Sequence[str | Path] = ()) -> dict[str, Any]:
    """``workdir/config/config.yaml`` updated by each of ``overrides`` (paths relative to
    ``workdir`` unless absolute), validated against the workflow's schema."""
    from snakemake.utils import update_config

    workdir = Path(workdir)
    base = workdir / BASE_CONFIG
    config = _read(base) if base.is_file() else {}
    for path in overrides:
        path = Path(path) if Path(path).is_absolute() else workdir / path
        if base.is_file() and path.resolve() == base.resolve():
            continue
        update_config(config, _read(path))
    if not config:
        raise ConfigError(f"no config: {base} does not exist and no --config was given")
    with tempfile.TemporaryDirectory(prefix="ergorl-config-") as tmp:
        merged = Path(tmp) / "config.yaml"
        merged.write_text(yaml.safe_dump(config, sort_keys=False))
        return load_config(merged)
