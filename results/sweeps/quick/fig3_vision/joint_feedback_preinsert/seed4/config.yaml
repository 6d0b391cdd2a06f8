seed: 4
world:
  peg_diameter_m: 0.025
  peg_length_m: 0.07
  peg_mass_kg: 0.05
  hole_diameter_m: 0.0258
  hole_depth_m: 0.04
  bore_sectors: 24
  fixture_half_width_m: 0.1
  fixture_base_thickness_m: 0.01
  hole_nominal_pos_m:
  - 0.5
  - 0.0
  - 0.1
  physics_timestep_s: 0.001
  control_timestep_s: 0.025
  time_limit_s: 10.0
  camera_size_px: 84
uncertainty:
  name: position
  initial:
    pos: 0.007
    ori: 0.0
  eval:
    pos: 0.016
    ori: 0.0
  increment:
    pos: 0.001
    ori: 0.0
controller:
  name: adaptive
  stiffness:
  - 1500.0
  - 1500.0
  - 1500.0
  - 60.0
  - 60.0
  - 60.0
  damping_ratio: 1.0
  apparent_mass:
  - 2.0
  - 2.0
  - 2.0
  - 0.05
  - 0.05
  - 0.05
  min_damping:
  - 20.0
  - 20.0
  - 20.0
  - 1.0
  - 1.0
  - 1.0
  filter_time_constant_s: 0.02
  null_stiffness: 10.0
  pinv_damping: 0.0001
  adaptive: true
  adaptation:
    alpha:
    - 0.1
    - 0.1
    - 0.1
    - 0.005
    - 0.005
    - 0.005
    beta:
    - 25000.0
    - 25000.0
    - 25000.0
    - 10.0
    - 10.0
    - 10.0
    gamma_f:
    - 0.005
    - 0.005
    - 0.005
    - 0.1
    - 0.1
    - 0.1
    gamma_k:
    - 2.0e-08
    - 2.0e-08
    - 2.0e-08
    - 5.0e-05
    - 5.0e-05
    - 5.0e-05
    kappa:
    - 20.0
    - 20.0
    - 20.0
    - 20.0
    - 20.0
    - 20.0
    rate_f:
    - 0.005
    - 0.005
    - 0.005
    - 0.001
    - 0.001
    - 0.001
    rate_k:
    - 1.0
    - 1.0
    - 1.0
    - 0.05
    - 0.05
    - 0.05
    f_max:
    - 10.0
    - 10.0
    - 10.0
    - 1.0
    - 1.0
    - 1.0
    k_max:
    - 3000.0
    - 3000.0
    - 3000.0
    - 150.0
    - 150.0
    - 150.0
fsm:
  preinsert_height_m: 0.02
  preinsert_tilt_rad: 0.3
  approach_speed_m_s: 0.15
  settle_s: 0.25
  pose_tol_m: 0.003
  pose_tol_rad: 0.03
  contact_speed_m_s: 0.03
  contact_force_n: 3.0
  contact_travel_m: 0.05
  search_force_n: 8.0
  search_speed_m_s: 0.03
  spiral_pitch_m: 0.004
  spiral_radius_m: 0.0125
  hole_detect_depth_m: 0.002
  lead_margin_m: 0.0015
  align_force_n: 8.0
  align_duration_s: 0.5
  align_tol_rad: 0.02
  insert_force_n: 15.0
  wiggle_torque_nm: 0.4
  wiggle_hz: 3.0
  insert_goal_tol_m: 0.005
  stiffness_free:
  - 1500.0
  - 1500.0
  - 1500.0
  - 60.0
  - 60.0
  - 60.0
  stiffness_search_xy: 1000.0
  stiffness_insert_xy: 200.0
  stiffness_insert_rot: 30.0
  timeouts_s:
    move_to_preinsert: 4.0
    find_contact: 3.0
    search_hole: 5.0
    force_alignment: 2.0
    insertion: 3.0
  strict: false
  anchor: entry
curriculum:
  name: fixed
  window: 10
  lower: 0.6
  upper: 0.7
  adapt:
  - pos
  - ori
  max_pos: null
  max_ori: null
  level: eval
residual:
  name: joint_feedback
  scale:
  - 0.1
  - 0.1
  - 0.1
  - 0.15
  - 0.15
  - 0.15
  - 0.15
  states:
  - move_to_preinsert
  buffer_steps: 0
observation:
  name: vision
  pos_scale_m: 1.0
model:
  hidden: 64
  lstm_hidden: 64
  latent: 64
  vision_hidden: 256
  init_log_std: -1.6
  privileged_critic: false
  noise_hold_steps: 1
algo:
  name: ppo_atari
  gamma: 0.99
  gae_lambda: 0.95
  clip_epsilon: 0.1
  entropy_coef: 0.0
  value_coef: 0.5
  lr: 0.00025
  lr_schedule: linear
  adam_eps: 1.0e-05
  max_grad_norm: 0.5
  epochs: 4
  num_minibatches: 4
  normalize_advantages: true
  target_kl: null
  normalize_observations: true
  normalize_returns: true
  clip_value_loss: true
scale:
  name: quick
  train_episodes: 6000
  eval_interval: 250
  eval_episodes: 20
  zero_shot_episodes: 50
  final_eval_episodes: 50
  critic_warmup_episodes: 50
  n_train_envs: 4
  n_eval_envs: 4
  workers: null
  episodes_per_update: 16
inject_faults:
  nan_action_episodes: []
  divergence_episodes: []
  crash_seeds: []
variant:
  name: joint_feedback_preinsert
experiment:
  name: fig3_vision
  figure: fig3
  sweeps:
    smoke:
      seed: range(0,2)
      variant: effort_b0,joint_feedback_preinsert
    quick:
      seed: range(0,5)
      variant: effort_b0,effort_b10,effort_b100,effort_strict,joint_feedback_preinsert
    paper:
      seed: range(0,30)
      variant: effort_b0,effort_b10,effort_b100,effort_strict,joint_feedback_preinsert
  sweep_dir: fig3_vision
  sweep_subdir: joint_feedback_preinsert/seed4
  train: true
