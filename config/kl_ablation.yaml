# The KL ablation of README "Training jobs": the proposed method without its prior KL, two seeds.
#   snakemake --cores 2 train_proposed_kl0 --configfile config/config.yaml config/kl_ablation.yaml
# (an extra entry of rl.methods; the other methods and their files are untouched).
rl:
  seeds: 2
  methods:
    proposed_kl0: {risk: true, alpha_tail: 1.0, kl_beta: 0.0}
