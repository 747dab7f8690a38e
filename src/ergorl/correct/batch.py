"""Batch mode of ``ergorl correct``: many recordings, one output folder each, and a summary.

``ergorl correct DIR_OR_GLOB --out OUT/`` corrects every ``.npz`` of a folder (recursively) or of
a glob pattern, in file-name order, each into ``OUT/<recording name>/`` (the single-recording
folder, written atomically by :func:`ergorl.correct.outputs.write_outputs`). The worker of each
recording comes from ``--subjects workers.tsv`` (a tab-separated table with a ``recording``
column, the file's name or its path relative to the folder, and per row either the subject
fields of ``--subject`` or a ``subject_id`` of the workflow's subject table), or one worker for
all (``--subject FILE`` or ``--subject-id``); ``--task``, ``--payload-kg``, ``--start-s`` and
``--duration-s`` apply to all. Recordings run in ``--jobs`` processes with one progress bar
(:func:`ergorl.parallel.map_isolated`); a recording that fails (an unreadable file, a motion too
short, ...) is reported in the summary and skipped, never the batch.

``OUT/summary.csv`` and ``OUT/summary.md``: per recording its status (``ok`` or the error), the
category, mean risk (REBA) and tail probability before/after with the measured verdict, peak
L5/S1 before/after, clips succeeded before/after, the main correction (the joint motion with the
largest mean residual) and the named warnings.
"""

from __future__ import annotations

import glob
import logging
import re
import tempfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from ergorl.correct.inputs import validate_subject_fields
from ergorl.correct.pipeline import CorrectionRequest
from ergorl.data.babel import slug
from ergorl.errors import ConfigError, DataFormatError

log = logging.getLogger(__name__)

GLOB_CHARS = re.compile(r"[*?\[]")
RECORDING_COLUMN = "recording"
SUMMARY_COLUMNS = ("recording", "status", "error", "subject", "category", "risk_verdict", "mean_risk_original",
                   "mean_risk_corrected", "tail_prob_original", "tail_prob_corrected", "peak_l5s1_n_original",
                   "peak_l5s1_n_corrected", "clips", "clips_succeeded_original", "clips_succeeded_corrected",
                   "main_correction", "warnings", "out")


def is_batch(motion: str) -> bool:
    """Whether a MOTION argument names many recordings: a folder or a glob pattern."""
    return Path(motion).is_dir() or bool(GLOB_CHARS.search(motion))


def find_recordings(spec: str) -> tuple[list[Path], Path]:
    """The ``.npz`` files of a folder (recursively) or a glob pattern, sorted, and the folder
    their names in a subjects table are relative to."""
    path = Path(spec)
    if path.is_dir():
        found, root = sorted(p for p in path.rglob("*.npz") if p.is_file()), path
    else:
        found = sorted(Path(p) for p in glob.glob(spec, recursive=True) if Path(p).is_file() and p.endswith(".npz"))
        root = Path(spec.split("*")[0].split("?")[0].split("[")[0] or ".")
        root = root if root.is_dir() else root.parent
    if not found:
        raise ConfigError(f"{spec}: no .npz recordings found; give a folder of AMASS .npz files or a glob such as "
                          "'recordings/*_poses.npz' (quoted)")
    return found, root


@dataclass(frozen=True)
class WorkerRow:
    """One worker of a subjects table: the subject fields (as ``--subject``) or a ``subject_id``."""

    fields: dict[str, Any] | None
    subject_id: str | None


def read_workers(path: str | Path) -> dict[str, WorkerRow]:
    """The rows of a workers TSV by their ``recording`` value (module docstring), or a
    :class:`DataFormatError` naming the file and the fix."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "workers table not found", f"give a TSV with a '{RECORDING_COLUMN}' column and "
                              "the subject fields (stature_m, mass_kg, sex) or a subject_id per row")
    try:
        table = pd.read_csv(path, sep="\t", dtype={RECORDING_COLUMN: str, "subject_id": str})
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise DataFormatError(path, f"not a readable TSV ({exc})", "write a tab-separated table with a header row") from exc
    if RECORDING_COLUMN not in table.columns:
        raise DataFormatError(path, f"no '{RECORDING_COLUMN}' column (columns: {', '.join(table.columns)})",
                              f"add a '{RECORDING_COLUMN}' column with each recording's file name")
    duplicated = sorted(set(table.loc[table[RECORDING_COLUMN].duplicated(), RECORDING_COLUMN]))
    if duplicated:
        raise DataFormatError(path, f"recordings listed twice: {', '.join(duplicated)}", "keep one row per recording")
    out: dict[str, WorkerRow] = {}
    for row in table.to_dict("records"):
        name = str(row.pop(RECORDING_COLUMN)).strip()
        row = {k: v for k, v in row.items() if pd.notna(v)}
        if set(row) <= {"subject_id"}:
            if "subject_id" not in row:
                raise DataFormatError(path, f"row {name!r} has no subject", "give stature_m, mass_kg, sex or a subject_id")
            out[name] = WorkerRow(None, str(row["subject_id"]))
        else:
            out[name] = WorkerRow(validate_subject_fields(row, f"{path} (row {name!r})"), None)
    return out


def _relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` (its name when outside it)."""
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return path.name


