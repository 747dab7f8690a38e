"""The correction of one recording, with the workflow's own stages (package docstring).

1. the recording at 30 Hz in clips of ``clips.clip_frames`` with its SMPL joints (:mod:`~ergorl.correct.inputs`);
2. the subject's descriptor row and humanoid (:func:`ergorl.sim.humanoid.write_humanoid_xml`, the
   config's ``humanoid`` gains);
3. every clip retargeted by the ``retarget`` rule's code (:func:`ergorl.sim.references.retarget_clips`)
   into a private retarget index, read by a :class:`~ergorl.rl.library.ClipLibrary`;
4. each clip in its scene (RTO scene 0 of the clip: :func:`ergorl.sim.rollouts.rto_scene`) with the
   payload, played twice in the correction environment (:func:`ergorl.rl.build.make_batch`):
   u = 0 (:func:`ergorl.rl.rollout.zero_policy`, the original motion as the body executes it)
   and the trained policy (deterministic), both recorded (:func:`ergorl.evaluation.recorder.record_episodes`);
5. the risk teacher scores both on the same random numbers (:func:`ergorl.evaluation.scoring.score_episodes`),
   metrics per episode (:func:`ergorl.evaluation.metrics.episode_metrics`);
6. the corrected humanoid motion back to SMPL (:mod:`~ergorl.correct.smpl_export`) and its round-trip
   error through smplx.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ergorl.correct.inputs import (
    MotionClip, Recording, check_category, infer_category, known_subject, load_recording, read_subject_file,
    recording_load, subject_row, trained_categories, write_clip_file,
)
from ergorl.correct.policy import PolicyChoice, choose_policy, load_policy
from ergorl.correct.smpl_export import ClipFrame, ExportedClip, export_clip, smpl_keypoints
from ergorl.errors import ConfigError, DataFormatError
from ergorl.evaluation.job import metric_settings
from ergorl.evaluation.metrics import episode_metrics
from ergorl.evaluation.recorder import EpisodeRecord, record_episodes
from ergorl.evaluation.scoring import ScoringSettings, WindowScores, score_episodes
from ergorl.jobs import NUMERIC_THREADS
from ergorl.outputs import PerClipOutputs
from ergorl.rl.settings import EnvArtifacts, EnvConfig
from ergorl.smpl.model import SmplBodyModels
from ergorl.smpl.motion import BodyMotion

log = logging.getLogger(__name__)

TIMELINE_STRIDE = 4  # teacher windows at least every 4 steps (0.13 s), finer than the evaluation's when it is coarser
SCORING_STREAM = 29  # the teacher's random stream of a correction (the same for original and corrected)
SPLIT = "correct"  # the split name of the private retarget index


@dataclass(frozen=True)
class CorrectionRequest:
    """What ``ergorl correct`` was asked (CLI arguments), with the workflow directory's config."""

    motion: Path
    config: dict[str, Any]
    workdir: Path = Path(".")
    subject_file: Path | None = None
    subject_id: str | None = None
    policy: Path | None = None
    task: str | None = None
    payload_kg: float | None = None
    start_s: float | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class WorkflowFiles:
    """The workflow results a correction reads (``results/`` of the workflow directory, or the
    config's data paths)."""

    smpl_dir: Path
    amass_root: Path | None
    demo_loads: Path | None
    subjects: Path
    retarget_index: Path
    observation_stats: Path
    student: Path
    teacher: Path
    calibration: Path
    rl_root: Path
    eval_root: Path

    @classmethod
    def of(cls, config: dict[str, Any], workdir: Path) -> "WorkflowFiles":
        r = workdir / "results"
        data = config["data"]
        smpl = config["body_model"]["smpl_dir"]
        return cls(Path(smpl) if smpl else r / "data" / "body_models" / "smpl",
                   Path(data["amass_root"]) if data["amass_root"] else r / "data" / "amass",
                   Path(data["demo_loads_tsv"]) if data["demo_loads_tsv"] else r / "data" / "demo_loads.tsv",
                   r / "subjects" / "subjects.parquet", r / "retarget" / "index.parquet",
                   r / "rl" / "observation_stats.npz", r / "risk" / "student.pt", r / "risk" / "teacher.pt",
                   r / "risk" / "calibration.json", r / "rl", r / "eval")

    def check(self) -> None:
        """Every file a correction cannot do without, or a :class:`ConfigError` naming them."""
        needed = {"SMPL models": self.smpl_dir / "SMPL_NEUTRAL.pkl", "observation statistics": self.observation_stats,
                  "risk student": self.student, "risk teacher": self.teacher, "teacher calibration": self.calibration}
        missing = [f"{what} ({path})" for what, path in needed.items() if not path.exists()]
        if missing:
            raise ConfigError(f"missing workflow results: {'; '.join(missing)}. Run the workflow first in this "
                              "directory (snakemake --cores 2 all), or run ergorl correct from the workflow directory "
                              "(--workdir) with its config (--config)")


