# Tiny configuration for tests and CI: same pipeline, minutes on 2 cores.
seed: 0
embedded:
  n_subjects: 3
  distractors_per_subject: 1
  duration_s: [9.0, 10.0]
  source_fps: [120.0, 59.94, 100.0]
  smplx_fraction: 0.4
  val_fraction: 0.25
clips:
  stride_frames: 120
rto:
  episodes_per_clip: 2
risk:
  windows:
    episodes_per_clip: 8
  teacher:
    epochs: 40
    diffusion_steps: 50
    target_samples: 8        # the paper's S (the default's 32 only sharpens rho; tests need the wiring, not the precision)
  student:
    epochs: 60
  eval:
    teacher_samples: 32
    timing_repeats: 5
static_optimisation:
  keyframe_stride: 60        # 5 keyframes per clip (tests need the wiring, not the optimum)
  rounds: 2
  samples: 8
rl:
  seeds: 2
  train:
    total_timesteps: 1536
    n_envs: 4
    n_steps: 128
    batch_size: 128
    n_epochs: 2
    net_arch: [32, 32]
    checkpoint_every: 1
prior:
  hidden: 128
  cond_hidden: 128
  diffusion_steps: 50
  epochs: 40
  pair_stride: 1
  head:
    hidden: 64
    histories: 1000
    samples: 8
    epochs: 10
  eval:
    samples: 16
    max_pairs: 600
    figure_clips: 2
    figure_steps: 10
evaluation:
  episodes_per_seed: 4
  splits: [val]             # the train split's tables: tests/test_evaluation.py (keeps the suite short)
  teacher_stride: 16
  parallel_envs: 4
