"""The risk-window dataset: windows of H control steps from physics rollouts of the references.

For every retargeted clip, ``episodes_per_clip`` short episodes start by reference-state
initialisation at a random frame (so the whole clip is covered, not only its first second, before
the open-loop tracker loses balance) and track the reference for ``episode_steps`` control steps
plus a bounded, smooth random joint residual, in the clip's scene with a payload drawn per episode.
The residual is a cubic spline through Gaussian knots every ``residual_knot_s`` seconds, scaled by
a per-episode amplitude ~ U(0, 1) times ``residual_scale_rad`` and clipped to twice that: the data
then cover the states a learning policy's bounded residuals visit. Windows end every ``stride``
steps from step H - 1 on; the last window of an episode that a safety check ended is flagged
``terminated`` (a diverged state is dropped). With the collection limits below, what ends an
episode is a fall, a joint limit, a non-foot contact or lost support: the falling states after
the last window are not working postures and get no extra window. Episodes that end before H
steps give no window; the summary counts them by reason (they bias the data towards postures
that last, which is noted in the README). Risk labels are wanted for every posture a policy
may reach, the overloaded ones above all, so collection does not stop at L5/S1 overload or at the
COM leaving the support (:func:`collection_limits`); joint limits, falls, non-foot contact, lost
support and divergence still end an episode, since what follows them is no working posture.

Writes ``windows.npz``: ``X`` (n, N_FEATURES) float32, ``rule_risk`` (n,) smooth 1..15,
``rule_u`` (n,) = (rule_risk - 1) / 14, ``rule_reba`` (n,) discrete, ``split`` (n,) "train"/"val"
(``split_by="clip"``: the clip's BABEL split, so validation windows come from clips never seen in
training; ``"subject"``: every clip of a held-out share of the subjects is validation, so
validation windows come from unseen workers and clips; :func:`assign_split`; the clips of the
workers held out of everything, split ``new_workers``, are left out: :mod:`ergorl.data.workers`), ``clip_id``,
``subject_id``, ``category``, ``episode`` (n,), ``terminated`` (n,) bool (the episode's last
window, and a safety check ended the episode), ``feature_names``, ``feature_blocks``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline
from sklearn.model_selection import GroupShuffleSplit

from ergorl.risk.features import (
    FEATURE_BLOCKS, EpisodeContext, FeatureSpec, FrameBlock, to_unit, window_features,
)
from ergorl.data.workers import NEW_WORKERS
from ergorl.parallel import map_isolated
from ergorl.rates import CONTROL_DT_S
from ergorl.risk.posture import BODIES, FRAMES
from ergorl.sim.contacts import reference_static_support
from ergorl.sim.executor import Executor
from ergorl.sim.frames import FrameTable
from ergorl.sim.safety import PHYSICS_DIVERGENCE, SafetyLimits
from ergorl.sim.scenes import SceneSettings, sample_scene
from ergorl.sim.seeding import episode_seed
from ergorl.sim.tables import HINGE_QPOS

log = logging.getLogger(__name__)

WINDOW_STREAM = 7  # the seed stream of a clip's window episodes (RTO episodes use 0..per_clip-1)
NEVER = 1e12  # a threshold no episode reaches (SafetyLimits takes finite numbers only)


@dataclass(frozen=True)
class WindowSettings:
    """Config section ``risk.windows`` (how episodes are collected) and the split; what a window
    is (H, stride, coupling, limits) is the :class:`~ergorl.risk.features.FeatureSpec`."""

    episodes_per_clip: int = 24
    episode_steps: int = 48
    residual_scale_rad: float = 0.25
    residual_knot_s: float = 0.25
    split_by: str = "clip"  # "clip" (BABEL split) or "subject" (held-out workers)
    val_subject_fraction: float = 0.25

    def __post_init__(self) -> None:
        if self.split_by not in ("clip", "subject"):
            raise ValueError(f"risk.split_by must be 'clip' or 'subject', got {self.split_by!r}")
        if self.episodes_per_clip < 1:
            raise ValueError(f"risk.windows.episodes_per_clip must be >= 1, got {self.episodes_per_clip}")

    @classmethod
    def from_config(cls, risk_cfg: Mapping[str, Any]) -> "WindowSettings":
        """From config section ``risk`` (``risk.windows`` + the split keys)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(split_by=str(risk_cfg["split_by"]), val_subject_fraction=float(risk_cfg["val_subject_fraction"]),
                   **{k: v for k, v in risk_cfg["windows"].items() if k in names})


def collection_limits(limits: SafetyLimits) -> SafetyLimits:
    """The safety limits used while collecting windows: no L5/S1 overload or COM-outside-support
    termination (see the module docstring); the rest as configured."""
    return dataclasses.replace(limits, lumbar_limit_n=NEVER, com_outside_grace_s=NEVER)


