"""Rule embedded_dataset: generate the AMASS/BABEL stand-in dataset."""
from ergorl.embedded.dataset import EmbeddedSettings, write_embedded_dataset
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads):
    write_embedded_dataset(
        amass_root=snakemake.output.amass,
        babel_dir=snakemake.params.babel_dir,
        overrides_tsv=snakemake.output.overrides,
        manifest_tsv=snakemake.output.manifest,
        demo_loads_tsv=snakemake.output.demo_loads,
        smpl_dir=snakemake.params.smpl_dir,
        settings=EmbeddedSettings.from_config(snakemake.params.embedded),
        seed=snakemake.params.seed,
    )
