"""Rule ``evaluate_policy``: one method (or RTO) x seed x split on its fixed initialisations.

Loads the initialisations of the split and seed (rule ``evaluation_initialisations``), plays
them deterministically (the policy's mean action; RTO: u = 0; SO: the static optimisation's
offsets, :class:`~ergorl.rl.static_targets.StaticOffsetPolicy`) in the correction env with the
risk student, records every step (:mod:`ergorl.evaluation.recorder`), scores the windows with
the teacher (:mod:`ergorl.evaluation.scoring`) and writes, under
``results/eval/{method}/seed_{seed}/{split}/``:

* ``episodes.parquet``: one row per episode (:func:`ergorl.evaluation.metrics.episode_metrics`);
* ``steps.npz``: every executed step of every episode (``episode``, ``step`` and the arrays of
  :data:`~ergorl.evaluation.recorder.STEP_ARRAYS`, float32) and every scored window
  (``window_episode``, ``window_step``, ``window_mu``, ``window_rho``, ``window_mu_hat``,
  ``window_rho_hat``);
* ``summary.json``: the seed-level metrics (:func:`~ergorl.evaluation.metrics.seed_summary`),
  the termination reasons and the settings used.
"""

from __future__ import annotations

import json
import logging
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ergorl.errors import ConfigError
from ergorl.evaluation.initialisations import episodes_of, reset_options, split_number
from ergorl.evaluation.metrics import MetricSettings, episode_metrics, held_windows, seed_summary
from ergorl.evaluation.recorder import STEP_ARRAYS, EpisodeRecord, record_episodes
from ergorl.evaluation.scoring import ScoringSettings, WindowScores, score_episodes
from ergorl.risk.models import load_teacher
from ergorl.rl.build import env_config, make_batch
from ergorl.rl.rollout import sb3_policy, zero_policy
from ergorl.rl.settings import EnvArtifacts, make_library
from ergorl.rl.static_targets import StaticOffsetPolicy
from ergorl.static_optimisation.files import load_offsets
from ergorl.rl.trained import PolicyContract, load_trained_policy

log = logging.getLogger(__name__)

RTO = "rto"  # the zero-residual baseline's method name in the evaluation's paths and tables
SO = "so"  # the static optimisation tracked by the same controller (results/so/offsets.npz)
BASELINES = (RTO, SO)
TEACHER_STREAM = 13


@dataclass(frozen=True)
class EvaluationInputs:
    """The files one evaluation job reads."""

    initialisations: Path
    teacher: Path
    calibration: Path
    artifacts: EnvArtifacts
    model: Path | None = None  # None: RTO or SO
    static_offsets: Path | None = None  # SO: the static optimisation's offsets (results/so/offsets.npz)


@dataclass(frozen=True)
class EvaluationOutputs:
    episodes: Path
    steps: Path
    summary: Path


def metric_settings(evaluation: Mapping[str, Any]) -> MetricSettings:
    return MetricSettings(high_risk_rho=float(evaluation["high_risk_rho"]),
                          deviation_scale_m=float(evaluation["deviation_scale_m"]),
                          path_scale_m=float(evaluation["path_scale_m"]),
                          goal_tolerance_m=float(evaluation["goal_tolerance_m"]),
                          path_tolerance_m=float(evaluation["path_tolerance_m"]),
                          stride=int(evaluation["teacher_stride"]))


def teacher_seed(config_seed: int, seed: int, split: str, splits: list[str]) -> int:
    """The teacher's sampling seed of a policy seed and split: the same for every method
    (common random numbers), different across seeds and splits (:func:`split_number`)."""
    state = np.random.SeedSequence([config_seed, TEACHER_STREAM, seed, split_number(split, splits)]).generate_state(1)
    return int(state[0])


def policy_of(method: str, model: Path | None, observation_dim: int | None = None,
              contract: PolicyContract | None = None):
    """The deterministic policy callable of ``method``: u = 0 for RTO, else the trained ``model``
    (:func:`ergorl.rl.trained.load_trained_policy`: a missing, damaged or mismatched file fails by
    name; ``contract``: the env's, checked against the policy's)."""
    if method == RTO:
        return zero_policy
    return sb3_policy(load_trained_policy(model, method, observation_dim, contract), deterministic=True)


