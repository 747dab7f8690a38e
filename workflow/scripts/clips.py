"""Rule clips: BABEL selection, 30 Hz resampling, segmentation, SMPL joints."""
from ergorl.data.clips import ClipSettings, build_clips
from ergorl.data.workers import HeldoutWorkers
from ergorl.outputs import PerClipOutputs
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads):
    build_clips(
        amass_root=snakemake.params.amass_root,
        babel_dir=snakemake.params.babel_dir,
        smpl_dir=snakemake.params.smpl_dir,
        outputs=PerClipOutputs(index=snakemake.output.index, skipped=snakemake.output.skipped,
                            data_dir=snakemake.output.data),
        categories_spec=snakemake.params.categories,
        demo_loads_tsv=snakemake.params.demo_loads or None,
        settings=ClipSettings(**snakemake.params.clips),
        splits=tuple(snakemake.params.splits),
        heldout=HeldoutWorkers.from_config(snakemake.params.heldout),
        seed=int(snakemake.params.seed),
    )
