"""RTO episodes with and without the walking feedback (``humanoid.balance_feedback``), side by side.

Plays the workflow's RTO episodes (same scenes and payloads as rule ``reference_rollouts``) of the
chosen categories from ``results/`` and prints, per category and setting: survival (no safety
termination, the RTO table's ``success``), the locomotion task metrics (end region reached, path
progress, clearance violations), the median stance-foot slip (feet in contact) and how many
episodes came out bit-identical to the feedback-off run (targets and joint angles).

    PYTHONPATH=src python scripts/measure_locomotion.py --results /work/main/results \
        --categories turning_locomotion stoop_bend --set enabled=true feedforward_velocity=1.5
"""

from __future__ import annotations

import argparse
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from ergorl.sim.balance import BalanceSettings
from ergorl.sim.executor import Executor
from ergorl.sim.rollouts import rto_scene
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings, task_metrics
from ergorl.sim.tables import ROOT_XY

log = logging.getLogger("measure_locomotion")


def _value(text: str) -> bool | float:
    return text.lower() == "true" if text.lower() in ("true", "false") else float(text)


def episode(row: dict, results: Path, k: int, balance: BalanceSettings | None) -> tuple[dict, np.ndarray]:
    reference = dict(np.load(results.parent / row["path"] if not Path(row["path"]).is_absolute() else row["path"]))
    scene = rto_scene(row, reference, k, SceneSettings(), 0)
    executor = Executor(results / "humanoids" / f"{row['subject_id']}.xml", scene=scene, limits=SafetyLimits(),
                        balance=balance)
    start = time.perf_counter()
    rollout = executor.play_reference(reference)
    seconds = time.perf_counter() - start
    n = rollout.steps
    metrics = task_metrics(scene, rollout.key_positions[:n], rollout.pelvis_position[:n, ROOT_XY],
                           reference["qpos"][-1, ROOT_XY], reference["qpos"][:, ROOT_XY])
    contact = rollout.foot_contact[:n]
    slip = rollout.foot_slip[:n][contact]
    out = {"category": row["category"], "scene": scene.kind, "survived": rollout.termination_reason is None,
           "reason": rollout.termination_reason or "none", "steps": n, "slip_median_m_s": float(np.median(slip)) if len(slip) else np.nan,
           "seconds": seconds, **metrics}
    trace = np.concatenate([rollout.targets[:n].ravel(), rollout.joint_angles[:n].ravel()])
    return out, trace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--categories", nargs="+", default=["turning_locomotion"])
    parser.add_argument("--clips", type=int, default=0, help="clips per category (0: all)")
    parser.add_argument("--episodes-per-clip", type=int, default=3)
    parser.add_argument("--set", nargs="*", default=["enabled=true"], help="balance_feedback key=value")
    parser.add_argument("--out", type=Path, default=None, help="CSV of the episodes")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    on = replace(BalanceSettings(), **{k: _value(v) for k, v in (s.split("=", 1) for s in args.set)})
    index = pd.read_parquet(args.results / "retarget" / "index.parquet")
    rows = []
    for category in args.categories:
        clips = index[index.category == category]
        clips = clips if args.clips <= 0 else clips.iloc[np.linspace(0, len(clips) - 1, args.clips).astype(int)]
        for row in clips.to_dict("records"):
            for k in range(args.episodes_per_clip):
                off_row, off_trace = episode(row, args.results, k, None)
                on_row, on_trace = episode(row, args.results, k, on)
                identical = off_trace.shape == on_trace.shape and np.array_equal(off_trace, on_trace)
                rows.append({**{f"off_{c}": v for c, v in off_row.items()}, **{f"on_{c}": v for c, v in on_row.items()},
                             "category": category, "identical": identical})
    table = pd.DataFrame(rows)
    if args.out:
        table.to_csv(args.out, index=False)
    for category, g in table.groupby("category"):
        for side in ("off", "on"):
            log.info("%-18s %-3s episodes %3d survived %.3f end_reached %.3f path_progress %.3f clearance_viol_eps %.3f "
                     "slip_median %.3f m/s steps_mean %.1f cost %.2f ms/step", category, side, len(g),
                     g[f"{side}_survived"].mean(), np.nanmean(g[f"{side}_end_reached"]) if g[f"{side}_end_reached"].notna().any() else np.nan,
                     np.nanmean(g[f"{side}_path_progress"]) if g[f"{side}_path_progress"].notna().any() else np.nan,
                     (g[f"{side}_clearance_violations"] > 0).mean(), np.nanmedian(g[f"{side}_slip_median_m_s"]),
                     g[f"{side}_steps"].mean(), 1e3 * g[f"{side}_seconds"].sum() / g[f"{side}_steps"].sum())
        log.info("%-18s bit-identical on/off: %d of %d", category, int(g.identical.sum()), len(g))


if __name__ == "__main__":
    main()
