"""Named warnings of a correction: where the input is outside what the policy was trained and
evaluated on.

Each is a :class:`CorrectionWarning` (a stable ``name``, a sentence, the numbers behind it),
logged at WARNING level when it is made and listed in ``report.json`` (``warnings``):

* ``phase_token_absent``: a recording has no BABEL stage labels, so the policy's phase token
  stays at index 0 throughout (training saw the BABEL stages of each clip);
* ``task_inferred``: no ``--task``; the category was inferred from the motion (its evidence is in
  the report);
* ``category_fails_in_evaluation``: the chosen policy's success on this category in the
  workflow's evaluation (``results/eval/<method>/seed_<k>/<split>/episodes.parquet``, every split
  there) is below :data:`FAILING_SUCCESS`;
* ``subject_outside_training_range``: a subject descriptor (:data:`ergorl.risk.features.SUBJECT_FIELDS`)
  outside the range of the training split's subjects (``results/subjects/subjects.parquet``
  restricted to the subjects with clips in the retarget index's training split);
* ``payload_outside_training_range``: the payload outside the range the training scenes drew
  (``scenes.payload_mode`` demo: the training clips' demonstration loads times
  ``scenes.payload_jitter``; range: ``scenes.payload_kg``);
* ``subject_age_default``: the worker's file (``--subject``, or the row of a batch's workers
  table) has no ``age_years``, so the population default
  (:data:`ergorl.body.norms.DEFAULT_AGE_YEARS`) is used; the message names the file, the key and
  the fix.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ergorl.body.norms import DEFAULT_AGE_YEARS
from ergorl.risk.features import SUBJECT_FIELDS

log = logging.getLogger(__name__)

FAILING_SUCCESS = 0.5  # a category "fails" in evaluation below this success rate
WARNING_NAMES = ("phase_token_absent", "task_inferred", "category_fails_in_evaluation",
                 "subject_outside_training_range", "payload_outside_training_range", "subject_age_default")


@dataclass(frozen=True)
class CorrectionWarning:
    """One named warning: ``name`` (one of :data:`WARNING_NAMES`), a sentence and its numbers."""

    name: str
    message: str
    details: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "message": self.message, "details": self.details}


def make_warning(name: str, message: str, **details: Any) -> CorrectionWarning:
    """A :class:`CorrectionWarning`, logged as ``[name] message``."""
    if name not in WARNING_NAMES:
        raise ValueError(f"unknown warning name {name!r}; known: {', '.join(WARNING_NAMES)}")
    log.warning("[%s] %s", name, message)
    return CorrectionWarning(name, message, details)


def age_warnings(fields: dict[str, Any] | None, source: str | Path | None) -> list[CorrectionWarning]:
    """``subject_age_default`` when the worker's fields (read from ``source``, a subject file or a
    workers-table row) have no ``age_years``; none for a subject of the workflow's table (``fields`` None)."""
    if fields is None or "age_years" in fields:
        return []
    where = str(source) if source is not None else "the subject fields"
    return [make_warning(
        "subject_age_default",
        f"{where} has no age_years: the worker is taken to be {DEFAULT_AGE_YEARS:.0f} years old (the population "
        f"default), and the lumbar limit and the joint strengths depend on age; add age_years (the worker's age in "
        f"years, e.g. 'age_years: 52' in a YAML file or an age_years column in a TSV) to {where}",
        file=where, key="age_years", default_years=float(DEFAULT_AGE_YEARS))]


def training_subjects(subjects: pd.DataFrame, retarget_index: Path | None, train_split: str) -> pd.DataFrame:
    """The rows of ``subjects`` with clips in the training split of ``retarget_index`` (all rows
    without an index)."""
    if retarget_index is None or not Path(retarget_index).is_file():
        return subjects
    index = pd.read_parquet(retarget_index, columns=["subject_id", "split"])
    ids = set(index.loc[index["split"] == train_split, "subject_id"])
    return subjects[subjects["subject_id"].isin(ids)]


