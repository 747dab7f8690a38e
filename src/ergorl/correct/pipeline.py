"""The correction of one recording, with the workflow's own stages (package docstring).

1. the recording at 30 Hz in clips of ``clips.clip_frames`` with its SMPL joints (:mod:`~ergorl.correct.inputs`);
2. the subject's descriptor row and humanoid (:func:`ergorl.sim.humanoid.write_humanoid_xml`, the
   config's ``humanoid`` gains);
3. every clip retargeted by the ``retarget`` rule's code (:func:`ergorl.sim.references.retarget_clips`)
   into a private retarget index, read by a :class:`~ergorl.rl.library.ClipLibrary`;
4. each clip in its scene (RTO scene 0 of the clip: :func:`ergorl.sim.rollouts.rto_scene`; the clip
   id, and so the scene, derives from the recording's content) with the payload, played twice in
   the correction environment (:func:`ergorl.rl.build.make_batch`): u = 0
   (:func:`ergorl.rl.rollout.zero_policy`, the original motion as the body executes it) and the
   trained policy (deterministic), both recorded (:func:`ergorl.evaluation.recorder.record_episodes`).
   **Clips chain**: each run plays its clips in order, and a clip starts from that run's body
   state at the end of the previous clip (:func:`transfer_state`: the state after the previous
   episode's last step, at the time of the clip's first frame, moved from the previous clip's
   retargeting frame into this one's), not from the recording; after a termination (a safety
   stop) the next clip starts from the recording (its retargeted first frame). The frames of a
   terminated clip after the stop are the recording's, marked invalid (``valid`` mask). The body's
   state is continuous across a chained boundary; what the environment's reset renews is the
   policy's side: its residual starts again from zero (so the PD targets can step by the last
   residual, within the residual bounds) and its observation history is the reference's;
5. the risk teacher scores both on the same random numbers (:func:`ergorl.evaluation.scoring.score_episodes`),
   metrics per episode (:func:`ergorl.evaluation.metrics.episode_metrics`), and again on
   :data:`ergorl.correct.outcome.NOISE_SEEDS` more seeds for the seed noise of the verdict
   (:mod:`~ergorl.correct.outcome`);
6. the corrected humanoid motion back to SMPL (:mod:`~ergorl.correct.smpl_export`) over the whole
   span (the recording's pose where the mask is false) and its round-trip error through smplx.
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
from scipy.spatial.transform import Rotation

from ergorl.correct.checks import (
    CorrectionWarning, age_warnings, category_warnings, make_warning, payload_warnings, subject_warnings,
)
from ergorl.correct.inputs import (
    MotionClip, Recording, TaskInference, check_category, infer_task, known_subject, load_recording, read_subject_file,
    recording_load, subject_row, trained_categories, write_clip_file,
)
from ergorl.correct.outcome import NOISE_SEEDS
from ergorl.correct.policy import PolicyChoice, choose_policy, load_policy
from ergorl.rl.trained import PolicyContract
from ergorl.correct.smpl_export import ClipFrame, ExportedClip, export_clip, smpl_keypoints
from ergorl.errors import ConfigError, DataFormatError
from ergorl.evaluation.job import metric_settings
from ergorl.evaluation.metrics import episode_metrics
from ergorl.evaluation.recorder import EpisodeRecord, record_episodes
from ergorl.evaluation.scoring import ScoringSettings, WindowScores, score_episodes
from ergorl.jobs import NUMERIC_THREADS
from ergorl.outputs import PerClipOutputs
from ergorl.rl.library import ClipLibrary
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
    subject_fields: dict[str, Any] | None = None  # checked subject fields (a batch's workers table), instead of a file
    subject_source: str | None = None  # where subject_fields came from (named in warnings), e.g. a workers-table row
    policy: Path | None = None
    task: str | None = None
    payload_kg: float | None = None
    start_s: float | None = None
    duration_s: float | None = None
    progress: bool = True  # progress bars of the runs (off in batch mode, which has its own)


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
    corrected_frames: np.ndarray  # (T, nq) executed corrected states, the retargeted recording after a stop
    export_error_m: np.ndarray  # (F1, K) SMPL joints of the export vs the humanoid's joint centres (executed frames)
    valid: np.ndarray  # (T,) bool: the corrected frame is the simulated body's (False: after a safety stop)
    original_start: str = "recording"  # where the original run's clip started: "recording" or "chained"
    corrected_start: str = "recording"
    original_chain_gap_m: float = float("nan")  # root distance of a chained start from the recording's first frame
    corrected_chain_gap_m: float = float("nan")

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
    task: TaskInference | None = None
    warnings: list[CorrectionWarning] = field(default_factory=list)
    category_success: dict[str, dict[str, float]] = field(default_factory=dict)  # the category in evaluation, per split
    noise: list[tuple[dict[str, float], dict[str, float]]] = field(default_factory=list)  # (original, corrected) per teacher seed
    noise_seeds: list[int] = field(default_factory=list)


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
    """The subject's fields (given, or a file) or, for ``--subject-id`` alone, None (its table row
    is read later)."""
    if request.subject_fields is not None:
        return dict(request.subject_fields)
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


def executed_frames(record: EpisodeRecord, reference_qpos: np.ndarray, start_qpos: np.ndarray | None = None) -> np.ndarray:
    """The executed states (F, nq) frame by frame: frame 0 is the episode's initial state
    (``start_qpos``, default the reference's first frame), frame f the state after step f - 1 (the
    last step of a full episode lands at the next clip's first frame and is left out)."""
    n = min(record.executed_steps, len(reference_qpos) - 1)
    first = reference_qpos[:1] if start_qpos is None else np.asarray(start_qpos, dtype=float)[None]
    return np.vstack([first, record.array("qpos")[:n]])


def transfer_state(qpos: np.ndarray, qvel: np.ndarray, source: ClipFrame, target: ClipFrame) -> tuple[np.ndarray, np.ndarray]:
    """A humanoid state (free root + hinges) in ``source``'s retargeting frame moved into
    ``target``'s: the root position and orientation through the recording's world, the root's
    world-frame linear velocity turned; hinge angles, hinge velocities and the root's body-frame
    angular velocity are frame-free."""
    qpos, qvel = np.array(qpos, dtype=float), np.array(qvel, dtype=float)
    world = source.points(qpos[:3])
    qpos[:3] = (world - target.origin) @ target.rotation + np.array([0.0, 0.0, target.floor_shift_m])
    turn = Rotation.from_matrix(target.rotation.T @ source.rotation)
    w, x, y, z = qpos[3:7]
    turned = (turn * Rotation.from_quat([x, y, z, w])).as_quat()
    qpos[3:7] = np.sign(turned[3] or 1.0) * np.array([turned[3], turned[0], turned[1], turned[2]])  # w >= 0
    qvel[:3] = turn.apply(qvel[:3])
    return qpos, qvel


class ChainedLibrary(ClipLibrary):
    """A :class:`~ergorl.rl.library.ClipLibrary` whose clips can start from a given body state
    (:meth:`start_from`) instead of their reference's first frame. The scene is the recording's
    (computed from the unchanged reference); only the episode's reference copy has the state as
    its start frame, which the environment initialises from."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._starts: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def start_from(self, clip_id: str, state: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Start ``clip_id``'s episodes from ``state`` (qpos, qvel), or from the recording (None)."""
        if state is None:
            self._starts.pop(clip_id, None)
        else:
            self._starts[clip_id] = (np.asarray(state[0], dtype=float), np.asarray(state[1], dtype=float))

    def episode(self, rng: np.random.Generator, clip_id: str | None = None, scene_index: int | None = None,
                start_frame: int | None = None, max_start_frame: int = 0, payload_scale: float = 1.0) -> Any:
        spec = super().episode(rng, clip_id, scene_index, start_frame, max_start_frame, payload_scale)
        state = self._starts.get(spec.clip_id)
        if state is None:
            return spec
        reference = dict(spec.reference)
        qpos = np.array(reference["qpos"], dtype=float)
        qvel = np.array(reference["qvel"], dtype=float)
        qpos[spec.start], qvel[spec.start] = state
        reference["qpos"], reference["qvel"] = qpos, qvel
        return replace(spec, reference=reference)


@dataclass
class ChainedRun:
    """One run (original or corrected) of every clip in order: per clip its record, where it
    started ("recording" or "chained") with the initial qpos, and the root's distance (m) from
    the chained start to the recording's retargeted first frame (NaN when not chained)."""

    records: list[EpisodeRecord]
    starts: list[str]
    start_qpos: list[np.ndarray]
    chain_gap_m: list[float]


def play_chained(batch: Any, library: ChainedLibrary, policy: Any, clips: list[MotionClip], frames: dict[str, ClipFrame],
                 description: str, progress: bool = True) -> ChainedRun:
    """Play ``clips`` (in recording order) one after the other on the one-slot ``batch`` of
    ``library``, each from the run's state at the end of the previous clip when that clip ran
    to its end and is the recording's directly preceding clip, else from the recording."""
    from tqdm import tqdm

    run = ChainedRun([], [], [], [])
    state: tuple[np.ndarray, np.ndarray] | None = None
    previous: MotionClip | None = None
    for clip in tqdm(clips, desc=description, unit="clip", disable=not progress, mininterval=5):
        reference = library.reference(clip.clip_id)
        chained = state is not None and previous is not None and previous.start + previous.n_frames == clip.start
        if chained:
            qpos, qvel = transfer_state(state[0], state[1], frames[previous.clip_id], frames[clip.clip_id])
            library.start_from(clip.clip_id, (qpos, qvel))
            run.chain_gap_m.append(float(np.linalg.norm(qpos[:3] - np.asarray(reference["qpos"])[0, :3])))
            run.start_qpos.append(qpos)
        else:
            library.start_from(clip.clip_id, None)
            run.chain_gap_m.append(float("nan"))
            run.start_qpos.append(np.asarray(reference["qpos"], dtype=float)[0])
        run.starts.append("chained" if chained else "recording")
        (record,) = record_episodes(batch, policy, [{"clip_id": clip.clip_id, "scene_index": 0, "start_frame": 0}])
        run.records.append(record)
        state = None if record.terminated else (record.array("qpos")[-1], record.array("qvel")[-1])
        previous = clip
    return run


def _noise_seed(base: int, k: int) -> int:
    return int(np.random.SeedSequence([base, SCORING_STREAM, k]).generate_state(1)[0])


def full_clip_export(export: ExportedClip, clip: MotionClip) -> tuple[ExportedClip, np.ndarray]:
    """The clip's export over all its frames: the executed frames of ``export``, then the
    recording's own pose for the frames after a safety stop; and the ``valid`` mask (T,)."""
    n, total = len(export.frames), clip.n_frames
    valid = np.arange(total) < n
    if n == total:
        return export, valid
    full = ExportedClip(np.vstack([export.root_orient, clip.root_orient[n:]]),
                        np.vstack([export.pose_body, clip.pose_body[n:]]),
                        np.vstack([export.trans, clip.trans[n:]]),
                        np.concatenate([export.keypoints, smpl_keypoints(clip.joints[n:])]), np.arange(total))
    return full, valid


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
        task = infer_task(recording.joints, trained, request.task)
        train_split = str(config["rl"]["env"]["split"])
        warnings = [make_warning("phase_token_absent",
                                 "the recording has no BABEL stage labels: the policy's phase token stays at index 0 "
                                 "throughout (training saw the BABEL stages of each clip)")]
        if task.inferred:
            warnings.append(make_warning("task_inferred", f"task category inferred from the motion: {task.category} "
                                         f"({task.reason}); give --task to choose one of {', '.join(trained)}",
                                         category=task.category, evidence=task.evidence))
        failing, rates = category_warnings(files.eval_root, choice.method, choice.seed, task.category)
        warnings += failing
        warnings += subject_warnings(subject, files.subjects, files.retarget_index, train_split)
        warnings += payload_warnings(payload, cfg.scenes, files.retarget_index, train_split)
        warnings += age_warnings(fields, request.subject_source if request.subject_fields is not None
                                 else request.subject_file)
        result = _run(request, cfg, files, choice, recording, models, subject, task.category, payload, payload_source,
                      work)
        result.task, result.warnings, result.category_success = task, warnings, rates
        return result


def _run(request: CorrectionRequest, cfg: EnvConfig, files: WorkflowFiles, choice: PolicyChoice, recording: Recording,
         models: SmplBodyModels, subject: dict[str, Any], category: str, payload: float, payload_source: str,
         work: Path) -> CorrectionResult:
    from ergorl.risk.models import load_teacher
    from ergorl.rl.build import make_batch
    from ergorl.rl.rollout import sb3_policy, zero_policy
    from ergorl.sim.humanoid import body_options, write_humanoid_xml

    config = request.config
    humanoid_dir = work / "humanoids"
    xml = write_humanoid_xml(subject, humanoid_dir / f"{subject['subject_id']}.xml", **body_options(config["humanoid"]))
    log.info("subject %s: %.2f m, %.1f kg, %s, strength index %.2f; humanoid %s", subject["subject_id"],
             subject["stature_m"], subject["mass_kg"], subject["gender"], subject["strength_index"], xml)
    log.info("retargeting %d clip(s) of %s", len(recording.clips), category)
    index = _retarget(recording, category, subject, payload, humanoid_dir, work)
    scenes = cfg.scenes
    if payload_source.startswith("--payload") or payload_source == "none given":
        scenes = replace(scenes, payload_mode="demo", payload_jitter=(1.0, 1.0))  # exactly the load given
    else:
        scenes = replace(scenes, payload_mode="demo")
    artifacts = EnvArtifacts(files.retarget_index, files.subjects, humanoid_dir, files.observation_stats, files.student,
                             work)
    rows = {r["clip_id"]: r for r in index.to_dict("records")}
    clips = [c for c in recording.clips if c.clip_id in rows]  # recording order; unretargetable clips left out
    frames = {c.clip_id: ClipFrame.of(c.joints, rows[c.clip_id]["heading_deg"], rows[c.clip_id]["floor_shift_m"])
              for c in clips}
    runs: dict[str, ChainedRun] = {}
    model = None
    for name in ("original", "corrected"):
        library = ChainedLibrary(index, pd.DataFrame([subject]), humanoid_dir, scenes, cfg.seed, split=SPLIT, root=work)
        batch = make_batch(choice.method, 1, config, artifacts, library=library)
        if model is None:
            model = load_policy(choice, len(batch.stats.mean), PolicyContract.of_batch(batch, cfg.risk_spec))
        policy = zero_policy if name == "original" else sb3_policy(model, deterministic=True)
        log.info("playing %d clip(s) in a chain: %s", len(clips),
                 "original (u = 0)" if name == "original" else f"corrected ({choice.method} seed {choice.seed})")
        runs[name] = play_chained(batch, library, policy, clips, frames, name, request.progress)
    originals, corrected = runs["original"].records, runs["corrected"].records
    evaluation = config["evaluation"]
    scoring = ScoringSettings(int(evaluation["teacher_samples"]), min(int(evaluation["teacher_stride"]), TIMELINE_STRIDE))
    seed = int(np.random.SeedSequence([cfg.seed, SCORING_STREAM]).generate_state(1)[0])
    teacher = load_teacher(files.teacher, cfg.risk_spec, files.calibration)
    log.info("teacher scoring (%d samples per window, every %d steps; %d more seeds for the seed noise)",
             scoring.samples, scoring.stride, NOISE_SEEDS)
    original_scores = score_episodes(teacher, originals, scoring, seed)
    corrected_scores = score_episodes(teacher, corrected, scoring, seed)  # common random numbers
    settings = replace(metric_settings(evaluation), stride=scoring.stride)
    result = CorrectionResult(request, recording, subject, category, payload, payload_source, choice, xml, scoring, seed,
                              cfg.risk_spec.tail_threshold, cfg.limits.lumbar_action_limit_n)
    reference_library = ClipLibrary(index, pd.DataFrame([subject]), humanoid_dir, scenes, cfg.seed, split=SPLIT,
                                    root=work)
    for k, (clip, o, c, so, sc) in enumerate(zip(clips, originals, corrected, original_scores, corrected_scores)):
        row = rows[clip.clip_id]
        reference = reference_library.reference(clip.clip_id)
        ref_qpos = np.asarray(reference["qpos"], dtype=float)
        corrected_qpos = executed_frames(c, ref_qpos, runs["corrected"].start_qpos[k])
        export = export_clip(xml, float(subject["foot_m"]), models, recording.motion.betas, recording.motion.gender,
                             clip.root_orient, clip.pose_body, clip.joints, ref_qpos, corrected_qpos, frames[clip.clip_id])
        error = roundtrip_error(models, recording, export)
        full, valid = full_clip_export(export, clip)
        full_qpos = ref_qpos[:clip.n_frames].copy()
        full_qpos[:len(corrected_qpos)] = corrected_qpos
        result.clips.append(ClipResult(
            clip, row, reference, o, c, so, sc, episode_metrics(o, so, settings), episode_metrics(c, sc, settings), full,
            executed_frames(o, ref_qpos, runs["original"].start_qpos[k]), full_qpos, error, valid,
            runs["original"].starts[k], runs["corrected"].starts[k], runs["original"].chain_gap_m[k],
            runs["corrected"].chain_gap_m[k]))
    result.noise = [(_overall_of(result.clips, "original_metrics"), _overall_of(result.clips, "corrected_metrics"))]
    for j in range(1, NOISE_SEEDS + 1):
        extra = _noise_seed(cfg.seed, j)
        o_scores, c_scores = score_episodes(teacher, originals, scoring, extra), score_episodes(teacher, corrected, scoring, extra)
        o_rows = [episode_metrics(r, s, settings) for r, s in zip(originals, o_scores)]
        c_rows = [episode_metrics(r, s, settings) for r, s in zip(corrected, c_scores)]
        result.noise.append((weighted_risk(o_rows), weighted_risk(c_rows)))
    result.noise_seeds = [seed] + [_noise_seed(cfg.seed, j) for j in range(1, NOISE_SEEDS + 1)]
    return result


def weighted_risk(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Mean risk and tail probability of episode-metric rows, weighted by their planned steps (as
    the report's overall values)."""
    weights = np.array([r["planned_steps"] for r in rows], dtype=float)
    return {key: float(np.average([r[key] for r in rows], weights=weights)) for key in ("mean_risk", "tail_prob")}


def _overall_of(clips: list[ClipResult], attribute: str) -> dict[str, float]:
    return weighted_risk([getattr(c, attribute) for c in clips])


def roundtrip_error(models: SmplBodyModels, recording: Recording, export: ExportedClip) -> np.ndarray:
    """Distance (F, K) of the exported pose's SMPL joints (smplx) to the humanoid's joint centres."""
    motion = BodyMotion(export.root_orient, export.pose_body, export.trans, recording.motion.betas,
                        recording.motion.gender, recording.motion.fps, recording.path, recording.motion.flavour)
    return np.linalg.norm(smpl_keypoints(models.joints(motion)) - export.keypoints, axis=-1)
