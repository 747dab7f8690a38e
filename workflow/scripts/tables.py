"""Rule tables: Tables 1-3, per-category and termination tables and the paper comparison."""
import json
from pathlib import Path

import pandas as pd

from ergorl.evaluation.tables import write_tables
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads) as log:
    summaries = [json.loads(Path(p).read_text()) for p in snakemake.input.summaries]
    episodes = pd.concat([pd.read_parquet(p).assign(method=s["method"], seed=s["seed"], split=s["split"])
                          for p, s in zip(snakemake.input.episodes, summaries)], ignore_index=True)
    out_dir = Path(snakemake.output[0]).parent
    for path in write_tables(summaries, episodes, snakemake.params.evaluation, out_dir):
        log.info("wrote %s", path)