def smooth_residuals(rng: np.random.Generator, steps: int, n_joints: int, scale_rad: float, knot_s: float) -> np.ndarray:
    """(steps, n_joints) smooth random residuals, |r| <= 2 * scale_rad."""
    if scale_rad <= 0:
        return np.zeros((steps, n_joints))
    knot_steps = max(1, int(round(knot_s / CONTROL_DT_S)))
    knots_t = np.arange(0, steps + knot_steps, knot_steps)
    amplitude = rng.uniform(0.0, 1.0) * scale_rad
    knots = rng.normal(0.0, amplitude, size=(len(knots_t), n_joints))
    values = CubicSpline(knots_t, knots, axis=0)(np.arange(steps))
    return np.clip(values, -2 * scale_rad, 2 * scale_rad)


def rollout_frames(executor: Executor, reference: Mapping[str, np.ndarray], start: int, targets: np.ndarray,
                   static: np.ndarray, payload_kg: float) -> tuple[FrameBlock, str | None]:
    """Run ``targets`` (steps, nu) from reference frame ``start`` with ``payload_kg`` at the hands;
    per-step records (the executor's frame records, :meth:`Executor.read_frame`) until the first
    termination (its state included unless it diverged) and the termination reason."""
    executor.reset(reference["qpos"][start], reference["qvel"][start], payload_kg=payload_kg)
    n_ref = len(reference["qpos"])
    table = FrameTable.allocate(len(targets), BODIES, FRAMES, executor.model.nu)
    reason, rows = None, 0
    for k, target in enumerate(targets):
        frame = min(start + k + 1, n_ref - 1)
        info = executor.step(target, bool(static[frame]))
        if info.termination == PHYSICS_DIVERGENCE:
            reason = info.termination
            break
        executor.read_frame(table, rows)
        rows += 1
        if info.done:
            reason = info.termination
            break
    return FrameBlock.from_table(table.rows(slice(0, rows))), reason


def _clip_windows(args: tuple) -> tuple[list[dict], list[str]]:
    """The windows of one clip, and the termination reasons of its episodes too short for a window."""
    row, subject, model_xml, settings, spec, scene_settings, limits, seed = args
    reference = dict(np.load(row["path"]))
    rng = np.random.default_rng(episode_seed(seed, row["clip_id"], WINDOW_STREAM))
    demo_load = float(row.get("demo_load_kg", np.nan))
    scene = sample_scene(row["category"], reference["qpos"], reference["key_positions"], rng, scene_settings,
                         demo_load_kg=demo_load)
    executor = Executor(model_xml, scene=scene, limits=collection_limits(limits), record=False)
    static = reference_static_support(executor.model, reference)
    n_ref, nu = len(reference["qpos"]), executor.model.nu
    steps = settings.episode_steps
    out, short = [], []  # short: termination reasons of episodes too short for one window
    for episode in range(settings.episodes_per_clip):
        start = int(rng.integers(0, max(1, n_ref - steps - 1)))
        payload_kg = scene_settings.draw_payload(rng, demo_load)
        frames = np.minimum(np.arange(start + 1, start + steps + 1), n_ref - 1)
        residual = smooth_residuals(rng, steps, nu, settings.residual_scale_rad, settings.residual_knot_s)
        targets = reference["qpos"][frames, HINGE_QPOS] + residual
        block, reason = rollout_frames(executor, reference, start, targets, static, payload_kg)
        context = EpisodeContext(payload_kg, scene.kind, subject)
        safety_end = reason is not None and reason != PHYSICS_DIVERGENCE
        ends = window_ends(len(block), spec.window_frames, spec.stride)
        for end in ends:
            risk = window_features(block.window(end, spec.window_frames), context, spec)
            out.append({"X": risk.features, "rule_risk": risk.rule_risk, "rule_reba": risk.rule_reba,
                        "terminated": safety_end and end == ends[-1], "episode": episode,
                        "payload_kg": payload_kg})
        if len(block) < spec.window_frames:
            short.append(reason or "none")
    return out, short


def assign_split(clip_split: np.ndarray, subject_id: np.ndarray, split_by: str, val_subject_fraction: float,
                 seed: int) -> np.ndarray:
    """The train/val label of each window: its clip's split, or ``"val"`` for the windows of a
    seeded random ``val_subject_fraction`` of the subjects (at least one, never all; sklearn's
    :class:`~sklearn.model_selection.GroupShuffleSplit` with the subjects as groups)."""
    if split_by == "clip":
        return np.asarray(clip_split)
    subject_id = np.asarray(subject_id)
    n_subjects = len(set(subject_id.tolist()))
    if n_subjects < 2:
        raise ValueError("risk.split_by: subject needs at least two subjects")
    n_val = min(max(1, int(round(val_subject_fraction * n_subjects))), n_subjects - 1)
    splitter = GroupShuffleSplit(n_splits=1, test_size=n_val, random_state=seed)
    _, val_rows = next(splitter.split(subject_id, groups=subject_id))
    split = np.full(len(subject_id), "train", dtype=object)
    split[val_rows] = "val"
    return split.astype(str)


