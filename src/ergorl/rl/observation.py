"""The policy's observation: blocks, their raw values, and the dataset-level normalisation.

Blocks (:func:`observation_layout`, in this order; sizes at the defaults H = 32, 4 snippet
offsets, 8 phase tokens):

============== ====== ==========================================================================
block          size   content
============== ====== ==========================================================================
history        1312   the last H states (oldest first, the current one last), 41 each: pelvis
                      height, pelvis tilt (6D in the heading frame), pelvis linear and angular
                      velocity in the heading frame x dt, the 28 hinge angles
current        113    the current state in full: pelvis height, pelvis 6D, its velocities x dt,
                      each of the 12 joints' local rotation as 6D (72), hinge velocities x dt (28)
goal           10     the goal relative to the pelvis: position in the heading frame (target
                      region: its centre; locomotion: the path's end at pelvis height), the
                      reference pelvis orientation at the goal frame (6D, heading frame), frames
                      to the goal frame / clip length
phase          8      one-hot stage token: retargeting's ``phase_index`` of the current frame
                      (stages past the last slot share it)
snippet        176    the reference ahead, relative to the current state: per offset k (1, 2, 4,
                      8 frames ahead of the current frame): hinge targets minus current angles
                      (28), pelvis position in the heading frame (3), pelvis rotation relative to
                      the current one (6D); plus the reference hinge velocities x dt at k = 1 (28)
payload        1      the virtual payload, kg
scene          3      scene kind one-hot (corridor_corner, low_clearance, target_region)
time_left      1      control steps left to the clip's end / clip length
residual       28     the previous applied residual / bound_j (the filter's state, the rate cost's reference)
subject        8      stature, mass, BMI, strength index, trunk / shoulder / knee flexion ROM, sex
                      code (only with the method's ``subject: true``)
============== ====== ==========================================================================

Before an episode's first step the history is the reference's frames ``start - H + 1 .. start``
(frame 0 repeated before the clip's start): the same pre-roll the risk tracker sees.

Normalisation (:class:`ObservationStats`, artifact ``results/rl/observation_stats.npz``, rule
``observation_stats``): ``(raw - mean) / std`` clipped to +-``obs_clip``, with mean and std of
each dimension over every frame of the training references as if the body followed them exactly
(one sampled scene per clip; the history block takes the per-frame statistics of its 41-vector),
std floored per block (:attr:`ObsBlock.std_floor`: the deviations a policy makes are larger than
the references' own spread); binary and already-scaled blocks (phase, scene, time_left, residual)
pass through unchanged. The file records the layout; loading it for another layout fails by the
blocks that differ.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ergorl.errors import DataFormatError
from ergorl.rl.library import CATEGORY_SCENES, ClipLibrary, EpisodeSpec
from ergorl.rates import CONTROL_DT_S
from ergorl.rl.settings import EnvArtifacts, EnvConfig, EnvSettings, make_library
from ergorl.rl.state import (
    COMPACT_FRAME_SIZE, FULL_FRAME_SIZE, RootState, compact_frame, full_frame, quat_to_matrix, root_state, six_d,
    to_heading_frame,
)
from ergorl.risk.features import SUBJECT_FIELDS, subject_vector
from ergorl.sim.tables import HINGE_QPOS, HINGE_QVEL, JOINT_NAMES, ROOT_POS, ROOT_QUAT

N_HINGES = len(JOINT_NAMES)
SNIPPET_PER_OFFSET = N_HINGES + 3 + 6


class ObservationLayoutMismatch(ValueError):
    """Normalisation statistics made for another observation layout."""


@dataclass(frozen=True)
class ObsBlock:
    """One named block of the observation vector."""

    name: str
    size: int
    normalised: bool  # (raw - mean) / std with the dataset statistics; else passed through
    std_floor: float = 0.0


def observation_layout(settings: EnvSettings, subject: bool) -> tuple[ObsBlock, ...]:
    """The blocks of the observation (see the module docstring)."""
    blocks = [
        ObsBlock("history", settings.history_frames * COMPACT_FRAME_SIZE, True, 0.01),
        ObsBlock("current", FULL_FRAME_SIZE, True, 0.01),
        ObsBlock("goal", 10, True, 0.05),
        ObsBlock("phase", settings.phase_tokens, False),
        ObsBlock("snippet", len(settings.snippet_offsets) * SNIPPET_PER_OFFSET + N_HINGES, True, 0.02),
        ObsBlock("payload", 1, True, 1.0),
        ObsBlock("scene", len(CATEGORY_SCENES), False),
        ObsBlock("time_left", 1, False),
        ObsBlock("residual", N_HINGES, False),
    ]
    if subject:
        blocks.append(ObsBlock("subject", len(SUBJECT_FIELDS) + 1, True, 1e-3))
    return tuple(blocks)


def layout_slices(layout: Sequence[ObsBlock]) -> dict[str, slice]:
    """Each block's slice of the observation vector."""
    out, start = {}, 0
    for block in layout:
        out[block.name] = slice(start, start + block.size)
        start += block.size
    return out


