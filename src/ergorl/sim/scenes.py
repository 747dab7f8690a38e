"""Parameterised construction-like scenes built around a reference clip, and task metrics.

Every episode gets a scene sampled from a seed (parameters recorded with the episode):

* ``corridor_corner`` (clips whose root travels and turns): two straight corridor legs along the
  reference path, meeting at its point of largest heading change; parameters: corridor width,
  turn angle (the reference's heading change plus a random jitter of the second leg).
* ``low_clearance`` (clips whose root travels straight): a ceiling over the path at the
  reference's peak head height plus a random clearance margin; parameter: ceiling height.
* ``target_region`` (stationary clips: stoop, squat, reach, overhead work): a goal region at the
  working hand's extreme reference position (lowest for bends and crouches, farthest for reaches,
  highest for overhead work), jittered, with a random radius.

All scenes carry a virtual payload: a constant downward force at the hand frames for a mass
drawn from the configured range, producing trunk moments and L5/S1 loading.
Task metrics (:func:`task_metrics`): goal-reaching error and clearance violations (steps with
the head above the ceiling or a key body outside the corridor). Trajectory deviation from the
demonstration (pelvis and key bodies) is the executor's (``RolloutSummary.root_position_error_m``,
``key_body_error_mean_m``), measured once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ergorl.sim.tables import HAND_BODIES, KEY_SITE_INDEX, ROOT_QUAT, ROOT_XY

WALL_HEIGHT_M = 2.2
WALL_THICKNESS_M = 0.05
CEILING_THICKNESS_M = 0.05
HEAD_RADIUS_M = 0.10  # clearance the head needs above the head site
TRAVEL_THRESHOLD_M = 1.0  # root travel that makes a clip locomotion
TURN_THRESHOLD_DEG = 30.0
CORRIDOR_CLEARANCE_M = 0.08  # free space between the demonstration's key bodies and a wall


PAYLOAD_MODES = ("demo", "range")


@dataclass(frozen=True)
class SceneSettings:
    """Config section ``scenes``. The payload: ``payload_mode="demo"`` takes the clip's
    demonstration load times a factor drawn from ``payload_jitter``; ``"range"`` draws it from
    ``payload_kg`` (for data that records no load, e.g. AMASS)."""

    payload_mode: str = "demo"
    payload_jitter: tuple[float, float] = (0.8, 1.2)
    payload_kg: tuple[float, float] = (8.0, 20.0)
    corridor_width_m: tuple[float, float] = (1.0, 1.6)
    turn_jitter_deg: float = 5.0
    ceiling_margin_m: tuple[float, float] = (0.05, 0.15)
    goal_radius_m: tuple[float, float] = (0.10, 0.20)
    goal_jitter_m: float = 0.05

    def __post_init__(self) -> None:
        if self.payload_mode not in PAYLOAD_MODES:
            raise ValueError(f"scenes.payload_mode must be one of {PAYLOAD_MODES}, got {self.payload_mode!r}")

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> "SceneSettings":
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()})

    def draw_payload(self, rng: np.random.Generator, demo_load_kg: float) -> float:
        """One episode's payload (kg); one draw from ``rng`` in either mode."""
        if self.payload_mode == "range":
            return float(rng.uniform(*self.payload_kg))
        if not np.isfinite(demo_load_kg):
            raise ValueError("scenes.payload_mode: demo needs the clip's demo_load_kg, which is unknown here: give "
                             "data.demo_loads_tsv or set scenes.payload_mode: range")
        return float(demo_load_kg * rng.uniform(*self.payload_jitter))


@dataclass
class Scene:
    kind: str
    payload_kg: float
    params: dict[str, float] = field(default_factory=dict)
    goal: np.ndarray | None = None  # (3,) world position of the target region's centre
    walls: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # corridor legs (start, end) of the centreline
    clearance_geoms: tuple[str, ...] = ()

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Add the scene's static geoms to the world body of ``spec``."""
        world = spec.worldbody
        names = []
        width = self.params.get("corridor_width_m", 0.0)
        for i, (a, b) in enumerate(self.walls):
            direction = (b - a) / max(np.linalg.norm(b - a), 1e-9)
            normal = np.array([-direction[1], direction[0]])
            yaw = float(np.arctan2(direction[1], direction[0]))
            half_length = 0.5 * float(np.linalg.norm(b - a)) + 0.5 * width
            for side in (-1, 1):
                centre = 0.5 * (a + b) + side * (0.5 * width + WALL_THICKNESS_M) * normal
                name = f"scene_wall_{i}_{'left' if side > 0 else 'right'}"
                world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                               size=[half_length, WALL_THICKNESS_M, WALL_HEIGHT_M / 2],
                               pos=[centre[0], centre[1], WALL_HEIGHT_M / 2],
                               quat=Rotation.from_euler("z", yaw).as_quat(scalar_first=True),
                               rgba=[0.6, 0.6, 0.65, 0.4])
                names.append(name)
        if self.kind == "low_clearance":
            x0, x1 = self.params["passage_start_x"], self.params["passage_end_x"]
            h = self.params["ceiling_height_m"]
            world.add_geom(name="scene_ceiling", type=mujoco.mjtGeom.mjGEOM_BOX,
                           size=[(x1 - x0) / 2, 1.0, CEILING_THICKNESS_M / 2],
                           pos=[(x0 + x1) / 2, self.params["passage_centre_y"], h + CEILING_THICKNESS_M / 2],
                           rgba=[0.7, 0.5, 0.3, 0.4])
            names.append("scene_ceiling")
        if self.goal is not None:
            world.add_site(name="scene_goal", pos=self.goal.tolist(), size=[self.params["goal_radius_m"], 0, 0],
                           rgba=[0.1, 0.8, 0.2, 0.4])
        self.clearance_geoms = tuple(names)

    def record(self) -> dict[str, float | str]:
        """Flat parameters stored with each episode."""
        out: dict[str, float | str] = {"scene": self.kind, "payload_kg": self.payload_kg, **self.params}
        if self.goal is not None:
            out.update(goal_x=float(self.goal[0]), goal_y=float(self.goal[1]), goal_z=float(self.goal[2]))
        return out