def worker_of(recording: Path, root: Path, workers: dict[str, WorkerRow], table: Path) -> WorkerRow:
    """The row of ``recording`` (by file name, or path relative to ``root``)."""
    keys = list(dict.fromkeys([recording.name, _relative(recording, root)]))
    for key in keys:
        if key in workers:
            return workers[key]
    raise ConfigError(f"{table}: no row for recording {recording.name!r} (column '{RECORDING_COLUMN}': its file name "
                      f"or {keys[-1]!r}); add one")


@dataclass(frozen=True)
class BatchJob:
    """One recording of a batch: its request (subject resolved), output folder and options."""

    request: CorrectionRequest
    out: Path
    force: bool
    threshold_deg: float
    gif: bool
    worker: WorkerRow | None = None  # from the workers table (None: the request's own subject)
    table: Path | None = None


@dataclass
class BatchRow:
    """One line of the summary (module docstring)."""

    recording: str
    status: str
    error: str = ""
    subject: str = ""
    category: str = ""
    risk_verdict: str = ""
    mean_risk_original: float = float("nan")
    mean_risk_corrected: float = float("nan")
    tail_prob_original: float = float("nan")
    tail_prob_corrected: float = float("nan")
    peak_l5s1_n_original: float = float("nan")
    peak_l5s1_n_corrected: float = float("nan")
    clips: int = 0
    clips_succeeded_original: int = 0
    clips_succeeded_corrected: int = 0
    main_correction: str = ""
    warnings: str = ""
    out: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def correct_to_folder(request: CorrectionRequest, out: Path, threshold_deg: float, gif: bool) -> tuple[Any, dict[str, Any]]:
    """Correct one recording into ``out`` (atomically): (the result, the report)."""
    from ergorl.correct.outputs import write_outputs
    from ergorl.correct.pipeline import run_correction

    with tempfile.TemporaryDirectory(prefix="ergorl-correct-") as work:
        result = run_correction(request, Path(work))
        summary = write_outputs(result, out, threshold_deg=threshold_deg, gif=gif)
    return result, summary


def run_job(job: BatchJob) -> BatchRow:
    """Correct one recording of a batch (in a worker process); raises on failure."""
    import os

    from ergorl.correct.advice import largest_residual
    from ergorl.correct.outputs import check_output, clip_steps

    os.environ.setdefault("MUJOCO_GL", "egl")
    request = job.request
    if job.worker is not None:
        request = replace(request, subject_file=None, subject_fields=job.worker.fields,
                          subject_id=job.worker.subject_id,
                          subject_source=f"{job.table} (the row of {request.motion.name})")
    check_output(job.out, job.force)
    result, summary = correct_to_folder(request, job.out, job.threshold_deg, job.gif)
    o, k = summary["original"], summary["corrected"]
    motion, amount = largest_residual([clip_steps(c) for c in result.clips])
    return BatchRow(request.motion.name, "ok", "", str(result.subject["subject_id"]), result.category,
                    summary["outcome"]["risk"], o["mean_risk"], k["mean_risk"], o["tail_prob"], k["tail_prob"],
                    o["peak_l5s1_n"], k["peak_l5s1_n"], len(result.clips), o["clips_succeeded"], k["clips_succeeded"],
                    f"{motion.replace('_', ' ')} (mean {amount:.2f} deg)",
                    "; ".join(dict.fromkeys(w.name for w in result.warnings)), str(job.out))


def output_names(recordings: list[Path]) -> list[str]:
    """One folder name per recording: its stem (AMASS suffixes removed) as a slug, numbered when two collide."""
    names, seen = [], {}
    for path in recordings:
        stem = path.name
        for suffix in ("_poses.npz", "_stageii.npz", ".npz"):
            if stem.endswith(suffix):
                stem = stem[: -len(suffix)]
                break
        base = slug(stem) or "recording"
        seen[base] = seen.get(base, 0) + 1
        names.append(base if seen[base] == 1 else f"{base}-{seen[base]}")
    return names


