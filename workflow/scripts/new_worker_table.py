"""Rule new_worker_table: Table 4, every method on the held-out workers beside the seen workers' val split."""
import json
from pathlib import Path

from ergorl.evaluation.tables import write_new_worker_table
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads) as log:
    summaries = [json.loads(Path(p).read_text()) for p in snakemake.input.summaries]
    for path in write_new_worker_table(summaries, snakemake.params.evaluation, Path(snakemake.output.csv).with_suffix("")):
        log.info("wrote %s", path)
