# ErgoRL workflow configuration: the embedded default.
# Every key is documented in config/README.md and validated against
# workflow/schemas/config.schema.yaml (missing keys take the schema's defaults).

seed: 0                      # master seed; every stochastic step derives its seed from it

data:
  amass_root: null           # folder holding the AMASS tree; null = embedded stand-in (results/data/amass)
  babel_dir: null            # folder holding BABEL train.json / val.json; null = embedded stand-in
  demo_loads_tsv: null       # TSV feat_p -> demo_load_kg (load carried in each recording); null = none (embedded: generated)
  splits: [train, val]       # BABEL files to read

body_model:
  smpl_dir: null             # folder holding SMPL_NEUTRAL.pkl (+ MALE/FEMALE); null = embedded stand-in

embedded:                    # the generated stand-in dataset (used only where the paths above are null)
  n_subjects: 12
  activities:                # sequences per subject of each activity (category in brackets)
    stoop_pick: 1            # stoop pick-up and put-down at floor level [stoop_bend]
    twist_lift: 1            # pick up beside the feet, put down on the other side, twisting [stoop_bend]
    squat_pick: 1            # squat pick-up [crouch]
    floor_work: 1            # crouch and work at floor level, reaching forward [crouch]
    forward_reach: 1         # reach forward and down, hold, return [reach]
    overhead_work: 1         # hands above the head, neck extended [overhead]
    walk_turn: 1             # carry the load along a corridor with a turn [turning_locomotion]
    crouch_walk: 0           # walk crouched under a low ceiling [crouch]
  distractors_per_subject: 1 # sequences of non-selected actions (wave, jump, sit down)
  duration_s: [14.0, 20.0]   # min/max sequence length
  source_fps: [120.0, 100.0, 60.0, 59.94, 250.0]
  smplx_fraction: 0.35       # share of sequences written as SMPL-X N *_stageii.npz
  val_fraction: 0.2          # share of sequences in BABEL val.json
  demo_load_kg: [8.0, 20.0]  # load each task demonstration carries at the hands (counterbalanced)

clips:
  clip_frames: 240           # 8 s at 30 Hz (the episode horizon)
  stride_frames: 60          # window start every 2 s
  min_coverage: 0.5          # fraction of a window's frames its category's labels must cover

selection:
  categories:
    stoop_bend:
      act_cat: [bend, lean, bow, touch ground, take/pick something up, lift something]
      labels: [stoop, bend over, pick up]
    crouch:
      act_cat: [crouch, squat, kneel]
      labels: [crouch, squat]
    reach:                   # BABEL has no 'reach' act_cat: match label text
      act_cat: []
      labels: [reach]
    overhead:
      act_cat: []
      labels: [overhead, above head, raise arms]
    turning_locomotion:
      act_cat: [walk, turn, step]
      labels: [walk, turn]
      must_include:          # a window must contain a turn
        act_cat: [turn]
        labels: [turn]

subjects:
  overrides_tsv: null        # TSV of per-subject descriptor overrides; null = none (embedded: generated)

humanoid:                    # per-subject MuJoCo bodies (PD gains fixed across methods)
  gains: ase                 # base gain set: ase (stands) | isaacgymenvs (falls on zero targets)
  stiffness: 3.0             # x kp and armature of the base set (see README, "Gains")
  damping: 1.0               # x kd of the base set (joint damping is not torque-clamped)
  armature_floor: 2.0        # armature >= this x kp h^2: keeps the explicit PD servo stable at 1/120 s (0 = off)
  damping_in_drive: 1.0      # share of kd inside the torque-clamped drive (actuator kv); the rest is passive joint damping
  balance_feedback:          # walking feedback on the joint targets, before every method's residual (README, "Balance feedback")
    enabled: false           # off: today's open-loop tracking bit for bit (on did not make the walks execute, see README)

