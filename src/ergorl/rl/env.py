"""The correction environment: one retargeted clip in a scene with a payload, corrected by joint residuals.

:class:`CorrectionBatch` runs the episodes of ``n`` slots in lockstep: one executor per slot (the
physics is a Python loop over them), while the observation, the reward terms and the risk term
are computed for all slots at once (numpy over the slots; the risk student in one forward call).
:class:`CorrectionEnv` is the gymnasium env of one slot (``ergorl/Correction-v0``);
:class:`~ergorl.rl.vec_env.CorrectionVecEnv` is the SB3 vector env of ``n`` slots. Both are the
same code, so a policy sees the same observations and rewards in either.

Episodes (gymnasium contract):

* ``reset(seed=..., options=...)``: reference-state initialisation at the episode's start frame.
  ``options`` may fix ``clip_id``, ``scene_index`` (the RTO baseline's scene of that index: same
  layout and payload) and ``start_frame``; what is not fixed is drawn from the env's own
  ``np_random`` (clip uniform over the library's split, a sampled scene whose payload is scaled by
  the curriculum, a start frame uniform in ``0..rl.env.max_start_frame``).
* ``step(u)``: the residual ``a = bound * tanh(u)`` (per joint group bounds, ``u`` clipped to the
  action Box), optionally low-pass filtered (``rl.env.residual_filter``), added to the
  demonstration's target for the next frame; the executor clips the target to the joint range and
  runs one 30 Hz control step. ``terminated`` on a safety termination (``info["termination"]``
  its reason code; the reward includes ``-P_term``) *and* at the clip's end
  (``info["clip_end"]``, ``info["termination"]`` None, no penalty): the observation's
  ``time_left`` block says how many steps the clip has left, so its end is part of the observed
  state, a true terminal whose value is 0 (not a truncation to bootstrap through). ``truncated``
  is reserved for a time limit the policy does not observe; the env itself has none (it is always
  False), a gymnasium ``TimeLimit`` wrapper would add one. Only a safety termination is a failure:
  ``episode_summary["survived"]`` is True at the clip's end.
* ``info`` of a step: ``reward_terms`` (each R_k, and diagnostics), ``termination``,
  ``clip_end``, ``l5s1_compression_n``, ``residual_abs_mean_rad``, ``cursor`` (the reference
  frame reached), ``mu_hat``/``rho_hat`` when the risk student runs; at an episode's end
  ``episode_summary`` (``survived``: no safety termination; ``steps``, ``termination``,
  ``clip_id``).
  ``info`` of a reset: the episode's identity, ``risk_context`` and ``risk_preroll``.

u = 0 gives exactly the RTO baseline's episode (same targets, same scene, same executor; with
``humanoid.balance_feedback`` on, the same walking feedback is added before the residual). The
curriculum is pushed with ``set_timestep`` (:mod:`ergorl.rl.curriculum`); observation blocks:
:mod:`ergorl.rl.observation`; reward terms: :mod:`ergorl.rl.reward` and :mod:`ergorl.rl.risk_shaping`.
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
from ergorl.rl.observation import ObservationStats, ReferenceTracks, observation_layout, raw_observation
from ergorl.rl.reward import StepRewards, weighted_sum
from ergorl.rl.risk_shaping import RiskScorer, risk_term
from ergorl.rl.settings import Curriculum, EnvSettings, Method, RewardSettings
from ergorl.rl.state import COMPACT_FRAME_SIZE, compact_frame, root_state
from ergorl.sim.balance import BalanceSettings, BalanceState, BalanceTracks, StateReader, read_balance_state, reference_gait
from ergorl.sim.contacts import reference_static_support
from ergorl.sim.executor import Executor, read_frames
from ergorl.sim.frames import FrameTable
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.tables import FREE_JOINT_NQ, FREE_JOINT_NV, HINGE_QPOS, JOINT_NAMES

NON_RISK_TERMS = ("task", "smooth", "energy", "physics")
RESET_OPTIONS = ("clip_id", "scene_index", "start_frame")
N_ACTUATORS = len(JOINT_NAMES)


class CorrectionBatch:
    """``n`` episode slots stepped in lockstep (see the module docstring)."""

    render_mode = None

    def __init__(self, library: ClipLibrary, stats: ObservationStats, settings: EnvSettings, reward: RewardSettings,
                 curriculum: Curriculum, method: Method, n: int, limits: SafetyLimits = SafetyLimits(),
                 scorer: RiskScorer | None = None, balance: BalanceSettings | None = None) -> None:
        check_terminal_penalty(curriculum, reward.terminal_penalty, method.alpha_tail if method.risk else 0.0)
        if scorer is not None and scorer.n_envs != n:
            raise ValueError(f"the risk scorer tracks {scorer.n_envs} envs, the batch has {n}")
        self.library, self.settings, self.reward_settings = library, settings, reward
        self.curriculum, self.method, self.limits, self.n = curriculum, method, limits, n
        self.scorer = scorer
        self.layout = observation_layout(settings, method.subject)
        self.stats = stats.select(self.layout)
        self._mean, self._inv_std = self.stats.mean, 1.0 / self.stats.std
        self.bounds = settings.bounds()
        self.dt = CONTROL_DT_S
        self.h = h = settings.history_frames
        frames = library.max_frames
        self.tracks = ReferenceTracks(n, frames, settings, self.dt, method.subject)
        self.rewards = StepRewards(reward, n, frames, N_ACTUATORS, self.dt)
        self.executors: list[Executor | None] = [None] * n
        self.episodes: list[EpisodeSpec | None] = [None] * n
        self.frames = FrameTable.allocate(n, BODIES, FRAMES)  # row i: slot i's last frame record
        self._targets = np.zeros((n, frames, N_ACTUATORS))
        self._static = np.zeros((n, frames), dtype=bool)
        self._history = np.zeros((n, 2 * h, COMPACT_FRAME_SIZE))  # doubled ring, one head for all slots
        self._head = 0
        self._residual = np.zeros((n, N_ACTUATORS))
        self._cursor = np.zeros(n, dtype=int)
        self._steps = np.zeros(n, dtype=int)
        self._episode_steps = np.ones(n, dtype=int)
        self._qpos = np.zeros((n, FREE_JOINT_NQ + N_ACTUATORS))
        self._qvel = np.zeros((n, FREE_JOINT_NV + N_ACTUATORS))
        self._force = np.zeros((n, N_ACTUATORS))
        self._slots = np.arange(n)
        # walking feedback before the residual (ergorl.sim.balance), identical for every method
        self.balance = BalanceTracks(balance, n, frames) if balance is not None and balance.enabled else None
        self._balance_readers: list[StateReader | None] = [None] * n
        self._balance_state = BalanceState.allocate(n)
        self.raw_observation: np.ndarray | None = None  # the last observe()'s raw rows (n, dim)
        self.set_timestep(0)

    # --------------------------------------------------------------------------- curriculum

    def set_timestep(self, timestep: int) -> None:
        """The curriculum's weights and payload scale at global ``timestep``."""
        self.schedule = curriculum_at(self.curriculum, timestep)
        self.weights = dict(self.schedule.weights)
        if not self.method.risk:
            self.weights["risk"] = 0.0

    # --------------------------------------------------------------------------- episodes

    def reset_slot(self, i: int, rng: np.random.Generator, options: dict[str, Any] | None = None) -> dict[str, Any]:
        """Start a new episode in slot ``i`` (options as in the module docstring); returns its
        reset info. Call :meth:`observe` for the observation."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: {', '.join(RESET_OPTIONS)}")
        episode = self.library.episode(rng, clip_id=options.get("clip_id"), scene_index=options.get("scene_index"),
                                       start_frame=options.get("start_frame"),
                                       max_start_frame=self.settings.max_start_frame,
                                       payload_scale=self.schedule.payload_scale)
        ref = episode.reference
        qpos, qvel = np.asarray(ref["qpos"], dtype=float), np.asarray(ref["qvel"], dtype=float)
        executor = Executor(self.library.humanoid(episode.subject_id), scene=episode.scene, limits=self.limits,
                            record=False)
        s, n = episode.start, episode.frames
        executor.reset(qpos[s], qvel[s])
        self.executors[i], self.episodes[i] = executor, episode
        self._targets[i, :n] = qpos[:, HINGE_QPOS]
        self._static[i, :n] = reference_static_support(executor.model, ref)
        if self.balance is not None:
            self.balance.set(i, reference_gait(executor.model, ref, executor.payload_kg, self.balance.settings))
            self._balance_readers[i] = StateReader(executor.model)
        pre_roll = FrameTable.allocate(self.h, BODIES, FRAMES, executor.model.nu)
        executor.reference_frames(ref, preroll_frames(s, self.h), pre_roll)
        subject = self.library.subjects[episode.subject_id]
        self.tracks.set(i, episode, subject if self.method.subject else None)
        self.rewards.reset(i, episode, executor.model.actuator_forcerange[:, 1], pre_roll.rows(slice(self.h - 1, self.h)))
        positions = (self._head + np.arange(self.h)) % self.h  # oldest at the common head
        history = self.tracks.history(i, s)
        self._history[i, positions] = history
        self._history[i, positions + self.h] = history
        self._residual[i] = 0.0
        self._cursor[i], self._steps[i], self._episode_steps[i] = s, 0, episode.steps
        self._qpos[i], self._qvel[i] = executor.data.qpos, executor.data.qvel
        context = EpisodeContext(float(episode.scene.payload_kg), episode.scene.kind, subject)
        if self.scorer is not None:
            self.scorer.reset(i, context, pre_roll)
        return {"clip_id": episode.clip_id, "subject_id": episode.subject_id, "category": episode.category,
                "scene_index": episode.scene_index, "start_frame": s, "payload_kg": float(episode.scene.payload_kg),
                "scene": episode.scene.record(), "risk_context": context, "risk_preroll": pre_roll}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One control step of every slot: (rewards, terminated, truncated, infos), each (n,);
        ``terminated``: a safety termination (``infos[i]["termination"]`` its reason) or the clip's
        end (``infos[i]["clip_end"]``); ``truncated``: always False (see the module docstring).
        Then :meth:`observe` (after resetting the slots that ended, if wanted)."""
        if any(e is None for e in self.executors):
            raise RuntimeError("every slot needs a reset before the first step")
        u = np.clip(np.asarray(actions, dtype=float).reshape(self.n, N_ACTUATORS), -self.settings.action_clip,
                    self.settings.action_clip)
        new = self.bounds * np.tanh(u)
        f = self.settings.residual_filter
        applied = f * self._residual + (1.0 - f) * new if f else new
        n_frames = self.tracks.frames
        target_frames = np.minimum(self._cursor + 1, n_frames - 1)
        targets = self._targets[self._slots, target_frames] + applied
        if self.balance is not None and self.balance.active(self._slots, target_frames).any():
            state = read_balance_state(self._balance_readers, [e.data for e in self.executors], self._balance_state)
            targets += self.balance.corrections(self._slots, target_frames, state)
        static = self._static[self._slots, target_frames]
        outcomes = []
        for i, executor in enumerate(self.executors):
            outcomes.append(executor.step(targets[i], bool(static[i])))
            d = executor.data
            self._qpos[i], self._qvel[i], self._force[i] = d.qpos, d.qvel, d.actuator_force
        read_frames(self.executors, self.frames)  # row i: slot i (the joint moments of all slots at once)
        terms = self.rewards.terms(self.frames, target_frames, applied - self._residual, self._force)
        self._residual = applied
        self._cursor = target_frames
        self._steps += 1
        failed = np.array([o.done for o in outcomes])  # safety terminations: the only failures
        clip_end = ~failed & (self._steps >= self._episode_steps)  # observed through time_left: terminal
        terminated = failed | clip_end
        truncated = np.zeros(self.n, dtype=bool)  # no unobserved time limit in the env
        rewards = weighted_sum(terms, self.weights, NON_RISK_TERMS)
        if self.scorer is not None:
            mu, rho = self.scorer.score(self.frames)
            terms["risk"] = risk_term(mu, rho, self.method.alpha_tail, self.reward_settings.risk_centre,
                                      self.reward_settings.risk_scale)
            rewards = rewards + self.weights["risk"] * terms["risk"]
        rewards = rewards - self.reward_settings.terminal_penalty * failed
        self._push_history()
        infos = []
        # per-slot Python values, converted once per array (tolist: the same floats as float(v[i]))
        columns = {k: np.asarray(v, dtype=float).tolist() for k, v in terms.items()}
        cursors, clip_ends = target_frames.tolist(), clip_end.tolist()
        if self.scorer is not None:
            mus, rhos = np.asarray(mu, dtype=float).tolist(), np.asarray(rho, dtype=float).tolist()
        for i, outcome in enumerate(outcomes):
            info = {"termination": outcome.termination, "clip_end": clip_ends[i],
                    "l5s1_compression_n": outcome.l5s1_compression_n,
                    "residual_abs_mean_rad": float(np.abs(applied[i]).mean()), "cursor": cursors[i],
                    "reward_terms": {k: column[i] for k, column in columns.items()}}
            if self.scorer is not None:
                info["mu_hat"], info["rho_hat"] = mus[i], rhos[i]
            if terminated[i] or truncated[i]:
                info["episode_summary"] = {"survived": not failed[i], "steps": int(self._steps[i]),
                                           "termination": outcome.termination, "clip_id": self.episodes[i].clip_id}
            infos.append(info)
        return rewards, terminated, truncated, infos

    def observe(self) -> np.ndarray:
        """The normalised observations (n, dim) of every slot's current state; their raw values
        (before normalisation and clipping) are kept as :attr:`raw_observation` (the motion
        prior's inputs in training: :class:`~ergorl.rl.prior_kl.ActionSpacePrior`)."""
        root = root_state(self._qpos, self._qvel)
        window = self._history[:, self._head:self._head + self.h]
        raw = raw_observation(self.tracks, self._slots, self._cursor, self._qpos, self._qvel, window,
                              self._residual / self.bounds, root)
        self.raw_observation = raw
        obs = (raw - self._mean) * self._inv_std
        np.nan_to_num(obs, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        np.clip(obs, -self.settings.obs_clip, self.settings.obs_clip, out=obs)
        return obs.astype(np.float32)

    def _push_history(self) -> None:
        rows = compact_frame(self._qpos, self._qvel, self.dt)
        self._history[:, self._head] = rows
        self._history[:, self._head + self.h] = rows
        self._head = (self._head + 1) % self.h

    @property
    def residual(self) -> np.ndarray:
        """The residual applied in the last step, (n, 28) rad."""
        return self._residual.copy()

    @property
    def cursor(self) -> np.ndarray:
        """Every slot's current reference frame (n,): the next step targets frame ``cursor + 1``."""
        return self._cursor.copy()


class CorrectionEnv(gym.Env):
    """One slot of :class:`CorrectionBatch` as a gymnasium env (see the module docstring);
    ``student`` + ``risk_spec``: the risk term runs in the env (else R_risk is left out)."""

    metadata = {"render_modes": []}

    def __init__(self, library: ClipLibrary, stats: ObservationStats, settings: EnvSettings, reward: RewardSettings,
                 curriculum: Curriculum, method: Method, limits: SafetyLimits = SafetyLimits(),
                 risk_spec: FeatureSpec | None = None, student: str | Path | None = None,
                 balance: BalanceSettings | None = None) -> None:
        super().__init__()
        scorer = RiskScorer(student, risk_spec, 1) if student is not None and risk_spec is not None else None
        self.batch = CorrectionBatch(library, stats, settings, reward, curriculum, method, 1, limits, scorer, balance)
        clip = settings.action_clip
        self.action_space = gym.spaces.Box(-clip, clip, shape=(N_ACTUATORS,), dtype=np.float32)
        dim = len(self.batch.stats.mean)
        self.observation_space = gym.spaces.Box(-settings.obs_clip, settings.obs_clip, shape=(dim,), dtype=np.float32)
        self._done = True

    def set_timestep(self, timestep: int) -> None:
        """The curriculum at global ``timestep`` (a training loop calls it at every rollout start)."""
        self.batch.set_timestep(timestep)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        info = self.batch.reset_slot(0, self.np_random, options)
        self._done = False
        return self.batch.observe()[0], info

    def step(self, action: np.ndarray):
        if self._done:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        rewards, terminated, truncated, infos = self.batch.step(np.asarray(action)[None])
        self._done = bool(terminated[0] or truncated[0])
        return self.batch.observe()[0], float(rewards[0]), bool(terminated[0]), bool(truncated[0]), infos[0]

    @property
    def episode(self) -> EpisodeSpec | None:
        return self.batch.episodes[0]

    @property
    def executor(self) -> Executor | None:
        return self.batch.executors[0]
