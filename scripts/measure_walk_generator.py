"""Regenerate the embedded walking clips with the current generator and execute them with RTO.

Without rerunning the workflow: for the chosen clip windows of ``results/clips/index.parquet``
(default: turning locomotion) the source sequence is generated again with the *current*
embedded generator (same subject, habits, load and per-sequence seed as
:func:`ergorl.embedded.dataset.write_embedded_dataset`, sampled at 30 Hz), cut to the window,
retargeted onto the subject's humanoid from ``results/humanoids`` with the package's IK
(:func:`ergorl.sim.retarget.solve_clip`) and played with RTO (same scenes and payloads as rule
``reference_rollouts``), balance feedback off and on. Prints survival, stance-foot slip, and the
reference's required centre of pressure (:func:`ergorl.sim.feasibility.reference_cop`) outside
the support in single support; ``--workflow`` also measures the workflow's own references.

    PYTHONPATH=src python scripts/measure_walk_generator.py --results /work/main/results --clips 6
"""

from __future__ import annotations

import argparse
import logging
import time
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd

from ergorl.embedded import kinematics as kin
from ergorl.embedded import walking
from ergorl.embedded.motions import generate_sequence
from ergorl.embedded.subject import SubjectHabits
from ergorl.rates import CONTROL_FPS
from ergorl.sim.balance import BalanceSettings
from ergorl.sim.contacts import static_support_frames
from ergorl.sim.executor import Executor
from ergorl.sim.feasibility import reference_cop
from ergorl.sim.retarget import KEYPOINTS, ik_model, smpl_head_orientations, solve_clip
from ergorl.sim.rollouts import rto_scene
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings, task_metrics
from ergorl.sim.tables import KEY_SITES, ROOT_XY
from ergorl.smpl.model import SmplBodyModels

log = logging.getLogger("measure_walk_generator")

SOURCE_FPS = (120.0, 100.0, 60.0, 59.94, 250.0)  # config embedded.source_fps (drawn first from the sequence rng)
DURATION_S = (14.0, 20.0)  # config embedded.duration_s
HABIT_FIELDS = ("lift_strategy", "reach_height", "tempo", "stance_width", "step_length", "arm_dominance")


def regenerate(results: Path, row: dict, manifest: pd.DataFrame, subjects: pd.DataFrame, models: SmplBodyModels,
               seed: int, frames: int) -> np.ndarray:
    """SMPL joints (frames, 24, 3) at 30 Hz of the clip window ``row``, from the current generator."""
    entry = manifest.loc[int(row["babel_sid"])]
    subject = subjects.loc[row["subject_id"]]
    rng = np.random.default_rng([seed, int(row["babel_sid"])])
    rng.choice(SOURCE_FPS), rng.random()  # fps and flavour draws of write_embedded_dataset
    duration = float(rng.uniform(*DURATION_S))
    rest = models.rest_body(np.asarray(subject["betas"], dtype=float), str(subject["gender"]))
    habits = SubjectHabits(**{f: entry[f] for f in HABIT_FIELDS})
    load_fraction = float(entry["demo_load_kg"]) / (float(subject["bmi"]) * rest.stature_m**2)
    motion = generate_sequence(str(entry["activity"]), rest.joints, habits, float(CONTROL_FPS), duration, rng,
                               load_fraction=load_fraction)
    start = int(row["start_frame"])
    sl = slice(start, start + frames)
    joints = kin.forward_kinematics(rest.joints, motion.root_orient[sl], motion.pose_body[sl], motion.trans[sl])
    return joints, smpl_head_orientations(motion.root_orient[sl], motion.pose_body[sl])


def retarget(model_xml: Path, foot_m: float, joints: np.ndarray, heads: np.ndarray) -> dict[str, np.ndarray]:
    """A reference dict as rule ``retarget`` writes it (phase labels left out)."""
    model = ik_model(model_xml, foot_m)
    result = solve_clip(model, joints, heads)
    static = static_support_frames(mujoco.MjModel.from_xml_path(str(model_xml)), result.qpos)
    return {"qpos": result.qpos, "qvel": result.qvel, "key_positions": result.key_positions, "static_support": static,
            "key_names": np.array(KEY_SITES), "keypoints": np.array(KEYPOINTS), "floor_shift_m": result.floor_shift_m,
            "ik_err_mean_cm": float(result.errors_m.mean() * 100)}


def episode(row: dict, reference: dict, model_xml: Path, k: int, balance: BalanceSettings | None) -> dict:
    """One RTO episode: survival, steps, median stance-foot slip, locomotion task metrics."""
    scene = rto_scene(row, reference, k, SceneSettings(), 0)
    executor = Executor(model_xml, scene=scene, limits=SafetyLimits(), balance=balance)
    rollout = executor.play_reference(reference)
    n = rollout.steps
    metrics = task_metrics(scene, rollout.key_positions[:n], rollout.pelvis_position[:n, ROOT_XY],
                           reference["qpos"][-1, ROOT_XY], reference["qpos"][:, ROOT_XY])
    slip = rollout.foot_slip[:n][rollout.foot_contact[:n]]
    return {"survived": rollout.termination_reason is None, "reason": rollout.termination_reason or "none",
            "steps": n, "slip_median_m_s": float(np.median(slip)) if len(slip) else np.nan,
            "payload_kg": scene.payload_kg, **metrics}


