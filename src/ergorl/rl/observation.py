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
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ergorl.errors import DataFormatError
from ergorl.rl.library import CATEGORY_SCENES, ClipLibrary, EpisodeSpec
from ergorl.rl.settings import EnvSettings
from ergorl.rl.state import (
    COMPACT_FRAME_SIZE, FULL_FRAME_SIZE, compact_frame, full_frame, quat_to_matrix, root_state, six_d,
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


@dataclass(frozen=True)
class ReferenceTrack:
    """Per-episode reference quantities, computed once at reset for every frame of the clip."""

    hinges: np.ndarray  # (n, 28)
    hinge_velocities_dt: np.ndarray  # (n, 28) x dt
    root_position: np.ndarray  # (n, 3)
    root_orientation: np.ndarray  # (n, 3, 3)
    compact: np.ndarray  # (n, 41) history blocks of the reference frames
    phase_one_hot: np.ndarray  # (n, K)
    goal_position: np.ndarray  # (3,) world
    goal_orientation: np.ndarray  # (3, 3) world
    goal_frame: int
    payload_kg: float
    scene_one_hot: np.ndarray  # (3,)
    subject: np.ndarray | None  # (8,)

    @property
    def frames(self) -> int:
        return len(self.hinges)

    @classmethod
    def of(cls, episode: EpisodeSpec, settings: EnvSettings, dt: float,
           subject: Mapping[str, Any] | None) -> "ReferenceTrack":
        ref = episode.reference
        qpos, qvel = np.asarray(ref["qpos"], dtype=float), np.asarray(ref["qvel"], dtype=float)
        orientation = quat_to_matrix(qpos[:, ROOT_QUAT])
        phases = np.minimum(np.asarray(ref["phase_index"], dtype=int), settings.phase_tokens - 1)
        g = episode.goal_frame
        goal = episode.scene.goal
        goal_position = qpos[g, ROOT_POS].copy() if goal is None else np.asarray(goal, dtype=float)
        return cls(qpos[:, HINGE_QPOS], qvel[:, HINGE_QVEL] * dt, qpos[:, ROOT_POS], orientation,
                   compact_frame(qpos, qvel, dt), np.eye(settings.phase_tokens)[phases], goal_position,
                   orientation[g], g, float(episode.scene.payload_kg),
                   np.array([float(episode.scene.kind == k) for k in CATEGORY_SCENES]),
                   None if subject is None else subject_vector(subject))


def raw_observation(track: ReferenceTrack, settings: EnvSettings, cursor: np.ndarray, qpos: np.ndarray,
                    qvel: np.ndarray, history: np.ndarray, residual: np.ndarray, dt: float) -> np.ndarray:
    """Raw observations (B, dim) of B states of one episode: ``cursor`` (B,) the reference frame
    each state is at, ``qpos`` (B, nq), ``qvel`` (B, nv), ``history`` (B, H, 41) (oldest first,
    the state's own block last), ``residual`` (B, 28) the previous applied residual / bound."""
    n = track.frames
    cursor = np.asarray(cursor, dtype=int)
    root = root_state(qpos, qvel)
    heading_t = np.swapaxes(root.heading, -1, -2)
    hinges = qpos[:, HINGE_QPOS]
    current = full_frame(qpos, qvel, dt, root)
    goal_rotation = heading_t @ track.goal_orientation
    goal = np.concatenate([to_heading_frame(root, track.goal_position - root.position), six_d(goal_rotation),
                           ((track.goal_frame - cursor) / n)[:, None]], axis=1)
    ahead = np.minimum(cursor[:, None] + np.asarray(settings.snippet_offsets)[None], n - 1)  # (B, O)
    deltas = track.hinges[ahead] - hinges[:, None]
    positions = np.einsum("bji,boj->boi", root.heading, track.root_position[ahead] - root.position[:, None])
    rotations = six_d(np.swapaxes(root.orientation, -1, -2)[:, None] @ track.root_orientation[ahead])
    snippet = np.concatenate([np.concatenate([deltas, positions, rotations], axis=2).reshape(len(cursor), -1),
                              track.hinge_velocities_dt[np.minimum(cursor + 1, n - 1)]], axis=1)
    b = len(cursor)
    blocks = [history.reshape(b, -1), current, goal, track.phase_one_hot[cursor], snippet,
              np.full((b, 1), track.payload_kg), np.broadcast_to(track.scene_one_hot, (b, 3)),
              ((n - cursor) / n)[:, None], residual]
    if track.subject is not None:
        blocks.append(np.broadcast_to(track.subject, (b, len(track.subject))))
    return np.concatenate(blocks, axis=1)


def history_indices(cursor: np.ndarray, history_frames: int) -> np.ndarray:
    """Reference frames (B, H) of the history of states at reference frames ``cursor`` (frame 0
    repeated before the clip's start)."""
    return np.maximum(np.asarray(cursor)[:, None] + np.arange(-history_frames + 1, 1)[None], 0)


def reference_observations(track: ReferenceTrack, settings: EnvSettings, reference: Mapping[str, np.ndarray],
                           dt: float) -> np.ndarray:
    """Raw observations of every frame of a reference as if the body followed it exactly."""
    qpos, qvel = np.asarray(reference["qpos"], dtype=float), np.asarray(reference["qvel"], dtype=float)
    cursor = np.arange(len(qpos))
    history = track.compact[history_indices(cursor, settings.history_frames)]
    return raw_observation(track, settings, cursor, qpos, qvel, history, np.zeros((len(qpos), N_HINGES)), dt)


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
        track = ReferenceTrack.of(episode, settings, dt, library.subjects[episode.subject_id])
        rows.append(reference_observations(track, settings, episode.reference, dt))
    return ObservationStats.fit(layout, np.concatenate(rows), settings.history_frames)
