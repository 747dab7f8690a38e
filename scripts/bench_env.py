"""Cost of the correction env's vector step against the bare executor on the same clips.

Side by side in one run, ``--envs`` environments (8 by default) on the same training clips and
scenes, random actions (``u ~ N(0, 0.08)``, PPO's initial exploration):

* ``executor``: the bare executors stepping the reference targets (physics + safety checks);
* ``env``: the vector env (:class:`~ergorl.rl.vec_env.CorrectionVecEnv`) without the risk term;
* ``env + risk``: the full training env: the risk features and the student every step.

Prints steps/s, ms per vector step, the ratios to the executor, and the split of the full env's
time (physics, safety, frame records, observation, reward terms, risk features, student, resets,
the rest: Python plumbing), each measured by timing those calls in the same run.

Usage (after ``make all``): ``python scripts/bench_env.py [--envs 8] [--steps 1500]``
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from contextlib import contextmanager

import numpy as np
import torch

from ergorl.risk.models import RiskStudent
from ergorl.risk.tracker import RiskWindowTracker
from ergorl.rl.build import make_batch
from ergorl.rl.env import CorrectionBatch
from ergorl.rl.reward import StepRewards
from ergorl.rl.vec_env import CorrectionVecEnv
from ergorl.sim.contacts import reference_static_support
from ergorl.sim.executor import Executor
from ergorl.sim.safety import SafetyMonitor
from ergorl.sim.tables import HINGE_QPOS


@contextmanager
def timed_calls(totals: dict[str, float], targets: dict[str, tuple[type, str]]):
    """Accumulate the wall time of each ``(class, method)`` under its name while inside."""
    originals = {}
    for name, (cls, attr) in targets.items():
        original = getattr(cls, attr)
        originals[(cls, attr)] = original

        def wrapper(*args, __original=original, __name=name, **kwargs):
            t = time.perf_counter()
            try:
                return __original(*args, **kwargs)
            finally:
                totals[__name] += time.perf_counter() - t
        setattr(cls, attr, wrapper)
    try:
        yield
    finally:
        for (cls, attr), original in originals.items():
            setattr(cls, attr, original)


def bare_executors(batch: CorrectionBatch, steps: int, rng: np.random.Generator) -> float:
    """Seconds for ``steps`` lockstep steps of bare executors on the batch's current clips."""
    runs = []
    for episode in batch.episodes:
        executor = Executor(batch.library.humanoid(episode.subject_id), scene=episode.scene, limits=batch.limits,
                            record=False)
        ref = episode.reference
        runs.append((executor, ref["qpos"], ref["qvel"], reference_static_support(executor.model, ref)))
    for executor, qpos, qvel, _ in runs:
        executor.reset(qpos[0], qvel[0])
    noise = rng.normal(0.0, 0.01, (steps, len(runs), 28))
    cursors = [0] * len(runs)
    t = time.perf_counter()
    for k in range(steps):
        for i, (executor, qpos, qvel, static) in enumerate(runs):
            frame = min(cursors[i] + 1, len(qpos) - 1)
            info = executor.step(qpos[frame, HINGE_QPOS] + noise[k, i], bool(static[frame]))
            cursors[i] = frame
            if info.done or frame == len(qpos) - 1:
                executor.reset(qpos[0], qvel[0])
                cursors[i] = 0
    return time.perf_counter() - t


def run_env(venv: CorrectionVecEnv, steps: int, rng: np.random.Generator) -> float:
    actions = rng.normal(0.0, 0.08, (steps, venv.num_envs, 28)).astype(np.float32)
    venv.reset()
    t = time.perf_counter()
    for k in range(steps):
        venv.step(actions[k])
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--method", default="proposed")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    full = CorrectionVecEnv(make_batch(args.method, args.envs))
    bare = CorrectionVecEnv(make_batch(args.method, args.envs, library=full.batch.library, risk=False))
    for venv in (full, bare):
        venv.seed(0)
        run_env(venv, 50, rng)  # warm-up
    executor_s = bare_executors(full.batch, args.steps, rng)
    env_s = run_env(bare, args.steps, rng)
    totals: dict[str, float] = defaultdict(float)
    with timed_calls(totals, {"physics+safety": (Executor, "step"), "safety": (SafetyMonitor, "check"),
                              "frame records": (Executor, "read_frame"), "observation": (CorrectionBatch, "observe"),
                              "reward terms": (StepRewards, "terms"), "risk features": (RiskWindowTracker, "push"),
                              "risk features ": (RiskWindowTracker, "features"), "student": (RiskStudent, "predict"),
                              "resets": (CorrectionBatch, "reset_slot")}):
        full_s = run_env(full, args.steps, rng)
    totals["risk features"] += totals.pop("risk features ")
    totals["physics"] = totals.pop("physics+safety") - totals["safety"]
    totals["other (plumbing)"] = full_s - sum(totals.values())
    n = args.steps * args.envs
    result = {
        "envs": args.envs, "vector_steps": args.steps,
        "steps_per_s": {"executor": round(n / executor_s), "env": round(n / env_s), "env + risk": round(n / full_s)},
        "ms_per_vector_step": {"executor": round(executor_s / args.steps * 1e3, 3), "env": round(env_s / args.steps * 1e3, 3),
                               "env + risk": round(full_s / args.steps * 1e3, 3)},
        "ratio_to_executor": {"env": round(env_s / executor_s, 2), "env + risk": round(full_s / executor_s, 2)},
        "split_of_env_plus_risk": {k: round(v / full_s, 3) for k, v in sorted(totals.items(), key=lambda kv: -kv[1])},
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
