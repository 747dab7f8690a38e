"""Held-out evaluation of the risk models (``results/risk/eval.json``) and its figure.

On the validation windows (clips never seen in training):

* student vs teacher: R^2 of mu and MAE of rho, against the teacher's statistics from
  ``eval_samples`` samples per window (its tail probability itself, not an 8-sample estimate),
  and against the S = 8 distillation targets; MAE of rho where the teacher's rho is positive and
  the correlation of the two rho (a mostly-zero rho makes the plain MAE small);
* teacher: R^2 of mu against the rule-based intensity, mean per-window sample standard deviation,
  how rho varies across windows, mean risk on the 1..15 scale;
* calibration: monotone on a dense grid, range within [0, 1];
* cost: teacher S = 8 sampling per batch of 8 and 64 environments vs one student forward call
  (medians over repeats, measured side by side), and their ratio.
"""

from __future__ import annotations

import logging
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from sklearn import metrics  # noqa: E402

from ergorl.risk.features import to_reba  # noqa: E402
from ergorl.risk.models import Calibration, load_student, load_teacher  # noqa: E402
from ergorl.risk.training import load_windows, windows_spec  # noqa: E402

log = logging.getLogger(__name__)

ACCEPTANCE = {"student_r2_mu": 0.9, "student_mae_rho": 0.05, "teacher_r2_mu_vs_rule": 0.8, "speedup": 100.0}


def r2_score(prediction: np.ndarray, target: np.ndarray) -> float:
    """Coefficient of determination of ``prediction`` for ``target`` (sklearn's, arguments in this order)."""
    return float(metrics.r2_score(target, prediction))


