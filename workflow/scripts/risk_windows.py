"""Rule risk_windows: the risk-window dataset from physics rollouts of the references."""
import pandas as pd

from ergorl.jobs import workflow_job
from ergorl.risk.training import write_json
from ergorl.risk.windows import WindowSettings, build_windows
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings

with workflow_job(snakemake.log[0], 1):
    scenes = {k: v for k, v in snakemake.params.scenes.items() if k != "per_clip"}
    summary = build_windows(
        pd.read_parquet(snakemake.input.retarget), pd.read_parquet(snakemake.input.subjects), snakemake.input.humanoids,
        snakemake.output.windows, WindowSettings.from_config(snakemake.params.risk), SceneSettings.from_config(scenes),
        SafetyLimits.from_config(snakemake.params.safety), snakemake.params.seed, threads=snakemake.threads,
    )
    write_json(snakemake.output.summary, summary)
