"""Recorded evaluation episodes: every control step of every episode, for metrics and figures.

:func:`record_episodes` plays a list of initialisations on the slots of a
:class:`~ergorl.rl.env.CorrectionBatch` (the policy once per lockstep for all slots, as
:func:`ergorl.rl.rollout.run_episodes` does) and keeps, per episode, an :class:`EpisodeRecord`:
the commanded joint targets (demonstration + applied residual), the residuals, the humanoid's
qpos / qvel and actuator torques, L5/S1 compression, the key bodies' and the pelvis's positions
beside the demonstration's, the risk student's mu / rho and the window features of every step
(the input of the teacher, :mod:`ergorl.evaluation.scoring`), and how it ended: termination
reason, goal error and clearance violations (:func:`ergorl.sim.scenes.task_metrics`).

Step ``t`` (0-based) is the transition into state ``t + 1``; its window ends at that state.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from ergorl.risk.posture import BODIES
from ergorl.rl.env import N_ACTUATORS, CorrectionBatch
from ergorl.sim.scenes import task_metrics
from ergorl.sim.tables import HINGE_QPOS, KEY_SITES, ROOT_BODY, ROOT_POS, ROOT_XY

Policy = Callable[[np.ndarray], np.ndarray]
_KEY_ROWS = np.array([BODIES.index(name) for name in KEY_SITES])
_ROOT_ROW = BODIES.index(ROOT_BODY)
STEP_ARRAYS = ("targets", "residual", "qpos", "qvel", "torque", "l5s1_n", "key_positions", "reference_key_positions",
               "pelvis", "reference_pelvis", "mu_hat", "rho_hat")


@dataclass
class EpisodeRecord:
    """One evaluated episode: identity, per-step arrays (leading axis: executed steps) and outcome."""

    episode: int
    clip_id: str
    category: str
    subject_id: str
    scene_index: int
    scene_kind: str
    payload_kg: float
    planned_steps: int  # steps to the clip's end (the horizon when nothing terminates)
    goal_frame: int  # the reference frame the goal refers to (rl.library.goal_frame)
    start_frame: int
    goal_radius_m: float  # the target region's radius (NaN for locomotion scenes)
    steps: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in (*STEP_ARRAYS, "features")})
    termination: str | None = None
    goal_error_m: float = np.nan
    clearance_violations: int = 0
    path_progress: float = np.nan  # locomotion scenes: share of the demonstration's pelvis path covered
    end_reached: float = np.nan  # locomotion scenes: 1.0 when the final pelvis is in the end region
    last_cursor: int = 0

    @property
    def executed_steps(self) -> int:
        return len(self.steps["targets"])

    @property
    def terminated(self) -> bool:
        return self.termination is not None

    def array(self, name: str) -> np.ndarray:
        """A per-step array stacked (executed steps, ...)."""
        return np.asarray(self.steps[name])

    def finish(self, termination: str | None, scene: Any, reference: dict) -> None:
        """Close the episode: its termination and task metrics from the executed key bodies."""
        self.termination = termination
        metrics = task_metrics(scene, self.array("key_positions"), self.array("pelvis")[:, :2],
                               np.asarray(reference["qpos"])[-1, ROOT_XY], np.asarray(reference["qpos"])[:, ROOT_XY])
        self.goal_error_m = float(metrics["goal_error_m"])
        self.clearance_violations = int(metrics["clearance_violations"])
        self.path_progress = float(metrics["path_progress"])
        self.end_reached = float(metrics["end_reached"])
        self.steps = {k: np.asarray(v) for k, v in self.steps.items()}


def record_episodes(batch: CorrectionBatch, policy: Policy, episodes: Sequence[dict[str, Any]],
                    progress: bool = False, description: str = "episodes") -> list[EpisodeRecord]:
    """Play ``episodes`` (reset options) on the slots of ``batch`` and record them (module
    docstring); ``batch`` needs the risk student (its features feed the teacher). Idle slots
    replay the first episode, their records dropped. Records come back in episode order."""
    if not episodes:
        raise ValueError("no episodes to record")
    if batch.scorer is None:
        raise ValueError("recording needs the batch's risk scorer (make_batch(..., risk=True)): the window "
                         "features of every step are what the teacher scores")
    rng = np.random.default_rng(0)  # the options fix the episode; nothing is drawn
    queue = list(enumerate(episodes))
    live: dict[int, EpisodeRecord] = {}
    done_records: list[EpisodeRecord] = []
    bar = tqdm(total=len(episodes), disable=not progress, desc=description, mininterval=5)

    def start(i: int) -> None:
        if not queue:
            batch.reset_slot(i, rng, episodes[0])
            live.pop(i, None)
            return
        number, options = queue.pop(0)
        info = batch.reset_slot(i, rng, options)
        spec = batch.episodes[i]
        live[i] = EpisodeRecord(number, spec.clip_id, spec.category, spec.subject_id, int(options["scene_index"]),
                                spec.scene.kind, float(spec.scene.payload_kg), int(spec.steps), int(spec.goal_frame),
                                int(info["start_frame"]), float(spec.scene.params.get("goal_radius_m", np.nan)))

    for i in range(batch.n):
        start(i)
    obs = batch.observe()
    while live:
        _, terminated, truncated, infos = batch.step(policy(obs))
        features = batch.scorer.tracker.features().features
        residual = batch.residual
        for i in range(batch.n):
            if i not in live:
                continue
            record, info, spec = live[i], infos[i], batch.episodes[i]
            cursor = info["cursor"]
            ref = spec.reference
            data = batch.executors[i].data
            steps = record.steps
            steps["targets"].append(np.asarray(ref["qpos"][cursor, HINGE_QPOS]) + residual[i])
            steps["residual"].append(residual[i])
            steps["qpos"].append(data.qpos.copy())
            steps["qvel"].append(data.qvel.copy())
            steps["torque"].append(data.actuator_force[:N_ACTUATORS].copy())
            steps["l5s1_n"].append(float(info["l5s1_compression_n"]))
            steps["key_positions"].append(batch.frames.xpos[i, _KEY_ROWS].copy())
            steps["reference_key_positions"].append(np.asarray(ref["key_positions"][cursor]))
            steps["pelvis"].append(batch.frames.xpos[i, _ROOT_ROW].copy())
            steps["reference_pelvis"].append(np.asarray(ref["qpos"][cursor, ROOT_POS]))
            steps["mu_hat"].append(info.get("mu_hat", np.nan))
            steps["rho_hat"].append(info.get("rho_hat", np.nan))
            steps["features"].append(features[i].astype(np.float32))
            record.last_cursor = cursor
            if terminated[i] or truncated[i]:
                record.finish(info["termination"], spec.scene, ref)  # None at the clip's end: not a failure
                done_records.append(record)
                bar.update()
                start(i)
        obs = batch.observe()
    bar.close()
    return sorted(done_records, key=lambda r: r.episode)