@dataclass
class ClipResult:
    """One clip: its retargeting, both recorded episodes, teacher scores, metrics and the export."""

    clip: MotionClip
    retarget: dict[str, Any]  # the clip's row of the private retarget index
    reference: dict[str, np.ndarray]
    original: EpisodeRecord
    corrected: EpisodeRecord
    original_scores: WindowScores
    corrected_scores: WindowScores
    original_metrics: dict[str, Any]
    corrected_metrics: dict[str, Any]
    export: ExportedClip
    original_frames: np.ndarray  # (F0, nq) executed original states, frame f = clip frame f
    corrected_frames: np.ndarray  # (F1, nq)
    export_error_m: np.ndarray  # (F1, K) SMPL joints of the export vs the humanoid's joint centres

    @property
    def start_s(self) -> float:
        return self.clip.start_s


@dataclass
class CorrectionResult:
    """Everything the outputs are written from."""

    request: CorrectionRequest
    recording: Recording
    subject: dict[str, Any]
    category: str
    payload_kg: float
    payload_source: str
    policy: PolicyChoice
    humanoid_xml: Path
    scoring: ScoringSettings
    scoring_seed: int
    tail_threshold: float
    lumbar_action_limit_n: float
    clips: list[ClipResult] = field(default_factory=list)


@contextlib.contextmanager
def numeric_threads() -> Iterator[None]:
    """torch and BLAS on the workflow's thread count (bit-identical numerics), restored afterwards."""
    import torch
    from threadpoolctl import threadpool_limits

    previous = torch.get_num_threads()
    torch.set_num_threads(NUMERIC_THREADS)
    try:
        with threadpool_limits(limits=NUMERIC_THREADS):
            yield
    finally:
        torch.set_num_threads(previous)


def min_clip_frames(config: dict[str, Any]) -> int:
    """The shortest clip a correction takes: two risk windows (the teacher scores windows of
    ``risk.window_frames``; the policy's history is as long)."""
    return 2 * int(config["risk"]["window_frames"])


def resolve_subject(request: CorrectionRequest, files: WorkflowFiles) -> dict[str, Any] | None:
    """The subject's fields (a file) or, for ``--subject-id`` alone, None (its table row is read later)."""
    if request.subject_file is not None:
        return read_subject_file(request.subject_file, request.subject_id)
    if request.subject_id is None:
        raise ConfigError("no subject: give --subject FILE (stature_m, mass_kg, sex) or --subject-id of a "
                          f"subject of {files.subjects}")
    return None


def decide_payload(request: CorrectionRequest, files: WorkflowFiles) -> tuple[float, str, str | None]:
    """(payload kg, where it came from, the recording's feat_p in the workflow's tables)."""
    known, feat_p = recording_load(request.motion, files.demo_loads, files.amass_root)
    if request.payload_kg is not None:
        if not np.isfinite(request.payload_kg) or request.payload_kg < 0:
            raise ConfigError(f"--payload-kg {request.payload_kg:g}: give the load carried in kg (>= 0)")
        return float(request.payload_kg), "--payload-kg", feat_p
    if known is not None:
        return float(known), f"{files.demo_loads} (x the workflow's payload jitter)", feat_p
    log.warning("no --payload-kg and %s is not in the demo-loads table: correcting without a payload", request.motion)
    return 0.0, "none given", feat_p


