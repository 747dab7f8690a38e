"""The static optimisation's output file, ``results/so/offsets.npz``, and its reader.

One file for every clip: ``clip_ids`` (k,), ``frames`` (k,) the frame count of each, ``offsets``
(sum of frames, n_hinges) float32 rad (clip i's rows follow clip i - 1's), ``joint_names`` the
hinge order, ``bounds_rad`` (n_hinges,) the box the offsets were searched in. A clip without
optimisation (another category, or a failed search) has zero offsets. Readers check the hinge
order and, for a policy's warm start, that the box fits the policy's residual bounds; a clip that
is not in the file fails by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ergorl.errors import ConfigError, DataFormatError


@dataclass(frozen=True)
class StaticOffsets:
    """Per-clip hinge offsets of the static optimisation (module docstring)."""

    offsets: dict[str, np.ndarray]  # clip_id -> (frames, n_hinges) rad
    joint_names: tuple[str, ...]
    bounds_rad: np.ndarray
    path: Path | None = None

    def of(self, clip_id: str) -> np.ndarray:
        """The offsets (frames, n_hinges) of ``clip_id``; a missing clip fails by name."""
        try:
            return self.offsets[clip_id]
        except KeyError:
            raise DataFormatError(self.path or "static offsets", f"no clip {clip_id!r} (the file has "
                                  f"{len(self.offsets)} clips)", "rerun the static_optimisation rule on this "
                                  "retarget index") from None

    def check(self, joint_names: tuple[str, ...], bounds: np.ndarray | None = None) -> None:
        """Refuse another hinge order, or (``bounds``) a box wider than a policy's residual bounds."""
        if tuple(joint_names) != self.joint_names:
            raise DataFormatError(self.path or "static offsets", f"hinge order {self.joint_names[:3]}... is not "
                                  f"the env's {tuple(joint_names)[:3]}...", "rerun the static_optimisation rule")
        if bounds is not None and np.any(self.bounds_rad > np.asarray(bounds) + 1e-9):
            wide = [n for n, b, p in zip(self.joint_names, self.bounds_rad, bounds) if b > p + 1e-9]
            raise ConfigError(f"{self.path}: the static optimisation's box is wider than the policy's residual "
                              f"bounds at {wide[:4]}: lower static_optimisation.bound_scale to <= 1")


def write_offsets(path: str | Path, offsets: dict[str, np.ndarray], joint_names: tuple[str, ...],
                  bounds_rad: np.ndarray) -> None:
    """Write ``offsets`` (clip_id -> (frames, n_hinges)) in the module's format."""
    ids = sorted(offsets)
    stacked = np.concatenate([np.asarray(offsets[c], dtype=np.float32) for c in ids]) if ids else \
        np.zeros((0, len(joint_names)), dtype=np.float32)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, clip_ids=np.array(ids, dtype=str), frames=np.array([len(offsets[c]) for c in ids]),
                        offsets=stacked, joint_names=np.array(joint_names, dtype=str),
                        bounds_rad=np.asarray(bounds_rad, dtype=float))


def load_offsets(path: str | Path) -> StaticOffsets:
    """Read a file written by :func:`write_offsets`; a missing or malformed file fails by name."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "no static optimisation file", "run `snakemake --cores 2 static_optimisation`")
    try:
        with np.load(path) as data:
            ids, frames, stacked = data["clip_ids"], data["frames"], data["offsets"]
            names, bounds = tuple(str(n) for n in data["joint_names"]), np.asarray(data["bounds_rad"], dtype=float)
    except (KeyError, ValueError, OSError) as exc:
        raise DataFormatError(path, f"not a static optimisation file ({exc})",
                              "rerun the static_optimisation rule") from exc
    if int(np.sum(frames)) != len(stacked) or stacked.shape[1:] != (len(names),):
        raise DataFormatError(path, f"offsets {stacked.shape} do not match frames {int(np.sum(frames))} x "
                              f"{len(names)} hinges", "rerun the static_optimisation rule")
    starts = np.concatenate([[0], np.cumsum(frames)])
    table = {str(c): stacked[starts[i]:starts[i + 1]] for i, c in enumerate(ids)}
    return StaticOffsets(table, names, bounds, path)