def window_ends(n_frames: int, window: int, stride: int) -> list[int]:
    """Last-frame indices of the windows of an ``n_frames`` record: every ``stride`` from ``window - 1``."""
    return list(range(window - 1, n_frames, stride))


def build_windows(retarget_index: pd.DataFrame, subjects: pd.DataFrame, humanoid_dir: str | Path, out_path: str | Path,
                  settings: WindowSettings, spec: FeatureSpec, scene_settings: SceneSettings, limits: SafetyLimits,
                  seed: int, threads: int = 1) -> dict:
    """Collect the windows of every clip (a failing clip is logged and skipped) into ``out_path``,
    with ``spec`` recorded; returns a summary."""
    if settings.episode_steps < spec.window_frames:
        raise ValueError(f"risk.windows.episode_steps ({settings.episode_steps}) must be >= risk.window_frames "
                         f"({spec.window_frames})")
    new_workers = retarget_index["split"] == NEW_WORKERS  # held out of everything (ergorl.data.workers)
    if new_workers.any():
        log.info("leaving out the %d clips of the new workers %s (split %s)", int(new_workers.sum()),
                 sorted(set(retarget_index.loc[new_workers, "subject_id"])), NEW_WORKERS)
    retarget_index = retarget_index[~new_workers]
    subject_rows = subjects.set_index("subject_id").to_dict("index")
    missing = sorted(set(retarget_index["subject_id"]) - set(subject_rows))
    if missing:
        raise ValueError(f"subjects {missing} of the retarget index are not in the subject table; rebuild both "
                         "from the same clips (rules subjects and retarget)")
    jobs = [(row, {**subject_rows[row["subject_id"]], "subject_id": row["subject_id"]},
             str(Path(humanoid_dir) / f"{row['subject_id']}.xml"), settings, spec, scene_settings, limits, seed)
            for row in retarget_index.to_dict("records")]
    records, meta, short = [], [], []
    mapped = map_isolated(_clip_windows, jobs, lambda job: job[0]["clip_id"], threads, "risk windows")
    for job, (windows, too_short) in mapped.done:
        row = job[0]
        records += windows
        short += too_short
        meta += [(row["clip_id"], row["subject_id"], row["category"], row["split"])] * len(windows)
    failed = [f"{f.name}: {f.reason}" for f in mapped.failed]
    if not records:
        raise RuntimeError("no risk window could be collected; see the log")
    clip_id, subject_id, category, clip_split = (np.array(column) for column in zip(*meta))
    split = assign_split(clip_split, subject_id, settings.split_by, settings.val_subject_fraction, seed)
    rule_risk = np.array([r["rule_risk"] for r in records])
    arrays = {
        "X": np.stack([r["X"] for r in records]).astype(np.float32), "rule_risk": rule_risk, "rule_u": to_unit(rule_risk),
        "rule_reba": np.array([r["rule_reba"] for r in records], dtype=np.int16),
        "terminated": np.array([r["terminated"] for r in records]), "episode": np.array([r["episode"] for r in records]),
        "payload_kg": np.array([r["payload_kg"] for r in records]), "clip_id": clip_id, "subject_id": subject_id,
        "category": category, "split": split, "feature_names": np.array(spec.feature_names),
        "feature_spec": np.array(spec.to_json()),
        "feature_blocks": np.array(json.dumps({k: [v.start, v.stop] for k, v in FEATURE_BLOCKS.items()})),
    }
    if not np.isfinite(arrays["X"]).all():
        raise RuntimeError("non-finite risk features; this is a bug")
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out_path, **arrays)
    summary = {"windows": len(rule_risk), "train": int((split == "train").sum()), "val": int((split == "val").sum()),
               "split_by": settings.split_by, "val_subjects": sorted(set(subject_id[split == "val"].tolist())),
               "val_subjects_also_in_train": sorted(set(subject_id[split == "val"].tolist())
                                                    & set(subject_id[split == "train"].tolist())),
               "clips": int(len(set(clip_id))), "clips_failed": failed,
               "new_worker_clips_left_out": int(new_workers.sum()),
               "rule_risk": {"mean": float(rule_risk.mean()), "p05": float(np.percentile(rule_risk, 5)),
                             "p95": float(np.percentile(rule_risk, 95)), "max": float(rule_risk.max())},
               "tail_threshold": spec.tail_threshold,
               "rule_u_in_tail": float((to_unit(rule_risk) >= spec.tail_threshold).mean()),
               "terminated_windows": float(arrays["terminated"].mean()),
               "episodes": len(jobs) * settings.episodes_per_clip,
               "episodes_too_short": {reason: short.count(reason) for reason in sorted(set(short))}}
    if short:
        log.info("%d episodes ended before %d steps and gave no window: %s", len(short), spec.window_frames,
                 summary["episodes_too_short"])
    log.info("risk windows: %d (train %d, val %d), rule risk mean %.2f, p95 %.2f", summary["windows"],
             summary["train"], summary["val"], summary["rule_risk"]["mean"], summary["rule_risk"]["p95"])
    return summary
