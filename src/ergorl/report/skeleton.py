"""Keypoint skeletons of the retargeting (SMPL targets and humanoid sites alike) for the report
figures: bones, the body's heading, trunk flexion and the body-frame projection."""

from __future__ import annotations

import numpy as np

from ergorl.sim.retarget import KEYPOINTS
from ergorl.sim.scenes import root_yaw

K = {name: i for i, name in enumerate(KEYPOINTS)}
# Skeleton lines over the retargeting keypoints; the trunk (pelvis - neck - head) is added by
# :func:`segments`, the neck being the midpoint of the shoulders.
LIMB_CHAINS = (("thigh", "shin"), ("shin", "foot"), ("foot", "toe"), ("upper_arm", "lower_arm"), ("lower_arm", "hand"))
BONES = [("pelvis", f"{s}_thigh") for s in ("left", "right")] + [
    (f"{s}_{a}", f"{s}_{b}") for s in ("left", "right") for a, b in LIMB_CHAINS
] + [("left_upper_arm", "right_upper_arm")]


def neck(points: np.ndarray) -> np.ndarray:
    """Midpoint of the shoulders (``*_upper_arm`` keypoints) of one (keypoints, 3) frame."""
    return 0.5 * (points[K["left_upper_arm"]] + points[K["right_upper_arm"]])


def segments(points: np.ndarray) -> list[np.ndarray]:
    """The skeleton's line segments, each (2, 3), of one (keypoints, 3) frame."""
    lines = [points[[K[a], K[b]]] for a, b in BONES]
    top = neck(points)
    return lines + [np.stack([points[K["pelvis"]], top]), np.stack([top, points[K["head_centre"]]])]


def heading_rad(qpos: np.ndarray) -> float:
    """Yaw of the free root of one ``qpos`` row: the body's facing direction (the humanoid faces
    its pelvis frame's +x); :func:`ergorl.sim.scenes.root_yaw` for a single frame."""
    return float(root_yaw(np.asarray(qpos)[None])[0])


def trunk_flexion_deg(points: np.ndarray) -> float:
    """Angle between the pelvis -> neck line and the vertical, in degrees (0: upright)."""
    trunk = neck(points) - points[K["pelvis"]]
    return float(np.degrees(np.arccos(np.clip(trunk[2] / np.linalg.norm(trunk), -1.0, 1.0))))


def body_frame(points: np.ndarray, origin_xy: np.ndarray, heading: float) -> np.ndarray:
    """Points as (forward, lateral-left, up) coordinates in metres relative to ``origin_xy`` on the
    floor, forward along ``heading`` (radians)."""
    c, s = np.cos(heading), np.sin(heading)
    rel = np.asarray(points, dtype=float) - np.array([origin_xy[0], origin_xy[1], 0.0])
    return np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1], rel[..., 2]], axis=-1)
