"""Figure of the motion prior: autoregressive continuations of held-out clips against the truth,
and the held-out next-target error of the prior and its baselines (``results/prior/eval.json``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ergorl.report.canvas import plt, save_figure

MODEL_LABELS = {"constant_velocity": "constant velocity", "gaussian_mlp": "Gaussian MLP", "diffusion": "diffusion",
                "gaussian_head": "Gaussian head"}


def write_prior_continuations(arrays_path: str | Path, report_path: str | Path, out: str | Path) -> Path:
    """One row per clip, one column per joint (continuations in colour, the truth in black), and a
    bar panel of the held-out RMSE per model."""
    with np.load(arrays_path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    report = json.loads(Path(report_path).read_text())
    truth, samples = arrays["truth"], arrays["samples"]  # (clips, past + 1 + steps, joints), (clips, n, steps, joints)
    n_clips, n_joints = truth.shape[0], truth.shape[2]
    steps = samples.shape[2]
    past = truth.shape[1] - 1 - steps
    fig, axes = plt.subplots(n_clips + 1, n_joints, figsize=(3.6 * n_joints, 2.4 * (n_clips + 1)), squeeze=False)
    t_truth = (np.arange(truth.shape[1]) - past) / 30.0
    t_samples = np.arange(1, steps + 1) / 30.0
    for c in range(n_clips):
        for j in range(n_joints):
            ax = axes[c, j]
            for s in range(samples.shape[1]):
                ax.plot(t_samples, np.degrees(samples[c, s, :, j]), color="tab:blue", alpha=0.35, lw=1)
            ax.plot(t_truth, np.degrees(truth[c, :, j]), color="black", lw=1.5)
            ax.axvline(0.0, color="grey", lw=0.8, ls=":")
            if c == 0:
                ax.set_title(str(arrays["joints"][j]))
            if j == 0:
                ax.set_ylabel(f"{arrays['categories'][c]}\nangle (deg)")
            if c == n_clips - 1:
                ax.set_xlabel("time from the last observed frame (s)")
    models = report["models"]
    names = list(models)
    ax = axes[n_clips, 0]
    ax.bar([MODEL_LABELS.get(n, n) for n in names], [np.degrees(models[n]["rmse_rad"]) for n in names],
           color=["grey", "tab:orange", "tab:blue", "tab:cyan"][:len(names)])
    ax.set_ylabel("held-out next-target RMSE (deg)")
    ax.tick_params(axis="x", rotation=20)
    ax = axes[n_clips, 1]
    ax.bar([MODEL_LABELS.get(n, n) for n in names], [models[n]["nll_per_joint"] for n in names],
           color=["grey", "tab:orange", "tab:blue", "tab:cyan"][:len(names)])
    ax.set_ylabel("NLL per joint (nats)")
    ax.tick_params(axis="x", rotation=20)
    for ax in axes[n_clips, 2:]:
        ax.axis("off")
    fig.suptitle(f"Motion prior: {samples.shape[1]} sampled {steps}-frame continuations (blue) vs the clip (black), "
                 f"held-out clips; {report['val_pairs']} held-out pairs")
    fig.tight_layout()
    return save_figure(fig, out)
