"""The evaluation episodes: ``episodes_per_seed`` randomised initialisations per seed and split.

An initialisation is a clip of the split, a scene index and a start frame. The scene index picks
the scene that the RTO baseline would build for that clip and index
(:func:`ergorl.sim.rollouts.rto_scene`), so it fixes the layout parameters, the goal jitter and
the payload together. Indices come from ``0 .. scene_pool - 1``; the RTO rollouts of the
reference stage use only the first few, so most evaluation scenes are new to every model.

Every method of a seed sees the same initialisations: one table, written once by the rule
``evaluation_initialisations``, is read by every ``evaluate_policy`` job. Different seeds get
different draws, from ``numpy.random.default_rng([seed, STREAM, policy seed, split number])``
(:func:`split_number`: the split's position in ``evaluation.splits``; the held-out workers'
split ``new_workers``, evaluated when ``evaluation.heldout_subjects`` holds any out, has
:data:`NEW_WORKERS_NUMBER`, so adding it changes no other split's draws).
Clips are drawn without replacement while the split has enough, stratified over categories by
round-robin, so that every category appears in proportion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ergorl.data.workers import NEW_WORKERS
from ergorl.errors import ConfigError

STREAM = 12  # this stage's stream of the config seed
COLUMNS = ("split", "seed", "episode", "clip_id", "category", "subject_id", "scene_index", "start_frame")
NEW_WORKERS_NUMBER = 3  # after the at most three configured splits (val, train, test)


def split_number(split: str, splits: Sequence[str]) -> int:
    """The stream number of ``split``: its position in ``splits`` (``evaluation.splits``), or
    :data:`NEW_WORKERS_NUMBER` for the held-out workers' split."""
    if split == NEW_WORKERS:
        return NEW_WORKERS_NUMBER
    if split not in splits:
        raise ConfigError(f"split {split!r} is not in evaluation.splits {list(splits)} (nor {NEW_WORKERS!r})")
    return list(splits).index(split)


@dataclass(frozen=True)
class InitialisationSettings:
    """The ``evaluation`` config keys that choose the episodes."""

    episodes_per_seed: int = 40
    splits: tuple[str, ...] = ("val", "train")
    scene_pool: int = 1000
    new_workers: bool = False  # also the held-out workers' split (evaluation.heldout_subjects on)

    @property
    def all_splits(self) -> tuple[str, ...]:
        """The configured splits, then ``new_workers`` when it is evaluated."""
        return (*self.splits, NEW_WORKERS) if self.new_workers else self.splits

    def __post_init__(self) -> None:
        if self.episodes_per_seed < 1 or self.scene_pool < 1:
            raise ConfigError(f"evaluation.episodes_per_seed and evaluation.scene_pool must be >= 1, got "
                              f"{self.episodes_per_seed} and {self.scene_pool}")
        if not self.splits:
            raise ConfigError("evaluation.splits is empty: name at least one split (val, train)")


def stratified_clips(clips: pd.DataFrame, n: int, rng: np.random.Generator) -> pd.DataFrame:
    """``n`` rows of ``clips`` (columns clip_id, category): categories in turn, each category's
    clips in a random order, so clips repeat only once all of a category's clips were used."""
    if clips.empty:
        raise ValueError("no clips to draw from")
    queues = {}
    for category, group in clips.groupby("category", sort=True):
        queues[category] = group.iloc[rng.permutation(len(group))].reset_index(drop=True)
    order = list(queues)
    rows, used = [], {c: 0 for c in order}
    while len(rows) < n:
        for category in order:
            if len(rows) == n:
                break
            queue = queues[category]
            rows.append(queue.iloc[used[category] % len(queue)])
            used[category] += 1
    chosen = pd.DataFrame(rows).reset_index(drop=True)
    return chosen.iloc[rng.permutation(len(chosen))].reset_index(drop=True)


def draw_initialisations(index: pd.DataFrame, settings: InitialisationSettings, seeds: Sequence[int],
                         config_seed: int) -> pd.DataFrame:
    """The initialisations of every policy seed and split (columns :data:`COLUMNS`) from the
    retarget index (its ``split``, ``clip_id``, ``category``, ``subject_id`` columns)."""
    missing = sorted({"split", "clip_id", "category", "subject_id"} - set(index.columns))
    if missing:
        raise ConfigError(f"the retarget index lacks columns {missing}: rerun the retarget rule")
    tables = []
    for split in settings.all_splits:
        number = split_number(split, settings.splits)
        clips = index[index["split"] == split][["clip_id", "category", "subject_id"]]
        if clips.empty:
            key = "evaluation.heldout_subjects" if split == NEW_WORKERS else "evaluation.splits"
            raise ConfigError(f"{key} asks for the split {split!r}, but no retargeted clip is in it "
                              f"(splits present: {sorted(index['split'].unique())})")
        for seed in seeds:
            rng = np.random.default_rng([config_seed, STREAM, int(seed), number])
            chosen = stratified_clips(clips, settings.episodes_per_seed, rng)
            chosen["scene_index"] = rng.integers(0, settings.scene_pool, len(chosen))
            chosen["start_frame"] = 0
            chosen["split"], chosen["seed"], chosen["episode"] = split, int(seed), np.arange(len(chosen))
            tables.append(chosen[list(COLUMNS)])
    return pd.concat(tables, ignore_index=True)


def episodes_of(table: pd.DataFrame, split: str, seed: int) -> pd.DataFrame:
    """The initialisations of one split and seed, in episode order."""
    rows = table[(table["split"] == split) & (table["seed"] == seed)].sort_values("episode")
    if rows.empty:
        raise ConfigError(f"no evaluation initialisations for split {split!r} and seed {seed}: the table has "
                          f"splits {sorted(table['split'].unique())} and seeds {sorted(table['seed'].unique())}")
    return rows.reset_index(drop=True)


def reset_options(rows: pd.DataFrame) -> list[dict]:
    """The env reset options of the rows (clip_id, scene_index, start_frame)."""
    return [{"clip_id": str(r.clip_id), "scene_index": int(r.scene_index), "start_frame": int(r.start_frame)}
            for r in rows.itertuples()]
