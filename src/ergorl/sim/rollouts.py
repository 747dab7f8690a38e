"""Rule ``reference_rollouts``: the RTO baseline. Every retargeted clip is played through PD
tracking from reference-state initialisation in several randomised scenes with a payload.

Writes ``rollouts.parquet`` (one row per episode: clip, subject, scene parameters, success,
termination reason, task errors, peak L5/S1, effort, slip), per-episode step records
(``episodes/<episode_id>.npz``), ``summary.json`` (success rate, distribution of termination
reasons overall and per category, L5/S1 statistics) and ``failed.tsv`` (clips whose rollouts
raised, with the reason).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ergorl.parallel import map_isolated
from ergorl.sim.balance import BalanceSettings
from ergorl.sim.executor import Executor
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import LOCOMOTION_SCENES, Scene, SceneSettings, sample_scene, task_metrics
from ergorl.sim.seeding import episode_seed
from ergorl.sim.tables import ROOT_XY

log = logging.getLogger(__name__)

EPISODE_ARRAYS = ("targets", "actuator_force", "joint_angles", "foot_normal_force", "foot_slip", "com",
                  "com_margin", "lumbar_force", "lumbar_torque", "l5s1_compression", "key_positions",
                  "pelvis_position")


def rto_scene(row: dict, reference: dict[str, np.ndarray], index: int, settings: SceneSettings, seed: int) -> Scene:
    """The seeded scene of RTO episode ``index`` of a retarget-index ``row`` (its clip's reference)."""
    rng = np.random.default_rng(episode_seed(seed, row["clip_id"], index))
    return sample_scene(row["category"], reference["qpos"], reference["key_positions"], rng, settings,
                        demo_load_kg=float(row.get("demo_load_kg", np.nan)))


def _clip_episodes(args: tuple) -> list[dict]:
    row, model_xml, episodes_dir, scene_settings, limits, per_clip, seed, balance = args
    reference = dict(np.load(row["path"]))
    rows = []
    for k in range(per_clip):
        scene = rto_scene(row, reference, k, scene_settings, seed)
        executor = Executor(model_xml, scene=scene, limits=limits, balance=balance)
        rollout = executor.play_reference(reference)
        n = rollout.steps
        episode_id = f"{row['clip_id']}__s{k}"
        np.savez_compressed(Path(episodes_dir) / f"{episode_id}.npz",
                            **{name: np.asarray(getattr(rollout, name)[:n], dtype=np.float32) for name in EPISODE_ARRAYS})
        metrics = task_metrics(scene, rollout.key_positions[:n], rollout.pelvis_position[:n, ROOT_XY],
                               ref_final_xy=reference["qpos"][-1, ROOT_XY], ref_path_xy=reference["qpos"][:, ROOT_XY])
        rows.append({"episode_id": episode_id, "clip_id": row["clip_id"], "subject_id": row["subject_id"],
                     "category": row["category"], "split": row["split"], "scene_index": k,
                     "reference_static_frac": float(np.mean(reference["static_support"])) if "static_support" in reference else math.nan,
                     **scene.record(), **asdict(rollout.summary), **metrics})
    return rows


@dataclass(frozen=True)
class RolloutOutputs:
    """Where :func:`run_reference_rollouts` writes."""

    rollouts: Path  # rollouts.parquet
    summary: Path  # summary.json
    episodes_dir: Path  # episodes/<episode_id>.npz
    failed: Path  # failed.tsv

    @classmethod
    def under(cls, folder: str | Path) -> "RolloutOutputs":
        """The workflow's layout (``results/rto/``)."""
        folder = Path(folder)
        return cls(folder / "rollouts.parquet", folder / "summary.json", folder / "episodes", folder / "failed.tsv")


def run_reference_rollouts(retarget_index: pd.DataFrame, humanoid_dir: str | Path, outputs: RolloutOutputs,
                           scene_settings: SceneSettings, limits: SafetyLimits, per_clip: int, seed: int,
                           threads: int = 1, balance: BalanceSettings | None = None) -> pd.DataFrame:
    """Play every clip in ``per_clip`` scenes (with the walking feedback ``balance``, if on); returns and writes the episode table and the summary
    (figure: :mod:`ergorl.report.rto_terminations`). A clip whose rollouts raise is listed in
    ``outputs.failed``; the run fails only when no episode finished."""
    episodes_dir = Path(outputs.episodes_dir)
    episodes_dir.mkdir(parents=True, exist_ok=True)
    jobs = [(row, str(Path(humanoid_dir) / f"{row['subject_id']}.xml"), str(episodes_dir), scene_settings, limits,
             per_clip, seed, balance) for row in retarget_index.to_dict("records")]
    mapped = map_isolated(_clip_episodes, jobs, lambda job: job[0]["clip_id"], threads, "reference rollouts")
    rows = [episode for _, episodes in mapped.done for episode in episodes]
    failed = pd.DataFrame([{"clip_id": f.name, "reason": f.reason} for f in mapped.failed], columns=["clip_id", "reason"])
    failed.to_csv(outputs.failed, sep="\t", index=False)
    if not rows:
        raise RuntimeError(f"no reference rollout finished; see {outputs.failed}")
    table = pd.DataFrame(rows).sort_values("episode_id").reset_index(drop=True)
    table["termination_reason"] = table["termination_reason"].fillna("none")
    table.to_parquet(outputs.rollouts, index=False)
    summary = summarise_rollouts(table, limits)
    summary["clips_failed"] = len(failed)
    Path(outputs.summary).write_text(json.dumps(summary, indent=2))
    log.info("RTO: %d episodes, success %.2f, reasons %s", len(table), summary["success_rate"], summary["termination_reasons"])
    return table


def _locomotion_summary(group: pd.DataFrame) -> dict:
    """Task metrics of a category's locomotion-scene episodes (``path_progress``, ``end_reached``,
    clearance violations), over all of them and over the successful ones."""
    walking = group[group["scene"].isin(LOCOMOTION_SCENES)] if "scene" in group else group.iloc[:0]
    if walking.empty or "path_progress" not in walking:
        return {}
    ok = walking[walking.success]
    return {"locomotion": {
        "episodes": int(len(walking)),
        "path_progress_mean": round(float(walking.path_progress.mean()), 4),
        "end_reached_rate": round(float(walking.end_reached.mean()), 4),
        "clearance_violation_episodes": round(float((walking.clearance_violations > 0).mean()), 4),
        "successful_episodes": int(len(ok)),
        "successful_end_reached_rate": round(float(ok.end_reached.mean()), 4) if len(ok) else None,
        "successful_clearance_violations_mean": round(float(ok.clearance_violations.mean()), 4) if len(ok) else None,
        "by_scene": {kind: {"episodes": int(len(g)), "success_rate": round(float(g.success.mean()), 4),
                            "path_progress_mean": round(float(g.path_progress.mean()), 4),
                            "end_reached_rate": round(float(g.end_reached.mean()), 4)}
                     for kind, g in walking.groupby("scene")},
    }}


def _category_summary(group: pd.DataFrame) -> dict:
    return {"episodes": int(len(group)), "success_rate": round(float(group.success.mean()), 4),
            "termination_reasons": group.termination_reason.value_counts().to_dict(), **_locomotion_summary(group)}


def summarise_rollouts(table: pd.DataFrame, limits: SafetyLimits) -> dict:
    """Success rate, termination reasons (overall and per category) and L5/S1 statistics."""
    reasons = table["termination_reason"].value_counts(normalize=True).round(4).to_dict()
    per_category = {category: _category_summary(group) for category, group in table.groupby("category")}
    return {
        "episodes": int(len(table)),
        "success_rate": round(float(table.success.mean()), 4),
        "termination_reasons": reasons,
        "per_category": per_category,
        "peak_l5s1_n": {q: round(float(table.peak_l5s1_n.quantile(v)), 1) for q, v in (("p50", 0.5), ("p95", 0.95), ("max", 1.0))},
        "episodes_above_action_limit": round(float((table.peak_l5s1_n > limits.lumbar_action_limit_n).mean()), 4),
        "goal_error_m_mean": round(float(table.goal_error_m.mean()), 4),
        "root_position_error_m_mean": round(float(table.root_position_error_m.mean()), 4),
        "clearance_violation_episodes": round(float((table.clearance_violations > 0).mean()), 4),
    }

