"""The output layout shared by the per-clip stages (``clips``, ``retarget``): an index table, a
table of what was skipped and why, and one file per clip in a data folder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class PerClipOutputs:
    """Where a per-clip stage writes."""

    index: Path  # index.parquet: one row per clip written
    skipped: Path  # skipped.tsv: what was not written, with the reason
    data_dir: Path  # data/<clip_id>.npz

    @classmethod
    def under(cls, folder: str | Path) -> "PerClipOutputs":
        """The workflow's layout: ``index.parquet``, ``skipped.tsv`` and ``data/`` in ``folder``."""
        folder = Path(folder)
        return cls(folder / "index.parquet", folder / "skipped.tsv", folder / "data")
