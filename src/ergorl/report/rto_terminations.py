"""``results/figures/rto_terminations.png``: how the RTO baseline's episodes end, per motion
category, and the distribution of their peak L5/S1 compression against the NIOSH limits.

Reads ``results/rto/rollouts.parquet`` (one row per episode, see :mod:`ergorl.sim.rollouts`);
the limits come from the workflow's ``safety`` configuration (:class:`ergorl.sim.safety.SafetyLimits`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from ergorl.report.canvas import plt, save_figure
from ergorl.sim.safety import REASONS, SafetyLimits

SUCCESS = "success"
NO_TERMINATION = "none"  # the stage's termination_reason of an episode that ran to the end
OUTCOME_LABELS = {
    NO_TERMINATION: SUCCESS,
    "physics_divergence": "physics divergence",
    "joint_limit": "joint limit",
    "fall": "fall",
    "non_foot_contact": "non-foot contact",
    "lumbar_overload": "L5/S1 overload",
    "support_lost": "support lost",
    "com_outside_support": "COM outside support",
}
OUTCOME_ORDER = (SUCCESS, *(OUTCOME_LABELS[r] for r in REASONS))
OUTCOME_COLOURS = {SUCCESS: "#4daf4a", "physics divergence": "#999999", "joint limit": "#984ea3",
                   "fall": "#e41a1c", "non-foot contact": "#ff7f00", "L5/S1 overload": "#a65628",
                   "support lost": "#f781bf", "COM outside support": "#377eb8"}
CLIP_PERCENTILE = 99.0
FENCE_IQR = 3.0  # Tukey's far-out fence: Q3 + 3 IQR


def outcome_label(reason: str) -> str:
    """Display name of a termination reason (``none`` -> ``success``; unknown codes de-underscored)."""
    return OUTCOME_LABELS.get(reason, reason.replace("_", " "))


def category_label(category: str) -> str:
    """``stoop_bend`` -> ``stoop / bend``, ``turning_locomotion`` -> ``turning locomotion``."""
    return category.replace("stoop_bend", "stoop / bend").replace("_", " ")


def outcome_shares(table: pd.DataFrame) -> pd.DataFrame:
    """Share of each outcome per category (rows: categories, columns: outcome labels in
    :data:`OUTCOME_ORDER`, only those that occur; each row sums to 1)."""
    outcomes = table.termination_reason.fillna(NO_TERMINATION).map(outcome_label)
    shares = pd.crosstab(table.category, outcomes, normalize="index")
    known = [c for c in OUTCOME_ORDER if c in shares.columns]
    return shares[known + sorted(set(shares.columns) - set(known))]


@dataclass(frozen=True)
class ClippedRange:
    """An axis range cut high in the data: values above ``upper`` are counted, not drawn;
    ``rule`` says what set the cut."""

    upper: float
    n_beyond: int
    max_value: float
    rule: str


def clipped_range(values: np.ndarray, percentile: float = CLIP_PERCENTILE,
                  keep_visible: tuple[float, ...] = (), margin: float = 1.05,
                  fence_iqr: float = FENCE_IQR) -> ClippedRange:
    """Upper end of a histogram axis: the ``percentile`` of ``values`` (an observed value, not
    interpolated towards an outlier) or, if lower, the fence Q3 + ``fence_iqr`` IQR (so that more
    than 1 % of outliers cannot stretch the axis either), widened to show every value in
    ``keep_visible`` (reference lines) with ``margin``; counts the values beyond it."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return ClippedRange(max(keep_visible, default=1.0) * margin, 0, float("nan"), "limits")
    q1, q3 = np.percentile(values, [25.0, 75.0])
    candidates = {f"p{percentile:g}": float(np.percentile(values, percentile, method="lower")),
                  f"Q3 + {fence_iqr:g} IQR": float(q3 + fence_iqr * (q3 - q1))}
    rule = min(candidates, key=candidates.get)
    upper = candidates[rule]
    if keep_visible and max(keep_visible) * margin > upper:
        upper, rule = max(keep_visible) * margin, f"{margin - 1:.0%} past the {max(keep_visible):.0f} N line"
    return ClippedRange(upper, int((values > upper).sum()), float(values.max()), rule)


