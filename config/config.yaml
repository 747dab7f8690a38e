# ErgoRL workflow configuration: the embedded default.
# Every key is documented in config/README.md and validated against
# workflow/schemas/config.schema.yaml (missing keys take the schema's defaults).

seed: 0                      # master seed; every stochastic step derives its seed from it

data:
  amass_root: null           # folder holding the AMASS tree; null = embedded stand-in (results/data/amass)
  babel_dir: null            # folder holding BABEL train.json / val.json; null = embedded stand-in
  splits: [train, val]       # BABEL files to read

body_model:
  smpl_dir: null             # folder holding SMPL_NEUTRAL.pkl (+ MALE/FEMALE); null = embedded stand-in

embedded:                    # the generated stand-in dataset (used only where the paths above are null)
  n_subjects: 12
  sequences_per_activity: 1  # per subject and activity
  distractors_per_subject: 1 # sequences of non-selected actions (wave, jump, sit down)
  duration_s: [14.0, 20.0]   # min/max sequence length
  source_fps: [120.0, 100.0, 60.0, 59.94, 250.0]
  smplx_fraction: 0.35       # share of sequences written as SMPL-X N *_stageii.npz
  val_fraction: 0.2          # share of sequences in BABEL val.json

clips:
  fps: 30.0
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
