# SLURM profile: every job of the workflow becomes one SLURM job, submitted by Snakemake's own
# executor (snakemake-executor-plugin-slurm, pinned in requirements.lock):
#
#   snakemake --profile profiles/slurm --workflow-profile none all --configfile <your config>
#
# `--workflow-profile none`: otherwise Snakemake also loads the local profile profiles/default, whose
# settings win over this one's key by key; its `cores: 2` would cap every job's threads at 2.
# Site settings can live in a second profile given after this one (`--profile profiles/slurm
# --profile ~/my-site`): the later profile replaces whole top-level keys (copy all default-resources).
# Run it on the cluster's login (submit) node, from the checkout, in the venv (`make setup`); the
# jobs inherit that environment (sbatch --export=ALL: PATH, PYTHONPATH, MUJOCO_GL...) and need the
# checkout, results/ and .snakemake/ on a file system the compute nodes share.
#
# How a rule's declaration becomes sbatch options (no cluster names inside workflow/rules/*.smk):
#   threads: N             -> --cpus-per-task=N  (a `cpus_per_task` resource, set below, wins)
#   resources: mem_mb      -> --mem <MB>          (mem_mb_per_cpu -> --mem-per-cpu)
#   resources: runtime     -> --time <minutes>   (measured from each rule's benchmark file, 3x margin)
#   slurm_partition        -> -p,  slurm_account -> -A,  qos -> --qos,  constraint -> -C
#   slurm_extra            -> copied verbatim, e.g. "'--gres=gpu:1'" or "'--mail-type=FAIL'"
# A rule's own resources win over default-resources; `set-resources` (below) wins over both.
executor: slurm
jobs: 100                 # SLURM jobs queued or running at once
latency-wait: 60          # seconds an output may take to appear on the shared file system
retries: 2                # a failed, cancelled (scancel), timed-out or out-of-memory job is resubmitted
rerun-incomplete: true    # after a killed Snakemake, half-written outputs are redone, never reused
keep-going: true          # a job that failed all its retries stops only what depends on it
printshellcmds: true
show-failed-logs: true    # a failed job's rule log in Snakemake's output
max-status-checks-per-second: 1
slurm-requeue: true       # sbatch --requeue: SLURM itself requeues a preempted or node-failed job
# Job states from squeue, not sacct: the plugin (2.8.0) compares sacct's state literally, and sacct
# reports a job killed by scancel as "CANCELLED by <uid>", not "CANCELLED": Snakemake would wait for it
# forever instead of resubmitting it. squeue says "CANCELLED". It sees a finished job for MinJobAge
# (slurm.conf, 300 s by default) and the plugin polls at least every 180 s; where MinJobAge is under
# 120 s the plugin goes back to sacct by itself (and warns).
slurm-status-command: squeue
# slurm-logdir: .snakemake/slurm_logs   # SLURM's own job logs (kept for failed jobs only)
# slurm-qos: normal                     # one QOS for every job (or `qos` as a resource, per rule)

default-resources:
  # --- set these for your site ------------------------------------------------------------------
  slurm_partition: ""     # "" = the cluster's default partition; e.g. "cpu", "compute"
  slurm_account: ""       # "" = guessed from your recent jobs (sacct), none if there are none
  # qos: "normal"
  # constraint: "intel"
  # --- defaults for rules that declare less (every rule here declares mem_mb and runtime) ----------
  mem_mb: 2000
  runtime: 30             # minutes

# Per-rule overrides. Paper-scale configs run longer than the embedded default the rules' runtimes
# were measured on: raise them here rather than in the rules, e.g.
# set-resources:
#   retarget:
#     runtime: 240
#   reference_rollouts:
#     runtime: 480
#     mem_mb: 16000
#
# GPU variant for the training jobs (untested here: this machine has no GPU). These lines only
# reserve the GPU; the risk teacher/student code trains on CPU today, so point them at the rules whose
# code selects CUDA (the RL training rule, when it lands). Results on a GPU are not bit-identical to CPU.
# set-resources:
#   train_teacher:
#     slurm_partition: "gpu"
#     slurm_extra: "'--gres=gpu:1'"     # or gpu: 1 (-> --gpus=1) and gpu_model: "a100"
#     cpus_per_task: 8                 # CPUs alongside the GPU (threads stays the rule's own)
#     mem_mb: 32000
#   distill_student:
#     slurm_partition: "gpu"
#     slurm_extra: "'--gres=gpu:1'"
