# Paper-scale budgets for a cluster or a GPU machine, on top of config/config.yaml:
#   snakemake --cores 16 all --configfile config/config.yaml config/paper.yaml [--profile profiles/slurm]
# (later config files override earlier ones key by key). The study design (methods, seeds,
# curriculum, reward, env) stays the default's; only the budgets grow.
prior:
  epochs: 100                # 5x the default's 20 (about 10 min on one core)
  pair_stride: 1             # every pair
  head:
    histories: 50000
rl:
  train:
    total_timesteps: 5000000 # per method x seed: about 55 min per job at the measured 1500 env steps/s per core
    n_envs: 32               # 32 x 256 = 8192 env steps per update, as the default's recipe (the paper: 4096)
    n_steps: 256
evaluation:
  teacher_stride: 1          # every window (8x the teacher time of the default's 8): exact high-risk episode rates
