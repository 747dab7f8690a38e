"""Rule retarget: constrained IK of every clip onto its subject's humanoid."""
from pathlib import Path

import pandas as pd

from ergorl.jobs import workflow_job
from ergorl.sim.references import retarget_clips

with workflow_job(snakemake.log[0], 1):
    retarget_clips(pd.read_parquet(snakemake.input.clips), pd.read_parquet(snakemake.input.subjects),
                   snakemake.input.humanoids, Path(snakemake.output.index).parent, threads=snakemake.threads)