class ReferenceTracks:
    """Per-episode reference quantities of ``envs`` slots, each clip's frames computed once at its
    reset (arrays with leading (slot, frame) axes; clips shorter than ``max_frames`` leave the
    tail unused)."""

    def __init__(self, envs: int, max_frames: int, settings: EnvSettings, dt: float, subject: bool) -> None:
        k, nh = settings.phase_tokens, N_HINGES
        self.settings, self.dt = settings, dt
        self.frames = np.ones(envs, dtype=int)
        self.hinges = np.zeros((envs, max_frames, nh))
        self.hinge_velocities_dt = np.zeros((envs, max_frames, nh))
        self.root_position = np.zeros((envs, max_frames, 3))
        self.root_orientation = np.tile(np.eye(3), (envs, max_frames, 1, 1))
        self.compact = np.zeros((envs, max_frames, COMPACT_FRAME_SIZE))
        self.phase_one_hot = np.zeros((envs, max_frames, k))
        self.goal_position = np.zeros((envs, 3))
        self.goal_orientation = np.tile(np.eye(3), (envs, 1, 1))
        self.goal_frame = np.zeros(envs, dtype=int)
        self.payload_kg = np.zeros(envs)
        self.scene_one_hot = np.zeros((envs, len(CATEGORY_SCENES)))
        self.subject = np.zeros((envs, len(SUBJECT_FIELDS) + 1)) if subject else None
        self._offsets = np.asarray(settings.snippet_offsets)

    @classmethod
    def single(cls, episode: EpisodeSpec, settings: EnvSettings, dt: float,
               subject: Mapping[str, Any] | None) -> "ReferenceTracks":
        """The tracks of one episode (one slot, its clip's length)."""
        tracks = cls(1, episode.frames, settings, dt, subject is not None)
        tracks.set(0, episode, subject)
        return tracks

    def set(self, slot: int, episode: EpisodeSpec, subject: Mapping[str, Any] | None) -> None:
        """Fill ``slot`` with an episode (``subject``: its descriptors, when observed)."""
        ref = episode.reference
        qpos, qvel = np.asarray(ref["qpos"], dtype=float), np.asarray(ref["qvel"], dtype=float)
        n = len(qpos)
        if n > self.hinges.shape[1]:
            raise ValueError(f"clip {episode.clip_id!r} has {n} frames, more than the {self.hinges.shape[1]} allocated")
        orientation = quat_to_matrix(qpos[:, ROOT_QUAT])
        phases = np.minimum(np.asarray(ref["phase_index"], dtype=int), self.settings.phase_tokens - 1)
        g = episode.goal_frame
        goal = episode.scene.goal
        self.frames[slot] = n
        self.hinges[slot, :n] = qpos[:, HINGE_QPOS]
        self.hinge_velocities_dt[slot, :n] = qvel[:, HINGE_QVEL] * self.dt
        self.root_position[slot, :n] = qpos[:, ROOT_POS]
        self.root_orientation[slot, :n] = orientation
        self.compact[slot, :n] = compact_frame(qpos, qvel, self.dt)
        self.phase_one_hot[slot, :n] = np.eye(self.settings.phase_tokens)[phases]
        self.goal_position[slot] = qpos[g, ROOT_POS] if goal is None else np.asarray(goal, dtype=float)
        self.goal_orientation[slot] = orientation[g]
        self.goal_frame[slot] = g
        self.payload_kg[slot] = float(episode.scene.payload_kg)
        self.scene_one_hot[slot] = [float(episode.scene.kind == k) for k in CATEGORY_SCENES]
        if self.subject is not None:
            if subject is None:
                raise ValueError("these tracks observe the subject: give its descriptors")
            self.subject[slot] = subject_vector(subject)

    def history(self, slot: int, cursor: int) -> np.ndarray:
        """The reference history (H, 41) of a state at frame ``cursor`` of ``slot`` (the pre-roll)."""
        return self.compact[slot, history_indices(np.array([cursor]), self.settings.history_frames)[0]]


