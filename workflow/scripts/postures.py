"""Rule postures: Figure 2 and the SMPL-vs-humanoid check image."""
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (Mesa EGL, no GPU needed)

import pandas as pd  # noqa: E402

from ergorl.jobs import workflow_job  # noqa: E402
from ergorl.report.postures import write_posture_figures  # noqa: E402

with workflow_job(snakemake.log[0], snakemake.threads):
    write_posture_figures(pd.read_parquet(snakemake.input.retarget), snakemake.input.humanoids,
                          snakemake.output.postures, snakemake.output.check)
