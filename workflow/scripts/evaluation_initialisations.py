"""Rule evaluation_initialisations: the fixed evaluation episodes of every seed and split."""
import pandas as pd

from ergorl.evaluation.initialisations import InitialisationSettings, draw_initialisations
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads) as log:
    evaluation = snakemake.params.evaluation
    settings = InitialisationSettings(int(evaluation["episodes_per_seed"]), tuple(evaluation["splits"]),
                                      int(evaluation["scene_pool"]), new_workers=bool(snakemake.params.new_workers))
    table = draw_initialisations(pd.read_parquet(snakemake.input.retarget), settings, snakemake.params.seeds,
                                 int(snakemake.params.seed))
    table.to_parquet(snakemake.output.table, index=False)
    log.info("%d initialisations: %s", len(table), table.groupby(["split", "category"]).size().to_dict())
