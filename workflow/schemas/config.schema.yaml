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
      balance_feedback:
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled: {type: boolean, default: false}
          torso_gain: {type: number, default: 1.0}
          torso_rate_s: {type: number, minimum: 0, default: 0.05}
          yaw_gain: {type: number, default: 0.0}
          swing_world_frame: {type: number, minimum: 0, maximum: 1, default: 1.0}
          placement_cd: {type: number, default: 0.5}
          placement_cv: {type: number, default: 0.2}
          placement_cd_lateral: {type: number, default: 0.5}
          placement_cv_lateral: {type: number, default: 0.2}
          ankle_kd: {type: number, default: 1.0}
          ankle_kv: {type: number, default: 0.2}
          ankle_kd_lateral: {type: number, default: 1.0}
          ankle_kv_lateral: {type: number, default: 0.2}
          feedforward_torque: {type: number, minimum: 0, default: 0.0}
          feedforward_velocity: {type: number, minimum: 0, default: 0.0}
          max_correction_rad: {type: number, exclusiveMinimum: 0, default: 0.5}
          gait_window_s: {type: number, minimum: 0, default: 0.5}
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
      rule: {enum: [fused, reba_steps], default: fused}
      fused:
        type: object
        additionalProperties: false
        default: {}
        properties:
          lumbar_weight: {type: number, minimum: 0, default: 2.0}
          strength_weight: {type: number, minimum: 0, default: 2.0}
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
          target_samples: {type: integer, minimum: 1, default: 32}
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
  static_optimisation:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      keyframe_stride: {type: integer, minimum: 1, default: 16}
      rounds: {type: integer, minimum: 1, default: 4}
      samples: {type: integer, minimum: 1, default: 24}
      spread: {type: number, exclusiveMinimum: 0, default: 0.5}
      shrink: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.6}
      smoothness_weight: {type: number, minimum: 0, default: 0.5}
      bound_scale: {type: number, exclusiveMinimum: 0, default: 1.0}
      hand_tolerance_m: {type: number, exclusiveMinimum: 0, default: 0.05}
      balance_margin_m: {type: number, minimum: 0, default: 0.03}
      categories:
        type: array
        items: {type: string}
        default: [stoop_bend, crouch, reach, overhead]
      joint_groups:
        type: array
        items: {enum: [abdomen, neck, shoulder, elbow, hip, knee, ankle]}
        minItems: 1
        default: [abdomen, neck, shoulder, elbow]
  rl:
    type: object
    additionalProperties: false
    default: {}
    properties:
      env:
        type: object
        additionalProperties: false
        default: {}
        properties:
          residual_bound_rad:
            type: object
            additionalProperties: false
            default: {abdomen: 0.15, neck: 0.15, shoulder: 0.2, elbow: 0.2, hip: 0.15, knee: 0.2, ankle: 0.1}
            properties:
              abdomen: {type: number, exclusiveMinimum: 0, maximum: 1}
              neck: {type: number, exclusiveMinimum: 0, maximum: 1}
              shoulder: {type: number, exclusiveMinimum: 0, maximum: 1}
              elbow: {type: number, exclusiveMinimum: 0, maximum: 1}
              hip: {type: number, exclusiveMinimum: 0, maximum: 1}
              knee: {type: number, exclusiveMinimum: 0, maximum: 1}
              ankle: {type: number, exclusiveMinimum: 0, maximum: 1}
            required: [abdomen, neck, shoulder, elbow, hip, knee, ankle]
          snippet_offsets:
            type: array
            items: {type: integer, minimum: 1}
            minItems: 1
            default: [1, 2, 4, 8]
          phase_tokens: {type: integer, minimum: 1, default: 8}
          action_clip: {type: number, exclusiveMinimum: 0, default: 3.0}
          residual_filter: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.8}
          max_start_frame: {type: integer, minimum: 0, default: 0}
          obs_clip: {type: number, exclusiveMinimum: 0, default: 10.0}
          split: {enum: [train, val], default: train}
      reward:
        type: object
        additionalProperties: false
        default: {}
        properties:
          terminal_penalty: {type: number, minimum: 0, default: 100.0}
          joint_pose_rad: {type: number, exclusiveMinimum: 0, default: 0.15}
          key_body_m: {type: number, exclusiveMinimum: 0, default: 0.10}
          root_m: {type: number, exclusiveMinimum: 0, default: 0.10}
          goal_m: {type: number, exclusiveMinimum: 0, default: 0.10}
          action_rate_rad: {type: number, exclusiveMinimum: 0, default: 0.02}
          joint_accel_rad_s2: {type: number, exclusiveMinimum: 0, default: 60.0}
          foot_slip_m_s: {type: number, exclusiveMinimum: 0, default: 0.10}
          com_margin_m: {type: number, exclusiveMinimum: 0, default: 0.03}
          risk_centre: {type: number, minimum: 0, default: 0.0}
          risk_scale: {type: number, exclusiveMinimum: 0, default: 1.0}
          task_parts:
            type: object
            additionalProperties: false
            default: {pose: 1.0, key_bodies: 1.0, root: 1.0, goal: 1.0}
            properties:
              pose: {type: number, minimum: 0}
              key_bodies: {type: number, minimum: 0}
              root: {type: number, minimum: 0}
              goal: {type: number, minimum: 0}
            required: [pose, key_bodies, root, goal]
          physics_parts:
            type: object
            additionalProperties: false
            default: {slip: 1.0, balance: 1.0}
            properties:
              slip: {type: number, minimum: 0}
              balance: {type: number, minimum: 0}
            required: [slip, balance]
      curriculum:
        type: array
        minItems: 1
        default:
          - {step: 0, task: 0.6, smooth: 0.2, energy: 0.1, physics: 0.1, risk: 0.0}
          - {step: 50000, task: 0.6, smooth: 0.2, energy: 0.1, physics: 0.1, risk: 0.0}
          - {step: 150000, task: 0.4, smooth: 0.1, energy: 0.05, physics: 0.05, risk: 0.2}
        items:
          type: object
          additionalProperties: false
          required: [step]
          properties:
            step: {type: integer, minimum: 0}
            payload_scale: {type: number, minimum: 0}
            task: {type: number, minimum: 0}
            risk: {type: number, minimum: 0}
            smooth: {type: number, minimum: 0}
            energy: {type: number, minimum: 0}
            physics: {type: number, minimum: 0}
      methods:
        type: object
        minProperties: 1
        default:
          spo: {risk: false, alpha_tail: 0.0}
          ppo: {risk: true, alpha_tail: 0.0}
          proposed: {risk: true, alpha_tail: 1.0}
          no_subject: {risk: true, alpha_tail: 1.0, subject: false}
        additionalProperties:
          type: object
          additionalProperties: false
          properties:
            risk: {type: boolean, default: true}
            alpha_tail: {type: number, minimum: 0, default: 1.0}
            subject: {type: boolean, default: true}
            kl_beta: {type: number, minimum: 0, default: 0.02}
      seeds: {type: integer, minimum: 1, default: 5}
      train:
        type: object
        additionalProperties: false
        default: {}
        properties:
          total_timesteps: {type: integer, minimum: 1, default: 300000}
          n_envs: {type: integer, minimum: 1, default: 16}
          n_steps: {type: integer, minimum: 2, default: 512}
          batch_size: {type: integer, minimum: 2, default: 256}
          n_epochs: {type: integer, minimum: 1, default: 10}
          learning_rate: {type: number, exclusiveMinimum: 0, default: 0.0001}
          gamma: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.99}
          gae_lambda: {type: number, minimum: 0, maximum: 1, default: 0.95}
          clip_range: {type: number, exclusiveMinimum: 0, default: 0.2}
          target_kl: {type: ["number", "null"], exclusiveMinimum: 0, default: 0.01}
          log_std_init: {type: number, default: -1.0}
          net_arch: {type: array, items: {type: integer, minimum: 1}, minItems: 1, default: [256, 256]}
          frame_features: {type: integer, minimum: 1, default: 8}
          prior: {enum: [diffusion, product, demonstration], default: product}
          prior_std: {type: number, exclusiveMinimum: 0, default: 0.37}
          prior_u_std_floor: {type: number, exclusiveMinimum: 0, default: 0.05}
          prior_samples: {type: integer, minimum: 2, multipleOf: 2, default: 16}
          warm_start: {enum: [none, so], default: none}
          bc:
            type: object
            additionalProperties: false
            default: {}
            properties:
              steps: {type: integer, minimum: 1, default: 16384}
              epochs: {type: integer, minimum: 1, default: 20}
              batch_size: {type: integer, minimum: 1, default: 256}
              learning_rate: {type: number, exclusiveMinimum: 0, default: 0.001}
          initial_residual:
            type: object
            default: {}
            additionalProperties: {type: number, minimum: -1, maximum: 1}
          checkpoint_every: {type: integer, minimum: 1, default: 5}
  prior:
    type: object
    additionalProperties: false
    default: {}
    properties:
      hidden: {type: integer, minimum: 1, default: 256}
      layers: {type: integer, minimum: 1, default: 3}
      cond_hidden: {type: integer, minimum: 1, default: 256}
      diffusion_steps: {type: integer, minimum: 2, default: 100}
      ddim_steps: {type: integer, minimum: 1, default: 10}
      epochs: {type: integer, minimum: 1, default: 20}
      batch_size: {type: integer, minimum: 1, default: 512}
      lr: {type: number, exclusiveMinimum: 0, default: 0.001}
      weight_decay: {type: number, minimum: 0, default: 0.0001}
      rto_episodes: {type: boolean, default: true}
      pair_stride: {type: integer, minimum: 1, default: 2}
      augment:
        type: object
        additionalProperties: false
        default: {}
        properties:
          offset_rad: {type: number, minimum: 0, default: 0.05}
          jitter_rad: {type: number, minimum: 0, default: 0.005}
      head:
        type: object
        additionalProperties: false
        default: {}
        properties:
          hidden: {type: integer, minimum: 1, default: 256}
          layers: {type: integer, minimum: 1, default: 2}
          histories: {type: integer, minimum: 1, default: 10000}
          samples: {type: integer, minimum: 2, default: 16}
          epochs: {type: integer, minimum: 1, default: 30}
          sigma_floor_rad: {type: number, exclusiveMinimum: 0, default: 0.003}
      eval:
        type: object
        additionalProperties: false
        default: {}
        properties:
          samples: {type: integer, minimum: 2, default: 32}
          max_pairs: {type: integer, minimum: 1, default: 4000}
          figure_clips: {type: integer, minimum: 1, default: 3}
          figure_steps: {type: integer, minimum: 1, default: 30}
          figure_start: {type: integer, minimum: 0, default: 60}
  evaluation:
    type: object
    additionalProperties: false
    default: {}
    properties:
      episodes_per_seed: {type: integer, minimum: 1, default: 40}
      splits:
        type: array
        items: {type: string, enum: [val, train, test]}
        minItems: 1
        uniqueItems: true
        default: [val, train]
      scene_pool: {type: integer, minimum: 1, default: 1000}
      teacher_samples: {type: integer, minimum: 64, default: 64}
      teacher_stride: {type: integer, minimum: 1, default: 8}
      parallel_envs: {type: integer, minimum: 1, default: 20}
      high_risk_rho: {type: number, minimum: 0, maximum: 1, default: 0.5}
      deviation_scale_m: {type: number, exclusiveMinimum: 0, default: 0.1}
      path_scale_m: {type: number, exclusiveMinimum: 0, default: 0.5}
      goal_tolerance_m: {type: number, minimum: 0, default: 0.05}
      path_tolerance_m: {type: number, minimum: 0, default: 0.5}
      heldout_subjects:        # workers held out of every training stage, evaluated as the split new_workers (Table 4)
        default: auto
        oneOf:
          - {type: string, enum: [auto]}
          - {type: array, items: {type: string}, uniqueItems: true}
          - {type: "null"}
      heldout_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.25}
      tables:
        type: object
        additionalProperties: false
        default: {table1: [rto, so, spo, ppo, proposed], table2: [spo, ppo, proposed], table3: [no_subject, proposed]}
        properties:
          table1: {type: array, items: {type: string}}
          table2: {type: array, items: {type: string}}
          table3: {type: array, items: {type: string}}
          extra: {type: array, items: {type: string}}
          table4: {type: array, items: {type: string}}
      labels:
        type: object
        additionalProperties: {type: string}
        default: {rto: RTO, so: SO, spo: SPO, ppo: PPO, proposed: Proposed, no_subject: W/o Subject}
      example:
        type: object
        additionalProperties: false
        default: {}
        properties:
          method: {type: string, default: proposed}
          seed: {type: integer, minimum: 0, default: 0}
required: [selection]
