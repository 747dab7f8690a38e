"""Rule humanoids: one MJCF per subject, and their index (in the same folder)."""
import pandas as pd

from ergorl.jobs import workflow_job
from ergorl.sim.humanoid import write_humanoids

with workflow_job(snakemake.log[0], snakemake.threads) as log:
    index = write_humanoids(pd.read_parquet(snakemake.input.subjects), snakemake.output.models,
                            **snakemake.params.humanoid)
    index.to_csv(f"{snakemake.output.models}/index.tsv", sep="\t", index=False)
    log.info("%d humanoids, %.1f-%.1f kg", len(index), index.mass_kg.min(), index.mass_kg.max())
