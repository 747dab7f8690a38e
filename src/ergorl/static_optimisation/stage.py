"""Rule ``static_optimisation``: every clip of the retarget index, optimised (:mod:`.optimise`).

Each clip of a category in ``static_optimisation.categories`` is optimised at its
demonstration's load (``demo_load_kg``) with its worker's descriptors (the fused risk's lumbar
limit and strengths are the worker's), in worker processes, seeded per clip from the master seed
and the clip's name (so the result of a clip does not depend on the others or on the number of
workers); other clips get zero offsets. A clip whose search raises is logged, listed in the
summary and gets zero offsets (one bad clip never kills the run). Writes the offsets
(:mod:`.files`) and a JSON summary: per category the mean static fused risk of the keyframes
before and after, the share of keyframes optimised, the mean |offset| per joint group, the
postures scored and (under ``timing``) the wall time.
"""

from __future__ import annotations

import json
import logging
import time
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pandas as pd

from ergorl.errors import ConfigError
from ergorl.parallel import map_isolated
from ergorl.risk.features import FeatureSpec, subject_vector
from ergorl.risk.headroom import StaticRisk, hinge_groups, joint_group_bounds
from ergorl.sim.tables import JOINT_NAMES
from ergorl.static_optimisation.files import write_offsets
from ergorl.static_optimisation.optimise import ClipOptimisation, OptimisationSettings, optimise_clip

log = logging.getLogger(__name__)

STREAM = 21  # the static optimisation's entry in the master seed's streams


def clip_seed(seed: int, clip_id: str) -> np.random.SeedSequence:
    """The search's seed of one clip: the master seed, this stage's stream and the clip's name."""
    return np.random.SeedSequence([int(seed), STREAM, zlib.crc32(clip_id.encode())])


def _optimise_job(job: tuple) -> ClipOptimisation:
    row, model_path, subject, spec, bounds, settings, seed, support_buffer_m = job
    model = mujoco.MjModel.from_xml_path(model_path)
    static = StaticRisk(model, subject, float(row["demo_load_kg"]), spec, support_buffer_m)
    with np.load(row["path"]) as data:
        qpos, support = data["qpos"], data["static_support"].astype(bool)
    return optimise_clip(static, qpos, support, bounds, settings, np.random.default_rng(seed))


def static_optimisation(config: Mapping[str, Any], retarget_index: str | Path, subjects: str | Path,
                        humanoid_dir: str | Path, offsets_out: str | Path, summary_out: str | Path,
                        threads: int = 1) -> dict:
    """Optimise every clip of ``retarget_index`` (module docstring); returns the summary."""
    settings = OptimisationSettings.from_config(config.get("static_optimisation", {}))
    spec = FeatureSpec.from_config(config)
    groups = dict(config["rl"]["env"]["residual_bound_rad"])
    unknown = sorted(set(settings.joint_groups) - set(groups))
    if unknown:
        raise ConfigError(f"static_optimisation.joint_groups: {unknown} are not rl.env.residual_bound_rad groups "
                          f"({sorted(groups)})")
    searched = np.isin(np.array(hinge_groups(list(groups), JOINT_NAMES)), settings.joint_groups)
    bounds = joint_group_bounds(groups, JOINT_NAMES, settings.bound_scale) * searched
    index = pd.read_parquet(retarget_index)
    table = pd.read_parquet(subjects).set_index("subject_id", drop=False)
    seed = int(config["seed"])
    buffer_m = float(config["safety"]["support_buffer_m"])
    rows = index.to_dict("records")
    chosen = [r for r in rows if settings.enabled and r["category"] in settings.categories]
    jobs = [(r, str(Path(humanoid_dir) / f"{r['subject_id']}.xml"), subject_vector(table.loc[r["subject_id"]].to_dict()),
             spec, bounds, settings, clip_seed(seed, r["clip_id"]), buffer_m) for r in chosen]
    t0 = time.perf_counter()
    mapped = map_isolated(_optimise_job, jobs, lambda job: job[0]["clip_id"], threads, "static optimisation")
    wall = time.perf_counter() - t0
    offsets = {r["clip_id"]: np.zeros((_frames(r), len(JOINT_NAMES)), dtype=np.float32) for r in rows}
    results = []
    for job, result in mapped.done:
        offsets[job[0]["clip_id"]] = result.offsets
        results.append((job[0], result))
    write_offsets(offsets_out, offsets, JOINT_NAMES, bounds)
    summary = summarise(results, groups, wall, [f"{f.name}: {f.reason}" for f in mapped.failed], settings)
    Path(summary_out).parent.mkdir(parents=True, exist_ok=True)
    Path(summary_out).write_text(json.dumps(summary, indent=1))
    overall = {k: (v if v is not None else np.nan) for k, v in summary["per_category"].get("all", {}).items()}
    log.info("static optimisation: %d clips in %.0f s, static fused risk %.2f -> %.2f (%.1f %% lower) at the "
             "optimised keyframes; %d failed", len(results), wall, overall.get("reference_risk", np.nan),
             overall.get("optimised_risk", np.nan), 100 * overall.get("reduction", np.nan), len(mapped.failed))
    return summary


def _frames(row: Mapping[str, Any]) -> int:
    with np.load(row["path"]) as data:
        return int(len(data["qpos"]))


def summarise(results: list[tuple[dict, ClipOptimisation]], groups: Mapping[str, float], wall_s: float,
              failed: list[str], settings: OptimisationSettings) -> dict:
    """The summary JSON (module docstring)."""
    group_of = np.array(hinge_groups(list(groups), JOINT_NAMES))
    per_category: dict[str, dict] = {}
    by_category: dict[str, list] = {}
    for row, result in results:
        by_category.setdefault(row["category"], []).append(result)
    for category, items in [*sorted(by_category.items()), ("all", [r for _, r in results])]:
        if not items:
            continue
        mask = np.concatenate([r.optimised for r in items])
        before = np.concatenate([r.reference_risk for r in items])[mask]
        after = np.concatenate([r.optimised_risk for r in items])[mask]
        offsets = np.concatenate([r.offsets for r in items])
        per_category[category] = {
            "clips": len(items), "keyframes": int(len(mask)), "optimised_share": round(float(mask.mean()), 3),
            "reference_risk": round(float(before.mean()), 3) if len(before) else None,
            "optimised_risk": round(float(after.mean()), 3) if len(after) else None,
            "reduction": round(float(1.0 - after.mean() / before.mean()), 3) if len(before) else None,
            "mean_abs_offset_rad": {g: round(float(np.abs(offsets[:, group_of == g]).mean()), 4) for g in groups}}
    return {"settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.__dict__.items()},
            "per_category": per_category, "postures_scored": int(sum(r.evaluations for _, r in results)),
            "failed": failed, "timing": {"wall_s": round(wall_s, 1)}}  # timing: machine-dependent by nature
