"""Exceptions raised on bad input. Every message names the offending file or key and the fix."""

from __future__ import annotations

from pathlib import Path


class ErgoRLError(Exception):
    """Base class of all ErgoRL input errors."""


class DataFormatError(ErgoRLError):
    """A data file (AMASS npz, BABEL json, SMPL pickle, TSV) is unreadable or malformed."""

    def __init__(self, path: str | Path, problem: str, fix: str = "") -> None:
        self.path = Path(path)
        self.problem = problem
        self.fix = fix
        message = f"{self.path}: {problem}"
        if fix:
            message += f" ({fix})"
        super().__init__(message)


class BodyModelError(ErgoRLError):
    """The SMPL body-model directory or file is missing or unusable."""


class ConfigError(ErgoRLError):
    """A configuration value is missing or invalid."""