scenes:                      # construction-like layouts built around each reference clip
  payload_mode: demo         # demo: the clip's demo_load_kg x payload_jitter | range: uniform in payload_kg
  payload_jitter: [0.8, 1.2] # payload_mode demo: factor on the demonstration's load
  payload_kg: [8.0, 20.0]    # payload_mode range: virtual payload at the hands (constant downward force)
  corridor_width_m: [1.0, 1.6]
  turn_jitter_deg: 5.0       # random change of the corridor's second leg
  ceiling_margin_m: [0.05, 0.15]   # ceiling above the demonstration's peak head height
  goal_radius_m: [0.10, 0.20]
  goal_jitter_m: 0.05

safety:                      # hard terminations
  joint_limit_tolerance_rad: 0.05
  lumbar_limit_n: 6400.0     # L5/S1 compression limit (NIOSH maximum permissible limit)
  lumbar_action_limit_n: 3400.0   # action limit: logged, not a termination
  fall_pelvis_height_m: 0.45
  fall_head_height_m: 0.6
  com_outside_grace_s: 0.5   # COM may leave the support polygon this long (e.g. a step)
  support_lost_grace_s: 0.5  # no foot on the floor for longer than this = support lost
  support_buffer_m: 0.01

rto:                         # the reference-tracking baseline (zero residual), rule reference_rollouts
  episodes_per_clip: 3       # randomised scenes (episodes) per clip

risk:                        # rule-based risk, diffusion teacher, calibration, student (README, "Risk")
  window_frames: 32          # H: control steps per window (the policy's history length)
  tail_threshold: 0.8        # u_hi: tail event u >= 0.8 on the calibrated scale (REBA ~12.2)
  coupling: 1                # REBA coupling of the virtual payload: 1 = fair (no handle)
  split_by: clip             # validation windows: clip (the BABEL split) | subject (held-out workers)
  val_subject_fraction: 0.25 # with split_by: subject, the share of subjects held out
  rule: fused               # rule risk: fused (graded REBA + lumbar + strength terms) | reba_steps (the previous rule)
  fused:                     # README, "The fused risk"
    lumbar_weight: 2.0       # w_L: points at the worker's Dortmund L5/S1 limit, (F_c / F_lim)^2 scaled
    strength_weight: 2.0     # w_S: points with every joint at 100 % of the worker's strength, mean of min(M / S, 2)^2 scaled
  windows:                   # physics rollouts the windows come from
    episodes_per_clip: 24    # episodes per clip, each from a random reference frame
    episode_steps: 48        # control steps per episode
    stride: 8                # a window ends every 8 steps (from step H - 1)
    residual_scale_rad: 0.25 # random smooth joint residual: amplitude U(0, 1) x this, clipped at 2x
    residual_knot_s: 0.25    # spline knot spacing of the residual
  teacher:                   # conditional DDPM over the scalar risk
    hidden: 128
    layers: 3
    diffusion_steps: 100
    sampler: ddpm            # ddpm (ancestral, every step) | ddim (deterministic, ddim_steps)
    ddim_steps: 20
    label_noise_reba: 1.0    # rater variability added to the rule targets (REBA points, SD)
    epochs: 200
    batch_size: 256
    lr: 0.001
    weight_decay: 0.0001
    target_samples: 32       # S: samples per window for the distillation targets (mu, rho); 8 gave MAE(rho) 0.068 with the fused risk
    calibration: quantile    # quantile (raw samples onto noisy labels: keeps the spread) | isotonic
    calibration_knots: 64
  student:                   # MLP (mu_hat, rho_hat), MSE on the teacher's targets
    hidden: 64
    layers: 2
    epochs: 300
    batch_size: 256
    lr: 0.002
    weight_decay: 0.00001
  eval:
    teacher_samples: 64      # samples per held-out window for the teacher's own (mu, rho)
    timing_repeats: 20

