"""The paper's Tables 1-3 and the comparison with its numbers (rule ``tables``).

Input: the ``summary.json`` of every evaluation job (method or RTO x seed x split). Per split,
each method's seed-level metrics (smoothness against RTO's jerk of the same seed) become mean +-
SD across seeds (:func:`ergorl.evaluation.metrics.across_seeds`), laid out as the paper's tables
(``evaluation.tables`` says which methods each table has, ``evaluation.labels`` their column
names). Written as CSV (numbers: ``<metric>_mean``, ``<metric>_sd``), Markdown and LaTeX; the
validation split has the plain names (``table1``), the others a suffix (``table1_train``).

:func:`paper_comparison` puts the paper's numbers beside ours and checks each ordering the paper
claims: *clear* when the means are ordered and the mean +- SD intervals do not overlap, *in the
mean* when only the means are ordered, else *no*.

:func:`new_worker_table` is Table 4 (rule ``new_worker_table``): the workers held out of every
training stage (split ``new_workers``) beside the seen workers' validation split.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ergorl.evaluation.metrics import across_seeds, with_smoothness

# metric key -> (row label, decimals, scale): effort is shown in 10^3 N^2 m^2
ROWS: dict[str, tuple[str, int, float]] = {
    "mean_risk": ("Mean risk", 2, 1.0), "tail_prob": ("Tail prob.", 2, 1.0), "task_error": ("Task error", 2, 1.0),
    "success": ("Success", 2, 1.0), "residual_rad": ("Res. mag.", 3, 1.0), "smoothness": ("Smoothness", 2, 1.0),
    "effort": ("Effort (10³ N² m²)", 1, 1e-3), "p95_risk": ("P95 risk", 2, 1.0),
    "high_risk": ("High-risk episodes", 2, 1.0), "survived": ("Survived (no termination)", 2, 1.0),
    "mean_risk_executed": ("Mean risk (executed steps)", 2, 1.0),
    "tail_prob_executed": ("Tail prob. (executed steps)", 2, 1.0),
    "student_mean_risk": ("Student mean risk", 2, 1.0), "student_teacher_gap": ("Student-teacher gap", 2, 1.0),
    "exact_reba": ("Exact REBA", 2, 1.0), "graded_reba": ("Graded REBA", 2, 1.0), "lumbar_term": ("Lumbar term", 2, 1.0),
    "strength_term": ("Strength term", 2, 1.0), "peak_l5s1_n": ("Peak L5/S1 (kN)", 2, 1e-3),
}
TABLE_METRICS: dict[str, tuple[str, ...]] = {
    "table1": ("mean_risk", "tail_prob", "task_error", "success", "residual_rad", "smoothness", "effort"),
    "table2": ("p95_risk", "high_risk"),
    "table3": ("mean_risk", "tail_prob", "success"),
    "extra": ("survived", "mean_risk_executed", "tail_prob_executed", "student_mean_risk", "student_teacher_gap"),
    "risk_terms": ("exact_reba", "graded_reba", "lumbar_term", "strength_term", "peak_l5s1_n"),
}
TRANSPOSED = {"table1": True, "table2": False, "table3": False, "extra": True, "risk_terms": True}  # table1: metrics as rows (paper)
TABLE_NAMES = tuple(TABLE_METRICS)

# The paper's published numbers (mean, SD), Tables 1-3.
PAPER: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "table1": {
        "rto": {"mean_risk": (10.88, 0.27), "tail_prob": (0.25, 0.01), "task_error": (0.38, 0.01),
                "success": (0.62, 0.02), "residual_rad": (0.00, 0.0), "smoothness": (1.00, 0.03)},
        "spo": {"mean_risk": (9.93, 0.33), "tail_prob": (0.22, 0.02), "task_error": (0.29, 0.01),
                "success": (0.82, 0.02), "residual_rad": (0.15, 0.01), "smoothness": (1.07, 0.05)},
        "ppo": {"mean_risk": (8.32, 0.26), "tail_prob": (0.20, 0.02), "task_error": (0.23, 0.01),
                "success": (0.84, 0.02), "residual_rad": (0.21, 0.02), "smoothness": (1.10, 0.04)},
        "proposed": {"mean_risk": (6.15, 0.23), "tail_prob": (0.14, 0.01), "task_error": (0.19, 0.01),
                     "success": (0.85, 0.01), "residual_rad": (0.19, 0.01), "smoothness": (1.03, 0.03)},
    },
    "table2": {"spo": {"p95_risk": (12.18, 0.42), "high_risk": (0.34, 0.05)},
               "ppo": {"p95_risk": (11.64, 0.47), "high_risk": (0.29, 0.04)},
               "proposed": {"p95_risk": (9.63, 0.27), "high_risk": (0.12, 0.02)}},
    "table3": {"no_subject": {"mean_risk": (9.92, 0.41), "tail_prob": (0.23, 0.02), "success": (0.81, 0.04)},
               "proposed": {"mean_risk": (6.15, 0.23), "tail_prob": (0.14, 0.01), "success": (0.85, 0.01)}},
}


@dataclass(frozen=True)
class Claim:
    """An ordering the paper claims: ``chain`` of methods from lowest to highest ``metric``."""

    text: str
    metric: str
    chain: tuple[str, ...]


CLAIMS: tuple[Claim, ...] = (
    Claim("mean risk: Proposed < PPO < SPO < RTO", "mean_risk", ("proposed", "ppo", "spo", "rto")),
    Claim("tail probability: Proposed < PPO < SPO < RTO", "tail_prob", ("proposed", "ppo", "spo", "rto")),
    Claim("task error: Proposed < PPO < SPO < RTO", "task_error", ("proposed", "ppo", "spo", "rto")),
    Claim("success: RTO < SPO < PPO < Proposed", "success", ("rto", "spo", "ppo", "proposed")),
    Claim("P95 risk: Proposed < PPO < SPO", "p95_risk", ("proposed", "ppo", "spo")),
    Claim("high-risk episodes: Proposed < PPO < SPO", "high_risk", ("proposed", "ppo", "spo")),
    Claim("SO executes less often than Proposed (success)", "success", ("so", "proposed")),
    Claim("Proposed reaches SO's risk or lower (mean risk)", "mean_risk", ("proposed", "so")),
    Claim("w/o subject riskier than Proposed (mean risk)", "mean_risk", ("proposed", "no_subject")),
    Claim("w/o subject riskier than Proposed (tail probability)", "tail_prob", ("proposed", "no_subject")),
)


def method_statistics(summaries: Sequence[Mapping[str, Any]], split: str) -> dict[str, dict[str, tuple[float, float]]]:
    """Per method (RTO included): mean and SD across seeds of every seed-level metric on
    ``split``; smoothness against RTO's jerk of the same seed."""
    of_split = [s for s in summaries if s["split"] == split]
    rto_jerk = {s["seed"]: s["metrics"]["jerk"] for s in of_split if s["method"] == "rto"}
    by_method: dict[str, list[dict]] = {}
    for s in sorted(of_split, key=lambda s: (s["method"], s["seed"])):
        if s["seed"] not in rto_jerk:
            raise ValueError(f"split {split!r}: no RTO evaluation of seed {s['seed']} for the smoothness of "
                             f"{s['method']}")
        by_method.setdefault(s["method"], []).append(with_smoothness(s["metrics"], rto_jerk[s["seed"]]))
    return {m: across_seeds(rows, [k for k in rows[0]]) | {"seeds": (float(len(rows)), 0.0)}
            for m, rows in by_method.items()}


