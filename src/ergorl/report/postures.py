"""Rule ``postures``: the paper's Figure 2 (representative postures of retargeted clips) and a
side-by-side SMPL-skeleton vs humanoid check image."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ergorl.sim.render import render_states  # noqa: E402
from ergorl.sim.retarget import KEYPOINTS  # noqa: E402

log = logging.getLogger(__name__)

K = {name: i for i, name in enumerate(KEYPOINTS)}
# Skeleton lines over the retargeting keypoints (SMPL targets and humanoid sites alike).
BONES = [("pelvis", f"{s}_thigh") for s in ("left", "right")] + [
    (f"{s}_{a}", f"{s}_{b}") for s in ("left", "right")
    for a, b in (("thigh", "shin"), ("shin", "foot"), ("foot", "toe"), ("upper_arm", "lower_arm"), ("lower_arm", "hand"))
] + [("left_upper_arm", "right_upper_arm")]


@dataclass(frozen=True)
class Panel:
    title: str
    category: str
    score: str  # how the representative frame is chosen


PANELS = (
    Panel("Stoop / bend", "stoop_bend", "lowest_head"),
    Panel("Crouch", "crouch", "lowest_pelvis"),
    Panel("Overhead reach", "overhead", "highest_hand"),
)


def representative_frame(reference: dict, score: str) -> int:
    keys = reference["key_positions"]  # right_hand, left_hand, right_foot, left_foot, head
    if score == "lowest_head":
        return int(np.argmin(keys[:, 4, 2]))
    if score == "lowest_pelvis":
        return int(np.argmin(reference["qpos"][:, 2]))
    return int(np.argmax(keys[:, :2, 2].max(axis=1)))


def pick_examples(index: pd.DataFrame) -> list[tuple[Panel, pd.Series, int]]:
    """The most pronounced frame of each panel's category over the retargeted clips (train split first)."""
    picks = []
    for panel in PANELS:
        rows = index[index.category == panel.category]
        if rows.empty:
            log.warning("no %s clip to show", panel.category)
            continue
        best = None
        for row in rows.head(20).itertuples():
            ref = dict(np.load(row.path))
            t = representative_frame(ref, panel.score)
            value = {"lowest_head": -ref["key_positions"][t, 4, 2], "lowest_pelvis": -ref["qpos"][t, 2],
                     "highest_hand": ref["key_positions"][t, :2, 2].max()}[panel.score]
            if best is None or value > best[0]:
                best = (value, row, t)
        picks.append((panel, best[1], best[2]))
    return picks


def _skeleton(ax, points: np.ndarray, colour: str, label: str) -> None:
    for a, b in BONES:
        seg = points[[K[a], K[b]]]
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colour, lw=2)
    neck = 0.5 * (points[K["left_upper_arm"]] + points[K["right_upper_arm"]])
    for a, b in ((points[K["pelvis"]], neck), (neck, points[K["head_centre"]])):
        ax.plot(*np.stack([a, b]).T, color=colour, lw=2)
    ax.scatter(*points.T, color=colour, s=10, label=label)


def write_posture_figures(retarget_index: pd.DataFrame, humanoid_dir: str | Path, postures_png: str | Path,
                          check_png: str | Path) -> None:
    picks = pick_examples(retarget_index)
    renders = []
    for panel, row, t in picks:
        model = mujoco.MjModel.from_xml_path(str(Path(humanoid_dir) / f"{row.subject_id}.xml"))
        renders.append(render_states(model, [np.load(row.path)["qpos"][t]])[0])
    fig, axes = plt.subplots(1, len(picks), figsize=(4 * len(picks), 5.6))
    for ax, (panel, row, t), image in zip(np.atleast_1d(axes), picks, renders):
        ax.imshow(image)
        ax.set_title(f"{panel.title}\n{row.subject_id}, frame {t}", fontsize=10)
        ax.axis("off")
    fig.suptitle("Representative whole-body postures (retargeted, MuJoCo)")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(postures_png, dpi=120)
    plt.close(fig)

    fig = plt.figure(figsize=(4 * len(picks), 9))
    for i, ((panel, row, t), image) in enumerate(zip(picks, renders)):
        ref = np.load(row.path)
        ax = fig.add_subplot(2, len(picks), i + 1, projection="3d")
        _skeleton(ax, ref["targets"][t], "tab:orange", "SMPL joints")
        _skeleton(ax, ref["achieved"][t], "tab:blue", "humanoid")
        centre = ref["targets"][t].mean(axis=0)
        for setter, c in zip((ax.set_xlim, ax.set_ylim), centre[:2]):
            setter(c - 0.9, c + 0.9)
        ax.set_zlim(0, 1.8)
        ax.view_init(elev=10, azim=-135)
        err = np.linalg.norm(ref["achieved"][t] - ref["targets"][t], axis=-1).mean() * 100
        ax.set_title(f"{panel.title}: mean keypoint error {err:.1f} cm", fontsize=9)
        if i == 0:
            ax.legend(loc="upper left", fontsize=8)
        ax2 = fig.add_subplot(2, len(picks), len(picks) + i + 1)
        ax2.imshow(image)
        ax2.axis("off")
    fig.suptitle("Retargeting check: SMPL skeleton (orange) vs humanoid keypoints (blue), and the humanoid")
    fig.tight_layout()
    fig.savefig(check_png, dpi=110)
    plt.close(fig)
    log.info("wrote %s and %s", postures_png, check_png)
