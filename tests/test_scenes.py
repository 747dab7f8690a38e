"""Scenes built around a reference, and the task metrics of a rollout in them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ergorl.sim.scenes import SceneSettings, classify, clearance_violations, sample_scene, task_metrics
from ergorl.sim.tables import HAND_BODIES, KEY_SITE_INDEX, KEY_SITES

T = 90


def reference(travel_m: float = 0.0, turn_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """qpos (T, 35) walking ``travel_m`` along x while turning ``turn_deg``, and key positions."""
    qpos = np.zeros((T, 35))
    yaw = np.radians(np.linspace(0.0, turn_deg, T))
    qpos[:, 0] = np.linspace(0.0, travel_m, T)
    qpos[:, 2] = 0.9
    qpos[:, 3:7] = Rotation.from_euler("z", yaw[:, None]).as_quat(scalar_first=True)
    keys = np.zeros((T, len(KEY_SITES), 3))
    keys[:] = qpos[:, None, :3]
    keys[:, KEY_SITE_INDEX["head"], 2] = 1.6
    for i, hand in enumerate(HAND_BODIES):
        keys[:, KEY_SITE_INDEX[hand]] += [0.3, 0.2 * (1 - 2 * i), 0.1]
    return qpos, keys


def test_scene_kind_follows_travel_and_turn():
    assert classify(reference()[0])[0] == "target_region"
    assert classify(reference(3.0)[0])[0] == "low_clearance"
    kind, turn = classify(reference(3.0, 90.0)[0])
    assert kind == "corridor_corner" and turn == pytest.approx(90.0 * 75 / 89, abs=0.1)  # last vs first 15 frames


@pytest.mark.parametrize("travel, turn", [(0.0, 0.0), (3.0, 0.0), (3.0, 90.0)])
def test_scenes_are_seeded_within_the_configured_ranges_and_fit_the_demonstration(travel, turn):
    qpos, keys = reference(travel, turn)
    settings = SceneSettings(payload_mode="range", payload_kg=(5.0, 6.0))
    a = sample_scene("reach", qpos, keys, np.random.default_rng(3), settings)
    b = sample_scene("reach", qpos, keys, np.random.default_rng(3), settings)
    assert a.record() == b.record() and 5.0 <= a.payload_kg <= 6.0
    assert clearance_violations(a, keys) == 0  # the demonstration itself never violates its scene
    if a.kind == "corridor_corner":
        assert a.params["corridor_width_m"] >= settings.corridor_width_m[0]
    if a.kind == "low_clearance":
        assert a.params["ceiling_height_m"] > 1.6
    if a.kind == "target_region":
        assert settings.goal_radius_m[0] <= a.params["goal_radius_m"] <= settings.goal_radius_m[1]


def test_task_metrics_goal_and_clearance():
    qpos, keys = reference()
    scene = sample_scene("reach", qpos, keys, np.random.default_rng(0), SceneSettings(), demo_load_kg=10.0)
    at_goal = keys.copy()
    at_goal[-1, KEY_SITE_INDEX[HAND_BODIES[0]]] = scene.goal
    metrics = task_metrics(scene, at_goal, qpos[:, :2], qpos[-1, :2])
    assert {k: metrics[k] for k in ("goal_error_m", "clearance_violations")} == {"goal_error_m": 0.0, "clearance_violations": 0}
    assert np.isnan(metrics["path_progress"]) and np.isnan(metrics["end_reached"])  # not a locomotion scene
    far = keys + [0.0, 0.0, 2.0]
    assert task_metrics(scene, far, qpos[:, :2], qpos[-1, :2])["goal_error_m"] > 1.0
    walk_q, walk_keys = reference(3.0)
    tunnel = sample_scene("turning_locomotion", walk_q, walk_keys, np.random.default_rng(0), SceneSettings(), 5.0)
    ducking_not = walk_keys.copy()
    ducking_not[:, KEY_SITE_INDEX["head"], 2] = tunnel.params["ceiling_height_m"]  # head hits the ceiling
    inside = (walk_keys[:, 0, 0] >= tunnel.params["passage_start_x"]) & (walk_keys[:, 0, 0] <= tunnel.params["passage_end_x"])
    metrics = task_metrics(tunnel, ducking_not, walk_q[:, :2], walk_q[-1, :2])
    assert metrics["clearance_violations"] == int(inside.sum()) > 0
    assert metrics["goal_error_m"] == pytest.approx(0.0)  # ended where the demonstration ends


def test_payload_follows_the_demonstration_or_the_range():
    qpos, keys = reference()
    demo = SceneSettings(payload_jitter=(0.8, 1.2))
    loads = [sample_scene("reach", qpos, keys, np.random.default_rng(s), demo, demo_load_kg=10.0).payload_kg
             for s in range(50)]
    assert 8.0 <= min(loads) and max(loads) <= 12.0 and np.std(loads) > 0.5
    ranged = SceneSettings(payload_mode="range", payload_kg=(5.0, 6.0))
    assert 5.0 <= sample_scene("reach", qpos, keys, np.random.default_rng(0), ranged, demo_load_kg=40.0).payload_kg <= 6.0
    # one draw either way, so the rest of the scene is the same random stream
    a = sample_scene("reach", qpos, keys, np.random.default_rng(1), demo, demo_load_kg=10.0)
    b = sample_scene("reach", qpos, keys, np.random.default_rng(1), ranged)
    assert a.params == b.params
    with pytest.raises(ValueError, match="payload_mode: range"):
        sample_scene("reach", qpos, keys, np.random.default_rng(0), demo)  # no load known
    with pytest.raises(ValueError, match="payload_mode"):
        SceneSettings(payload_mode="heavy")


def test_locomotion_task_metrics_progress_and_end_region():
    """Along an L-shaped 4 m path: a pelvis that stops halfway has progress 0.5 and has not reached
    the end region; one that reaches the end has 1.0; target-region scenes have NaN."""
    from ergorl.sim.scenes import Scene, path_progress

    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0]])
    assert path_progress(path[:3] + [0.0, 0.1], path) == pytest.approx(2.1 / 4.0)  # (2, 0.1) lies on the second leg
    assert path_progress(path, path) == pytest.approx(1.0)
    assert path_progress(path[:1], path) == pytest.approx(0.0)
    corridor = Scene("corridor_corner", 5.0, {"corridor_width_m": 1.0}, walls=[(path[0], path[2]), (path[2], path[4])])
    keys = np.zeros((3, 5, 3))
    half = task_metrics(corridor, keys, path[:3], path[-1], path)
    assert half["path_progress"] == pytest.approx(0.5) and half["end_reached"] == 0.0
    full = task_metrics(corridor, keys + [2.0, 2.0, 0.0], path, path[-1], path)
    assert full["path_progress"] == pytest.approx(1.0) and full["end_reached"] == 1.0
    goal = Scene("target_region", 5.0, {"goal_radius_m": 0.1}, goal=np.zeros(3))
    assert np.isnan(task_metrics(goal, keys, path[:3], path[-1], path)["path_progress"])
