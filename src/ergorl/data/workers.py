"""Workers held out of everything: the ``new_workers`` clip split (``evaluation.heldout_subjects``).

The clips of a held-out worker get the split :data:`NEW_WORKERS` in the clip index (and so in the
retarget index, which copies it), whatever their BABEL split was (kept as ``babel_split``). Every
stage that trains reads ``split == "train"`` (the risk windows, the teacher, its calibration and
the student; the motion prior; the observation statistics; the RL training clips) and every
stage that validates reads ``split == "val"``, so no stage sees these workers before the
evaluation plays them as the ``new_workers`` split (Table 4). The risk windows leave their clips
out altogether, so ``risk.split_by: subject`` draws its validation workers from the seen ones.

``evaluation.heldout_subjects``:

* ``auto`` (default): a seeded quarter (``evaluation.heldout_fraction``) of the subjects of the
  clip index, at least one and never all, drawn from ``default_rng([seed, HELDOUT_STREAM])``
  over the sorted subject ids;
* a list of subject ids: exactly those (each must have clips; at least one worker must stay seen);
* ``[]`` or ``null``: off (no ``new_workers`` split, no Table 4).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ergorl.errors import ConfigError

log = logging.getLogger(__name__)

NEW_WORKERS = "new_workers"  # the clip split of the held-out workers (neither train nor val)
AUTO = "auto"
HELDOUT_STREAM = 31  # this choice's stream of the config seed


@dataclass(frozen=True)
class HeldoutWorkers:
    """``evaluation.heldout_subjects`` and ``evaluation.heldout_fraction`` (module docstring)."""

    subjects: str | tuple[str, ...] = AUTO  # "auto", the ids, or () = off
    fraction: float = 0.25

    def __post_init__(self) -> None:
        if isinstance(self.subjects, str) and self.subjects != AUTO:
            raise ConfigError(f"evaluation.heldout_subjects: {self.subjects!r} is neither 'auto' nor a list of "
                              "subject ids; write auto, a list such as [ErgoSynth_S03], or [] for none")
        if not 0.0 < self.fraction < 1.0:
            raise ConfigError(f"evaluation.heldout_fraction must be in (0, 1), got {self.fraction}")

    @classmethod
    def from_config(cls, evaluation: Mapping[str, Any]) -> "HeldoutWorkers":
        """From config section ``evaluation`` (``null`` and ``[]`` both mean off)."""
        given = evaluation.get("heldout_subjects", AUTO)
        subjects = AUTO if given == AUTO else tuple(str(s) for s in (given or ()))
        return cls(subjects, float(evaluation.get("heldout_fraction", 0.25)))

    @property
    def enabled(self) -> bool:
        return self.subjects == AUTO or bool(self.subjects)


def heldout_enabled(evaluation: Mapping[str, Any]) -> bool:
    """Whether ``evaluation.heldout_subjects`` holds any worker out (the workflow's switch)."""
    return HeldoutWorkers.from_config(evaluation).enabled


def choose_heldout(subject_ids: Iterable[str], settings: HeldoutWorkers, seed: int) -> tuple[str, ...]:
    """The held-out subject ids (sorted) among ``subject_ids`` (module docstring); a
    :class:`ConfigError` naming the key for unknown ids, too few workers or none left seen."""
    ids = sorted(set(str(s) for s in subject_ids))
    if not settings.enabled:
        return ()
    if settings.subjects == AUTO:
        if len(ids) < 2:
            raise ConfigError(f"evaluation.heldout_subjects: auto holds a share of the workers out, but the clips "
                              f"have {len(ids)} worker(s); set evaluation.heldout_subjects: [] to evaluate without "
                              "new workers")
        n = min(max(1, int(np.floor(settings.fraction * len(ids) + 0.5))), len(ids) - 1)
        rng = np.random.default_rng([int(seed), HELDOUT_STREAM])
        return tuple(sorted(str(s) for s in rng.choice(ids, size=n, replace=False)))
    unknown = sorted(set(settings.subjects) - set(ids))
    if unknown:
        raise ConfigError(f"evaluation.heldout_subjects names {unknown}, which have no selected clip; the workers "
                          f"with clips are {ids}")
    if set(settings.subjects) >= set(ids):
        raise ConfigError(f"evaluation.heldout_subjects holds out every worker ({ids}): nothing would be left to "
                          "train on; keep at least one out of the list")
    return tuple(sorted(settings.subjects))


def mark_new_workers(index: pd.DataFrame, heldout: Iterable[str]) -> pd.DataFrame:
    """``index`` (a clip index: ``subject_id``, ``split``) with the BABEL split kept as
    ``babel_split`` and the clips of the ``heldout`` subjects in the split :data:`NEW_WORKERS`."""
    out = index.copy()
    out["babel_split"] = out["split"]
    out.loc[out["subject_id"].isin(list(heldout)), "split"] = NEW_WORKERS
    return out
