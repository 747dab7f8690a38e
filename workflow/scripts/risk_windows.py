"""Rule risk_windows: the risk-window dataset from physics rollouts of the references."""
import pandas as pd

from ergorl.jobs import workflow_job
from ergorl.risk.features import FeatureSpec
from ergorl.risk.training import write_json
from ergorl.risk.windows import WindowSettings, build_windows
from ergorl.sim.safety import SafetyLimits
from ergorl.sim.scenes import SceneSettings

with workflow_job(snakemake.log[0], snakemake.threads):
    summary = build_windows(
        retarget_index=pd.read_parquet(snakemake.input.retarget),
        subjects=pd.read_parquet(snakemake.input.subjects),
        humanoid_dir=snakemake.input.humanoids,
        out_path=snakemake.output.windows,
        settings=WindowSettings.from_config(snakemake.params.risk),
        spec=FeatureSpec.from_config({"risk": snakemake.params.risk, "safety": snakemake.params.safety}),
        scene_settings=SceneSettings.from_config(snakemake.params.scenes),
        limits=SafetyLimits.from_config(snakemake.params.safety),
        seed=snakemake.params.seed,
        threads=snakemake.threads,
    )
    write_json(snakemake.output.summary, summary)
