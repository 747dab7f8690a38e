"""The evaluation metrics, defined once (README, "Evaluation", gives the same formulas).

Per episode (a :class:`~ergorl.evaluation.recorder.EpisodeRecord` with its teacher
:class:`~ergorl.evaluation.scoring.WindowScores`), with T the planned horizon (control steps to
the clip's end, 240 for an 8 s clip), n <= T the executed steps and W the scored windows:

* **risk, held to the horizon** (the tables' default): the teacher's windows of the executed
  steps, then, for a terminated episode, its last window repeated for every window slot the
  horizon still had. An episode cannot look safer for ending early. ``mean_risk`` is the mean of
  the held windows' mu on the REBA scale (1 + 14 u), ``tail_prob`` the mean of their rho.
  ``*_executed`` is the same over the executed windows only.
* **high-risk episode**: any executed window with teacher rho >= ``high_risk_rho`` (0.5: the
  teacher gives the tail at least even odds).
* **task error** in [0, 1], comparable across categories: the mean of
  *trajectory deviation*, the mean over the horizon of min(1, e_t / ``deviation_scale_m``) with e_t
  the mean key-body (hands, feet, head) distance to the demonstration's at the same frame, every
  step after a termination counting 1; and *goal error*, min(1, g / s), g the goal error of
  :func:`ergorl.sim.scenes.goal_error` (target region: the closest hand approach beyond the
  region's radius; locomotion: the final pelvis distance to the demonstration's end), s the
  region's radius or ``path_scale_m``; 1 if the episode terminated before the goal frame.
* **success**: no safety termination over the horizon *and* the task objective met: g <=
  ``goal_tolerance_m`` (target region) or <= ``path_tolerance_m`` (locomotion), and no clearance
  violation. ``survived`` is the first part alone (the training stage's "success").
* **residual magnitude**: mean |a| (rad) of the applied residual over executed steps and joints.
* **risk terms** (rule side, from the recorded window features of the executed steps): mean exact
  REBA, graded REBA, lumbar and strength terms of the fused risk (``risk_terms`` table), and the
  peak L5/S1 compression.
* **jerk**: mean squared third difference of the realised hinge angles / dt^3 (rad^2 / s^6)
  of an episode; smoothness is a policy's mean jerk over a seed's *survived* episodes divided by
  RTO's over its survived episodes of the same initialisations (:func:`with_smoothness`), so RTO
  is exactly 1.00. A terminated episode's jerk (kept in its row) is left out of the mean: its
  fall transient dwarfs any correction's jerk, so averaging it in made a policy that falls less
  look smoother. A seed without a survived episode has no smoothness (NaN).
* **effort**: mean ||tau||^2 (N^2 m^2) of the actuator torques over executed steps.

Per seed (:func:`seed_summary`, then :func:`with_smoothness`): the episode metrics' means, P95 risk (the 95th percentile of
the held windows' mu, REBA scale, pooled over the seed's episodes), the high-risk episode rate,
the student's mean risk on the same windows and the mean student-teacher gap |mu_hat - mu|
(REBA points). Across seeds (:func:`across_seeds`): mean and SD (ddof 1, as the paper's +-).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ergorl.evaluation.recorder import EpisodeRecord
from ergorl.evaluation.scoring import WindowScores, scored_steps
from ergorl.rates import CONTROL_DT_S
from ergorl.risk.features import FEATURE_INDEX, to_reba
from ergorl.sim.tables import FREE_JOINT_NQ

RISK_TERMS = ("exact_reba", "graded_reba", "lumbar_term", "strength_term", "peak_l5s1_n")  # rule-side, per episode
SEED_METRICS = ("mean_risk", "tail_prob", "p95_risk", "high_risk", "task_error", "success", "survived",
                "residual_rad", "smoothness", "effort", "mean_risk_executed", "tail_prob_executed",
                "student_mean_risk", "student_teacher_gap", "deviation", "goal_term", *RISK_TERMS)


@dataclass(frozen=True)
class MetricSettings:
    """The ``evaluation`` keys of the metric definitions (module docstring)."""

    high_risk_rho: float = 0.5
    deviation_scale_m: float = 0.10
    path_scale_m: float = 0.5
    goal_tolerance_m: float = 0.05
    path_tolerance_m: float = 0.5
    stride: int = 4  # the scoring stride (window slots of the horizon)


def held_to_horizon(values: np.ndarray, executed: int, planned: int, stride: int) -> np.ndarray:
    """Window values of the executed steps followed by the last one repeated for the window slots
    (every ``stride``-th step, and the last) that the ``planned`` horizon had left."""
    slots = len(scored_steps(max(planned, executed), stride))
    missing = max(0, slots - len(values))
    return np.concatenate([values, np.repeat(values[-1:], missing)])


def mean_squared_jerk(hinge_angles: np.ndarray, dt: float = CONTROL_DT_S) -> float:
    """Mean squared third difference / dt^3 of (steps, joints) angles; NaN under four steps."""
    if len(hinge_angles) < 4:
        return float("nan")
    jerk = np.diff(hinge_angles, n=3, axis=0) / dt ** 3
    return float(np.mean(jerk ** 2))


def episode_metrics(record: EpisodeRecord, scores: WindowScores, settings: MetricSettings) -> dict:
    """One row of the episodes table: identity, outcome and per-episode metrics (module docstring)."""
    n, horizon = record.executed_steps, max(record.planned_steps, record.executed_steps)
    mu_held = held_to_horizon(scores.mu, n, horizon, settings.stride)
    rho_held = held_to_horizon(scores.rho, n, horizon, settings.stride)
    distance = np.linalg.norm(record.array("key_positions") - record.array("reference_key_positions"), axis=-1).mean(1)
    deviation = (np.minimum(1.0, distance / settings.deviation_scale_m).sum() + (horizon - n)) / horizon
    locomotion = record.scene_kind != "target_region"
    reached = record.last_cursor >= record.goal_frame
    if record.terminated and not reached:
        goal_term = 1.0
    else:
        scale = settings.path_scale_m if locomotion else record_radius(record)
        goal_term = float(min(1.0, record.goal_error_m / scale))
    tolerance = settings.path_tolerance_m if locomotion else settings.goal_tolerance_m
    objective = bool(record.goal_error_m <= tolerance and record.clearance_violations == 0)
    torque = record.array("torque")
    return {
        "episode": record.episode, "clip_id": record.clip_id, "category": record.category,
        "subject_id": record.subject_id, "scene_index": record.scene_index, "scene_kind": record.scene_kind,
        "payload_kg": record.payload_kg, "planned_steps": record.planned_steps, "steps": n,
        "termination": record.termination or "none", "survived": not record.terminated,
        "objective_met": objective, "success": (not record.terminated) and objective,
        "goal_error_m": record.goal_error_m, "clearance_violations": record.clearance_violations,
        "path_progress": record.path_progress, "end_reached": record.end_reached,
        "mean_risk": float(to_reba(mu_held.mean())), "tail_prob": float(rho_held.mean()),
        "mean_risk_executed": float(to_reba(scores.mu.mean())), "tail_prob_executed": float(scores.rho.mean()),
        "max_rho": float(scores.rho.max()), "high_risk": bool(scores.rho.max() >= settings.high_risk_rho),
        "student_mean_risk": float(to_reba(np.nanmean(scores.mu_hat))),
        "student_teacher_gap": float(np.nanmean(np.abs(to_reba(scores.mu_hat) - to_reba(scores.mu)))),
        "deviation": float(deviation), "goal_term": goal_term, "task_error": 0.5 * (float(deviation) + goal_term),
        "residual_rad": float(np.abs(record.array("residual")).mean()),
        "jerk": mean_squared_jerk(record.array("qpos")[:, FREE_JOINT_NQ:]),
        "effort": float(np.mean(np.sum(torque ** 2, axis=1))),
        "peak_l5s1_n": float(np.nanmax(record.array("l5s1_n"))) if np.isfinite(record.array("l5s1_n")).any() else np.nan,
        "windows": len(scores.step),
        **risk_term_metrics(record),
    }


def risk_term_metrics(record: EpisodeRecord) -> dict[str, float]:
    """The rule-side risk of an episode's executed steps, from its recorded window features: mean
    exact REBA, graded REBA, lumbar and strength terms of the fused risk (the terms a correction
    moves; README, "The fused risk")."""
    features = record.array("features")
    column = lambda name: float(np.mean(features[:, FEATURE_INDEX[name]])) if len(features) else np.nan  # noqa: E731
    return {"exact_reba": column("reba_last"), "graded_reba": column("reba_graded_last"),
            "lumbar_term": column("lumbar_term_last"), "strength_term": column("strength_term_last")}


def record_radius(record: EpisodeRecord) -> float:
    """The target region's radius of a record."""
    radius = record.goal_radius_m
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"episode {record.episode} ({record.clip_id}): a target-region episode needs its goal radius")
    return float(radius)


