"""Rule subjects: the per-subject descriptor table."""
import pandas as pd

from ergorl.body.subjects import build_subject_table
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads) as log:
    table = build_subject_table(
        pd.read_parquet(snakemake.input.index), snakemake.params.smpl_dir, snakemake.input.overrides or None
    )
    table.to_parquet(snakemake.output.table, index=False)
    table.drop(columns=["betas"]).to_csv(snakemake.output.tsv, sep="\t", index=False, float_format="%.4f")
    log.info("%d subjects: stature %.2f-%.2f m, mass %.1f-%.1f kg", len(table), table.stature_m.min(),
             table.stature_m.max(), table.mass_kg.min(), table.mass_kg.max())
