# Local workflow profile (applied automatically: `snakemake --cores 2 all`).
# Cluster profiles live next to it (e.g. profiles/slurm) and are chosen with --workflow-profile.
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
keep-going: false
