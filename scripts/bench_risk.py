"""Benchmark: teacher S = 8 sampling vs one student forward per batched environment step.

Both models come from a finished workflow run (``results/risk/``); both run on the same batch of
held-out windows, side by side in one process, and the median of ``--repeats`` calls is reported.
The workflow's ``evaluate_risk`` rule records the same measurement in ``results/risk/eval.json``.

Usage: ``python scripts/bench_risk.py [--results results/risk] [--envs 8 64 256] [--repeats 20] [--threads 1]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from ergorl.risk.evaluation import median_seconds
from ergorl.risk.models import load_student, load_teacher
from ergorl.risk.training import load_windows, windows_spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results/risk"))
    parser.add_argument("--envs", type=int, nargs="+", default=[8, 64, 256])
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    windows = load_windows(args.results / "windows.npz")
    spec = windows_spec(windows)
    teacher = load_teacher(args.results / "teacher.pt", spec)
    student = load_student(args.results / "student.pt", spec)
    x = windows["X"][windows["split"] == "val"]
    print(f"{'envs':>6} {'teacher S=' + str(args.samples) + ' ms':>16} {'student ms':>11} {'ratio':>8}")
    for n in args.envs:
        batch = x[np.arange(n) % len(x)]
        t_teacher = median_seconds(lambda: teacher.stats(batch, args.samples), args.repeats)
        t_student = median_seconds(lambda: student.predict(batch), 20 * args.repeats)
        print(f"{n:>6} {1e3 * t_teacher:>16.2f} {1e3 * t_student:>11.3f} {t_teacher / t_student:>7.0f}x")


if __name__ == "__main__":
    main()