def raw_observation(tracks: ReferenceTracks, slots: np.ndarray, cursor: np.ndarray, qpos: np.ndarray,
                    qvel: np.ndarray, history: np.ndarray, residual: np.ndarray,
                    root: RootState | None = None) -> np.ndarray:
    """Raw observations (B, dim) of B states: state ``b`` in episode slot ``slots[b]`` at reference
    frame ``cursor[b]``, ``qpos`` (B, nq), ``qvel`` (B, nv), ``history`` (B, H, 41) (oldest first,
    the state's own block last), ``residual`` (B, 28) the previous applied residual / bound;
    ``root``: :func:`~ergorl.rl.state.root_state` of the states, if at hand."""
    dt = tracks.dt
    slots, cursor = np.asarray(slots, dtype=int), np.asarray(cursor, dtype=int)
    b = len(cursor)
    n = tracks.frames[slots]
    root = root_state(qpos, qvel) if root is None else root
    heading_t = np.swapaxes(root.heading, -1, -2)
    hinges = qpos[:, HINGE_QPOS]
    current = full_frame(qpos, qvel, dt, root)
    goal = np.concatenate([to_heading_frame(root, tracks.goal_position[slots] - root.position),
                           six_d(heading_t @ tracks.goal_orientation[slots]),
                           ((tracks.goal_frame[slots] - cursor) / n)[:, None]], axis=1)
    ahead = np.minimum(cursor[:, None] + tracks._offsets[None], (n - 1)[:, None])  # (B, O)
    rows = slots[:, None]
    deltas = tracks.hinges[rows, ahead] - hinges[:, None]
    positions = np.einsum("bji,boj->boi", root.heading, tracks.root_position[rows, ahead] - root.position[:, None])
    rotations = six_d(np.swapaxes(root.orientation, -1, -2)[:, None] @ tracks.root_orientation[rows, ahead])
    snippet = np.concatenate([np.concatenate([deltas, positions, rotations], axis=2).reshape(b, -1),
                              tracks.hinge_velocities_dt[slots, np.minimum(cursor + 1, n - 1)]], axis=1)
    blocks = [history.reshape(b, -1), current, goal, tracks.phase_one_hot[slots, cursor], snippet,
              tracks.payload_kg[slots][:, None], tracks.scene_one_hot[slots], ((n - cursor) / n)[:, None], residual]
    if tracks.subject is not None:
        blocks.append(tracks.subject[slots])
    return np.concatenate(blocks, axis=1)


def history_indices(cursor: np.ndarray, history_frames: int) -> np.ndarray:
    """Reference frames (B, H) of the history of states at reference frames ``cursor`` (frame 0
    repeated before the clip's start)."""
    return np.maximum(np.asarray(cursor)[:, None] + np.arange(-history_frames + 1, 1)[None], 0)


def reference_observations(tracks: ReferenceTracks, reference: Mapping[str, np.ndarray]) -> np.ndarray:
    """Raw observations of every frame of a one-episode ``tracks``' reference as if the body
    followed it exactly."""
    qpos, qvel = np.asarray(reference["qpos"], dtype=float), np.asarray(reference["qvel"], dtype=float)
    cursor = np.arange(len(qpos))
    history = tracks.compact[0][history_indices(cursor, tracks.settings.history_frames)]
    return raw_observation(tracks, np.zeros(len(qpos), dtype=int), cursor, qpos, qvel, history,
                           np.zeros((len(qpos), N_HINGES)))


