"""``results/figures/risk_calibration.png``: the risk teacher's calibration and the student's
agreement with the teacher on the held-out windows.

Reads ``results/risk/calibration.json`` (:class:`ergorl.risk.models.Calibration`) and the arrays
that the evaluation writes next to ``eval.json`` (``results/risk/eval_arrays.npz``, see
:func:`ergorl.risk.evaluation.evaluate_risk`): ``raw_samples`` (windows x samples) with the
same windows' ``raw_rule_u``, and per held-out window ``mu``, ``mu_hat``, ``rho``, ``rho_hat``.

Most held-out windows have teacher and student tail probability 0, so the agreement panels are
2-D histograms (log colour scale) with the count at the origin written out, not scatter plots.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ergorl.report.canvas import plt, save_figure
from ergorl.risk.models import Calibration

ARRAYS = ("raw_samples", "raw_rule_u", "mu", "mu_hat", "rho", "rho_hat")
ORIGIN_TOLERANCE = 0.01  # |teacher|, |student| within this of 0 counts as "at (0, 0)" (u and rho in [0, 1])
BINS = 40


@dataclass(frozen=True)
class Histogram2D:
    """Counts of (x, y) pairs on a regular grid, and the number of pairs at (0, 0)."""

    counts: np.ndarray  # (x bins, y bins)
    x_edges: np.ndarray
    y_edges: np.ndarray
    n: int
    at_origin: int


def count_at_origin(x: np.ndarray, y: np.ndarray, tolerance: float = ORIGIN_TOLERANCE) -> int:
    """Number of pairs with both ``|x|`` and ``|y|`` within ``tolerance`` of 0."""
    return int(((np.abs(np.asarray(x)) <= tolerance) & (np.abs(np.asarray(y)) <= tolerance)).sum())


def histogram_2d(x: np.ndarray, y: np.ndarray, bins: int = BINS,
                 extent: tuple[float, float, float, float] | None = None) -> Histogram2D:
    """2-D histogram of the pairs (finite ones only) over ``extent`` = (x0, x1, y0, y1), by
    default the joint range of x and y (a square extent, so the diagonal is y = x)."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if extent is None:
        lo, hi = (float(min(x.min(), y.min())), float(max(x.max(), y.max()))) if x.size else (0.0, 1.0)
        hi = hi if hi > lo else lo + 1.0
        extent = (lo, hi, lo, hi)
    counts, x_edges, y_edges = np.histogram2d(x, y, bins=bins, range=[extent[:2], extent[2:]])
    return Histogram2D(counts, x_edges, y_edges, int(x.size), count_at_origin(x, y))


def _draw_histogram(ax: Axes, hist: Histogram2D, fig: Figure, label: str = "windows per bin") -> None:
    """The non-empty bins on a log colour scale, with a colour bar in plain counts."""
    counts = np.ma.masked_equal(hist.counts.T, 0)
    vmax = max(float(hist.counts.max()), 2.0)
    mesh = ax.pcolormesh(hist.x_edges, hist.y_edges, counts, cmap="viridis", norm=LogNorm(vmin=1, vmax=vmax))
    bar = fig.colorbar(mesh, ax=ax, label=label, pad=0.02)
    bar.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    bar.ax.yaxis.set_minor_formatter(NullFormatter())


def _agreement_panel(ax: Axes, fig: Figure, teacher: np.ndarray, student: np.ndarray, name: str) -> None:
    hist = histogram_2d(teacher, student)
    _draw_histogram(ax, hist, fig)
    lo, hi = hist.x_edges[0], hist.x_edges[-1]
    ax.plot([lo, hi], [lo, hi], color="k", lw=1, label="student = teacher")
    ax.set(xlabel=f"teacher {name}", ylabel=f"student {name}", xlim=(lo, hi), ylim=(lo, hi))
    ax.set_title(f"Student vs teacher: {name} (held out, n={hist.n})", fontsize=10)
    if hist.at_origin:
        ax.annotate(f"{hist.at_origin} of {hist.n} windows ({hist.at_origin / hist.n:.0%})\n"
                    f"within {ORIGIN_TOLERANCE:g} of (0, 0)", xy=(0.97, 0.05),
                    xycoords="axes fraction", ha="right", fontsize=9,
                    bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"})
    ax.legend(loc="upper left", fontsize=8)


def plot_risk_calibration(calibration: Calibration, raw_samples: np.ndarray, raw_rule_u: np.ndarray,
                          mu: np.ndarray, mu_hat: np.ndarray, rho: np.ndarray, rho_hat: np.ndarray,
                          path: str | Path) -> Path:
    """Four panels: (a) raw teacher samples vs the rule-based u of their windows (2-D
    histogram); (b) the fitted monotone calibration, raw risk -> calibrated u, on its own axis
    with the linear (REBA - 1) / 14 map for reference; (c, d) student vs teacher mean risk mu and
    tail probability rho on the held-out windows (2-D histograms, count at (0, 0) written out)."""
    raw_samples = np.asarray(raw_samples, dtype=float)
    pairs_u = np.repeat(np.asarray(raw_rule_u, dtype=float), raw_samples.shape[1] if raw_samples.ndim > 1 else 1)
    knots = np.asarray(calibration.raw_knots)
    x0, x1 = float(min(knots[0], raw_samples.min())), float(max(knots[-1], raw_samples.max()))
    fig, axes = plt.subplots(2, 2, figsize=(12, 9.5))

    ax = axes[0, 0]
    hist = histogram_2d(raw_samples, pairs_u, extent=(x0, x1, 0.0, 1.0))
    _draw_histogram(ax, hist, fig, "samples per bin")
    ax.set(xlabel="raw teacher risk sample (REBA-like units)", ylabel="rule-based u of the window", xlim=(x0, x1),
           ylim=(0, 1))
    ax.set_title(f"(a) Raw teacher samples vs rule u (n={hist.n} samples, "
                 f"{len(raw_rule_u)} windows)", fontsize=10)

    ax = axes[0, 1]
    grid = np.linspace(x0, x1, 400)
    ax.plot(grid, calibration(grid), color="C3", lw=2,
            label=f"monotone calibration ({calibration.method}, {len(knots)} knots)")
    ax.plot(grid, np.clip((grid - 1) / 14, 0, 1), color="C0", ls="--", lw=1, label="linear (REBA - 1) / 14")
    ax.plot(knots, calibration(knots), "o", color="C3", ms=3)
    ax.set(xlabel="raw teacher risk (REBA-like units)", ylabel="calibrated u", xlim=(x0, x1), ylim=(-0.02, 1.02))
    ax.set_title(f"(b) Calibration map (fitted on n={calibration.fitted_on} pairs)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")

    _agreement_panel(axes[1, 0], fig, np.asarray(mu), np.asarray(mu_hat), "mean risk mu")
    axes[1, 0].set_title("(c) " + axes[1, 0].get_title(), fontsize=10)
    _agreement_panel(axes[1, 1], fig, np.asarray(rho), np.asarray(rho_hat), "tail probability rho")
    axes[1, 1].set_title("(d) " + axes[1, 1].get_title(), fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def write_risk_calibration(calibration: str | Path, arrays: str | Path, figure: str | Path) -> Path:
    """The figure from the stage's calibration and evaluation arrays."""
    with np.load(arrays) as data:
        values = {name: data[name] for name in ARRAYS}
    return plot_risk_calibration(Calibration.load(calibration), **values, path=figure)
