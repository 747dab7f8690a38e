"""Training pairs of the motion prior: H realised frames in, the next joint target out.

One **frame** of the prior's history is the pelvis height and the 28 hinge angles
(:data:`FRAME_SIZE` = 29), the same numbers as the policy's history block holds (the hinge angles
and ``qpos`` z of :func:`ergorl.rl.state.compact_frame`), so the prior conditions on nothing the
policy does not see (no subject descriptors, no scene). The **target** is the next joint target
(the 28 PD targets of the following control step).

Two sources, both of the workflow's own files:

* **references** (``results/retarget``): a clip as if the body followed it exactly: history =
  reference frames ``t - H + 1 .. t``, target = reference frame ``t + 1`` (the RTO target);
* **RTO rollouts** (``results/rto/episodes``): the realised states of PD tracking, which lag the
  targets and drift in the scene: history = realised frames ``k - H + 1 .. k``, target = the
  target applied at step ``k + 1``. These are the off-reference histories a policy's rollouts
  produce, and they teach the prior the lag between what a body does and what it is commanded.

Before a clip's or an episode's first frame the history repeats the reference's first frame, as
the environment's pre-roll does. Clips and episodes are kept whole per split (``split`` of the
retarget index), so validation measures held-out clips.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ergorl.errors import DataFormatError
from ergorl.sim.tables import HINGE_QPOS, JOINT_NAMES, ROOT_Z

log = logging.getLogger(__name__)

N_JOINTS = len(JOINT_NAMES)
FRAME_SIZE = 1 + N_JOINTS  # pelvis height, hinge angles
SOURCES = ("reference", "rto")


@dataclass(frozen=True)
class PriorPairs:
    """Histories (N, H, FRAME_SIZE) and next targets (N, 28), with each pair's clip and source."""

    history: np.ndarray
    target: np.ndarray
    clip_id: np.ndarray  # (N,) str
    source: np.ndarray  # (N,) int: index into SOURCES

    def __len__(self) -> int:
        return len(self.target)

    def subset(self, mask: np.ndarray) -> "PriorPairs":
        return PriorPairs(self.history[mask], self.target[mask], self.clip_id[mask], self.source[mask])

    @staticmethod
    def concat(parts: list["PriorPairs"], history_frames: int) -> "PriorPairs":
        if not parts:
            return PriorPairs(np.zeros((0, history_frames, FRAME_SIZE), np.float32), np.zeros((0, N_JOINTS), np.float32),
                              np.zeros(0, dtype=object), np.zeros(0, dtype=int))
        return PriorPairs(*(np.concatenate([getattr(p, name) for p in parts])
                            for name in ("history", "target", "clip_id", "source")))


def windows(frames: np.ndarray, first: np.ndarray, history_frames: int) -> np.ndarray:
    """History windows (T, H, F) ending at each row of ``frames`` (T, F), the rows before the
    first padded with ``first`` (F,)."""
    padded = np.concatenate([np.repeat(first[None], history_frames - 1, axis=0), frames], axis=0)
    view = np.lib.stride_tricks.sliding_window_view(padded, history_frames, axis=0)  # (T, F, H)
    return np.ascontiguousarray(np.swapaxes(view, 1, 2))


def reference_pairs(qpos: np.ndarray, history_frames: int, clip_id: str) -> PriorPairs:
    """Pairs of one reference clip: history up to frame t, target = frame t + 1's hinges."""
    frames = np.concatenate([qpos[:, ROOT_Z:ROOT_Z + 1], qpos[:, HINGE_QPOS]], axis=1).astype(np.float32)
    hist = windows(frames[:-1], frames[0], history_frames)
    n = len(hist)
    return PriorPairs(hist, frames[1:, 1:].copy(), np.full(n, clip_id, dtype=object), np.zeros(n, dtype=int))


def rollout_pairs(reference_qpos: np.ndarray, episode: dict[str, np.ndarray], steps: int, history_frames: int,
                  clip_id: str) -> PriorPairs:
    """Pairs of one RTO episode (``steps`` rows recorded): the realised frame after step k (row k;
    before step 0 the reference's frame 0) with the target applied at step k + 1."""
    start = np.concatenate([reference_qpos[0, ROOT_Z:ROOT_Z + 1], reference_qpos[0, HINGE_QPOS]]).astype(np.float32)
    realised = np.concatenate([episode["pelvis_position"][:steps, 2:3], episode["joint_angles"][:steps]], axis=1)
    realised = np.concatenate([start[None], realised.astype(np.float32)], axis=0)  # row j = state before step j
    targets = episode["targets"][:steps].astype(np.float32)
    ok = np.isfinite(realised).all(axis=1)
    last = int(np.argmin(ok)) if not ok.all() else len(realised)  # stop at the first non-finite state
    n = min(last, len(targets))
    hist = windows(realised[:n], start, history_frames)
    keep = np.isfinite(targets[:n]).all(axis=1)
    return PriorPairs(hist[keep], targets[:n][keep], np.full(int(keep.sum()), clip_id, dtype=object),
                      np.ones(int(keep.sum()), dtype=int))


def build_pairs(retarget_index: pd.DataFrame, rollouts: pd.DataFrame | None, episodes_dir: str | Path | None,
                split: str, history_frames: int, root: str | Path = ".") -> PriorPairs:
    """Every pair of ``split``'s clips: their references, and their RTO episodes when ``rollouts``
    (the ``rollouts.parquet`` table) is given. An unreadable file is logged and skipped."""
    root = Path(root)
    rows = retarget_index[retarget_index["split"] == split]
    parts: list[PriorPairs] = []
    references: dict[str, np.ndarray] = {}
    for row in rows.itertuples(index=False):
        path = root / row.path
        try:
            with np.load(path) as npz:
                qpos = np.asarray(npz["qpos"], dtype=float)
        except (OSError, KeyError, ValueError) as exc:
            log.warning("%s: skipped, not a readable reference (%s)", path, exc)
            continue
        references[row.clip_id] = qpos
        parts.append(reference_pairs(qpos, history_frames, row.clip_id))
    if rollouts is not None and episodes_dir is not None:
        for row in rollouts[rollouts["clip_id"].isin(references)].itertuples(index=False):
            path = Path(episodes_dir) / f"{row.episode_id}.npz"
            try:
                with np.load(path) as npz:
                    episode = {k: np.asarray(npz[k]) for k in ("pelvis_position", "joint_angles", "targets")}
            except (OSError, KeyError, ValueError, EOFError) as exc:
                log.warning("%s: skipped, not a readable RTO episode (%s)", path, exc)
                continue
            parts.append(rollout_pairs(references[row.clip_id], episode, int(row.steps), history_frames, row.clip_id))
    pairs = PriorPairs.concat(parts, history_frames)
    if not len(pairs):
        raise DataFormatError(root, f"no prior training pairs for split {split!r}",
                              "check that the retarget index has clips of that split and their files exist")
    log.info("split %s: %d pairs (%d reference, %d RTO) from %d clips", split, len(pairs),
             int((pairs.source == 0).sum()), int((pairs.source == 1).sum()), len(references))
    return pairs