def cop_summary(model_xml: Path, reference: dict, payload_kg: float) -> dict:
    """Required COP outside the support (single / any support), median and p90, in cm."""
    model = mujoco.MjModel.from_xml_path(str(model_xml))
    trace = reference_cop(model, reference["qpos"], float(CONTROL_FPS), payload_kg)
    single = trace.single_support & np.isfinite(trace.outside_m)
    every = np.isfinite(trace.outside_m)
    return {"cop_out_single_median_cm": 100 * float(np.median(trace.outside_m[single])) if single.any() else np.nan,
            "cop_out_single_p90_cm": 100 * float(np.percentile(trace.outside_m[single], 90)) if single.any() else np.nan,
            "cop_out_all_p90_cm": 100 * float(np.percentile(trace.outside_m[every], 90)) if every.any() else np.nan,
            "cop_inside_share": float(np.mean(trace.outside_m[every] <= 0.01)) if every.any() else np.nan}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--category", default="turning_locomotion")
    parser.add_argument("--clips", type=int, default=6, help="clip windows, spread over the category (0: all)")
    parser.add_argument("--episodes-per-clip", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0, help="the workflow's seed")
    parser.add_argument("--set", nargs="*", default=["enabled=true", "feedforward_velocity=1.5"],
                        help="balance_feedback key=value of the 'on' setting")
    parser.add_argument("--workflow", action="store_true", help="also measure the workflow's references")
    parser.add_argument("--zmp-com", action="store_true",
                        help="plan the walks' COM from the ZMP (embedded.walking.PLAN_COM_WITH_ZMP)")
    parser.add_argument("--zmp-corrections", type=int, default=None, help="multi-body ZMP corrections (default: module's)")
    parser.add_argument("--out", type=Path, default=None, help="CSV of the episodes")
    args = parser.parse_args()
    walking.PLAN_COM_WITH_ZMP = args.zmp_com
    if args.zmp_corrections is not None:
        walking.ZMP_CORRECTIONS = args.zmp_corrections
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    on = replace(BalanceSettings(), **{k: (v.lower() == "true" if v.lower() in ("true", "false") else float(v))
                                       for k, v in (s.split("=", 1) for s in args.set)})
    results = args.results
    clips = pd.read_parquet(results / "clips" / "index.parquet")
    clips = clips[clips.category == args.category]
    if args.clips > 0:
        clips = clips.iloc[np.unique(np.linspace(0, len(clips) - 1, args.clips).astype(int))]
    retargeted = pd.read_parquet(results / "retarget" / "index.parquet").set_index("clip_id")
    manifest = pd.read_csv(results / "data" / "manifest.tsv", sep="\t").set_index("sid")
    subjects = pd.read_parquet(results / "subjects" / "subjects.parquet").set_index("subject_id")
    models = SmplBodyModels(results / "data" / "body_models" / "smpl")
    rows = []
    for row in clips.to_dict("records"):
        model_xml = results / "humanoids" / f"{row['subject_id']}.xml"
        sources = {}
        start = time.perf_counter()
        joints, heads = regenerate(results, row, manifest, subjects, models, args.seed, int(row["n_frames"]))
        sources["generated"] = retarget(model_xml, float(subjects.loc[row["subject_id"], "foot_m"]), joints, heads)
        log.info("%s: regenerated and retargeted in %.0f s (floor shift %.3f m, IK error %.2f cm)", row["clip_id"],
                 time.perf_counter() - start, sources["generated"]["floor_shift_m"],
                 sources["generated"]["ik_err_mean_cm"])
        if args.workflow and row["clip_id"] in retargeted.index:
            path = Path(retargeted.loc[row["clip_id"], "path"])
            sources["workflow"] = dict(np.load(path if path.is_absolute() else results.parent / path))
        for source, reference in sources.items():
            cops = cop_summary(model_xml, reference, float(row["demo_load_kg"]))
            for k in range(args.episodes_per_clip):
                for side, balance in (("off", None), ("on", on)):
                    rows.append({"clip_id": row["clip_id"], "source": source, "feedback": side, "episode": k,
                                 **cops, **episode(row, reference, model_xml, k, balance)})
            last = rows[-2 * args.episodes_per_clip:]
            log.info("  %-9s COP out (single support) median %.1f cm p90 %.1f cm; survived off %s on %s; steps %s",
                     source, cops["cop_out_single_median_cm"], cops["cop_out_single_p90_cm"],
                     [r["survived"] for r in last if r["feedback"] == "off"],
                     [r["survived"] for r in last if r["feedback"] == "on"], [r["steps"] for r in last])
    table = pd.DataFrame(rows)
    if args.out:
        table.to_csv(args.out, index=False)
    for (source, side), g in table.groupby(["source", "feedback"]):
        log.info("%-9s feedback %-3s episodes %3d survived %.3f end_reached %.3f path_progress %.3f "
                 "slip_median %.3f m/s steps_mean %.1f | reference COP outside support, single support: "
                 "median %.1f cm, p90 %.1f cm", source, side, len(g), g.survived.mean(),
                 np.nanmean(g.end_reached.astype(float)), np.nanmean(g.path_progress), np.nanmedian(g.slip_median_m_s),
                 g.steps.mean(), np.nanmedian(g.cop_out_single_median_cm), np.nanmedian(g.cop_out_single_p90_cm))


if __name__ == "__main__":
    main()
