"""Readable summaries of the files ErgoRL reads and writes (``ergorl data inspect``).

Recognised: AMASS motion files (SMPL+H ``_poses.npz``, SMPL-X ``_stageii.npz``), BABEL json, and
the workflow's own clip (``results/clips/data/*.npz``) and retargeted reference
(``results/retarget/data/*.npz``) files, told apart by their arrays.
"""

from __future__ import annotations

import zipfile
from collections import Counter
from pathlib import Path

import numpy as np

from ergorl.data.amass import load_amass
from ergorl.data.babel import load_babel_file
from ergorl.errors import DataFormatError

CLIP_KEYS = frozenset({"root_orient", "pose_body", "trans", "joints", "frame_actions", "category"})
REFERENCE_KEYS = frozenset({"qpos", "qvel", "key_positions", "category"})
HELP = "expected an AMASS .npz, a BABEL .json, or a clip / reference .npz written by the workflow"


def summarize_amass(path: Path) -> str:
    m = load_amass(path)
    betas = np.array2string(m.betas[:16], precision=2, max_line_width=120)
    return "\n".join([
        f"AMASS file   {path}",
        f"flavour      {'SMPL-X N (_stageii)' if m.flavour == 'smplx' else 'SMPL+H G (_poses)'}",
        f"frames       {m.n_frames}",
        f"fps          {m.fps:g}",
        f"duration     {m.duration_s:.2f} s",
        f"gender       {m.gender}",
        f"betas ({m.betas.size})  {betas}",
        f"root height  {m.trans[:, 2].min():.3f} .. {m.trans[:, 2].max():.3f} m (z-up)",
    ])


def _phases(labels: np.ndarray) -> str:
    runs = [str(labels[0])] if len(labels) else []
    for label in labels[1:]:
        if str(label) != runs[-1]:
            runs.append(str(label))
    return " > ".join(label or "-" for label in runs)


def summarize_clip(path: Path, arrays: dict[str, np.ndarray]) -> str:
    joints, fps = arrays["joints"], float(arrays["fps"])
    return "\n".join([
        f"clip file    {path} (rule clips)",
        f"category     {arrays['category']}",
        f"frames       {len(joints)} at {fps:g} Hz ({len(joints) / fps:.2f} s)",
        f"gender       {arrays['gender']}",
        f"joints       {joints.shape[1]} SMPL joints, pelvis height {joints[:, 0, 2].min():.3f} .. "
        f"{joints[:, 0, 2].max():.3f} m",
        f"phases       {_phases(arrays['frame_actions'])}",
    ])


def summarize_reference(path: Path, arrays: dict[str, np.ndarray]) -> str:
    qpos = arrays["qpos"]
    fps = float(arrays["fps"]) if "fps" in arrays else float("nan")
    lines = [
        f"reference    {path} (rule retarget)",
        f"category     {arrays['category']}",
        f"frames       {len(qpos)} at {fps:g} Hz, nq {qpos.shape[1]} (free root + {qpos.shape[1] - 7} hinges)",
        f"root height  {qpos[:, 2].min():.3f} .. {qpos[:, 2].max():.3f} m",
    ]
    if "static_support" in arrays:
        lines.append(f"static       {float(np.mean(arrays['static_support'])):.0%} of frames with the COM over the soles")
    if "phase_labels" in arrays:
        lines.append(f"phases       {_phases(arrays['phase_labels'])}")
    return "\n".join(lines)


def summarize_babel(path: Path) -> str:
    split = path.stem
    sequences, failures = load_babel_file(path, split)
    counts = Counter(cat for s in sequences for lab in s.labels for cat in (lab.act_cat or ("<none>",)))
    frame_level = sum(s.frame_level for s in sequences)
    lines = [
        f"BABEL file   {path}",
        f"sequences    {len(sequences)} ({frame_level} with frame labels, {len(sequences) - frame_level} sequence labels only)",
        f"duration     {sum(s.dur for s in sequences) / 60:.1f} min",
        f"malformed    {len(failures)}",
        "labels per act_cat:",
    ]
    lines += [f"  {n:6d}  {cat}" for cat, n in counts.most_common()]
    return "\n".join(lines)


def _summarize_npz(path: Path) -> str:
    if not zipfile.is_zipfile(path):  # numpy would report a pickle for any non-zip file
        raise DataFormatError(path, "not an .npz archive (no zip signature; an .npz is a zip of .npy arrays)", HELP)
    try:
        with np.load(path, allow_pickle=False) as npz:
            keys = set(npz.files)
            arrays = {k: npz[k] for k in keys & (CLIP_KEYS | REFERENCE_KEYS | {"fps", "gender", "static_support",
                                                                              "phase_labels"})}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise DataFormatError(path, f"not a readable .npz archive ({exc})", HELP) from exc
    if CLIP_KEYS <= keys:
        return summarize_clip(path, arrays)
    if REFERENCE_KEYS <= keys:
        return summarize_reference(path, arrays)
    return summarize_amass(path)


def summarize(path: str | Path) -> str:
    """Summary of one file; raises :class:`DataFormatError` naming the file and the problem."""
    path = Path(path)
    if not path.exists():
        raise DataFormatError(path, "no such file", HELP)
    if path.suffix == ".npz":
        return _summarize_npz(path)
    if path.suffix == ".json":
        return summarize_babel(path)
    raise DataFormatError(path, f"unknown file type {path.suffix!r}", HELP)