def steps_arrays(records: list[EpisodeRecord], scores: list[WindowScores]) -> dict[str, np.ndarray]:
    """The per-step and per-window arrays of ``steps.npz`` (module docstring)."""
    arrays: dict[str, np.ndarray] = {
        "episode": np.concatenate([np.full(r.executed_steps, r.episode) for r in records]).astype(np.int32),
        "step": np.concatenate([np.arange(r.executed_steps) for r in records]).astype(np.int32),
    }
    for name in STEP_ARRAYS:
        arrays[name] = np.concatenate([r.array(name) for r in records]).astype(np.float32)
    arrays["window_episode"] = np.concatenate([np.full(len(s.step), r.episode) for r, s in zip(records, scores)])
    arrays["window_step"] = np.concatenate([s.step for s in scores]).astype(np.int32)
    for name in ("mu", "rho", "mu_hat", "rho_hat"):
        arrays[f"window_{name}"] = np.concatenate([getattr(s, name) for s in scores]).astype(np.float32)
    return arrays


def evaluate_policy(config: Mapping[str, Any], method: str, seed: int, split: str, inputs: EvaluationInputs,
                    outputs: EvaluationOutputs, progress: bool = True) -> dict:
    """Evaluate ``method`` (an entry of ``rl.methods``, or ``rto``) of ``seed`` on ``split``
    (module docstring); returns the summary."""
    evaluation = config["evaluation"]
    cfg = env_config(config)
    if method not in BASELINES:
        cfg.method(method)  # an unknown method fails here, naming rl.methods
    rows = episodes_of(pd.read_parquet(inputs.initialisations), split, seed)
    library = make_library(cfg, inputs.artifacts, split=split)
    env_method = method if method not in BASELINES else next(iter(cfg.methods))  # baselines ignore the observation
    n_parallel = max(1, min(int(evaluation["parallel_envs"]), len(rows)))
    batch = make_batch(env_method, n_parallel, config, inputs.artifacts, library=library)
    if method == SO:
        if inputs.static_offsets is None:
            raise ConfigError("method 'so' needs the static optimisation's offsets (results/so/offsets.npz)")
        policy = StaticOffsetPolicy(batch, load_offsets(inputs.static_offsets))
    else:
        contract = PolicyContract.of_batch(batch, cfg.risk_spec) if method != RTO else None
        policy = policy_of(method, inputs.model, len(batch.stats.mean), contract)
    t0 = time.perf_counter()
    records = record_episodes(batch, policy, reset_options(rows), progress=progress,
                              description=f"{method} seed {seed} {split}")
    t_rollout = time.perf_counter() - t0
    scoring = ScoringSettings(int(evaluation["teacher_samples"]), int(evaluation["teacher_stride"]))
    teacher = load_teacher(inputs.teacher, cfg.risk_spec, inputs.calibration)
    t0 = time.perf_counter()
    scores = score_episodes(teacher, records, scoring, teacher_seed(cfg.seed, seed, split, list(evaluation["splits"])))
    t_teacher = time.perf_counter() - t0
    settings = metric_settings(evaluation)
    table = pd.DataFrame([episode_metrics(r, s, settings) for r, s in zip(records, scores)])
    summary = {"method": method, "seed": seed, "split": split, "episodes": len(table),
               "metrics": seed_summary(table, held_windows(scores, records, settings.stride)),
               "terminations": dict(Counter(table["termination"])),
               "by_category": {c: {"episodes": int(len(g)), "success": float(g.success.mean()),
                                   "survived": float(g.survived.mean()),
                                   "mean_risk": float(g.mean_risk.mean()), "tail_prob": float(g.tail_prob.mean())}
                               for c, g in table.groupby("category")},
               "settings": {**asdict(settings), **asdict(scoring)},
               "timing": {"rollout": round(t_rollout, 1), "teacher": round(t_teacher, 1)}}
    for path in (outputs.episodes, outputs.steps, outputs.summary):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    table.to_parquet(outputs.episodes, index=False)
    np.savez_compressed(outputs.steps, **steps_arrays(records, scores))
    Path(outputs.summary).write_text(json.dumps(summary, indent=1))
    m = summary["metrics"]
    log.info("%s seed %d %s: %d episodes, success %.3f (survived %.3f), mean risk %.2f, tail %.3f, task error %.3f "
             "(rollout %.0f s, teacher %.0f s)", method, seed, split, len(table), m["success"], m["survived"], m["mean_risk"],
             m["tail_prob"], m["task_error"], t_rollout, t_teacher)
    return summary
