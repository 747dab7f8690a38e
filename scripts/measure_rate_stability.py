"""How stable is an episode rate (RTO success) against small differences in the joint targets?

Two uses: with a tiny ``--eps`` (1e-6 rad) it measures how chaotic outcomes are (how many
episodes a rate needs); with several larger values (``--eps 0.01 0.02 0.03 0.05``) it measures
the basin of stability around the reference: how much RTO success survives i.i.d. noise of
that size on every joint target, about a residual policy's initial exploration.

The physics is chaotic near a fall: a difference of 1e-7 in a joint target can decide whether an
episode ends in a fall. This replays the ``reference_rollouts`` episodes of a finished run (same
clips, same seeded scenes) with an imperceptible random residual on the joint targets (Gaussian,
``--eps`` rad per step) under ``--variants`` different seeds, and reports how many episodes change
their outcome and how much the success rate moves. From the flip fraction ``f`` of ``n``
episodes, two runs' rates differ with SD ~ sqrt(f / n); the number of episodes a rate needs for
that SD to be below ``--target-sd`` is ``f / target_sd^2``.

Usage (after ``make all``): ``python scripts/measure_rate_stability.py [--eps 1e-6] [--variants 3]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from ergorl.parallel import map_isolated
from ergorl.sim.executor import Executor
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.rollouts import rto_scene
from ergorl.sim.scenes import SceneSettings


def _clip_outcomes(args: tuple) -> list[list[bool]]:
    row, xml, scene_settings, limits, per_clip, seed, eps, variants = args
    reference = dict(np.load(row["path"]))
    out = []
    for k in range(per_clip):
        executor = Executor(xml, scene=rto_scene(row, reference, k, scene_settings, seed), limits=limits, record=False)
        outcomes = []
        for v in range(variants + 1):  # variant 0: the run itself (no residual)
            noise = np.random.default_rng([seed, k, v, 99]).normal(0.0, eps, (len(reference["qpos"]), executor.model.nu))
            rollout = executor.play_reference(reference, residuals=None if v == 0 else noise)
            outcomes.append(bool(rollout.summary.success))
        out.append(outcomes)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=Path("config/config.yaml"))
    parser.add_argument("--eps", type=float, nargs="+", default=[1e-6], help="residual SD per step (rad), one or more")
    parser.add_argument("--variants", type=int, default=3)
    parser.add_argument("--target-sd", type=float, default=0.01)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    import yaml

    config = yaml.safe_load(args.config.read_text())
    index = pd.read_parquet("results/retarget/index.parquet")
    scenes = SceneSettings.from_config(config["scenes"])
    limits = SafetyLimits.from_config(config["safety"])
    per_clip = config.get("rto", {}).get("episodes_per_clip", 3)
    reports = []
    for eps in args.eps:
        jobs = [(row, f"results/humanoids/{row['subject_id']}.xml", scenes, limits, per_clip, config["seed"], eps,
                 args.variants) for row in index.to_dict("records")]
        mapped = map_isolated(_clip_outcomes, jobs, lambda job: job[0]["clip_id"], args.workers, f"replays {eps:g}")
        outcomes = np.array([o for _, clip in mapped.done for o in clip])  # (episodes, 1 + variants)
        n = len(outcomes)
        rates = outcomes.mean(axis=0)
        flips = float((outcomes[:, 1:] != outcomes[:, :1]).mean())
        reports.append({"episodes": n, "eps_rad": eps, "success_rate_run": round(float(rates[0]), 4),
                        "success_rate_variants": rates[1:].round(4).tolist(),
                        "kept_of_noise_free": round(float(rates[1:].mean() / max(rates[0], 1e-9)), 3),
                        "flip_fraction": round(flips, 4), "rate_sd_between_runs": round(float(np.sqrt(flips / n)), 4),
                        "episodes_for_target_sd": int(np.ceil(flips / args.target_sd**2)), "target_sd": args.target_sd})
    print(json.dumps(reports, indent=2))


if __name__ == "__main__":
    main()