def _retarget(recording: Recording, category: str, subject: dict[str, Any], payload_kg: float, humanoid_dir: Path,
              work: Path) -> pd.DataFrame:
    from ergorl.sim.references import retarget_clips

    clip_dir = work / "clips"
    clip_dir.mkdir()
    rows = [{"clip_id": c.clip_id, "subject_id": subject["subject_id"], "category": category, "split": SPLIT,
             "demo_load_kg": payload_kg, "path": str(write_clip_file(c, recording, category, clip_dir / f"{c.clip_id}.npz"))}
            for c in recording.clips]
    outputs = PerClipOutputs.under(work / "retarget")
    Path(outputs.data_dir).mkdir(parents=True)
    try:
        index = retarget_clips(pd.DataFrame(rows), pd.DataFrame([subject]), humanoid_dir, outputs, threads=1)
    except RuntimeError as exc:
        reasons = pd.read_csv(outputs.skipped, sep="\t")
        raise DataFormatError(recording.path, f"no clip could be retargeted ({'; '.join(reasons['reason'])})",
                              "check that the file holds a human body motion (SMPL poses, metres)") from exc
    skipped = pd.read_csv(outputs.skipped, sep="\t")
    for row in skipped.itertuples():
        log.warning("clip %s could not be retargeted and is left out: %s", row.clip_id, row.reason)
    return index


def executed_frames(record: EpisodeRecord, reference_qpos: np.ndarray) -> np.ndarray:
    """The executed states (F, nq) frame by frame: frame 0 is the reference-state initialisation,
    frame f the state after step f - 1 (the last step of a full episode repeats the clip's last
    frame and is left out)."""
    n = min(record.executed_steps, len(reference_qpos) - 1)
    return np.vstack([reference_qpos[:1], record.array("qpos")[:n]])


def run_correction(request: CorrectionRequest, work: Path) -> CorrectionResult:
    """Correct the recording of ``request`` (module docstring) with the empty scratch folder
    ``work`` (the clips, their references and the humanoid, which the result refers to: keep it
    until the outputs are written)."""
    config = request.config
    cfg = EnvConfig.of(config)
    files = WorkflowFiles.of(config, request.workdir)
    files.check()
    choice = choose_policy(request.policy, files.rl_root, files.eval_root, dict(cfg.methods))
    trained = trained_categories(config, files.retarget_index)
    if request.task is not None:
        check_category(request.task, trained)
    fields = resolve_subject(request, files)
    payload, payload_source, feat_p = decide_payload(request, files)
    clip_frames = int(config["clips"]["clip_frames"])
    with numeric_threads():
        recording = load_recording(request.motion, files.smpl_dir, clip_frames, min_clip_frames(config),
                                   request.start_s, request.duration_s, feat_p=feat_p)
        models = SmplBodyModels(files.smpl_dir)
        subject = (known_subject(files.subjects, request.subject_id) if fields is None
                   else subject_row(fields, recording, models))
        category = request.task or infer_category(recording.joints, trained)
        if request.task is None:
            log.warning("task category inferred from the motion: %s (give --task to choose one of %s)", category,
                        ", ".join(trained))
        return _run(request, cfg, files, choice, recording, models, subject, category, payload, payload_source, work)