def plot_rto_terminations(table: pd.DataFrame, path: str | Path, action_limit_n: float, limit_n: float,
                          percentile: float = CLIP_PERCENTILE) -> Path:
    """Left: stacked outcome shares per category (n per category on its label, legend below the
    bars). Right: histogram of the episodes' peak L5/S1 compression with the NIOSH action and
    maximum permissible limits, the axis cut by :func:`clipped_range` and the episodes beyond it counted."""
    shares = outcome_shares(table)
    counts = table.category.value_counts()
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.15, 1]})
    colours = [OUTCOME_COLOURS.get(c, "#666666") for c in shares.columns]
    shares.plot.barh(stacked=True, ax=left, color=colours, width=0.7, legend=False, edgecolor="white", lw=0.5)
    left.set_yticks(range(len(shares)), [f"{category_label(c)}\n(n={counts[c]})" for c in shares.index], fontsize=10)
    left.set_ylabel("")
    left.invert_yaxis()
    left.set_xlim(0, 1)
    left.set_xlabel("share of episodes", fontsize=10)
    left.set_title(f"RTO outcome per category (success {table.success.mean():.0%} of n={len(table)})", fontsize=11)
    handles, labels = left.get_legend_handles_labels()
    left.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=min(4, len(labels)),
                fontsize=9, frameon=False)

    peaks = table.peak_l5s1_n.to_numpy(dtype=float)
    cut = clipped_range(peaks, percentile, keep_visible=(action_limit_n, limit_n))
    heights, _, _ = right.hist(peaks[peaks <= cut.upper], bins=30, range=(0, cut.upper), color="#8c8c8c")
    headroom = 1.8 if cut.n_beyond else 1.4  # room for the legend (and the note on the cut)
    right.set_ylim(0, headroom * max(float(np.max(heights, initial=0.0)), 1.0))
    right.yaxis.set_major_locator(MaxNLocator(integer=True))
    for value, name, colour in ((action_limit_n, "NIOSH action limit", "#ff7f00"),
                                (limit_n, "NIOSH maximum permissible limit", "#e41a1c")):
        right.axvline(value, color=colour, ls="--", lw=1.5, label=f"{name} {value:.0f} N")
    right.set_xlim(0, cut.upper)
    right.set_xlabel("peak L5/S1 compression per episode (N)", fontsize=10)
    right.set_ylabel("episodes", fontsize=10)
    above = float(np.mean(peaks > action_limit_n)) if peaks.size else 0.0
    right.set_title(f"Peak L5/S1 compression (n={len(peaks)}, {above:.0%} above the action limit)", fontsize=11)
    right.legend(fontsize=9, loc="upper right")
    if cut.n_beyond:
        right.annotate(f"{cut.n_beyond} episode{'s' if cut.n_beyond > 1 else ''} beyond {cut.upper:.0f} N, "
                       f"max {cut.max_value:.0f} N\n(axis ends at {cut.rule})",
                       xy=(0.98, 0.80), xycoords="axes fraction", ha="right", va="top", fontsize=9, color="#333333",
                       bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"})
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def niosh_limits(safety: Mapping[str, Any] | None) -> tuple[float, float]:
    """(action limit, maximum permissible limit) of L5/S1 compression in N from the ``safety``
    config section (the package defaults, 3400 N and 6400 N, where it does not set them)."""
    limits = SafetyLimits.from_config(safety)
    return limits.lumbar_action_limit_n, limits.lumbar_limit_n


def write_rto_terminations(rollouts: str | Path, figure: str | Path, safety: Mapping[str, Any] | None) -> Path:
    """The figure from the stage's episode table, limits from the ``safety`` config section."""
    return plot_rto_terminations(pd.read_parquet(rollouts), figure, *niosh_limits(safety))