def median_seconds(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def evaluate_risk(teacher_path: str | Path, calibration_path: str | Path, student_path: str | Path,
                  windows_path: str | Path, targets_path: str | Path, figure_path: str | Path, eval_samples: int,
                  target_samples: int, timing_repeats: int, seed: int) -> dict:
    """All held-out numbers (see the module docstring); writes the figure."""
    windows = load_windows(windows_path)
    spec = windows_spec(windows, str(windows_path))
    teacher = load_teacher(teacher_path, spec, calibration_path)
    student = load_student(student_path, spec)
    calibration = teacher.calibration
    with np.load(targets_path) as targets:
        target_mu, target_rho = targets["mu"], targets["rho"]
    val = windows["split"] == "val"
    x, rule_u = windows["X"][val], windows["rule_u"][val]
    generator = torch.Generator().manual_seed(seed + 5)
    u = np.concatenate([teacher.sample(x[s:s + 2048], eval_samples, generator) for s in range(0, len(x), 2048)])
    mu, rho = u.mean(1), (u >= teacher.tail_threshold).mean(1)
    mu_hat, rho_hat = student.predict(x)
    grid = np.linspace(calibration.raw_knots[0] - 1, calibration.raw_knots[-1] + 1, 2001)
    mapped = calibration(grid)

    timings = {}
    for n_envs in (8, 64):
        batch = x[np.arange(n_envs) % len(x)]
        t_teacher = median_seconds(lambda: teacher.stats(batch, target_samples), timing_repeats)
        t_student = median_seconds(lambda: student.predict(batch), timing_repeats * 20)
        timings[f"envs_{n_envs}"] = {"teacher_s8_ms": 1e3 * t_teacher, "student_ms": 1e3 * t_student,
                                     "speedup": t_teacher / t_student}
    report = {
        "val_windows": int(val.sum()), "train_windows": int((windows["split"] == "train").sum()),
        "eval_samples": eval_samples, "target_samples": target_samples, "tail_threshold": teacher.tail_threshold,
        "student_vs_teacher": {
            "r2_mu": r2_score(mu_hat, mu), "mae_rho": float(np.abs(rho_hat - rho).mean()),
            "r2_mu_vs_s8_targets": r2_score(mu_hat, target_mu[val]),
            "mae_rho_vs_s8_targets": float(np.abs(rho_hat - target_rho[val]).mean()),
            "mae_rho_where_teacher_rho_positive": float(np.abs(rho_hat - rho)[rho > 0].mean()) if (rho > 0).any() else None,
            "corr_rho": float(np.corrcoef(rho_hat, rho)[0, 1]) if rho.std() > 0 else None,
        },
        "teacher": {
            "r2_mu_vs_rule": r2_score(mu, rule_u), "mean_sample_std": float(u.std(1).mean()),
            "rho_mean": float(rho.mean()), "rho_std": float(rho.std()), "rho_positive_fraction": float((rho > 0).mean()),
            "rho_between_0_and_1_fraction": float(((rho > 0) & (rho < 1)).mean()),
            "mean_risk_reba_scale": float(to_reba(mu).mean()), "rule_mean_risk_reba_scale": float(to_reba(rule_u).mean()),
        },
        "calibration": {"monotone": bool(np.all(np.diff(mapped) >= -1e-12)), "min": float(mapped.min()),
                        "max": float(mapped.max()), "knots": len(calibration.raw_knots),
                        "fitted_on": calibration.fitted_on},
        "timing": timings,
    }
    speedup = min(t["speedup"] for t in timings.values())
    report["acceptance"] = {
        "student_r2_mu>=0.9": report["student_vs_teacher"]["r2_mu"] >= ACCEPTANCE["student_r2_mu"],
        "student_mae_rho<=0.05": report["student_vs_teacher"]["mae_rho"] <= ACCEPTANCE["student_mae_rho"],
        "teacher_r2_mu_vs_rule>=0.8": report["teacher"]["r2_mu_vs_rule"] >= ACCEPTANCE["teacher_r2_mu_vs_rule"],
        "teacher_sample_std>0": report["teacher"]["mean_sample_std"] > 0,
        "rho_varies": report["teacher"]["rho_std"] > 0,
        "calibration_monotone_in_0_1": report["calibration"]["monotone"] and 0 <= report["calibration"]["min"]
        and report["calibration"]["max"] <= 1,
        "student_100x_cheaper": speedup >= ACCEPTANCE["speedup"],
    }
    plot_risk_calibration(calibration, teacher.sample_raw(x[:500], 4, generator), rule_u[:500], mu, mu_hat, rho,
                          rho_hat, figure_path)
    log.info("risk eval: student R2(mu) %.3f, MAE(rho) %.4f; teacher R2 vs rule %.3f, spread %.3f; speedup %.0fx",
             report["student_vs_teacher"]["r2_mu"], report["student_vs_teacher"]["mae_rho"],
             report["teacher"]["r2_mu_vs_rule"], report["teacher"]["mean_sample_std"], speedup)
    return report


def plot_risk_calibration(calibration: Calibration, raw_samples: np.ndarray, rule_u: np.ndarray, mu: np.ndarray,
                          mu_hat: np.ndarray, rho: np.ndarray, rho_hat: np.ndarray, path: str | Path) -> None:
    """Calibration curve over (raw sample, rule u) pairs; student vs teacher mu and rho."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    ax = axes[0]
    ax.scatter(raw_samples.ravel(), np.repeat(rule_u, raw_samples.shape[1]), s=3, alpha=0.25, color="grey",
               label="raw teacher sample vs rule u")
    grid = np.linspace(calibration.raw_knots[0], calibration.raw_knots[-1], 400)
    ax.plot(grid, calibration(grid), color="C3", lw=2, label="monotone calibration")
    ax.plot(grid, np.clip((grid - 1) / 14, 0, 1), color="C0", ls="--", lw=1, label="linear (REBA - 1) / 14")
    ax.set(xlabel="raw teacher risk (REBA-like units)", ylabel="calibrated u", title="Teacher calibration")
    ax.legend(fontsize=8, loc="upper left")
    for ax, truth, pred, name in ((axes[1], mu, mu_hat, "mean risk mu"), (axes[2], rho, rho_hat, "tail probability rho")):
        ax.scatter(truth, pred, s=4, alpha=0.35)
        lo, hi = float(min(truth.min(), pred.min())), float(max(truth.max(), pred.max()))
        ax.plot([lo, hi], [lo, hi], color="k", lw=1)
        ax.set(xlabel=f"teacher {name}", ylabel=f"student {name}", title=f"Student vs teacher: {name} (held out)")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
