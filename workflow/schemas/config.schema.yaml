$schema: "https://json-schema.org/draft/2020-12/schema"
description: ErgoRL workflow configuration (documented in config/README.md)
type: object
additionalProperties: false
definitions:
  range:
    type: array
    items: {type: number, minimum: 0}
    minItems: 2
    maxItems: 2
  matcher:
    type: object
    additionalProperties: false
    properties:
      act_cat: {type: array, items: {type: string}, default: []}
      labels: {type: array, items: {type: string}, default: []}
properties:
  seed: {type: integer, minimum: 0, default: 0}
  data:
    type: object
    additionalProperties: false
    default: {}
    properties:
      amass_root: {type: ["string", "null"], default: null}
      babel_dir: {type: ["string", "null"], default: null}
      demo_loads_tsv: {type: ["string", "null"], default: null}
      splits:
        type: array
        items: {enum: [train, val]}
        minItems: 1
        default: [train, val]
  body_model:
    type: object
    additionalProperties: false
    default: {}
    properties:
      smpl_dir: {type: ["string", "null"], default: null}
  embedded:
    type: object
    additionalProperties: false
    default: {}
    properties:
      n_subjects: {type: integer, minimum: 1, default: 12}
      activities:
        type: object
        additionalProperties: false
        default: {stoop_pick: 1, twist_lift: 1, squat_pick: 1, floor_work: 1, forward_reach: 1, overhead_work: 1,
                  walk_turn: 1, crouch_walk: 0}
        properties:
          stoop_pick: {type: integer, minimum: 0, default: 1}
          twist_lift: {type: integer, minimum: 0, default: 1}
          squat_pick: {type: integer, minimum: 0, default: 1}
          floor_work: {type: integer, minimum: 0, default: 1}
          forward_reach: {type: integer, minimum: 0, default: 1}
          overhead_work: {type: integer, minimum: 0, default: 1}
          walk_turn: {type: integer, minimum: 0, default: 1}
          crouch_walk: {type: integer, minimum: 0, default: 0}
      distractors_per_subject: {type: integer, minimum: 0, default: 1}
      duration_s:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [14.0, 20.0]
      source_fps:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 1
        default: [120.0, 100.0, 60.0, 59.94, 250.0]
      smplx_fraction: {type: number, minimum: 0, maximum: 1, default: 0.35}
      val_fraction: {type: number, minimum: 0, maximum: 1, default: 0.2}
      demo_load_kg: {$ref: "#/definitions/range", default: [8.0, 20.0]}
  clips:
    type: object
    additionalProperties: false
    default: {}
    properties:
      clip_frames: {type: integer, minimum: 2, default: 240}
      stride_frames: {type: integer, minimum: 1, default: 60}
      min_coverage: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.5}
  selection:
    type: object
    additionalProperties: false
    default: {}
    properties:
      categories:
        type: object
        minProperties: 1
        additionalProperties:
          type: object
          additionalProperties: false
          properties:
            act_cat: {type: array, items: {type: string}, default: []}
            labels: {type: array, items: {type: string}, default: []}
            must_include: {$ref: "#/definitions/matcher"}
  subjects:
    type: object
    additionalProperties: false
    default: {}
    properties:
      overrides_tsv: {type: ["string", "null"], default: null}
  humanoid:
    type: object
    additionalProperties: false
    default: {}
    properties:
      gains: {enum: [ase, isaacgymenvs], default: ase}
      stiffness: {type: number, exclusiveMinimum: 0, default: 3.0}
      damping: {type: number, exclusiveMinimum: 0, default: 1.0}
      armature_floor: {type: number, minimum: 0, default: 2.0}
      damping_in_drive: {type: number, minimum: 0, maximum: 1, default: 1.0}
  scenes:
    type: object
    additionalProperties: false
    default: {}
    properties:
      payload_mode: {enum: [demo, range], default: demo}
      payload_jitter: {$ref: "#/definitions/range", default: [0.8, 1.2]}
      payload_kg: {$ref: "#/definitions/range", default: [8.0, 20.0]}
      corridor_width_m: {$ref: "#/definitions/range", default: [1.0, 1.6]}
      turn_jitter_deg: {type: number, minimum: 0, default: 5.0}
      ceiling_margin_m: {$ref: "#/definitions/range", default: [0.05, 0.15]}
      goal_radius_m: {$ref: "#/definitions/range", default: [0.10, 0.20]}
      goal_jitter_m: {type: number, minimum: 0, default: 0.05}
  safety:
    type: object
    additionalProperties: false
    default: {}
    properties:
      joint_limit_tolerance_rad: {type: number, minimum: 0, default: 0.05}
      lumbar_limit_n: {type: number, exclusiveMinimum: 0, default: 6400.0}
      lumbar_action_limit_n: {type: number, exclusiveMinimum: 0, default: 3400.0}
      fall_pelvis_height_m: {type: number, minimum: 0, default: 0.45}
      fall_head_height_m: {type: number, minimum: 0, default: 0.6}
      com_outside_grace_s: {type: number, minimum: 0, default: 0.5}
      support_lost_grace_s: {type: number, minimum: 0, default: 0.5}
      support_buffer_m: {type: number, minimum: 0, default: 0.01}
  rto:
    type: object
    additionalProperties: false
    default: {}
    properties:
      episodes_per_clip: {type: integer, minimum: 1, default: 3}
  risk:
    type: object
    additionalProperties: false
    default: {}
    properties:
      window_frames: {type: integer, minimum: 2, default: 32}
      tail_threshold: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.8}
      coupling: {type: integer, minimum: 0, maximum: 3, default: 1}
      split_by: {enum: [clip, subject], default: clip}
      val_subject_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.25}
      windows:
        type: object
        additionalProperties: false
        default: {}
        properties:
          episodes_per_clip: {type: integer, minimum: 1, default: 24}
          episode_steps: {type: integer, minimum: 2, default: 48}
          stride: {type: integer, minimum: 1, default: 8}
          residual_scale_rad: {type: number, minimum: 0, default: 0.25}
          residual_knot_s: {type: number, exclusiveMinimum: 0, default: 0.25}
      teacher:
        type: object
        additionalProperties: false
        default: {}
        properties:
          hidden: {type: integer, minimum: 1, default: 128}
          layers: {type: integer, minimum: 1, default: 3}
          diffusion_steps: {type: integer, minimum: 2, default: 100}
          sampler: {enum: [ddpm, ddim], default: ddpm}
          ddim_steps: {type: integer, minimum: 1, default: 20}
          label_noise_reba: {type: number, minimum: 0, default: 1.0}
          epochs: {type: integer, minimum: 1, default: 200}
          batch_size: {type: integer, minimum: 1, default: 256}
          lr: {type: number, exclusiveMinimum: 0, default: 0.001}
          weight_decay: {type: number, minimum: 0, default: 0.0001}
          target_samples: {type: integer, minimum: 1, default: 8}
          calibration: {enum: [quantile, isotonic], default: quantile}
          calibration_knots: {type: integer, minimum: 2, default: 64}
      student:
        type: object
        additionalProperties: false
        default: {}
        properties:
          hidden: {type: integer, minimum: 1, default: 64}
          layers: {type: integer, minimum: 1, default: 2}
          epochs: {type: integer, minimum: 1, default: 300}
          batch_size: {type: integer, minimum: 1, default: 256}
          lr: {type: number, exclusiveMinimum: 0, default: 0.002}
          weight_decay: {type: number, minimum: 0, default: 0.00001}
      eval:
        type: object
        additionalProperties: false
        default: {}
        properties:
          teacher_samples: {type: integer, minimum: 1, default: 64}
          timing_repeats: {type: integer, minimum: 1, default: 20}
required: [selection]
