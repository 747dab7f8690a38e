"""The episodes an RL environment draws from: the workflow's artifacts, read once.

A :class:`ClipLibrary` holds the retarget index (clips of one split), the subject table, the
folder of per-subject humanoids and the scene settings; references are read lazily and kept
(one library is shared by all environments of a vector env). :meth:`ClipLibrary.episode` makes
the :class:`EpisodeSpec` of one episode: which clip, in which scene, with which payload, from
which frame. A chosen scene index reproduces the RTO baseline's scene of the same index
(:func:`ergorl.sim.rollouts.rto_scene`, same seed), so a zero-residual episode is that RTO episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ergorl.errors import ConfigError, DataFormatError
from ergorl.sim.rollouts import rto_scene
from ergorl.sim.scenes import Scene, SceneSettings, sample_scene
from ergorl.sim.tables import HAND_BODIES, KEY_SITE_INDEX

REFERENCE_KEYS = ("qpos", "qvel", "key_positions", "static_support", "phase_index")
CATEGORY_SCENES = ("corridor_corner", "low_clearance", "target_region")


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: a clip's reference in a scene with a payload, started at ``start``."""

    clip_id: str
    subject_id: str
    category: str
    reference: Mapping[str, np.ndarray]
    scene: Scene
    start: int
    scene_index: int | None  # the RTO scene index, None when the scene was sampled
    goal_frame: int  # the reference frame the goal refers to (target region: the hand's closest; else the last)

    @property
    def frames(self) -> int:
        return len(self.reference["qpos"])

    @property
    def steps(self) -> int:
        """Control steps to the clip's end (truncation)."""
        return self.frames - self.start


def goal_frame(scene: Scene, key_positions: np.ndarray) -> int:
    """The reference frame whose working hand is closest to the scene's goal (target regions), or
    the last frame (locomotion: the goal is the path's end)."""
    if scene.goal is None:
        return len(key_positions) - 1
    hands = key_positions[:, [KEY_SITE_INDEX[h] for h in HAND_BODIES]]
    return int(np.argmin(np.linalg.norm(hands - scene.goal, axis=-1).min(axis=1)))


class ClipLibrary:
    """Clips of one split with their references, subjects and humanoids (see the module docstring).

    The retarget index's reference paths are relative to the workflow directory ``root`` (as the
    workflow writes them) or absolute."""

    def __init__(self, retarget_index: str | Path | pd.DataFrame, subjects: str | Path | pd.DataFrame,
                 humanoid_dir: str | Path, scene_settings: SceneSettings, seed: int,
                 split: str | None = "train", categories: tuple[str, ...] | None = None,
                 root: str | Path = ".") -> None:
        index = retarget_index if isinstance(retarget_index, pd.DataFrame) else _read_table(retarget_index)
        table = subjects if isinstance(subjects, pd.DataFrame) else _read_table(subjects)
        if split is not None:
            index = index[index["split"] == split]
        if categories:
            index = index[index["category"].isin(categories)]
        if index.empty:
            raise ConfigError(f"no retargeted clip of split {split!r} and categories {categories}: check the "
                              "retarget index, rl.env.split and the categories asked for")
        self.index = index.sort_values("clip_id").reset_index(drop=True)
        self.rows: dict[str, dict[str, Any]] = {r["clip_id"]: r for r in self.index.to_dict("records")}
        self.clip_ids: tuple[str, ...] = tuple(self.index["clip_id"])
        self.subjects: dict[str, dict[str, Any]] = {r["subject_id"]: r for r in table.to_dict("records")}
        missing = sorted(set(self.index["subject_id"]) - set(self.subjects))
        if missing:
            raise DataFormatError(str(subjects) if not isinstance(subjects, pd.DataFrame) else "subjects",
                                  f"no descriptors for subjects {missing}", "rerun the subjects rule")
        self.root = Path(root)  # the workflow directory: the index's relative reference paths start here
        self.humanoid_dir = Path(humanoid_dir)
        self.scene_settings = scene_settings
        self.seed = seed
        self._references: dict[str, dict[str, np.ndarray]] = {}
        self._max_frames: int | None = None

    def __len__(self) -> int:
        return len(self.clip_ids)

    @property
    def max_frames(self) -> int:
        """The longest clip's frame count (reads every reference once)."""
        if self._max_frames is None:
            self._max_frames = max(len(self.reference(c)["qpos"]) for c in self.clip_ids)
        return self._max_frames

    def humanoid(self, subject_id: str) -> Path:
        """The subject's humanoid MJCF."""
        path = self.humanoid_dir / f"{subject_id}.xml"
        if not path.exists():
            raise DataFormatError(path, "humanoid missing", "rerun the humanoids rule")
        return path

    def reference(self, clip_id: str) -> dict[str, np.ndarray]:
        """The retargeted reference of ``clip_id`` (qpos, qvel, key positions, static support, phases)."""
        if clip_id not in self._references:
            row = self.rows.get(clip_id)
            if row is None:
                raise KeyError(f"clip {clip_id!r} is not in this library ({len(self)} clips of the split)")
            path = self.root / row["path"]  # an absolute path stays as it is
            try:
                with np.load(path) as npz:
                    self._references[clip_id] = {k: np.asarray(npz[k]) for k in REFERENCE_KEYS}
            except (OSError, KeyError, ValueError) as exc:
                raise DataFormatError(path, f"unreadable reference ({exc})", "rerun the retarget rule") from exc
        return self._references[clip_id]

    def episode(self, rng: np.random.Generator, clip_id: str | None = None, scene_index: int | None = None,
                start_frame: int | None = None, max_start_frame: int = 0, payload_scale: float = 1.0) -> EpisodeSpec:
        """An episode: ``clip_id`` (default: uniform over the library), the RTO scene
        ``scene_index`` (default: a scene sampled from ``rng``), ``start_frame`` (default: uniform in
        ``0..max_start_frame``); ``payload_scale`` multiplies a sampled scene's payload (a payload
        curriculum; an RTO scene keeps its own)."""
        if clip_id is None:
            clip_id = self.clip_ids[int(rng.integers(len(self.clip_ids)))]
        row = self.rows.get(clip_id)
        if row is None:
            raise KeyError(f"clip {clip_id!r} is not in this library ({len(self)} clips of the split)")
        reference = self.reference(clip_id)
        n = len(reference["qpos"])
        if scene_index is not None:
            scene = rto_scene(row, reference, int(scene_index), self.scene_settings, self.seed)
        else:
            scene = sample_scene(row["category"], reference["qpos"], reference["key_positions"], rng,
                                 self.scene_settings, demo_load_kg=float(row.get("demo_load_kg", np.nan)))
            scene.payload_kg *= float(payload_scale)
        if start_frame is None:
            start_frame = int(rng.integers(0, min(max_start_frame, n - 2) + 1)) if max_start_frame > 0 else 0
        if not 0 <= start_frame < n - 1:
            raise ValueError(f"start_frame must be in 0..{n - 2} for clip {clip_id!r}, got {start_frame}")
        return EpisodeSpec(clip_id, row["subject_id"], row["category"], reference, scene, int(start_frame),
                           scene_index, goal_frame(scene, reference["key_positions"]))


def _read_table(path: str | Path) -> pd.DataFrame:
    path = Path(path)
    if not path.exists():
        raise DataFormatError(path, "file missing", "run the workflow up to this stage first")
    return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path, sep="\t")