def held_windows(scores: Sequence[WindowScores], records: Sequence[EpisodeRecord], stride: int) -> np.ndarray:
    """Teacher mu of every held window (REBA scale) of a seed's episodes, pooled."""
    return np.concatenate([to_reba(held_to_horizon(s.mu, r.executed_steps, max(r.planned_steps, r.executed_steps),
                                                   stride)) for s, r in zip(scores, records)])


def seed_summary(episodes: pd.DataFrame, held_reba: np.ndarray) -> dict:
    """The seed-level metrics of one method and seed: episode means, P95 of the pooled held
    windows ``held_reba`` and the mean ``jerk`` of the survived episodes (NaN if none survived;
    smoothness needs RTO's: :func:`with_smoothness`)."""
    mean = lambda column: float(episodes[column].astype(float).mean())  # noqa: E731
    return {
        "mean_risk": mean("mean_risk"), "tail_prob": mean("tail_prob"), "p95_risk": float(np.percentile(held_reba, 95)),
        "high_risk": mean("high_risk"), "task_error": mean("task_error"), "success": mean("success"),
        "survived": mean("survived"), "residual_rad": mean("residual_rad"), "effort": mean("effort"),
        "mean_risk_executed": mean("mean_risk_executed"), "tail_prob_executed": mean("tail_prob_executed"),
        "student_mean_risk": mean("student_mean_risk"), "student_teacher_gap": mean("student_teacher_gap"),
        "deviation": mean("deviation"), "goal_term": mean("goal_term"), "jerk": survived_jerk(episodes),
        **{term: float(np.nanmean(episodes[term].astype(float))) for term in RISK_TERMS},
    }