def run_batch(spec: str, request: CorrectionRequest, out_root: Path, workers_tsv: Path | None, force: bool,
              threshold_deg: float, gif: bool, jobs: int = 1) -> list[BatchRow]:
    """Correct every recording of ``spec`` (module docstring) into ``out_root``; writes the
    summary and returns its rows (failures included)."""
    from ergorl.parallel import map_isolated

    recordings, root = find_recordings(spec)
    workers = read_workers(workers_tsv) if workers_tsv is not None else None
    if workers is None and request.subject_file is None and request.subject_id is None:
        raise ConfigError("no subject: give --subjects workers.tsv (one worker per recording), or --subject FILE / "
                          "--subject-id for all recordings")
    out_root.mkdir(parents=True, exist_ok=True)
    names = output_names(recordings)
    rows: dict[int, BatchRow] = {}
    items: list[tuple[int, BatchJob]] = []
    for i, (path, name) in enumerate(zip(recordings, names)):
        job = BatchJob(replace(request, motion=path, progress=False), out_root / name, force, threshold_deg, gif)
        if workers is not None:
            try:
                job = replace(job, worker=worker_of(path, root, workers, workers_tsv), table=workers_tsv)
            except ConfigError as exc:
                log.warning("%s: skipped: %s", path, exc)
                rows[i] = BatchRow(path.name, "failed", str(exc), out=str(out_root / name))
                continue
        items.append((i, job))
    if workers is not None:
        matched = set()
        for path in recordings:
            for key in (path.name, _relative(path, root)):
                if key in workers:
                    matched.add(key)
        for name in sorted(set(workers) - matched):
            log.warning("%s: row %r matches no recording of %s; it is not used", workers_tsv, name, spec)
    log.info("correcting %d recording(s) of %s into %s with %d job(s)", len(items), spec, out_root, jobs)
    mapped = map_isolated(_run_item, items, lambda item: str(item[1].out), max(1, int(jobs)), "correct",
                          unit="recording")
    for (i, _), row in mapped.done:
        rows[i] = row
    failed = {f.name: f.reason for f in mapped.failed}
    for i, job in items:
        if i not in rows:
            rows[i] = BatchRow(job.request.motion.name, "failed", failed.get(str(job.out), "failed"), out=str(job.out))
    ordered = [rows[i] for i in sorted(rows)]
    write_summary(ordered, out_root)
    return ordered


def _run_item(item: tuple[int, BatchJob]) -> BatchRow:
    """:func:`run_job`, a failure returned as a ``failed`` row: the project's errors take several
    constructor arguments and do not survive the trip back from a worker process (an exception
    that cannot be unpickled breaks the whole process pool)."""
    job = item[1]
    try:
        return run_job(job)
    except Exception as exc:  # one bad recording never kills the batch
        log.warning("%s failed: %s: %s", job.request.motion, type(exc).__name__, exc)
        return BatchRow(job.request.motion.name, "failed", f"{type(exc).__name__}: {exc}", out=str(job.out))


def write_summary(rows: list[BatchRow], out_root: Path) -> tuple[Path, Path]:
    """``summary.csv`` and ``summary.md`` of a batch (module docstring)."""
    table = pd.DataFrame([{k: v for k, v in asdict(r).items() if k != "extra"} for r in rows], columns=list(SUMMARY_COLUMNS))
    csv = out_root / "summary.csv"
    table.to_csv(csv, index=False)
    ok = table[table["status"] == "ok"]
    lines = [f"# ergorl correct: {len(table)} recording(s), {len(ok)} corrected, {len(table) - len(ok)} failed", "",
             "Mean risk and tail probability: teacher-scored (REBA 1-15); verdict: lower / unchanged (within the "
             "teacher's seed noise) / higher, as in each report.json's outcome.", "",
             "| recording | status | category | risk before -> after (verdict) | tail before -> after | "
             "peak L5/S1 before -> after | clips succeeded before -> after | main correction | warnings |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.status != "ok":
            lines.append(f"| {r.recording} | failed: {r.error.replace('|', '/')} | | | | | | | |")
            continue
        lines.append(f"| {r.recording} | ok | {r.category} | {r.mean_risk_original:.2f} -> {r.mean_risk_corrected:.2f} "
                     f"({r.risk_verdict}) | {r.tail_prob_original:.3f} -> {r.tail_prob_corrected:.3f} | "
                     f"{r.peak_l5s1_n_original / 1000:.2f} -> {r.peak_l5s1_n_corrected / 1000:.2f} kN | "
                     f"{r.clips_succeeded_original} -> {r.clips_succeeded_corrected} of {r.clips} | {r.main_correction} | "
                     f"{r.warnings} |")
    md = out_root / "summary.md"
    md.write_text("\n".join(lines) + "\n")
    log.info("wrote %s and %s", csv, md)
    return csv, md
