"""Figure 2 and the retargeting check: skeleton geometry helpers and the PNGs."""

from __future__ import annotations

import math

import matplotlib.image as mpimg
import mujoco
import numpy as np
import pandas as pd
import pytest

from ergorl.report.postures import PANELS, Example, plot_postures, write_posture_figures
from ergorl.report.retarget_check import keypoint_error_cm, plot_retarget_check
from ergorl.report.skeleton import K, body_frame, heading_rad, segments, trunk_flexion_deg
from ergorl.sim.humanoid import stand_qpos, write_humanoid_xml
from ergorl.sim.retarget import KEYPOINTS

STANDING = {"pelvis": (0.0, 0.0, 0.9), "head_centre": (0.0, 0.0, 1.65)}
for _sign, _side in ((1, "left"), (-1, "right")):
    STANDING.update({f"{_side}_thigh": (0.0, 0.1 * _sign, 0.85), f"{_side}_shin": (0.0, 0.1 * _sign, 0.48),
                     f"{_side}_foot": (0.0, 0.1 * _sign, 0.08), f"{_side}_toe": (0.12, 0.1 * _sign, 0.02),
                     f"{_side}_upper_arm": (0.0, 0.2 * _sign, 1.4), f"{_side}_lower_arm": (0.0, 0.25 * _sign, 1.1),
                     f"{_side}_hand": (0.0, 0.25 * _sign, 0.85)})


def standing_points() -> np.ndarray:
    return np.array([STANDING[name] for name in KEYPOINTS])


def yaw_qpos(yaw: float, nq: int = 7) -> np.ndarray:
    qpos = np.zeros(nq)
    qpos[2], qpos[3], qpos[6] = 0.9, math.cos(yaw / 2), math.sin(yaw / 2)
    return qpos


def test_heading_and_body_frame():
    assert heading_rad(yaw_qpos(math.radians(30))) == pytest.approx(math.radians(30))
    # facing +y: a point 1 m along +x lies 1 m to the body's right
    assert body_frame(np.array([[1.0, 0.0, 0.5]]), np.zeros(2), math.pi / 2) == pytest.approx(np.array([[0, -1, 0.5]]))
    assert body_frame(np.array([[3.0, 2.0, 0.0]]), np.array([1.0, 2.0]), 0.0) == pytest.approx(np.array([[2, 0, 0]]))


def test_trunk_flexion_and_segments():
    points = standing_points()
    assert trunk_flexion_deg(points) == pytest.approx(0.0)
    points[K["left_upper_arm"]] = (0.5, 0.2, 1.4)
    points[K["right_upper_arm"]] = (0.5, -0.2, 1.4)
    assert trunk_flexion_deg(points) == pytest.approx(45.0)  # neck 0.5 m forward, 0.5 m above the pelvis
    assert len(segments(points)) == 15 and all(s.shape == (2, 3) for s in segments(points))


def test_keypoint_error_in_cm():
    targets = standing_points()
    achieved = targets.copy()
    achieved[0, 2] += 0.16  # 16 cm off at one of 16 keypoints
    assert keypoint_error_cm(targets, achieved) == pytest.approx((1.0, 16.0))


def examples() -> list[Example]:
    bent = standing_points()
    bent[[K["left_upper_arm"], K["right_upper_arm"]], 0] = 0.4
    return [Example(panel, "S1", "unused.npz", 3, yaw_qpos(0.3 * i), bent, bent + 0.01)
            for i, panel in enumerate(PANELS)]


def test_figures_are_pngs_of_the_expected_size(tmp_path):
    images = [np.full((64, 48, 3), 200, np.uint8)] * 3
    postures = mpimg.imread(plot_postures(examples(), images, tmp_path / "postures.png"))
    assert postures.shape[:2] == (708, 1440)  # 12 x 5.9 in at 120 dpi
    check = mpimg.imread(plot_retarget_check(examples(), images, tmp_path / "check.png"))
    assert check.shape[:2] == (1400, 1260)  # 12.6 x 14 in at 100 dpi
    assert postures[..., :3].std() > 0.02 and check[..., :3].std() > 0.02


def test_write_posture_figures_renders_a_retargeted_clip(tmp_path):
    xml = write_humanoid_xml(None, tmp_path / "humanoids" / "S1.xml")
    model = mujoco.MjModel.from_xml_path(str(xml))
    qpos = np.repeat(stand_qpos(model)[None], 4, axis=0)
    keys = np.zeros((4, 5, 3))
    keys[:, 4, 2] = [1.6, 1.2, 1.4, 1.5]  # head lowest at frame 1
    points = np.repeat(standing_points()[None], 4, axis=0)
    np.savez(tmp_path / "clip.npz", qpos=qpos, key_positions=keys, targets=points, achieved=points)
    index = pd.DataFrame({"subject_id": ["S1"], "category": ["stoop_bend"], "path": [str(tmp_path / "clip.npz")]})
    write_posture_figures(index, tmp_path / "humanoids", tmp_path / "postures.png", tmp_path / "check.png")
    assert mpimg.imread(tmp_path / "postures.png").shape[:2] == (708, 480)  # one panel: 4 x 5.9 in
    assert mpimg.imread(tmp_path / "check.png").shape[:2] == (1400, 420)
