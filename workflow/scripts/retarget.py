"""Rule retarget: constrained IK of every clip onto its subject's humanoid."""
import pandas as pd

from ergorl.jobs import workflow_job
from ergorl.outputs import PerClipOutputs
from ergorl.sim.references import retarget_clips

with workflow_job(snakemake.log[0], snakemake.threads):
    retarget_clips(
        clip_index=pd.read_parquet(snakemake.input.clips),
        subjects=pd.read_parquet(snakemake.input.subjects),
        humanoid_dir=snakemake.input.humanoids,
        outputs=PerClipOutputs(index=snakemake.output.index, skipped=snakemake.output.skipped,
                                data_dir=snakemake.output.data),
        threads=snakemake.threads,
    )