prior:                       # motion diffusion prior: next joint target | 32 realised frames (README, "Motion prior")
  hidden: 256                # denoiser MLP width
  layers: 3
  cond_hidden: 256           # history encoder width
  diffusion_steps: 100       # DDPM training steps (cosine schedule)
  ddim_steps: 10             # deterministic DDIM steps when sampling
  epochs: 20
  batch_size: 512
  lr: 0.001
  weight_decay: 0.0001
  rto_episodes: true         # also train on the RTO episodes' realised histories (off-reference, tracking lag)
  pair_stride: 2             # keep every 2nd (history, target) pair (neighbours are near-duplicates)
  augment:                   # drawn afresh per minibatch
    offset_rad: 0.05         # constant joint offset on history and target
    jitter_rad: 0.005        # per-frame jitter on the history only
  head:                      # Gaussian head distilled from diffusion samples (what PPO's KL uses)
    hidden: 256
    layers: 2
    histories: 10000         # training histories distilled
    samples: 16              # K DDIM samples per history
    epochs: 30
    sigma_floor_rad: 0.003   # std floor of the head's Gaussian
  eval:
    samples: 32              # DDIM samples per held-out pair
    max_pairs: 4000          # held-out pairs evaluated (a seeded subset)
    figure_clips: 3
    figure_steps: 30         # frames of each autoregressive continuation
    figure_start: 60

static_optimisation:         # SO: lower-risk static postures per clip, the SO row and the warm start (README, "Static optimisation")
  enabled: true
  keyframe_stride: 16        # frames between optimised keyframes (0.53 s); PCHIP in between
  rounds: 4                  # search rounds per keyframe, from the previous keyframe's solution
  samples: 24                # Gaussian candidates per round
  spread: 0.5                # first round's step SD, x each hinge's bound
  shrink: 0.6                # spread factor per round
  smoothness_weight: 0.5     # risk points per mean squared (change / bound) between keyframes
  bound_scale: 1.0           # search box: this x rl.env.residual_bound_rad (<= 1 for the warm start)
  hand_tolerance_m: 0.05     # hands within this of the reference's (the arms re-solved to hold the load)
  balance_margin_m: 0.03     # centre of gravity this far inside the support (or the reference's margin if less)
  categories: [stoop_bend, crouch, reach, overhead]   # others get zero offsets (SO = RTO there)
  joint_groups: [abdomen, neck, shoulder, elbow]      # searched; legs keep the reference (README: leg offsets tip the body)