def root_yaw(qpos: np.ndarray) -> np.ndarray:
    """Unwrapped heading (rad) of the pelvis: yaw of its forward (x) axis, from the free-joint quaternion."""
    w, x, y, z = qpos[:, ROOT_QUAT].T
    forward_x, forward_y = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z)
    return np.unwrap(np.arctan2(forward_y, forward_x))


def classify(qpos: np.ndarray) -> tuple[str, float]:
    """Scene kind for a reference (root travel and heading change), and the turn in degrees."""
    root_xy = qpos[:, ROOT_XY]
    if float(np.linalg.norm(root_xy[-1] - root_xy[0])) < TRAVEL_THRESHOLD_M:
        return "target_region", 0.0
    yaw = root_yaw(qpos)
    turn = float(np.degrees(yaw[-15:].mean() - yaw[:15].mean()))
    return ("corridor_corner" if abs(turn) >= TURN_THRESHOLD_DEG else "low_clearance"), turn


def corridor_legs(start: np.ndarray, yaw_start: float, end: np.ndarray, yaw_end: float,
                  margin_m: float = 0.5) -> list[tuple[np.ndarray, np.ndarray]]:
    """Centrelines of the two corridor legs: the line through ``start`` along ``yaw_start`` and
    the line through ``end`` along ``yaw_end`` meet at the corner (legs extended by a margin)."""
    d1 = np.array([np.cos(yaw_start), np.sin(yaw_start)])
    d2 = np.array([np.cos(yaw_end), np.sin(yaw_end)])
    # start + a d1 = end - b d2  ->  [d1, d2] (a, b) = end - start
    a, _ = np.linalg.solve(np.stack([d1, d2], axis=1), end - start)
    corner = start + a * d1
    return [(start - margin_m * d1, corner), (corner, end + margin_m * d2)]


def _working_hand_target(category: str, key_positions: np.ndarray, root_xy: np.ndarray) -> np.ndarray:
    hands = key_positions[:, [KEY_SITE_INDEX[h] for h in HAND_BODIES]]  # (T, 2, 3)
    if category == "overhead":
        score = hands[..., 2]
    elif category == "reach":
        score = np.linalg.norm(hands[..., :2] - root_xy[:, None], axis=-1)
    else:  # stoop/bend, crouch: hands lowest
        score = -hands[..., 2]
    t, h = np.unravel_index(np.argmax(score), score.shape)
    return hands[t, h]


def sample_scene(category: str, qpos: np.ndarray, key_positions: np.ndarray, rng: np.random.Generator,
                 settings: SceneSettings, demo_load_kg: float = float("nan")) -> Scene:
    """A scene around one reference clip (``qpos`` (T, 35), ``key_positions`` (T, 5, 3)); the
    payload per :meth:`SceneSettings.draw_payload` (``demo_load_kg``: the clip's, if known)."""
    root_xy = qpos[:, ROOT_XY]
    kind, turn = classify(qpos)
    payload = settings.draw_payload(rng, demo_load_kg)
    if kind == "corridor_corner":
        width = float(rng.uniform(*settings.corridor_width_m))
        yaw = root_yaw(qpos)
        jitter = float(rng.uniform(-settings.turn_jitter_deg, settings.turn_jitter_deg))
        legs = corridor_legs(root_xy[0], yaw[:15].mean(), root_xy[-1], yaw[-15:].mean() + np.radians(jitter))
        needed = 2.0 * (_max_distance_to_legs(key_positions[..., :2], legs) + CORRIDOR_CLEARANCE_M)
        width = max(width, needed)  # feasible: the demonstration fits with clearance to spare
        return Scene(kind, payload, {"corridor_width_m": width, "turn_angle_deg": turn + jitter}, walls=legs)
    if kind == "low_clearance":
        head_peak = float(key_positions[:, KEY_SITE_INDEX["head"], 2].max())
        margin = float(rng.uniform(*settings.ceiling_margin_m))
        xs = root_xy[:, 0]
        return Scene(kind, payload, {"ceiling_height_m": head_peak + HEAD_RADIUS_M + margin,
                                     "passage_start_x": float(xs.min() + 0.5), "passage_end_x": float(xs.max() - 0.5),
                                     "passage_centre_y": float(root_xy[:, 1].mean())})
    goal = _working_hand_target(category, key_positions, root_xy) + rng.uniform(-1, 1, 3) * settings.goal_jitter_m
    goal[2] = max(goal[2], 0.02)
    return Scene(kind, payload, {"goal_radius_m": float(rng.uniform(*settings.goal_radius_m))}, goal=goal)