def survived_jerk(episodes: pd.DataFrame) -> float:
    """The mean ``jerk`` of the survived episodes (fall transients left out); NaN if none survived."""
    jerk = episodes.loc[episodes["survived"].astype(bool), "jerk"].astype(float)
    jerk = jerk[np.isfinite(jerk)]
    return float(jerk.mean()) if len(jerk) else float("nan")


def with_smoothness(summary: Mapping[str, float], rto_jerk: float) -> dict:
    """``summary`` plus smoothness: its survived episodes' mean jerk over RTO's on the same
    initialisations; NaN when either side had no survived episode (NaN jerk)."""
    if np.isnan(rto_jerk) or np.isnan(float(summary["jerk"])):
        return {**summary, "smoothness": float("nan")}
    if not np.isfinite(rto_jerk) or rto_jerk <= 0:
        raise ValueError(f"RTO's mean jerk must be positive and finite, got {rto_jerk}")
    return {**summary, "smoothness": float(summary["jerk"]) / float(rto_jerk)}


def across_seeds(rows: Sequence[Mapping[str, float]], metrics: Sequence[str] = SEED_METRICS) -> dict[str, tuple[float, float]]:
    """(mean, SD with ddof 1; 0 for a single seed) of each metric over the seeds' summaries."""
    out = {}
    for metric in metrics:
        values = np.array([row[metric] for row in rows], dtype=float)
        out[metric] = (float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else 0.0)
    return out
