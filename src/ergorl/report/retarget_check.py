"""``results/figures/retarget_check.png``: SMPL target skeleton vs the humanoid's keypoints for
each Figure 2 example, as side (sagittal) and front (frontal) projections in the body's frame
with metric axes, above the humanoid's render."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
from matplotlib.axes import Axes

from ergorl.report.canvas import plt, save_figure
from ergorl.report.skeleton import K, body_frame, segments

SMPL_STYLE = {"color": "tab:orange", "lw": 5.0, "alpha": 0.6, "solid_capstyle": "round"}
HUMANOID_STYLE = {"color": "tab:blue", "lw": 1.6}
HEIGHT_RANGE_M = (-0.05, 2.2)
HALF_WIDTH_M = 0.9


class Posed(Protocol):
    """What the check needs of one example (see :class:`ergorl.report.postures.Example`)."""

    title: str
    targets: np.ndarray
    achieved: np.ndarray
    heading: float


def keypoint_error_cm(targets: np.ndarray, achieved: np.ndarray) -> tuple[float, float]:
    """Mean and maximum keypoint distance between two (keypoints, 3) frames, in cm."""
    err = 100 * np.linalg.norm(np.asarray(achieved) - np.asarray(targets), axis=-1)
    return float(err.mean()), float(err.max())


def _projection(ax: Axes, targets: np.ndarray, achieved: np.ndarray, axis: int, xlabel: str) -> None:
    for points, style, marker, label in ((targets, SMPL_STYLE, "o", "SMPL joints (target)"),
                                         (achieved, HUMANOID_STYLE, ".", "humanoid keypoints")):
        for k, seg in enumerate(segments(points)):
            ax.plot(seg[:, axis], seg[:, 2], **style, label=label if k == 0 else None)
        ax.plot(points[:, axis], points[:, 2], marker, color=style["color"], ms=4 if marker == "o" else 5, ls="none")
    ax.axhline(0.0, color="0.5", lw=1)
    ax.set(xlim=(-HALF_WIDTH_M, HALF_WIDTH_M), ylim=HEIGHT_RANGE_M, xlabel=xlabel, ylabel="height above floor (m)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)


def plot_retarget_check(examples: Sequence[Posed], images: Sequence[np.ndarray], path: str | Path) -> Path:
    """Per example (columns): side projection (forward vs height), front projection (left vs
    height) of both skeletons, relative to the pelvis on the floor, and the humanoid's render."""
    n = len(examples)
    fig, axes = plt.subplots(3, n, figsize=(4.2 * n, 14), squeeze=False, gridspec_kw={"height_ratios": [1, 1, 1.15]})
    for i, (ex, image) in enumerate(zip(examples, images)):
        origin = ex.targets[K["pelvis"], :2]
        targets, achieved = body_frame(ex.targets, origin, ex.heading), body_frame(ex.achieved, origin, ex.heading)
        mean_cm, max_cm = keypoint_error_cm(ex.targets, ex.achieved)
        _projection(axes[0, i], targets, achieved, 0, "forward from pelvis (m)")
        axes[0, i].set_title(f"{ex.title}: side view\nkeypoint error mean {mean_cm:.1f} cm, max {max_cm:.1f} cm",
                             fontsize=10)
        _projection(axes[1, i], targets, achieved, 1, "to the body's left (m)")
        axes[1, i].set_title(f"{ex.title}: front view", fontsize=10)
        axes[2, i].imshow(image)
        axes[2, i].set_title(f"{ex.title}: humanoid (MuJoCo)", fontsize=10)
        axes[2, i].axis("off")
    axes[0, 0].legend(loc="upper left", fontsize=8)
    fig.suptitle("Retargeting check: SMPL joints (orange, wide) vs humanoid keypoints (blue, thin)")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return save_figure(fig, path, dpi=100)
