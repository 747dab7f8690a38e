"""BABEL (babel_v1.0_release) label loader and ``feat_p`` resolution under an AMASS root.

Quirks handled: the top level is a dict keyed by sequence id; ``frame_ann`` may be null
(the sequence labels then span the whole sequence); labels are unsorted and may overlap;
``end_t`` may exceed ``dur``; ``act_cat`` is a list (or null in test.json).
"""

from __future__ import annotations

import json
import re
import logging
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from ergorl.errors import DataFormatError

log = logging.getLogger(__name__)

SPLIT_FILES = {"train": "train.json", "val": "val.json"}
# Renamed AMASS dataset folders (BABEL's action_recognition/data_gen/create_dataset.py).
RENAMED_DATASETS = {"BioMotionLab_NTroje": "BMLrub", "DFaust_67": "DFaust"}


@dataclass(frozen=True)
class BabelLabel:
    """One action label over ``[start_t, end_t)`` seconds."""

    act_cat: tuple[str, ...]
    proc_label: str
    raw_label: str
    start_t: float
    end_t: float
    seg_id: str = ""


@dataclass(frozen=True)
class BabelSequence:
    sid: str
    feat_p: str
    dur: float
    labels: tuple[BabelLabel, ...]  # frame labels, sorted by start_t; sequence labels if frame_ann is null
    split: str
    frame_level: bool  # False when the labels came from seq_ann


def _parse_label(raw: dict, dur: float, whole_sequence: bool) -> BabelLabel:
    start = 0.0 if whole_sequence else float(raw["start_t"])
    end = dur if whole_sequence else float(raw["end_t"])
    return BabelLabel(
        act_cat=tuple(raw.get("act_cat") or ()),
        proc_label=str(raw.get("proc_label") or ""),
        raw_label=str(raw.get("raw_label") or ""),
        start_t=max(0.0, start),
        end_t=min(end, dur),  # BABEL end_t can exceed dur slightly
        seg_id=str(raw.get("seg_id") or ""),
    )


def parse_sequence(sid: str, entry: dict, split: str, path: Path) -> BabelSequence:
    """Parse one BABEL entry. Raises :class:`DataFormatError` naming the file and sid."""
    try:
        dur = float(entry["dur"])
        feat_p = str(entry["feat_p"])
        frame_ann = entry.get("frame_ann")
        whole = frame_ann is None
        annotation = entry["seq_ann"] if whole else frame_ann
        labels = [_parse_label(raw, dur, whole) for raw in (annotation or {}).get("labels") or []]
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(path, f"sequence {sid}: malformed entry ({type(exc).__name__}: {exc})",
                              "each entry needs dur, feat_p, seq_ann and frame_ann (may be null)") from exc
    labels = sorted((lab for lab in labels if lab.end_t > lab.start_t), key=lambda lab: (lab.start_t, lab.end_t))
    return BabelSequence(sid=str(sid), feat_p=feat_p, dur=dur, labels=tuple(labels), split=split, frame_level=not whole)


def load_babel_file(path: str | Path, split: str) -> tuple[list[BabelSequence], list[tuple[str, str]]]:
    """All sequences of one BABEL json, plus ``(sid, reason)`` for entries that failed to parse."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "BABEL file not found", "data.babel_dir must hold train.json and val.json")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataFormatError(path, f"not valid JSON ({exc})", "re-download the BABEL release") from exc
    if not isinstance(data, dict):
        raise DataFormatError(path, f"top level is a {type(data).__name__}", "BABEL json is a dict keyed by sequence id")
    sequences, failures = [], []
    for sid, entry in data.items():
        try:
            sequences.append(parse_sequence(sid, entry, split, path))
        except DataFormatError as exc:
            log.warning("%s", exc)
            failures.append((str(sid), str(exc)))
    return sequences, failures


def load_babel(babel_dir: str | Path, splits: tuple[str, ...] = ("train", "val")) -> tuple[list[BabelSequence], list[tuple[str, str]]]:
    """Sequences of the requested splits from ``babel_dir/{train,val}.json``."""
    babel_dir = Path(babel_dir)
    if not babel_dir.is_dir():
        raise DataFormatError(babel_dir, "BABEL directory not found", "set data.babel_dir to the folder holding train.json and val.json")
    sequences, failures = [], []
    for split in splits:
        seqs, fails = load_babel_file(babel_dir / SPLIT_FILES[split], split)
        sequences += seqs
        failures += fails
    return sequences, failures


def stageii_name(name: str) -> str:
    """SMPL-X release file name for a SMPL+H name: ``A1 - Stand_poses.npz`` -> ``A1_-_Stand_stageii.npz``."""
    stem = name[: -len("_poses.npz")] if name.endswith("_poses.npz") else Path(name).stem
    return stem.replace(" ", "_") + "_stageii.npz"


def feat_p_candidates(feat_p: str) -> list[PurePosixPath]:
    """Relative paths under an AMASS root where the file named by ``feat_p`` may live, best first.

    Covers the doubled dataset folder of the SMPL+H release (``CMU/CMU/...``) and its single
    form, renamed datasets (``BioMotionLab_NTroje`` -> ``BMLrub``, ``DFaust_67`` -> ``DFaust``),
    and SMPL-X ``_stageii`` names.
    """
    parts = PurePosixPath(feat_p.replace("\\", "/")).parts
    if len(parts) < 2:
        return [PurePosixPath(feat_p)]
    folders = [parts[:-1]]
    if len(parts) >= 3 and parts[0] == parts[1]:
        folders.append(parts[1:-1])
    renamed = []
    for folder in folders:
        for old, new in RENAMED_DATASETS.items():
            for a, b in ((old, new), (new, old)):
                if a in folder:
                    renamed.append(tuple(b if p == a else p for p in folder))
    names = [parts[-1], stageii_name(parts[-1])]
    seen, out = set(), []
    for folder in folders + renamed:
        for name in names:
            candidate = PurePosixPath(*folder, name)
            if candidate not in seen:
                seen.add(candidate)
                out.append(candidate)
    return out


def resolve_feat_p(feat_p: str, amass_root: str | Path) -> Path | None:
    """The existing AMASS file for a BABEL ``feat_p`` under ``amass_root``, or None."""
    root = Path(amass_root)
    for candidate in feat_p_candidates(feat_p):
        path = root / candidate
        if path.is_file():
            return path
    return None


def subject_id_from_feat_p(feat_p: str) -> str:
    """``DS/DS/subject/file.npz`` -> ``DS_subject`` (AMASS identifies subjects by folder)."""
    parts = PurePosixPath(feat_p.replace("\\", "/")).parts
    dataset, subject = (parts[0], parts[-2]) if len(parts) >= 2 else ("amass", Path(feat_p).stem)
    return "_".join(slug(part) for part in (dataset, subject))


def slug(text: str) -> str:
    """``text`` with every run of characters other than letters, digits and ``_`` as one ``-``."""
    return re.sub(r"[^A-Za-z0-9_]+", "-", text).strip("-")
