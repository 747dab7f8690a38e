"""Rule ``retarget``: per-clip reference motions on the subject's humanoid (constrained IK)."""

from __future__ import annotations

import logging
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd

from ergorl.data.clips import load_clip
from ergorl.outputs import PerClipOutputs
from ergorl.parallel import map_isolated
from ergorl.rates import CONTROL_FPS
from ergorl.sim.contacts import static_support_frames
from ergorl.sim.retarget import KEYPOINTS, hinge_ranges, ik_model, smpl_head_orientations, solve_clip
from ergorl.sim.tables import HINGE_QPOS, KEY_SITES

__all__ = ["SKIPPED_COLUMNS", "phase_indices", "retarget_clips"]

log = logging.getLogger(__name__)

SKIPPED_COLUMNS = ["clip_id", "reason"]


def phase_indices(labels: np.ndarray) -> np.ndarray:
    """Stage counter per frame: increments whenever the BABEL action label changes."""
    changes = np.r_[0, np.cumsum(labels[1:] != labels[:-1])]
    return changes.astype(np.int16)


def _retarget_one(args: tuple[dict, str, float, str]) -> dict:
    row, model_xml, foot_m, out_path = args
    model = ik_model(model_xml, foot_m)
    clip = load_clip(row["path"])
    result = solve_clip(model, clip.joints, smpl_head_orientations(clip.root_orient, clip.pose_body))
    lo, hi = hinge_ranges(model)
    hinges = result.qpos[:, HINGE_QPOS]
    violations = int(np.sum((hinges < lo) | (hinges > hi)))
    errors = result.errors_m
    static = static_support_frames(mujoco.MjModel.from_xml_path(model_xml), result.qpos)
    np.savez(out_path, qpos=result.qpos, qvel=result.qvel, key_positions=result.key_positions, static_support=static,
             key_names=np.array(KEY_SITES), keypoints=np.array(KEYPOINTS), targets=result.targets,
             achieved=result.achieved, phase_labels=clip.frame_actions, phase_index=phase_indices(clip.frame_actions),
             fps=np.array(CONTROL_FPS), category=np.array(clip.category))
    return {
        "clip_id": row["clip_id"], "subject_id": row["subject_id"], "category": row["category"], "split": row["split"],
        "demo_load_kg": float(row.get("demo_load_kg", np.nan)),
        "ik_err_mean_cm": float(errors.mean() * 100), "ik_err_max_cm": float(errors.max() * 100),
        "ik_err_p95_cm": float(np.percentile(errors, 95) * 100), "limit_violations": violations,
        "limit_clipped": result.limit_clipped, "heading_deg": float(np.degrees(result.heading_rad)),
        "floor_shift_m": result.floor_shift_m, "static_support_frac": float(static.mean()),
        "max_joint_step_rad": float(np.abs(np.diff(hinges, axis=0)).max()),
        "path": str(out_path),
    }


def retarget_clips(clip_index: pd.DataFrame, subjects: pd.DataFrame, humanoid_dir: str | Path,
                   outputs: PerClipOutputs, threads: int = 1) -> pd.DataFrame:
    """Retarget every clip onto its subject's humanoid; writes one reference npz per clip, the
    index and the skipped clips (a clip that fails is listed, never fatal)."""
    data_dir = Path(outputs.data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    foot = subjects.set_index("subject_id")["foot_m"]
    jobs = [(row, str(Path(humanoid_dir) / f"{row['subject_id']}.xml"), float(foot[row["subject_id"]]),
             str(data_dir / f"{row['clip_id']}.npz")) for row in clip_index.to_dict("records")]
    mapped = map_isolated(_retarget_one, jobs, lambda job: job[0]["clip_id"], threads, "retarget")
    rows = [row for _, row in mapped.done]
    skipped = pd.DataFrame([{"clip_id": f.name, "reason": f.reason} for f in mapped.failed], columns=SKIPPED_COLUMNS)
    skipped.to_csv(outputs.skipped, sep="\t", index=False)
    if not rows:
        raise RuntimeError(f"no clip could be retargeted; see {outputs.skipped}")
    index = pd.DataFrame(rows).sort_values("clip_id").reset_index(drop=True)
    index.to_parquet(outputs.index, index=False)
    log.info("retargeted %d clips (%d failed): IK error mean %.2f cm (max %.2f cm), limit violations %d",
             len(index), len(skipped), index.ik_err_mean_cm.mean(), index.ik_err_max_cm.max(), index.limit_violations.sum())
    return index
