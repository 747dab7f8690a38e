"""Readable summaries of AMASS and BABEL files (``ergorl data inspect``)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from ergorl.data.amass import load_amass
from ergorl.data.babel import load_babel_file
from ergorl.errors import DataFormatError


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


def summarize(path: str | Path) -> str:
    """Summary of an AMASS ``.npz`` or a BABEL ``.json``; raises :class:`DataFormatError` otherwise."""
    path = Path(path)
    if not path.exists():
        raise DataFormatError(path, "no such file", "give the path of an AMASS .npz or a BABEL .json")
    if path.suffix == ".npz":
        return summarize_amass(path)
    if path.suffix == ".json":
        return summarize_babel(path)
    raise DataFormatError(path, f"unknown file type {path.suffix!r}", "expected an AMASS .npz or a BABEL .json")
