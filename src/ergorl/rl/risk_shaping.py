"""The risk term of the reward: the risk student on every environment's post-transition window.

:class:`RiskScorer` keeps one :class:`~ergorl.risk.tracker.RiskWindowTracker` over ``n`` envs and
the student; after a vector step (:class:`~ergorl.rl.env.CorrectionBatch`) it pushes each env's
new frame record, aggregates all windows at once and runs the student once (one forward call for
all envs). At an episode's end the step's frame is the terminal state's, scored before the next
episode's pre-roll replaces it. The student sees the raw features (the tracker's own), so a
reward normaliser such as VecNormalize goes outside the env.

R_risk = clip((c - (mu_hat + alpha_tail * rho_hat)) / s, -(1 + alpha_tail), 1 + alpha_tail), with
the centre c and scale s of ``rl.reward.risk_centre`` / ``risk_scale``: at c = 0, s = 1 the
paper's -(mu_hat + alpha_tail rho_hat) exactly (mu_hat and rho_hat lie in [0, 1]). A smaller s
makes the same risk change a larger reward change (README, "A risk signal the return can see")
while the clip keeps every step's cost within the terminal-penalty bound
(:func:`~ergorl.rl.curriculum.check_terminal_penalty` counts |R_risk| <= 1 + alpha_tail); c
centres the band that is resolved on the risks the policies meet. A window with a non-finite
feature (a diverged physics step) scores the worst, -(1 + alpha_tail).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ergorl.risk.features import EpisodeContext, FeatureSpec
from ergorl.risk.models import RiskStudent, load_student
from ergorl.risk.tracker import RiskWindowTracker
from ergorl.sim.frames import FrameTable


class RiskScorer:
    """Tracker + student for ``n_envs`` environments: :meth:`reset` per episode, :meth:`score` per step."""

    def __init__(self, student: RiskStudent | str | Path, spec: FeatureSpec, n_envs: int) -> None:
        self.student = load_student(student, spec) if isinstance(student, (str, Path)) else student
        self.tracker = RiskWindowTracker(spec, n_envs)
        self.tracker.require(self.student.spec, str(student) if isinstance(student, (str, Path)) else "student")
        self.n_envs = n_envs

    def reset(self, env: int, context: EpisodeContext, pre_roll: FrameTable) -> None:
        self.tracker.reset(env, context, pre_roll)

    def score(self, frames: FrameTable) -> tuple[np.ndarray, np.ndarray]:
        """Push row ``i`` of ``frames`` as environment ``i``'s new frame; (mu_hat, rho_hat) (n,) of
        the windows ending there (NaN where a feature is not finite)."""
        self.tracker.push(frames)
        x = self.tracker.features().features
        finite = np.isfinite(x).all(axis=1)
        if finite.all():
            return self.student.predict(x)
        mu, rho = np.full(len(x), np.nan), np.full(len(x), np.nan)
        if finite.any():
            mu[finite], rho[finite] = self.student.predict(x[finite])
        return mu, rho


def risk_term(mu: np.ndarray, rho: np.ndarray, alpha_tail: float, centre: float = 0.0,
              scale: float = 1.0) -> np.ndarray:
    """R_risk = clip((centre - (mu + alpha_tail rho)) / scale, +-(1 + alpha_tail)) (module
    docstring), the worst value -(1 + alpha_tail) where unknown (NaN)."""
    bound = 1.0 + alpha_tail
    value = (centre - (mu + alpha_tail * rho)) / scale
    if centre != 0.0 or scale != 1.0:
        value = np.clip(value, -bound, bound)
    return np.where(np.isfinite(value), value, -bound)