def subject_warnings(subject: dict[str, Any], subjects_table: Path, retarget_index: Path | None,
                     train_split: str) -> list[CorrectionWarning]:
    """``subject_outside_training_range`` for each descriptor outside the training subjects' range."""
    if not Path(subjects_table).is_file():
        return []
    train = training_subjects(pd.read_parquet(subjects_table), retarget_index, train_split)
    out = []
    for key in SUBJECT_FIELDS:
        if key not in train.columns or key not in subject or train.empty:
            continue
        low, high, value = float(train[key].min()), float(train[key].max()), float(subject[key])
        if not low <= value <= high:
            out.append(make_warning(
                "subject_outside_training_range",
                f"subject {key} = {value:.3g} is outside the training subjects' range {low:.3g}..{high:.3g} "
                f"({len(train)} subjects): the policy has not seen such a body", field=key, value=value,
                low=low, high=high, training_subjects=int(len(train))))
    return out


def training_payload_range(scenes: Any, retarget_index: Path | None, train_split: str) -> tuple[float, float] | None:
    """The payload range (kg) of the training scenes (module docstring), or None when unknown."""
    if scenes.payload_mode == "range":
        return float(scenes.payload_kg[0]), float(scenes.payload_kg[1])
    if retarget_index is None or not Path(retarget_index).is_file():
        return None
    index = pd.read_parquet(retarget_index)
    if "demo_load_kg" not in index.columns:
        return None
    loads = index.loc[index["split"] == train_split, "demo_load_kg"].dropna()
    if loads.empty:
        return None
    return float(loads.min() * scenes.payload_jitter[0]), float(loads.max() * scenes.payload_jitter[1])


def payload_warnings(payload_kg: float, scenes: Any, retarget_index: Path | None,
                     train_split: str) -> list[CorrectionWarning]:
    """``payload_outside_training_range`` when the payload is outside :func:`training_payload_range`."""
    span = training_payload_range(scenes, retarget_index, train_split)
    if span is None or span[0] - 1e-9 <= payload_kg <= span[1] + 1e-9:
        return []
    return [make_warning("payload_outside_training_range",
                         f"payload {payload_kg:.1f} kg is outside the training scenes' range {span[0]:.1f}..{span[1]:.1f} kg",
                         payload_kg=payload_kg, low=span[0], high=span[1])]


def category_success(eval_root: Path, method: str, seed: int, category: str) -> dict[str, dict[str, float]]:
    """Per evaluated split of ``method`` seed ``seed``: the success rate and episode count of
    ``category`` (splits without its episodes left out)."""
    out: dict[str, dict[str, float]] = {}
    for path in sorted((Path(eval_root) / method / f"seed_{seed}").glob("*/episodes.parquet")):
        try:
            table = pd.read_parquet(path, columns=["category", "success"])
        except (OSError, ValueError, KeyError) as exc:
            log.warning("%s: unreadable evaluation episodes (%s); not used for the category check", path, exc)
            continue
        rows = table[table["category"] == category]
        if len(rows):
            out[path.parent.name] = {"success": float(np.mean(rows["success"])), "episodes": int(len(rows))}
    return out


def category_warnings(eval_root: Path, method: str, seed: int, category: str) -> tuple[list[CorrectionWarning], dict]:
    """(``category_fails_in_evaluation`` when a split's success is below :data:`FAILING_SUCCESS`,
    the per-split success of the category: an empty mapping when the evaluation has none)."""
    rates = category_success(eval_root, method, seed, category)
    failing = {split: r for split, r in rates.items() if r["success"] < FAILING_SUCCESS}
    if not rates:
        log.info("no evaluation episodes of %s for %s seed %d under %s: the category check is skipped", category,
                 method, seed, eval_root)
    where = ", ".join(f"{100 * r['success']:.0f} % of {r['episodes']} {split}" for split, r in failing.items())
    warnings = [make_warning(
        "category_fails_in_evaluation",
        f"{method} seed {seed} succeeds in {where} evaluation episodes of {category} (below "
        f"{100 * FAILING_SUCCESS:.0f} %)", category=category, splits=failing)] if failing else []
    return warnings, rates
