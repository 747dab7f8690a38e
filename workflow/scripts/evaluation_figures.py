"""Rule evaluation_figures: risk distributions, method bars, learning curves, before/after and risk timeline."""
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (Mesa EGL, no GPU needed), before mujoco is imported

from ergorl.evaluation.tables import method_statistics  # noqa: E402
from ergorl.jobs import workflow_job  # noqa: E402
from ergorl.report.evaluation_figures import write_evaluation_figures  # noqa: E402

with workflow_job(snakemake.log[0], snakemake.threads):
    summaries = [json.loads(Path(p).read_text()) for p in snakemake.input.summaries]
    evaluation = snakemake.params.evaluation
    seeds, methods = list(snakemake.params.seeds), list(snakemake.params.methods)
    progress = dict(zip([(m, s) for m in methods for s in seeds], map(Path, snakemake.input.progress)))  # expand order
    out = {key: Path(snakemake.output[key]) for key in ("risk_distributions", "method_bars", "learning_curves",
                                                         "before_after", "risk_timeline")}
    eval_root = Path(snakemake.input.steps[0]).parents[3]  # results/eval/<method>/seed_<s>/val/steps.npz
    write_evaluation_figures(eval_root, method_statistics(summaries, "val"), methods, seeds, progress,
                             snakemake.input.humanoids, dict(evaluation["labels"]),
                             float(snakemake.params.tail_threshold), evaluation["example"], out)
