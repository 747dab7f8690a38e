"""Teacher scoring of recorded episodes: the diffusion teacher's mu and rho on windows along each
executed episode, the risk student's beside them.

The paper scores evaluation with the teacher, not the student the policy was trained against, so
a policy that exploits the student's errors shows up as a student-teacher gap on policy data.
Windows: every ``stride``-th executed step (steps ``stride - 1, 2 stride - 1, ...``) and always
the last executed step (the terminal window, which a terminated episode's risk is held at; see
:mod:`ergorl.evaluation.metrics`). Per window ``samples`` (S >= 64) teacher samples, calibrated
to u in [0, 1]: mu is their mean, rho the fraction at or above the tail threshold u_hi.
One torch generator seeded from config draws every sample of a job, in episode order, so the
scores are bit-identical run after run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ergorl.evaluation.recorder import EpisodeRecord
from ergorl.risk.models import RiskTeacher


@dataclass(frozen=True)
class ScoringSettings:
    """``evaluation.teacher_samples`` and ``evaluation.teacher_stride``."""

    samples: int = 64
    stride: int = 4
    batch_windows: int = 1024  # windows per teacher call (memory: windows x samples rows)

    def __post_init__(self) -> None:
        if self.samples < 1 or self.stride < 1 or self.batch_windows < 1:
            raise ValueError(f"teacher samples, stride and batch must be >= 1, got {self.samples}, {self.stride}, "
                             f"{self.batch_windows}")


@dataclass(frozen=True)
class WindowScores:
    """The scored windows of one episode: executed step index, teacher and student statistics."""

    step: np.ndarray  # (W,) 0-based executed step whose window ends at its new state
    mu: np.ndarray  # teacher mean risk u in [0, 1]
    rho: np.ndarray  # teacher P(u >= u_hi)
    mu_hat: np.ndarray  # student
    rho_hat: np.ndarray


def scored_steps(executed: int, stride: int) -> np.ndarray:
    """Executed step indices whose windows are scored: every ``stride``-th, and the last."""
    if executed < 1:
        raise ValueError("an episode with no executed step has no window")
    steps = np.arange(stride - 1, executed, stride)
    if len(steps) == 0 or steps[-1] != executed - 1:
        steps = np.append(steps, executed - 1)
    return steps


def score_episodes(teacher: RiskTeacher, records: Sequence[EpisodeRecord], settings: ScoringSettings,
                   seed: int) -> list[WindowScores]:
    """Teacher (and student) statistics of the scored windows of every record, in record order."""
    steps = [scored_steps(r.executed_steps, settings.stride) for r in records]
    x = np.concatenate([r.array("features")[s] for r, s in zip(records, steps)]).astype(float)
    finite = np.isfinite(x).all(axis=1)
    mu, rho = np.ones(len(x)), np.ones(len(x))  # a diverged window scores the worst, as in the reward
    generator = torch.Generator().manual_seed(int(seed))
    rows = np.flatnonzero(finite)
    for start in range(0, len(rows), settings.batch_windows):
        chunk = rows[start:start + settings.batch_windows]
        m, r = teacher.stats(x[chunk], settings.samples, generator)
        mu[chunk], rho[chunk] = m, r
    out, offset = [], 0
    for record, s in zip(records, steps):
        n = len(s)
        out.append(WindowScores(s, mu[offset:offset + n], rho[offset:offset + n],
                                record.array("mu_hat")[s], record.array("rho_hat")[s]))
        offset += n
    return out
