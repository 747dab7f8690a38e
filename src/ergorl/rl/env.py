"""``CorrectionEnv``: one retargeted clip in a scene with a payload, corrected by joint residuals.

Gymnasium contract (registered as ``ergorl/Correction-v0``):

* ``reset(seed=..., options=...)``: reference-state initialisation at the episode's start frame.
  ``options`` may fix ``clip_id``, ``scene_index`` (the RTO baseline's scene of that index: same
  layout and payload) and ``start_frame``; what is not fixed is drawn from the env's own
  ``np_random`` (clip uniform over the library's split, a sampled scene whose payload is scaled by
  the curriculum, a start frame uniform in ``0..rl.env.max_start_frame``).
* ``step(u)``: the residual ``a = bound * tanh(u)`` (per joint group bounds, ``u`` clipped to the
  action Box), optionally low-pass filtered, added to the demonstration's target for the next
  frame; the executor clips the target to the joint range and runs one 30 Hz control step.
  ``terminated`` on a safety termination (``info["termination"]`` its reason code, reward
  including ``-P_term``), ``truncated`` at the clip's end (never both).
* ``info``: ``reward_terms`` (each R_k, plus diagnostics), ``reward_weights`` (w_k now),
  ``termination``, ``l5s1_compression_n``, ``residual_abs_mean_rad``, ``cursor`` (the reference
  frame reached) and ``risk_frame`` (the frame record the risk tracker pushes); at reset,
  ``risk_context`` and ``risk_preroll`` for the risk tracker and the episode's identity.

u = 0 gives exactly the RTO baseline's episode (same targets, same scene, same executor).
The risk term needs the student on the window that ends at the new state: batched across a
vector env by :class:`~ergorl.rl.risk_shaping.RiskShaping`; a single env can run it itself
(``inline_risk=True``). Observations: :mod:`ergorl.rl.observation`; reward:
:mod:`ergorl.rl.reward`; curriculum: :mod:`ergorl.rl.curriculum` (pushed with
:meth:`CorrectionEnv.set_timestep`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ergorl.rates import CONTROL_DT_S
from ergorl.risk.features import EpisodeContext, FeatureSpec
from ergorl.risk.posture import BODIES, FRAMES
from ergorl.risk.tracker import preroll_frames
from ergorl.rl.curriculum import check_terminal_penalty, curriculum_at
from ergorl.rl.library import ClipLibrary, EpisodeSpec
from ergorl.rl.observation import (
    ObservationStats, ReferenceTrack, history_indices, observation_layout, raw_observation,
)
from ergorl.rl.reward import EpisodeTargets, StepReward, weighted_sum
from ergorl.rl.risk_shaping import RiskScorer, risk_term
from ergorl.rl.settings import Curriculum, EnvSettings, Method, RewardSettings
from ergorl.rl.state import COMPACT_FRAME_SIZE, compact_frame
from ergorl.sim.contacts import reference_static_support
from ergorl.sim.executor import Executor
from ergorl.sim.frames import FrameTable
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.tables import HINGE_QPOS, HINGE_QVEL

NON_RISK_TERMS = ("task", "smooth", "energy", "physics")


class CorrectionEnv(gym.Env):
    """Residual correction of demonstrations (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, library: ClipLibrary, stats: ObservationStats, settings: EnvSettings, reward: RewardSettings,
                 curriculum: Curriculum, method: Method, limits: SafetyLimits = SafetyLimits(),
                 risk_spec: FeatureSpec | None = None, student: str | Path | None = None,
                 inline_risk: bool = False) -> None:
        super().__init__()
        check_terminal_penalty(curriculum, reward.terminal_penalty, method.alpha_tail if method.risk else 0.0)
        self.library = library
        self.settings = settings
        self.reward_settings = reward
        self.curriculum = curriculum
        self.method = method
        self.limits = limits
        self.layout = observation_layout(settings, method.subject)
        self.stats = stats.select(self.layout)
        self._mean, self._inv_std = self.stats.mean, 1.0 / self.stats.std
        self.bounds = settings.bounds()
        self.dt = CONTROL_DT_S
        clip = settings.action_clip
        self.action_space = gym.spaces.Box(-clip, clip, shape=(len(self.bounds),), dtype=np.float32)
        dim = len(self._mean)
        self.observation_space = gym.spaces.Box(-settings.obs_clip, settings.obs_clip, shape=(dim,), dtype=np.float32)
        self.risk_spec = risk_spec
        self._scorer = None
        if inline_risk:
            if risk_spec is None or student is None:
                raise ValueError("inline_risk needs risk_spec and student")
            self._scorer = RiskScorer(student, risk_spec, 1)
        self._window = settings.history_frames
        self._frame = FrameTable.allocate(1, BODIES, FRAMES)  # this step's frame record (info["risk_frame"])
        self._history = np.zeros((2 * self._window, COMPACT_FRAME_SIZE))
        self._head = 0
        self.set_timestep(0)
        self.executor: Executor | None = None
        self.episode: EpisodeSpec | None = None

    # --------------------------------------------------------------------------- curriculum

    def set_timestep(self, timestep: int) -> None:
        """The curriculum's weights and payload scale at global ``timestep`` (a training loop calls it
        at every rollout start, through ``env_method``)."""
        self.schedule = curriculum_at(self.curriculum, timestep)
        self._weights = dict(self.schedule.weights)
        if not self.method.risk:
            self._weights["risk"] = 0.0

    # --------------------------------------------------------------------------- gymnasium API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"clip_id", "scene_index", "start_frame"})
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: clip_id, scene_index, start_frame")
        episode = self.library.episode(self.np_random, clip_id=options.get("clip_id"),
                                       scene_index=options.get("scene_index"), start_frame=options.get("start_frame"),
                                       max_start_frame=self.settings.max_start_frame,
                                       payload_scale=self.schedule.payload_scale)
        self.episode = episode
        ref = episode.reference
        qpos, qvel = np.asarray(ref["qpos"], dtype=float), np.asarray(ref["qvel"], dtype=float)
        self.executor = executor = Executor(self.library.humanoid(episode.subject_id), scene=episode.scene,
                                            limits=self.limits, record=False)
        s = episode.start
        executor.reset(qpos[s], qvel[s])
        self._targets = qpos[:, HINGE_QPOS]
        self._static = reference_static_support(executor.model, ref)
        self._torque_limits = executor.model.actuator_forcerange[:, 1].copy()
        pre_roll = FrameTable.allocate(self._window, BODIES, FRAMES, executor.model.nu)
        executor.reference_frames(ref, preroll_frames(s, self._window), pre_roll)
        subject = self.library.subjects[episode.subject_id]
        self._track = ReferenceTrack.of(episode, self.settings, self.dt, subject if self.method.subject else None)
        self._reward = StepReward(self.reward_settings, self._torque_limits, self.dt)
        self._reward.reset(EpisodeTargets.of(episode), pre_roll.rows(slice(self._window - 1, self._window)),
                           qvel[s, HINGE_QVEL])
        history = self._track.compact[history_indices(np.array([s]), self._window)[0]]
        self._history[: self._window] = history
        self._history[self._window:] = history
        self._head = 0
        self._residual = np.zeros(len(self.bounds))
        self._cursor = s
        self._steps = 0
        self._done = False
        context = EpisodeContext(float(episode.scene.payload_kg), episode.scene.kind, subject)
        if self._scorer is not None:
            self._scorer.reset(0, context, pre_roll)
        info = {"clip_id": episode.clip_id, "subject_id": episode.subject_id, "category": episode.category,
                "scene_index": episode.scene_index, "start_frame": s, "payload_kg": float(episode.scene.payload_kg),
                "scene": episode.scene.record(), "risk_context": context, "risk_preroll": pre_roll}
        return self._observe(), info

    def step(self, action: np.ndarray):
        if self.executor is None or self._done:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        u = np.clip(np.asarray(action, dtype=float), self.action_space.low, self.action_space.high)
        new = self.bounds * np.tanh(u)
        f = self.settings.residual_filter
        applied = f * self._residual + (1.0 - f) * new if f else new
        n = self.episode.frames
        target_frame = min(self._cursor + 1, n - 1)
        executor = self.executor
        outcome = executor.step(self._targets[target_frame] + applied, bool(self._static[target_frame]))
        executor.read_frame(self._frame, 0)
        terms = self._reward.terms(self._frame, target_frame, applied - self._residual, executor.data.actuator_force)
        self._residual = applied
        self._cursor = target_frame
        self._steps += 1
        self._push_history()
        terminated = outcome.done
        truncated = not terminated and self._steps >= self.episode.steps
        self._done = terminated or truncated
        reward = weighted_sum(terms, self._weights, NON_RISK_TERMS)
        info: dict[str, Any] = {"termination": outcome.termination, "l5s1_compression_n": outcome.l5s1_compression_n,
                                "residual_abs_mean_rad": float(np.mean(np.abs(applied))), "cursor": target_frame,
                                "reward_terms": terms, "reward_weights": self._weights, "risk_frame": self._frame}
        if self._scorer is not None:
            mu, rho = self._scorer.score(self._frame)
            value = float(risk_term(mu, rho, self.method.alpha_tail)[0])
            terms["risk"] = value
            info["mu_hat"], info["rho_hat"] = float(mu[0]), float(rho[0])
            reward += self._weights["risk"] * value
        if terminated:
            reward -= self.reward_settings.terminal_penalty
        if self._done:
            info["episode_summary"] = {"success": not terminated, "steps": self._steps,
                                       "termination": outcome.termination, "clip_id": self.episode.clip_id}
        return self._observe(), float(reward), terminated, truncated, info

    # --------------------------------------------------------------------------- internals

    def _push_history(self) -> None:
        d = self.executor.data
        row = compact_frame(d.qpos, d.qvel, self.dt)
        h = self._window
        self._history[self._head] = row
        self._history[self._head + h] = row
        self._head = (self._head + 1) % h

    def _observe(self) -> np.ndarray:
        d = self.executor.data
        history = self._window_view()
        raw = raw_observation(self._track, self.settings, np.array([self._cursor]), d.qpos[None], d.qvel[None],
                              history[None], (self._residual / self.bounds)[None], self.dt)[0]
        obs = (raw - self._mean) * self._inv_std
        np.nan_to_num(obs, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        np.clip(obs, -self.settings.obs_clip, self.settings.obs_clip, out=obs)
        return obs.astype(np.float32)

    def _window_view(self) -> np.ndarray:
        """The last H history rows, oldest first (the doubled ring: one contiguous slice)."""
        return self._history[self._head: self._head + self._window]

    @property
    def reference_frame(self) -> int:
        """The reference frame the current state is at."""
        return self._cursor

    @property
    def residual(self) -> np.ndarray:
        """The residual applied in the last step (rad)."""
        return self._residual.copy()