rl:                          # the correction environment and the trained methods (README, "RL environment")
  env:
    residual_bound_rad:      # bound_j of a = bound_j * tanh(u), per joint group (rad)
      abdomen: 0.15
      neck: 0.15
      shoulder: 0.2
      elbow: 0.2
      hip: 0.15
      knee: 0.2
      ankle: 0.1
    snippet_offsets: [1, 2, 4, 8]   # reference frames ahead in the observation's snippet
    phase_tokens: 8          # one-hot slots of the stage token
    action_clip: 3.0         # PPO acts on u in [-3, 3] (tanh(3) = 0.995)
    residual_filter: 0.8     # applied residual = f * previous + (1 - f) * new (0 = off; README, "Learnability")
    max_start_frame: 0       # training episodes start at a frame uniform in 0..this
    obs_clip: 10.0           # normalised observations clipped to +-this
    split: train             # clips of training episodes
  reward:                    # each term normalised to [-1, 0]: exp(-(error / scale)^2) - 1
    terminal_penalty: 100.0  # P_term, once on a safety termination
    joint_pose_rad: 0.15
    key_body_m: 0.10
    root_m: 0.10
    goal_m: 0.10
    action_rate_rad: 0.02
    joint_accel_rad_s2: 60.0
    foot_slip_m_s: 0.10
    com_margin_m: 0.03
    task_parts: {pose: 1.0, key_bodies: 1.0, root: 1.0, goal: 1.0}
    physics_parts: {slip: 1.0, balance: 1.0}   # balance: the COM margin below com_margin_m (README, "The gate")
    risk_centre: 0.0         # c of R_risk = clip((c - (mu + alpha rho)) / s, +-(1 + alpha)); c = 0, s = 1: the paper's -(mu + alpha rho)
    risk_scale: 1.0          # s (README, "A risk signal the return can see")
  curriculum:                # w_k(t), piecewise linear in the global timestep
    - {step: 0, task: 0.6, smooth: 0.2, energy: 0.1, physics: 0.1, risk: 0.0}
    - {step: 50000, task: 0.6, smooth: 0.2, energy: 0.1, physics: 0.1, risk: 0.0}
    - {step: 150000, task: 0.4, smooth: 0.1, energy: 0.05, physics: 0.05, risk: 0.2}
  methods:                   # every trained method is one entry of switches (kl_beta: weight of the prior KL)
    spo: {risk: false, alpha_tail: 0.0, kl_beta: 0.02}             # no risk term
    ppo: {risk: true, alpha_tail: 0.0, kl_beta: 0.02}              # mean risk only
    proposed: {risk: true, alpha_tail: 1.0, kl_beta: 0.02}         # mean + tail
    no_subject: {risk: true, alpha_tail: 1.0, subject: false, kl_beta: 0.02}  # proposed without subject descriptors
  seeds: 5                   # training seeds per method
  train:                     # rule train_policy (PriorKLPPO; the paper's hyperparameters except where noted)
    total_timesteps: 300000  # per method x seed; 3-3.6 min per job with two at once on 2 cores (measured: 181-216 s)
    n_envs: 16
    n_steps: 512             # 16 x 512 = 8192 env steps per update (the paper: 4096; README, "The gate")
    batch_size: 256
    n_epochs: 10
    learning_rate: 0.0001    # the paper: 3e-4 (README, "The gate")
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    target_kl: 0.01          # early stop of an update's epochs (null = off)
    log_std_init: -1.0       # initial exploration: u std 0.37 (about 0.06 rad of residual, a third of it after the filter)
    net_arch: [256, 256]     # actor and critic MLPs after the history encoder
    frame_features: 8        # history encoder: features per history frame
    prior: product           # KL target: product (motion prior x demonstration) | diffusion (the motion prior alone) | demonstration (N(0, prior_std^2))
    prior_std: 0.37          # std of the demonstration prior (= the initial exploration std)
    prior_u_std_floor: 0.05  # std floor of the diffusion prior in u
    prior_samples: 16        # draws of the head's Gaussian pushed into u per step (antithetic)
    warm_start: none         # none | so: behaviour cloning of the static optimisation before PPO (README, "Warm start")
    bc:                      # the warm start's budget
      steps: 16384           # env steps of SO played (all envs together)
      epochs: 20             # passes over the (observation, u) pairs
      batch_size: 256
      learning_rate: 0.001
    checkpoint_every: 5      # rollouts between checkpoints

evaluation:                  # rules evaluation_initialisations, evaluate_policy, tables (README, "Evaluation")
  episodes_per_seed: 40      # randomised initialisations per seed and split (the same 40 for every method of a seed)
  splits: [val, train]       # val: held-out clips (Tables 1-3); train: the training clips, reported separately
  scene_pool: 1000           # scene indices drawn from 0..pool-1 (layout, goal jitter and payload of that clip)
  teacher_samples: 64        # S teacher samples per scored window (>= 64)
  teacher_stride: 8          # score every 8th window (and the last); 1 = every window
  parallel_envs: 20          # episodes stepped in lockstep per job
  high_risk_rho: 0.5         # an episode is high-risk if any window has teacher rho >= this
  deviation_scale_m: 0.10    # key-body deviation that counts as a fully failed step
  path_scale_m: 0.5          # locomotion goal error that counts as fully failed
  goal_tolerance_m: 0.05     # task objective: a hand within this beyond the target region's radius
  path_tolerance_m: 0.5      # task objective (locomotion): final pelvis within this of the demonstration's end
  heldout_subjects: auto     # new workers, held out of every training stage and evaluated as split new_workers (Table 4):
                             # auto (a seeded heldout_fraction of the workers) | a list of subject ids | [] = none
  heldout_fraction: 0.25     # heldout_subjects auto: the share of the workers held out (at least one, never all)
  tables:                    # which methods (and RTO) each of the paper's tables has, in column order
    table1: [rto, so, spo, ppo, proposed]
    table2: [spo, ppo, proposed]
    table3: [no_subject, proposed]
  labels: {rto: RTO, so: SO, spo: SPO, ppo: PPO, proposed: Proposed, no_subject: W/o Subject}
  example: {method: proposed, seed: 0}   # the before/after figure and risk timeline
