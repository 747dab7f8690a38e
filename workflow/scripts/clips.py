"""Rule clips: BABEL selection, 30 Hz resampling, segmentation, SMPL joints."""
from pathlib import Path

from ergorl.data.clips import ClipSettings, build_clips
from ergorl.jobs import workflow_job

with workflow_job(snakemake.log[0], snakemake.threads):
    build_clips(
        amass_root=snakemake.input.amass,
        babel_dir=snakemake.params.babel_dir,
        smpl_dir=snakemake.params.smpl_dir,
        out_dir=Path(snakemake.output.index).parent,
        categories_spec=snakemake.params.categories,
        settings=ClipSettings(**snakemake.params.clips),
        splits=tuple(snakemake.params.splits),
    )