def _distance_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    u = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[..., None] * ab), axis=-1)


def _max_distance_to_legs(xy: np.ndarray, legs: list[tuple[np.ndarray, np.ndarray]]) -> float:
    return float(np.min(np.stack([_distance_to_segment(xy, a, b) for a, b in legs]), axis=0).max())


def clearance_violations(scene: Scene, key_positions: np.ndarray) -> int:
    """Steps in which the head is above the ceiling or a key body leaves the corridor."""
    if scene.kind == "low_clearance":
        head = key_positions[:, KEY_SITE_INDEX["head"]]
        inside = (head[:, 0] >= scene.params["passage_start_x"]) & (head[:, 0] <= scene.params["passage_end_x"])
        return int(np.sum(inside & (head[:, 2] + HEAD_RADIUS_M > scene.params["ceiling_height_m"])))
    if scene.kind == "corridor_corner":
        distance = np.min(np.stack([_distance_to_segment(key_positions[..., :2], a, b) for a, b in scene.walls]), axis=0)
        return int(np.sum((distance > 0.5 * scene.params["corridor_width_m"]).any(axis=1)))
    return 0


def goal_error(scene: Scene, key_positions: np.ndarray, pelvis_xy: np.ndarray, ref_final_xy: np.ndarray) -> float:
    """Target region: closest approach of a hand to the goal, minus the radius (0 = reached);
    locomotion: final pelvis distance to the reference's end point."""
    if scene.goal is None:
        return float(np.linalg.norm(pelvis_xy[-1] - ref_final_xy))
    hands = key_positions[:, [KEY_SITE_INDEX[h] for h in HAND_BODIES]]
    closest = float(np.linalg.norm(hands - scene.goal, axis=-1).min())
    return max(0.0, closest - scene.params["goal_radius_m"])


END_REGION_RADIUS_M = 0.5  # locomotion: the end region around the demonstration's end point (the success criterion)
LOCOMOTION_SCENES = ("corridor_corner", "low_clearance")


def path_progress(pelvis_xy: np.ndarray, ref_path_xy: np.ndarray) -> float:
    """Share of the demonstration's pelvis path (arc length, ``ref_path_xy`` (T, 2)) covered: the
    farthest arc-length position of an executed pelvis point's nearest point on the path, over
    the path's length (1 = reached its end; 0 for a path shorter than 1 cm)."""
    path = np.asarray(ref_path_xy, dtype=float)
    seg = np.diff(path, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    total = float(lengths.sum())
    points = np.asarray(pelvis_xy, dtype=float)
    if total < 0.01 or len(points) == 0:
        return 0.0
    start = np.r_[0.0, np.cumsum(lengths)[:-1]]
    rel = points[:, None, :] - path[None, :-1, :]  # (P, S, 2)
    u = np.clip(np.einsum("psk,sk->ps", rel, seg) / np.maximum(lengths ** 2, 1e-12), 0.0, 1.0)
    distance = np.linalg.norm(rel - u[..., None] * seg[None], axis=-1)
    nearest = distance.argmin(axis=1)
    arc = start[nearest] + u[np.arange(len(points)), nearest] * lengths[nearest]
    return float(min(1.0, arc.max() / total))


def task_metrics(scene: Scene, key_positions: np.ndarray, pelvis_xy: np.ndarray,
                 ref_final_xy: np.ndarray, ref_path_xy: np.ndarray | None = None) -> dict[str, float]:
    """Goal error and clearance violations of a rollout (executed key bodies and pelvis, per step);
    ``ref_final_xy`` is the demonstration's end point. In a locomotion scene also
    ``path_progress`` (:func:`path_progress` along ``ref_path_xy``, the demonstration's pelvis
    path; NaN without it) and ``end_reached`` (final pelvis within ``END_REGION_RADIUS_M`` of the
    end point); both NaN in other scenes."""
    error = goal_error(scene, key_positions, pelvis_xy, ref_final_xy)
    locomotion = scene.kind in LOCOMOTION_SCENES
    progress = (path_progress(pelvis_xy, ref_path_xy) if locomotion and ref_path_xy is not None
                and len(pelvis_xy) else float("nan"))
    return {
        "goal_error_m": error,
        "clearance_violations": clearance_violations(scene, key_positions),
        "path_progress": progress,
        "end_reached": float(error <= END_REGION_RADIUS_M) if locomotion else float("nan"),
    }
