"""Rule ``reference_rollouts``: the RTO baseline. Every retargeted clip is played through PD
tracking from reference-state initialisation in several randomised scenes with a payload.

Writes ``rollouts.parquet`` (one row per episode: clip, subject, scene parameters, success,
termination reason, task errors, peak L5/S1, effort, slip), per-episode step records
(``episodes/<episode_id>.npz``) and ``summary.json`` (success rate, distribution of
termination reasons overall and per category, L5/S1 statistics).
"""

from __future__ import annotations

import json
import logging
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from ergorl.sim.executor import Executor
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings, sample_scene, task_metrics
from ergorl.sim.seeding import episode_seed

log = logging.getLogger(__name__)

EPISODE_ARRAYS = ("targets", "actuator_force", "joint_angles", "foot_normal_force", "foot_slip", "com",
                  "com_margin", "lumbar_force", "lumbar_torque", "l5s1_compression", "key_positions",
                  "pelvis_position")


def _clip_episodes(args: tuple) -> list[dict]:
    row, model_xml, episodes_dir, scene_settings, limits, per_clip, seed = args
    reference = dict(np.load(row["path"]))
    rows = []
    for k in range(per_clip):
        rng = np.random.default_rng(episode_seed(seed, row["clip_id"], k))
        scene = sample_scene(row["category"], reference["qpos"], reference["key_positions"], rng, scene_settings)
        executor = Executor(model_xml, scene=scene, limits=limits)
        rollout = executor.play_reference(reference)
        n = rollout.steps
        episode_id = f"{row['clip_id']}__s{k}"
        np.savez_compressed(Path(episodes_dir) / f"{episode_id}.npz",
                            **{name: np.asarray(getattr(rollout, name)[:n], dtype=np.float32) for name in EPISODE_ARRAYS})
        frames = rollout.frame[:n]  # the reference frame each step is compared with
        metrics = task_metrics(scene, rollout.key_positions[:n], rollout.pelvis_position[:n, :2],
                               reference["key_positions"][frames], reference["qpos"][frames, :2],
                               ref_final_xy=reference["qpos"][-1, :2])
        rows.append({"episode_id": episode_id, "clip_id": row["clip_id"], "subject_id": row["subject_id"],
                     "category": row["category"], "split": row["split"], "scene_index": k,
                     "reference_static_frac": float(np.mean(reference["static_support"])) if "static_support" in reference else math.nan,
                     **scene.record(), **asdict(rollout.summary), **metrics})
    return rows


def run_reference_rollouts(retarget_index: pd.DataFrame, humanoid_dir: str | Path, out_dir: str | Path,
                           scene_settings: SceneSettings, limits: SafetyLimits, per_clip: int, seed: int,
                           threads: int = 1, figure: str | Path | None = None) -> pd.DataFrame:
    """Play every clip in ``per_clip`` scenes; returns and writes the episode table, the summary
    and (if ``figure`` is given) a summary figure."""
    out_dir = Path(out_dir)
    episodes_dir = out_dir / "episodes"
    episodes_dir.mkdir(parents=True, exist_ok=True)
    jobs = [(row, str(Path(humanoid_dir) / f"{row['subject_id']}.xml"), str(episodes_dir), scene_settings, limits,
             per_clip, seed) for row in retarget_index.to_dict("records")]
    rows, failed = [], []
    with ProcessPoolExecutor(max_workers=max(1, threads)) as pool:
        futures = [pool.submit(_clip_episodes, job) for job in jobs]
        for job, future in tqdm(zip(jobs, futures), total=len(jobs), desc="reference rollouts", unit="clip", mininterval=2.0):
            try:
                rows += future.result()
            except Exception as exc:  # a bug or bad file in one clip never kills the run: listed, and the run fails loudly below
                log.exception("rollouts of %s failed", job[0]["clip_id"])
                failed.append({"clip_id": job[0]["clip_id"], "reason": f"{type(exc).__name__}: {exc}"})
    pd.DataFrame(failed, columns=["clip_id", "reason"]).to_csv(out_dir / "failed.tsv", sep="\t", index=False)
    if not rows:
        raise RuntimeError(f"no reference rollout finished; see {out_dir / 'failed.tsv'}")
    table = pd.DataFrame(rows).sort_values("episode_id").reset_index(drop=True)
    table["termination_reason"] = table["termination_reason"].fillna("none")
    table.to_parquet(out_dir / "rollouts.parquet", index=False)
    summary = summarise_rollouts(table, limits)
    summary["clips_failed"] = len(failed)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    if figure is not None:
        plot_rollout_summary(table, figure, limits.lumbar_action_limit_n, limits.lumbar_limit_n)
    log.info("RTO: %d episodes, success %.2f, reasons %s", len(table), summary["success_rate"], summary["termination_reasons"])
    return table


def summarise_rollouts(table: pd.DataFrame, limits: SafetyLimits) -> dict:
    """Success rate, termination reasons (overall and per category) and L5/S1 statistics."""
    reasons = table["termination_reason"].value_counts(normalize=True).round(4).to_dict()
    per_category = {
        category: {"episodes": int(len(group)), "success_rate": round(float(group.success.mean()), 4),
                   "termination_reasons": group.termination_reason.value_counts().to_dict()}
        for category, group in table.groupby("category")
    }
    return {
        "episodes": int(len(table)),
        "success_rate": round(float(table.success.mean()), 4),
        "termination_reasons": reasons,
        "per_category": per_category,
        "peak_l5s1_n": {q: round(float(table.peak_l5s1_n.quantile(v)), 1) for q, v in (("p50", 0.5), ("p95", 0.95), ("max", 1.0))},
        "episodes_above_action_limit": round(float((table.peak_l5s1_n > limits.lumbar_action_limit_n).mean()), 4),
        "goal_error_m_mean": round(float(table.goal_error_m.mean()), 4),
        "root_deviation_m_mean": round(float(table.root_deviation_m.mean()), 4),
        "clearance_violation_episodes": round(float((table.clearance_violations > 0).mean()), 4),
    }


def plot_rollout_summary(table: pd.DataFrame, path: str | Path, action_limit_n: float, limit_n: float) -> None:
    """Termination reasons per category (stacked shares) and the peak L5/S1 distribution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shares = pd.crosstab(table.category, table.termination_reason, normalize="index")
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    shares.plot.barh(stacked=True, ax=left, colormap="tab10", width=0.75)
    left.set_xlabel("share of episodes")
    left.set_title(f"RTO outcome per category (success {table.success.mean():.2f}, n={len(table)})")
    left.legend(fontsize=8, loc="lower right")
    right.hist(table.peak_l5s1_n, bins=30, color="tab:gray")
    for value, label, colour in ((action_limit_n, "action limit", "tab:orange"), (limit_n, "limit", "tab:red")):
        right.axvline(value, color=colour, ls="--", label=f"{label} {value:.0f} N")
    right.set_xlabel("peak L5/S1 compression per episode (N)")
    right.set_ylabel("episodes")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