@dataclass(frozen=True)
class ObservationStats:
    """Per-dimension mean and std of the observation (see the module docstring) and its layout."""

    layout: tuple[ObsBlock, ...]
    mean: np.ndarray
    std: np.ndarray
    frames: int  # reference frames the statistics come from

    @classmethod
    def fit(cls, layout: Sequence[ObsBlock], observations: np.ndarray, history_frames: int) -> "ObservationStats":
        """Statistics of raw observations (N, dim) of ``layout``."""
        layout = tuple(layout)
        slices = layout_slices(layout)
        mean = observations.mean(axis=0)
        std = observations.std(axis=0)
        history = slices["history"]
        frame = observations[:, history].reshape(len(observations) * history_frames, -1)
        mean[history] = np.tile(frame.mean(axis=0), history_frames)
        std[history] = np.tile(frame.std(axis=0), history_frames)
        for block in layout:
            s = slices[block.name]
            if block.normalised:
                std[s] = np.maximum(std[s], block.std_floor)
            else:
                mean[s], std[s] = 0.0, 1.0
        return cls(layout, mean, std, len(observations))

    def select(self, layout: Sequence[ObsBlock]) -> "ObservationStats":
        """The statistics of ``layout``'s blocks (a subset of this file's, e.g. without ``subject``);
        raises :class:`ObservationLayoutMismatch` naming the blocks that are missing or differ."""
        mine = {b.name: b for b in self.layout}
        problems = [f"{b.name} (missing)" if b.name not in mine else f"{b.name} (size {mine[b.name].size} here, {b.size} asked)"
                    for b in layout if b.name not in mine or mine[b.name] != b]
        if problems:
            raise ObservationLayoutMismatch("observation statistics were made for another layout: " + ", ".join(problems)
                                            + "; rerun the observation_stats rule with this config")
        slices = layout_slices(self.layout)
        index = np.concatenate([np.arange(slices[b.name].start, slices[b.name].stop) for b in layout])
        return ObservationStats(tuple(layout), self.mean[index], self.std[index], self.frames)

    def save(self, path: str | Path) -> None:
        np.savez(path, mean=self.mean, std=self.std, frames=np.array(self.frames),
                 layout=np.array(json.dumps([asdict(b) for b in self.layout])))

    @classmethod
    def load(cls, path: str | Path) -> "ObservationStats":
        path = Path(path)
        try:
            with np.load(path) as npz:
                layout = tuple(ObsBlock(**b) for b in json.loads(str(npz["layout"])))
                return cls(layout, np.asarray(npz["mean"]), np.asarray(npz["std"]), int(npz["frames"]))
        except (OSError, KeyError, ValueError, TypeError) as exc:
            raise DataFormatError(path, f"not an observation statistics file ({exc})",
                                  "rerun the observation_stats rule") from exc


def fit_observation_stats(library: ClipLibrary, settings: EnvSettings, dt: float) -> ObservationStats:
    """The statistics of every frame of every clip of ``library`` (its RTO scene 0, subject
    descriptors included), for :func:`observation_layout` with ``subject=True``."""
    layout = observation_layout(settings, subject=True)
    rows = []
    rng = np.random.default_rng(0)  # unused: scene 0 is the RTO scene, seeded by the library
    for clip_id in library.clip_ids:
        episode = library.episode(rng, clip_id=clip_id, scene_index=0, start_frame=0)
        tracks = ReferenceTracks.single(episode, settings, dt, library.subjects[episode.subject_id])
        rows.append(reference_observations(tracks, episode.reference))
    return ObservationStats.fit(layout, np.concatenate(rows), settings.history_frames)


def write_observation_stats(config: Mapping[str, Any], artifacts: EnvArtifacts, spec_path: str | Path) -> ObservationStats:
    """Rule ``observation_stats``: the normalisation statistics of the training references
    (``artifacts.observation_stats``) and ``spec_path``, a JSON of each method's observation
    blocks, the action bounds and the reward terms, for readers of the trained policies."""
    cfg = EnvConfig.of(config)
    library = make_library(cfg, artifacts)
    stats = fit_observation_stats(library, cfg.env, CONTROL_DT_S)
    Path(artifacts.observation_stats).parent.mkdir(parents=True, exist_ok=True)
    stats.save(artifacts.observation_stats)
    spec = {
        "observation": {name: {b.name: [s.start, s.stop] for b, s in zip(layout, layout_slices(layout).values())}
                        for name, layout in ((m.name, observation_layout(cfg.env, m.subject)) for m in cfg.methods.values())},
        "action": {"space": [-cfg.env.action_clip, cfg.env.action_clip], "residual": "bound * tanh(u)",
                   "bound_rad": dict(zip(JOINT_NAMES, cfg.env.bounds().tolist()))},
        "methods": {m.name: {"risk": m.risk, "alpha_tail": m.alpha_tail, "subject": m.subject} for m in cfg.methods.values()},
        "statistics": {"clips": len(library), "frames": stats.frames},
    }
    Path(spec_path).write_text(json.dumps(spec, indent=2))
    logging.getLogger(__name__).info("observation statistics of %d frames of %d clips -> %s", stats.frames, len(library),
                                     artifacts.observation_stats)
    return stats
