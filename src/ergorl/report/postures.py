"""Rule ``postures``: the paper's Figure 2 (representative postures of retargeted clips, side view
with a backdrop and a 1 m scale pole) and the SMPL-skeleton vs humanoid check image
(:mod:`ergorl.report.retarget_check`)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd

from ergorl.report.canvas import plt, save_figure
from ergorl.report.retarget_check import plot_retarget_check
from ergorl.report.skeleton import heading_rad, trunk_flexion_deg
from ergorl.sim.render import Ruler, render_states

log = logging.getLogger(__name__)

RULER = Ruler(length_m=1.0, band_m=0.25, offset_m=-0.8)
SIDE_ELEVATION_DEG = -6.0
CAMERA_DISTANCE_M = 3.4
LOOKAT_HEIGHT_M = 1.0  # frames -0.4 to 2.4 m: room for raised hands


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


@dataclass(frozen=True)
class Example:
    """One panel's clip and frame, with what the figures show of it."""

    panel: Panel
    subject_id: str
    path: str
    frame: int
    qpos: np.ndarray
    targets: np.ndarray  # (keypoints, 3) SMPL targets at the frame
    achieved: np.ndarray  # (keypoints, 3) humanoid keypoints at the frame

    @property
    def title(self) -> str:
        return self.panel.title

    @property
    def heading(self) -> float:
        return heading_rad(self.qpos)

    @property
    def side_azimuth_deg(self) -> float:
        """MuJoCo camera azimuth that views the body from its left side (facing right in the image)."""
        return float(np.degrees(self.heading)) + 90.0

    @property
    def trunk_flexion_deg(self) -> float:
        return trunk_flexion_deg(self.achieved)


def representative_frame(reference: dict, score: str) -> int:
    keys = reference["key_positions"]  # right_hand, left_hand, right_foot, left_foot, head
    if score == "lowest_head":
        return int(np.argmin(keys[:, 4, 2]))
    if score == "lowest_pelvis":
        return int(np.argmin(reference["qpos"][:, 2]))
    return int(np.argmax(keys[:, :2, 2].max(axis=1)))


def pick_examples(index: pd.DataFrame) -> list[Example]:
    """The most pronounced frame of each panel's category over the retargeted clips (first 20 per category)."""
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
                best = (value, Example(panel, row.subject_id, row.path, t, ref["qpos"][t], ref["targets"][t],
                                       ref["achieved"][t]))
        picks.append(best[1])
    return picks


def render_side_views(examples: list[Example], humanoid_dir: str | Path, width: int = 480,
                      height: int = 640) -> list[np.ndarray]:
    """Side-view render of each example's humanoid (backdrop, scale pole behind the body)."""
    images = []
    for ex in examples:
        model = mujoco.MjModel.from_xml_path(str(Path(humanoid_dir) / f"{ex.subject_id}.xml"))
        images += render_states(model, [ex.qpos], width, height, azimuth=ex.side_azimuth_deg,
                                elevation=SIDE_ELEVATION_DEG, distance=CAMERA_DISTANCE_M, ruler=RULER,
                                lookat_height_m=LOOKAT_HEIGHT_M)
    return images


def plot_postures(examples: list[Example], images: list[np.ndarray], path: str | Path) -> Path:
    """Figure 2: one side-view render per example, titled with subject, frame and trunk flexion."""
    fig, axes = plt.subplots(1, len(examples), figsize=(4 * len(examples), 5.9), squeeze=False)
    for ax, ex, image in zip(axes[0], examples, images):
        ax.imshow(image)
        ax.set_title(f"{ex.panel.title}\n{ex.subject_id}, frame {ex.frame}, trunk flexion {ex.trunk_flexion_deg:.0f}°",
                     fontsize=10)
        ax.axis("off")
    fig.suptitle("Representative whole-body postures (retargeted, MuJoCo, side view)")
    fig.text(0.5, 0.015, f"Scale pole: {RULER.length_m:g} m in {100 * RULER.band_m:.0f} cm bands; "
             "trunk flexion: pelvis-neck line from vertical", ha="center", fontsize=9, color="0.3")
    fig.tight_layout(rect=(0, 0.035, 1, 0.95))
    return save_figure(fig, path, dpi=120)


def write_posture_figures(retarget_index: pd.DataFrame, humanoid_dir: str | Path, postures_png: str | Path,
                          check_png: str | Path) -> None:
    """Figure 2 and the retargeting check image of the same examples."""
    examples = pick_examples(retarget_index)
    images = render_side_views(examples, humanoid_dir)
    plot_postures(examples, images, postures_png)
    plot_retarget_check(examples, images, check_png)
