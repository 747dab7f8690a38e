"""Rule embedded_smpl: write the stand-in SMPL model pickles."""
from pathlib import Path

from ergorl.embedded.smpl_standin import write_smpl_standin
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads):
    out_dir = Path(snakemake.output.models[0]).parent
    genders = [Path(p).stem.split("_", 1)[1].lower() for p in snakemake.output.models]
    write_smpl_standin(out_dir, genders=genders, seed=snakemake.params.seed)
