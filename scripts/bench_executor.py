"""Benchmark: control steps per second of the full executor vs a bare ``mj_step`` loop.

Both run the same model (a synthetic 1.75 m / 75 kg subject) on the same standing reference
(all-zero joint targets), episodes of 240 control steps with reference-state initialisation, the
same number of steps, side by side in one process; each is repeated and the median reported.
The executor does physics + safety check + per-step records; the bare loop only sets ``ctrl``
and calls ``mj_step`` ``CONTROL_SUBSTEPS`` times per control step.

Usage: ``python scripts/bench_executor.py [--episodes 20] [--repeats 5] [--rebuild-support]``.

Measured on the 2-vCPU development machine (runs vary by ~5 %): bare ~10.2k control steps/s
(~98 us), executor ~6.8-7.3k (~137-150 us), ratio 1.44-1.52x; with ``--rebuild-support`` (the
support polygon rebuilt every step, as when contacts move) 1.5-1.8x.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from ergorl.rates import CONTROL_SUBSTEPS
from ergorl.sim import humanoid as H
from ergorl.sim import standing as ST
from ergorl.sim.executor import Executor

SUBJECT = (1.75, 75.0, "male")
EPISODE_STEPS = 240


def bare_loop(model: mujoco.MjModel, qpos: np.ndarray, targets: np.ndarray, episodes: int) -> float:
    """Seconds for ``episodes`` x 240 control steps of plain ``mj_step``."""
    data = mujoco.MjData(model)
    start = time.perf_counter()
    for _ in range(episodes):
        mujoco.mj_resetData(model, data)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        for target in targets:
            data.ctrl[:] = target
            for _ in range(CONTROL_SUBSTEPS):
                mujoco.mj_step(model, data)
    return time.perf_counter() - start


def executor_loop(executor: Executor, qpos: np.ndarray, targets: np.ndarray, episodes: int) -> float:
    """Seconds for ``episodes`` x 240 control steps of :meth:`Executor.step` (with records)."""
    qvel = np.zeros(executor.model.nv)
    start = time.perf_counter()
    for _ in range(episodes):
        executor.reset(qpos, qvel)
        for target in targets:
            if executor.step(target).done:
                raise RuntimeError("the standing benchmark episode terminated")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rebuild-support", action="store_true",
                        help="rebuild the support polygon every step (worst case: moving contacts, e.g. walking)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        xml = H.write_humanoid_xml(ST.synthetic_subject(*SUBJECT), Path(tmp) / "subject.xml")
        executor = Executor(xml)
    if args.rebuild_support:
        executor.monitor.support.tolerance_m = -1.0  # never reuse the last polygon
    model = executor.model
    qpos = ST.stand_qpos(model)
    targets = np.zeros((EPISODE_STEPS, model.nu))
    steps = args.episodes * EPISODE_STEPS

    bare_loop(model, qpos, targets, 1)  # warm-up
    executor_loop(executor, qpos, targets, 1)
    rates = {"bare": [], "executor": []}
    for _ in range(args.repeats):  # interleaved, so drifts in machine load hit both alike
        rates["bare"].append(steps / bare_loop(model, qpos, targets, args.episodes))
        rates["executor"].append(steps / executor_loop(executor, qpos, targets, args.episodes))
    bare, full = statistics.median(rates["bare"]), statistics.median(rates["executor"])
    print(f"{'loop':<10}{'control steps/s':>18}{'us/step':>10}")
    print(f"{'bare':<10}{bare:>18.0f}{1e6 / bare:>10.1f}")
    print(f"{'executor':<10}{full:>18.0f}{1e6 / full:>10.1f}")
    print(f"ratio (executor time / bare time): {bare / full:.2f}x  "
          f"({args.repeats} repeats x {steps} control steps, median)")


if __name__ == "__main__":
    main()
