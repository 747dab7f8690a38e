"""Benchmark: control steps per second of the full executor vs a bare ``mj_step`` loop.

Both run the same model (a synthetic 1.75 m / 75 kg subject) on the same standing reference
(all-zero joint targets), episodes of 240 control steps with reference-state initialisation, the
same number of steps, side by side in one process; each is repeated and the median reported.
The executor does physics + safety check + per-step records; the bare loop only sets ``ctrl``
and calls ``mj_step`` ``CONTROL_SUBSTEPS`` times per control step.

Usage: ``python scripts/bench_executor.py [--episodes 20] [--repeats 5] [--rebuild-support]
[--compare-src DIR]``. ``--compare-src`` also times the executor of another checkout's ``src``
(e.g. ``git archive <rev> src | tar -x -C /tmp/old``, then ``/tmp/old/src``) in the same
process, interleaved with the other two: before/after ratios side by side, under the same load.

Measured on the 2-vCPU development machine, shared with other jobs (load average 3-6, so
wall-clock runs vary by 10-20 %): bare ~94-100 us per control step when quiet; executor before
the cost work (commit cde991e) 1.44-1.52x, after it 1.31-1.49x in separate runs, and side by
side in one process (``--compare-src``, order alternated) 0.83-0.92 of the old executor's time;
on CPU time, the minimum over 20 episodes gives 41-45 us of Python per step before and 31-33 us
after (1.45-1.49x -> 1.35x). With ``--rebuild-support`` (the support polygon rebuilt every
step, as when contacts move) 1.5-1.8x before.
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
from other_checkout import other_ergorl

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


def executor_from(src: str, xml: Path) -> object:
    """An executor built from the ``ergorl`` package under ``src`` (another checkout): its modules
    are imported under their own names and then set aside, so this process's ``ergorl`` stays
    the one it started with; the returned object keeps the other code alive."""
    with other_ergorl(src):
        from ergorl.sim.executor import Executor as OtherExecutor

        return OtherExecutor(xml)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rebuild-support", action="store_true",
                        help="rebuild the support polygon every step (worst case: moving contacts, e.g. walking)")
    parser.add_argument("--compare-src", metavar="DIR",
                        help="also time the executor of the ergorl package under DIR (another checkout's src)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        xml = H.write_humanoid_xml(ST.synthetic_subject(*SUBJECT), Path(tmp) / "subject.xml")
        executors = {"executor": Executor(xml)}
        if args.compare_src:
            executors["compared"] = executor_from(args.compare_src, xml)
    if args.rebuild_support:
        for other in executors.values():
            other.monitor.support.tolerance_m = -1.0  # never reuse the last polygon
    executor = executors["executor"]
    model = executor.model
    qpos = ST.stand_qpos(model)
    targets = np.zeros((EPISODE_STEPS, model.nu))
    steps = args.episodes * EPISODE_STEPS

    bare_loop(model, qpos, targets, 1)  # warm-up
    for other in executors.values():
        executor_loop(other, qpos, targets, 1)
    rates: dict[str, list[float]] = {"bare": [], **{name: [] for name in executors}}
    order = list(executors.items())
    for _ in range(args.repeats):  # interleaved, so drifts in machine load hit all alike
        rates["bare"].append(steps / bare_loop(model, qpos, targets, args.episodes))
        for name, other in order:
            rates[name].append(steps / executor_loop(other, qpos, targets, args.episodes))
        order.reverse()  # neither executor always runs right after the bare loop
    median = {name: statistics.median(values) for name, values in rates.items()}
    print(f"{'loop':<10}{'control steps/s':>18}{'us/step':>10}")
    for name, rate in median.items():
        print(f"{name:<10}{rate:>18.0f}{1e6 / rate:>10.1f}")
    for name in executors:
        label = "executor" if name == "executor" else f"executor of {args.compare_src}"
        print(f"ratio ({label} time / bare time): {median['bare'] / median[name]:.2f}x  "
              f"({args.repeats} repeats x {steps} control steps, median)")


if __name__ == "__main__":
    main()
