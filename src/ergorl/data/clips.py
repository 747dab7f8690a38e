"""Rule ``clips``: BABEL-selected, 30 Hz, fixed-length clips with their SMPL joints.

For every BABEL sequence: resolve ``feat_p`` under the AMASS root, load the AMASS file,
resample to the control rate, pick windows of the configured categories, compute the SMPL
joints (z-up, metres) through smplx, and write one ``.npz`` per clip plus
``index.parquet``. A bad sequence is skipped and listed in ``skipped.tsv`` with its reason;
the run fails only when no valid clip remains.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path, PurePosixPath

import numpy as np
import pandas as pd
from tqdm import tqdm

from ergorl.smpl.model import SmplBodyModels
from ergorl.data.amass import load_amass
from ergorl.data.babel import BabelSequence, load_babel, resolve_feat_p, slug, subject_id_from_feat_p
from ergorl.data.resample import resample_motion
from ergorl.data.selection import categories_from_config, frame_actions, frame_mask, select_windows
from ergorl.data.workers import NEW_WORKERS, HeldoutWorkers, choose_heldout, mark_new_workers
from ergorl.outputs import PerClipOutputs
from ergorl.errors import DataFormatError, ErgoRLError
from ergorl.rates import CONTROL_FPS

log = logging.getLogger(__name__)

SKIPPED_COLUMNS = ["sid", "source", "stage", "reason"]
DURATION_MISMATCH_S = 0.5  # warn when BABEL's dur and the AMASS file disagree by more


@dataclass(frozen=True)
class ClipSettings:
    clip_frames: int = 240
    stride_frames: int = 60
    min_coverage: float = 0.5


@dataclass(frozen=True)
class Skipped:
    sid: str
    source: str
    stage: str  # "resolve" | "load" | "babel" | "segment"
    reason: str


def clip_id_for(feat_p: str, start_frame: int) -> str:
    stem = PurePosixPath(feat_p.replace("\\", "/")).name
    stem = stem[: -len("_poses.npz")] if stem.endswith("_poses.npz") else Path(stem).stem
    return f"{subject_id_from_feat_p(feat_p)}__{slug(stem)}__f{start_frame:05d}"


def _too_short_reasons(seq: BabelSequence, categories, n_frames: int, settings: ClipSettings) -> list[str]:
    """Why matched label runs gave no clip (logged, listed in skipped.tsv)."""
    reasons = []
    for category in categories:
        mask = frame_mask(seq.labels, category.match, n_frames, CONTROL_FPS)
        if mask.any():
            reasons.append(
                f"{category.name}: {mask.sum() / CONTROL_FPS:.1f} s of matching labels in a "
                f"{n_frames / CONTROL_FPS:.1f} s sequence give no {settings.clip_frames}-frame window "
                f"with coverage >= {settings.min_coverage}"
            )
    return reasons


def build_clips(
    amass_root: str | Path,
    babel_dir: str | Path,
    smpl_dir: str | Path,
    outputs: PerClipOutputs,
    categories_spec: dict,
    settings: ClipSettings,
    splits: tuple[str, ...] = ("train", "val"),
    demo_loads_tsv: str | Path | None = None,
    heldout: HeldoutWorkers | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """Select, resample and segment clips; write the index, the skipped entries and one npz per clip.

    ``demo_loads_tsv`` (optional, columns ``feat_p``, ``demo_load_kg``) gives the load carried in
    each recording; the index's ``demo_load_kg`` is NaN for sequences it does not list.
    ``heldout`` (``evaluation.heldout_subjects``; None: off) puts the clips of the held-out workers
    in the split ``new_workers`` (:mod:`ergorl.data.workers`, drawn with ``seed``); the index's
    ``babel_split`` keeps the BABEL split of every clip.
    Returns the index. Raises :class:`ErgoRLError` only when no valid clip remains.
    """
    loads = read_demo_loads(demo_loads_tsv) if demo_loads_tsv else {}
    data_dir = Path(outputs.data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    Path(outputs.index).parent.mkdir(parents=True, exist_ok=True)
    categories = categories_from_config(categories_spec)
    sequences, babel_failures = load_babel(babel_dir, splits)
    skipped = [Skipped(sid, "", "babel", reason) for sid, reason in babel_failures]
    models = SmplBodyModels(smpl_dir)
    rows = []
    for seq in tqdm(sequences, desc="clips", unit="seq", mininterval=2.0):
        try:
            rows += _clips_of_sequence(seq, amass_root, models, categories, settings, data_dir, skipped)
        except DataFormatError as exc:
            log.warning("skipping sequence %s: %s", seq.sid, exc)
            skipped.append(Skipped(seq.sid, seq.feat_p, "load", str(exc)))
    index = pd.DataFrame(rows)
    if not index.empty:
        index["demo_load_kg"] = index["source"].map(loads).astype(float)
    pd.DataFrame([asdict(s) for s in skipped], columns=SKIPPED_COLUMNS).to_csv(outputs.skipped, sep="\t", index=False)
    if index.empty:
        raise ErgoRLError(
            f"no valid clip from {len(sequences)} BABEL sequences ({len(skipped)} skipped; see {outputs.skipped}); "
            "check data.amass_root, data.babel_dir and selection.categories"
        )
    index = index.sort_values("clip_id").reset_index(drop=True)
    held = choose_heldout(index["subject_id"], heldout, seed) if heldout is not None else ()
    index = mark_new_workers(index, held)
    if held:
        log.info("new workers (held out of every training and validation split): %s, %d clips; seen workers: %d",
                 list(held), int((index["split"] == NEW_WORKERS).sum()), index["subject_id"].nunique() - len(held))
    index.to_parquet(outputs.index, index=False)
    log.info("%d clips from %d sequences (%d skipped entries); per category: %s",
             len(index), index["source"].nunique(), len(skipped), index["category"].value_counts().to_dict())
    return index


def _clips_of_sequence(seq, amass_root, models, categories, settings, data_dir, skipped) -> list[dict]:
    path = resolve_feat_p(seq.feat_p, amass_root)
    if path is None:
        reason = f"feat_p {seq.feat_p!r} not found under {amass_root} (also tried SMPL-X _stageii and renamed-dataset names)"
        log.warning("skipping sequence %s: %s", seq.sid, reason)
        skipped.append(Skipped(seq.sid, seq.feat_p, "resolve", reason))
        return []
    motion = load_amass(path)
    if abs(motion.duration_s - seq.dur) > DURATION_MISMATCH_S:
        log.warning("%s: BABEL dur %.2f s but the file lasts %.2f s", path, seq.dur, motion.duration_s)
    motion30 = resample_motion(motion, CONTROL_FPS)
    windows = select_windows(seq.labels, categories, motion30.n_frames, CONTROL_FPS,
                             settings.clip_frames, settings.stride_frames, settings.min_coverage)
    if not windows:
        for reason in _too_short_reasons(seq, categories, motion30.n_frames, settings):
            log.info("sequence %s: %s", seq.sid, reason)
            skipped.append(Skipped(seq.sid, seq.feat_p, "segment", reason))
        return []
    joints = models.joints(motion30)
    actions = frame_actions(seq.labels, motion30.n_frames, CONTROL_FPS)
    subject_id = subject_id_from_feat_p(seq.feat_p)
    rows = []
    for window in windows:
        sl = slice(window.start_frame, window.start_frame + settings.clip_frames)
        clip_id = clip_id_for(seq.feat_p, window.start_frame)
        clip_path = data_dir / f"{clip_id}.npz"
        np.savez(
            clip_path,
            root_orient=motion30.root_orient[sl], pose_body=motion30.pose_body[sl], trans=motion30.trans[sl],
            joints=joints[sl], betas=motion30.betas, gender=np.array(motion30.gender), fps=np.array(CONTROL_FPS),
            frame_actions=actions[sl], category=np.array(window.category),
        )
        rows.append({
            "clip_id": clip_id, "subject_id": subject_id, "category": window.category, "source": seq.feat_p,
            "split": seq.split, "start_frame": window.start_frame, "n_frames": settings.clip_frames,
            "fps": CONTROL_FPS, "coverage": window.coverage, "gender": motion.gender, "flavour": motion.flavour,
            "source_fps": motion.fps, "babel_sid": seq.sid, "amass_path": str(path), "path": str(clip_path),
        })
    return rows


DEMO_LOAD_COLUMNS = ("feat_p", "demo_load_kg")


def read_demo_loads(path: str | Path) -> dict[str, float]:
    """``feat_p`` -> load (kg) carried in that recording, from a TSV with columns feat_p, demo_load_kg."""
    path = Path(path)
    try:
        table = pd.read_csv(path, sep="\t")
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise DataFormatError(path, f"not a readable TSV ({exc})", "give a tab-separated file with columns feat_p, "
                              "demo_load_kg (data.demo_loads_tsv)") from exc
    missing = [c for c in DEMO_LOAD_COLUMNS if c not in table.columns]
    if missing:
        raise DataFormatError(path, f"missing columns {missing}", "the columns are feat_p and demo_load_kg")
    loads = pd.to_numeric(table["demo_load_kg"], errors="coerce")
    bad = table.loc[loads.isna() | (loads < 0), "feat_p"].tolist()
    if bad:
        raise DataFormatError(path, f"demo_load_kg is not a load >= 0 kg for {bad[:3]}", "write a number of kg per row")
    return dict(zip(table["feat_p"].astype(str), loads.astype(float)))


@dataclass
class Clip:
    """One clip as written by :func:`build_clips` (30 Hz, ``clip_frames`` frames)."""

    root_orient: np.ndarray
    pose_body: np.ndarray
    trans: np.ndarray
    joints: np.ndarray  # (T, 24, 3) z-up metres
    betas: np.ndarray
    gender: str
    fps: float
    frame_actions: np.ndarray
    category: str


def load_clip(path: str | Path) -> Clip:
    """Read a clip ``.npz`` written by the ``clips`` rule."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            return Clip(
                root_orient=npz["root_orient"], pose_body=npz["pose_body"], trans=npz["trans"],
                joints=npz["joints"], betas=npz["betas"], gender=str(npz["gender"]), fps=float(npz["fps"]),
                frame_actions=npz["frame_actions"], category=str(npz["category"]),
            )
    except (OSError, KeyError, ValueError) as exc:
        raise DataFormatError(path, f"not a clip file ({exc})", "rerun the clips rule") from exc