def cell(mean: float, sd: float, decimals: int, seeds: int, exact: bool = False) -> str:
    """``mean ± SD`` (the SD left out with one seed, or where the value is exact by definition)."""
    text = f"{mean:.{decimals}f}"
    return text if seeds < 2 or exact else f"{text} ± {sd:.{decimals}f}"


def build_table(name: str, methods: Sequence[str], stats: Mapping[str, Mapping[str, tuple[float, float]]],
                labels: Mapping[str, str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(formatted table, numeric table) of ``name``'s metrics for ``methods`` present in ``stats``."""
    metrics = TABLE_METRICS[name]
    present = [m for m in methods if m in stats]
    formatted, numeric = {}, []
    for method in present:
        seeds = int(stats[method]["seeds"][0])
        column = {}
        for metric in metrics:
            label, decimals, scale = ROWS[metric]
            mean, sd = stats[method][metric]
            exact = method == "rto" and metric in ("smoothness", "residual_rad")
            column[label] = cell(mean * scale, sd * scale, decimals, seeds, exact)
            numeric.append({"method": method, "label": labels.get(method, method), "metric": metric,
                            "mean": mean, "sd": sd, "seeds": seeds})
        formatted[labels.get(method, method)] = column
    table = pd.DataFrame(formatted)  # rows: metrics, columns: methods (the paper's Table 1)
    if not TRANSPOSED[name]:
        table = table.T
    table.index.name = "Metrics" if TRANSPOSED[name] else "Method"
    return table, pd.DataFrame(numeric)


def to_markdown(table: pd.DataFrame) -> str:
    return table.to_markdown() + "\n"


def to_latex(table: pd.DataFrame, caption: str) -> str:
    body = table.map(lambda v: str(v).replace("±", r"$\pm$")) if hasattr(table, "map") else table
    latex = body.to_latex(escape=False, column_format="l" + "c" * len(table.columns))
    return "\\begin{table}[ht]\n\\centering\n" + latex + f"\\caption{{{caption}}}\n\\end{{table}}\n"


def verdict(claim: Claim, stats: Mapping[str, Mapping[str, tuple[float, float]]]) -> tuple[str, str]:
    """(verdict, our values) of one claimed ordering: ``clear`` / ``in the mean`` / ``no`` / ``n/a``."""
    if any(m not in stats for m in claim.chain):
        return "n/a (method not evaluated)", ""
    values = [stats[m][claim.metric] for m in claim.chain]
    ordered = all(a[0] < b[0] for a, b in zip(values, values[1:]))
    separated = all(a[0] + a[1] < b[0] - b[1] for a, b in zip(values, values[1:]))
    ours = "; ".join(f"{m} {v[0]:.3g}±{v[1]:.2g}" for m, v in zip(claim.chain, values))
    return ("clear" if ordered and separated else "in the mean" if ordered else "no"), ours


def paper_comparison(stats: Mapping[str, Mapping[str, tuple[float, float]]], labels: Mapping[str, str],
                     tables: Mapping[str, Sequence[str]]) -> str:
    """Markdown: the paper's numbers beside ours for Tables 1-3, then every claimed ordering."""
    lines = ["# Our results beside the paper's", "",
             "Ours: the validation-split evaluation, mean ± SD across seeds (`results/tables/table*.md`).", ""]
    for name in ("table1", "table2", "table3"):
        lines += [f"## {name.replace('table', 'Table ')}", "", "| method | metric | paper | ours |", "|---|---|---|---|"]
        for method in tables[name]:
            for metric in TABLE_METRICS[name]:
                label, decimals, scale = ROWS[metric]
                paper = PAPER[name].get(method, {}).get(metric)
                paper_text = f"{paper[0]:.2f} ± {paper[1]:.2f}" if paper else "—"
                ours = stats.get(method, {}).get(metric)
                seeds = int(stats[method]["seeds"][0]) if method in stats else 0
                ours_text = cell(ours[0] * scale, ours[1] * scale, decimals, seeds) if ours else "not evaluated"
                lines.append(f"| {labels.get(method, method)} | {label} | {paper_text} | {ours_text} |")
        lines.append("")
    lines += ["## The paper's orderings", "", "| claim | holds here | ours (mean±SD) |", "|---|---|---|"]
    for claim in CLAIMS:
        result, ours = verdict(claim, stats)
        lines.append(f"| {claim.text} | {result} | {ours} |")
    lines += ["", "*clear*: means ordered and mean ± SD intervals disjoint; *in the mean*: means ordered only.", ""]
    return "\n".join(lines)


def category_table(episodes: pd.DataFrame, methods: Sequence[str], labels: Mapping[str, str]) -> pd.DataFrame:
    """Success and mean risk per category (rows) and method (columns): per seed the category's
    mean, then mean ± SD across seeds."""
    out = {}
    for method in methods:
        rows = episodes[episodes["method"] == method]
        if rows.empty:
            continue
        per_seed = rows.groupby(["category", "seed"])[["success", "mean_risk"]].mean()
        grouped = per_seed.groupby("category")
        means, sds, seeds = grouped.mean(), grouped.std(ddof=1).fillna(0.0), grouped.size()
        for metric, decimals in (("success", 2), ("mean_risk", 2)):
            out[f"{labels.get(method, method)}: {ROWS[metric][0].lower()}"] = {
                c: cell(means.loc[c, metric], sds.loc[c, metric], decimals, int(seeds[c])) for c in means.index}
    table = pd.DataFrame(out)
    table.index.name = "Category"
    return table


def termination_table(summaries: Sequence[Mapping[str, Any]], split: str, methods: Sequence[str],
                      labels: Mapping[str, str]) -> pd.DataFrame:
    """Episodes per termination reason (summed over seeds) and method."""
    counts: dict[str, dict[str, int]] = {}
    for s in summaries:
        if s["split"] == split and s["method"] in methods:
            column = counts.setdefault(labels.get(s["method"], s["method"]), {})
            for reason, n in s["terminations"].items():
                column[reason] = column.get(reason, 0) + int(n)
    table = pd.DataFrame(counts).fillna(0).astype(int)
    table.index.name = "Termination"
    return table.sort_index()


def write_tables(summaries: Sequence[Mapping[str, Any]], episodes: pd.DataFrame, evaluation: Mapping[str, Any],
                 out_dir: str | Path) -> list[Path]:
    """Every table of every split into ``out_dir`` (module docstring); returns the files written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    labels, tables = dict(evaluation["labels"]), {k: list(v) for k, v in evaluation["tables"].items()}
    every = list(dict.fromkeys(m for v in tables.values() for m in v))
    written = []
    for split in evaluation["splits"]:
        suffix = "" if split == "val" else f"_{split}"
        stats = method_statistics(summaries, split)
        for name in TABLE_NAMES:
            methods = tables.get(name, every)
            table, numeric = build_table(name, methods, stats, labels)
            base = out_dir / f"{name}{suffix}"
            numeric.to_csv(base.with_suffix(".csv"), index=False)
            base.with_suffix(".md").write_text(to_markdown(table))
            base.with_suffix(".tex").write_text(to_latex(table, f"{name} ({split} split)"))
            written += [base.with_suffix(e) for e in (".csv", ".md", ".tex")]
        of_split = episodes[episodes["split"] == split]
        categories = category_table(of_split, every, labels)
        (out_dir / f"categories{suffix}.md").write_text(to_markdown(categories))
        terminations = termination_table(summaries, split, every, labels)
        (out_dir / f"terminations{suffix}.md").write_text(to_markdown(terminations))
        written += [out_dir / f"categories{suffix}.md", out_dir / f"terminations{suffix}.md"]
        if split == "val":
            (out_dir / "paper_comparison.md").write_text(paper_comparison(stats, labels, tables))
            written.append(out_dir / "paper_comparison.md")
    return written


# ---------------------------------------------------------------------------- Table 4: new workers

NEW_WORKER_METRICS = ("mean_risk", "tail_prob", "success")
NEW_WORKER_ROWS = (("new", "new workers"), ("seen", "seen workers"), ("gap", "gap (new − seen)"))


def _seed_values(summaries: Sequence[Mapping[str, Any]], split: str, method: str, metric: str) -> dict[int, float]:
    return {int(s["seed"]): float(s["metrics"][metric]) for s in summaries
            if s["split"] == split and s["method"] == method}


def new_worker_table(summaries: Sequence[Mapping[str, Any]], methods: Sequence[str], labels: Mapping[str, str],
                     new: str = "new_workers", seen: str = "val") -> tuple[pd.DataFrame, pd.DataFrame]:
    """(formatted, numeric) Table 4: per method of ``methods`` evaluated on both splits, mean ±
    SD across seeds of mean risk, tail probability and success on the ``new`` workers' split, on
    the ``seen`` workers' (Table 1's numbers) and of the per-seed gap new − seen (the same policy
    seed on both). Rows: metric × (new, seen, gap); columns: methods (Table 1's layout). The
    numeric table has columns method, label, metric, workers (new / seen / gap), mean, sd, seeds."""
    formatted: dict[str, dict[str, str]] = {}
    numeric = []
    for method in methods:
        column: dict[str, str] = {}
        for metric in NEW_WORKER_METRICS:
            values = {"new": _seed_values(summaries, new, method, metric),
                      "seen": _seed_values(summaries, seen, method, metric)}
            if not values["new"] or not values["seen"]:
                break
            if values["new"].keys() != values["seen"].keys():
                raise ValueError(f"{method}: seeds {sorted(values['new'])} evaluated on {new!r} but "
                                 f"{sorted(values['seen'])} on {seen!r}; Table 4 pairs them")
            values["gap"] = {k: values["new"][k] - values["seen"][k] for k in values["new"]}
            label, decimals, scale = ROWS[metric]
            for key, words in NEW_WORKER_ROWS:
                seeds = sorted(values[key])
                mean, sd = across_seeds([{metric: values[key][k]} for k in seeds], [metric])[metric]
                text = cell(mean * scale, sd * scale, decimals, len(seeds))
                column[f"{label}: {words}"] = f"+{text}" if key == "gap" and mean * scale >= 0 else text
                numeric.append({"method": method, "label": labels.get(method, method), "metric": metric,
                                "workers": key, "mean": mean, "sd": sd, "seeds": len(seeds)})
        else:
            formatted[labels.get(method, method)] = column
    if not formatted:
        raise ValueError(f"no method has evaluations on both the {new!r} and the {seen!r} split")
    table = pd.DataFrame(formatted)
    table.index.name = "Metrics"
    return table, pd.DataFrame(numeric)


def table4_methods(evaluation: Mapping[str, Any], summaries: Sequence[Mapping[str, Any]]) -> list[str]:
    """Table 4's columns: ``evaluation.tables.table4`` if given, else Table 1's methods and then
    every other evaluated method (RTO and every trained method)."""
    tables = evaluation.get("tables", {})
    if tables.get("table4"):
        return list(tables["table4"])
    evaluated = list(dict.fromkeys(s["method"] for s in sorted(summaries, key=lambda s: s["method"] != "rto")))
    return list(dict.fromkeys([*tables.get("table1", []), *evaluated]))


def write_new_worker_table(summaries: Sequence[Mapping[str, Any]], evaluation: Mapping[str, Any],
                           out_base: str | Path) -> list[Path]:
    """Table 4 (:func:`new_worker_table`) as ``<out_base>.csv`` (numbers), ``.md`` and ``.tex``."""
    base = Path(out_base)
    base.parent.mkdir(parents=True, exist_ok=True)
    table, numeric = new_worker_table(summaries, table4_methods(evaluation, summaries), dict(evaluation.get("labels", {})))
    paths = [base.with_suffix(".csv"), base.with_suffix(".md"), base.with_suffix(".tex")]
    numeric.to_csv(paths[0], index=False)
    paths[1].write_text(to_markdown(table))
    paths[2].write_text(to_latex(table, "Table 4: new workers (held out of every training stage) beside the seen "
                                        "workers' validation split"))
    return paths