def _run(request: CorrectionRequest, cfg: EnvConfig, files: WorkflowFiles, choice: PolicyChoice, recording: Recording,
         models: SmplBodyModels, subject: dict[str, Any], category: str, payload: float, payload_source: str,
         work: Path) -> CorrectionResult:
    from ergorl.risk.models import load_teacher
    from ergorl.rl.build import make_batch
    from ergorl.rl.library import ClipLibrary
    from ergorl.rl.rollout import sb3_policy, zero_policy
    from ergorl.sim.humanoid import write_humanoid_xml

    config = request.config
    humanoid_dir = work / "humanoids"
    xml = write_humanoid_xml(subject, humanoid_dir / f"{subject['subject_id']}.xml", **config["humanoid"])
    log.info("subject %s: %.2f m, %.1f kg, %s, strength index %.2f; humanoid %s", subject["subject_id"],
             subject["stature_m"], subject["mass_kg"], subject["gender"], subject["strength_index"], xml)
    log.info("retargeting %d clip(s) of %s", len(recording.clips), category)
    index = _retarget(recording, category, subject, payload, humanoid_dir, work)
    scenes = cfg.scenes
    if payload_source.startswith("--payload") or payload_source == "none given":
        scenes = replace(scenes, payload_mode="demo", payload_jitter=(1.0, 1.0))  # exactly the load given
    else:
        scenes = replace(scenes, payload_mode="demo")
    library = ClipLibrary(index, pd.DataFrame([subject]), humanoid_dir, scenes, cfg.seed, split=SPLIT, root=work)
    n_slots = max(1, min(len(library), int(config["evaluation"]["parallel_envs"])))
    artifacts = EnvArtifacts(files.retarget_index, files.subjects, humanoid_dir, files.observation_stats, files.student,
                             work)
    batch = make_batch(choice.method, n_slots, config, artifacts, library=library)
    model = load_policy(choice, len(batch.stats.mean))
    episodes = [{"clip_id": c, "scene_index": 0, "start_frame": 0} for c in library.clip_ids]
    log.info("playing %d episode(s): original (u = 0) and corrected (%s seed %d)", len(episodes), choice.method, choice.seed)
    originals = record_episodes(batch, zero_policy, episodes, progress=True, description="original")
    corrected = record_episodes(batch, sb3_policy(model, deterministic=True), episodes, progress=True,
                                description="corrected")
    evaluation = config["evaluation"]
    scoring = ScoringSettings(int(evaluation["teacher_samples"]), min(int(evaluation["teacher_stride"]), TIMELINE_STRIDE))
    seed = int(np.random.SeedSequence([cfg.seed, SCORING_STREAM]).generate_state(1)[0])
    teacher = load_teacher(files.teacher, cfg.risk_spec, files.calibration)
    log.info("teacher scoring (%d samples per window, every %d steps)", scoring.samples, scoring.stride)
    original_scores = score_episodes(teacher, originals, scoring, seed)
    corrected_scores = score_episodes(teacher, corrected, scoring, seed)  # common random numbers
    settings = replace(metric_settings(evaluation), stride=scoring.stride)
    result = CorrectionResult(request, recording, subject, category, payload, payload_source, choice, xml, scoring, seed,
                              cfg.risk_spec.tail_threshold, cfg.limits.lumbar_action_limit_n)
    clips = {c.clip_id: c for c in recording.clips}
    rows = {r["clip_id"]: r for r in index.to_dict("records")}
    for o, c, so, sc in zip(originals, corrected, original_scores, corrected_scores):
        clip, row = clips[o.clip_id], rows[o.clip_id]
        reference = library.reference(o.clip_id)
        ref_qpos = np.asarray(reference["qpos"], dtype=float)
        corrected_qpos = executed_frames(c, ref_qpos)
        frame = ClipFrame.of(clip.joints, row["heading_deg"], row["floor_shift_m"])
        export = export_clip(xml, float(subject["foot_m"]), models, recording.motion.betas, recording.motion.gender,
                             clip.root_orient, clip.pose_body, clip.joints, ref_qpos, corrected_qpos, frame)
        result.clips.append(ClipResult(clip, row, reference, o, c, so, sc, episode_metrics(o, so, settings),
                                       episode_metrics(c, sc, settings), export, executed_frames(o, ref_qpos),
                                       corrected_qpos, roundtrip_error(models, recording, export)))
    return result


def roundtrip_error(models: SmplBodyModels, recording: Recording, export: ExportedClip) -> np.ndarray:
    """Distance (F, K) of the exported pose's SMPL joints (smplx) to the humanoid's joint centres."""
    motion = BodyMotion(export.root_orient, export.pose_body, export.trans, recording.motion.betas,
                        recording.motion.gender, recording.motion.fps, recording.path, recording.motion.flavour)
    return np.linalg.norm(smpl_keypoints(models.joints(motion)) - export.keypoints, axis=-1)

