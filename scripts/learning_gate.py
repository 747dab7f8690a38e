"""The learning gate on risk: trained policies against RTO (and SO) on a held-out selection set.

Trains ``--methods`` x ``--seeds`` with the workflow's own training function
(:func:`ergorl.rl.training.train_policy`, the config plus ``--set`` overrides) into
``--out-dir``, then evaluates them, RTO and SO with the workflow's evaluation job
(:func:`ergorl.evaluation.job.evaluate_policy`: deterministic, recorded, teacher-scored) on a
selection set that the tables never report: ``--episodes`` initialisations of training-split
clips of the stationary categories in new scenes (scene indices ``evaluation.scene_pool`` and
above, which the evaluation's draws, ``0..scene_pool-1``, never reach; training samples its
scenes afresh), the same episodes for every method and seed (so RTO and SO, deterministic, are
evaluated once, at the first seed). Prints per method the mean ± SD
across seeds of the teacher's mean risk, tail probability, success, survived share and residual,
the ratios to RTO and the gate's verdict: mean risk <= 0.8 x RTO's, success >= RTO's - 0.02,
tail <= 0.7 x RTO's. Writes ``gate.json`` in ``--out-dir``.

Usage (after the workflow's risk, prior and static optimisation stages)::

    python scripts/learning_gate.py --out-dir /tmp/gate/so --seeds 0,1 \
        --set rl.train.warm_start=so --set rl.reward.risk_scale=0.2 --set rl.reward.risk_centre=0.6
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ergorl.configfile import load_config
from ergorl.evaluation.initialisations import COLUMNS, InitialisationSettings, draw_initialisations
from ergorl.evaluation.job import EvaluationInputs, EvaluationOutputs, evaluate_policy
from ergorl.rl.settings import EnvArtifacts
from ergorl.rl.training import PolicyOutputs, train_policy

STATIONARY = ("stoop_bend", "crouch", "reach", "overhead")
METRICS = ("mean_risk", "tail_prob", "success", "survived", "residual_rad", "task_error")
log = logging.getLogger("learning_gate")


def set_dotted(config: dict, dotted: str, value: str) -> None:
    keys = dotted.split(".")
    node = config
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = yaml.safe_load(value)


def selection_set(index: pd.DataFrame, episodes: int, seeds: list[int], config: dict) -> pd.DataFrame:
    """``episodes`` training-split clips of the stationary categories in scenes beyond the pool,
    the same rows for every seed (module docstring)."""
    clips = index[(index["split"] == "train") & index["category"].isin(STATIONARY)]
    pool = int(config["evaluation"]["scene_pool"])
    table = draw_initialisations(clips, InitialisationSettings(episodes, ("train",), pool), [0], int(config["seed"]) + 1)
    table["scene_index"] = table["scene_index"] + pool
    return pd.concat([table.assign(seed=s) for s in seeds], ignore_index=True)[list(COLUMNS)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="config/config.yaml")
    parser.add_argument("--set", action="append", default=[], help="dotted config KEY=VALUE (YAML value)")
    parser.add_argument("--methods", default="proposed")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--baselines", default="rto,so")
    parser.add_argument("--out-dir", type=Path, required=True)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    config = load_config(args.config)
    for item in args.set:
        key, value = item.split("=", 1)
        set_dotted(config, key, value)
    config["evaluation"]["splits"] = ["train"]
    seeds = [int(s) for s in args.seeds.split(",")]
    methods = [m for m in args.methods.split(",") if m]
    baselines = [b for b in args.baselines.split(",") if b]
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(yaml.safe_dump(config))
    artifacts = EnvArtifacts.under()
    offsets = Path("results/so/offsets.npz")
    prior = Path("results/prior/prior.pt")
    init = out / "selection.parquet"
    selection_set(pd.read_parquet(artifacts.retarget_index), args.episodes, seeds, config).to_parquet(init)
    summaries: dict[str, list[dict]] = {}
    for method in [*methods, *baselines]:  # the policies first: baselines can be linked from another run meanwhile
        # RTO and SO are deterministic and the selection set is the same for every seed: one evaluation each
        for seed in (seeds if method not in ("rto", "so") else seeds[:1]):
            model = None
            if method not in ("rto", "so"):
                outputs = PolicyOutputs.under(out, method, seed)
                if not outputs.model.exists():
                    train_policy(copy.deepcopy(config), method, seed, outputs, artifacts,
                                 prior_path=prior if config["rl"]["train"]["prior"] != "demonstration" else None,
                                 static_offsets_path=offsets if config["rl"]["train"]["warm_start"] == "so" else None)
                model = outputs.model
            folder = out / "eval" / method / f"seed_{seed}"
            summary_path = folder / "summary.json"
            if not summary_path.exists():
                evaluate_policy(config, method, seed, "train",
                                EvaluationInputs(init, Path("results/risk/teacher.pt"), Path("results/risk/calibration.json"),
                                                 artifacts, model, offsets if method == "so" else None),
                                EvaluationOutputs(folder / "episodes.parquet", folder / "steps.npz", summary_path),
                                progress=False)
            summaries.setdefault(method, []).append(json.loads(summary_path.read_text()))
    report = {"episodes": args.episodes, "seeds": seeds, "overrides": args.set, "methods": {}}
    for method, rows in summaries.items():
        values = {m: [r["metrics"][m] for r in rows] for m in METRICS}
        report["methods"][method] = {m: (float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0)
                                     for m, v in values.items()}
    rto = report["methods"].get("rto")
    lines = [f"{'method':<12}" + "".join(f"{m:>20}" for m in METRICS) + f"{'risk/RTO':>10}{'tail/RTO':>10}  gate"]
    for method, stats in report["methods"].items():
        cells = "".join(f"{stats[m][0]:>12.3f} ± {stats[m][1]:<5.3f}" for m in METRICS)
        verdict = ""
        if rto and method != "rto":
            risk_ratio = stats["mean_risk"][0] / rto["mean_risk"][0]
            tail_ratio = stats["tail_prob"][0] / max(rto["tail_prob"][0], 1e-9)
            passed = risk_ratio <= 0.8 and stats["success"][0] >= rto["success"][0] - 0.02 and tail_ratio <= 0.7
            stats["risk_ratio"], stats["tail_ratio"], stats["gate"] = risk_ratio, tail_ratio, bool(passed)
            verdict = f"{risk_ratio:>10.3f}{tail_ratio:>10.3f}  {'PASS' if passed else 'fail'}"
        lines.append(f"{method:<12}{cells}{verdict}")
    (out / "gate.json").write_text(json.dumps(report, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
