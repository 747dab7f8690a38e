"""Rule embedded_smpl: write the stand-in SMPL model pickles."""
from ergorl.embedded.smpl_standin import write_smpl_standin
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads):
    write_smpl_standin(snakemake.params.smpl_dir, genders=snakemake.params.genders, seed=snakemake.params.seed)
