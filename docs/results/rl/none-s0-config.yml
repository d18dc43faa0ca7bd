feedback: none
seed: 0
base_params:
  attitude_kp: 0.02
  kp: 0.5
  kd_s: 0.4
residual_scale: 1.0
commit: 060d5c7c3e8a7c97453e0c9e336227113aa2c11e
SuralpWalk-v0:
  algo: ppo
  n_timesteps: 600000
  n_envs: 2
  vec_env: dummy
  torch_threads: 1
  normalize:
    obs: true
    reward: true
    clip_obs: 10.0
  eval:
    freq: 98304
    episodes: 30
    seed: 1000000
    pushes_per_episode: 1
  task:
    pushes_per_episode: 1
    push_window_s:
    - 1.0
    - 4.6
    push_force_range_n:
    - 250.0
    - 500.0
    push_duration_s: 0.1
    payload_mass_range_kg:
    - 0.0
    - 10.0
    friction_range:
    - 0.7
    - 1.0
    sensor_noise: realistic
    estimator_config: effort-aware
    max_episode_steps: 1010
    footstep_scale_m: 0.1
    ankle_scale_rad: 0.05
    action_filter_alpha: 0.25
    com_tolerance_m: 0.1
    fall_penalty: 20.0
    gravity_source: imu
    attitude_kp: 0.02
  hyperparams:
    learning_rate: 0.0003
    n_steps: 1024
    batch_size: 512
    n_epochs: 5
    gamma: 0.995
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    net_arch:
    - 128
    - 128
    log_std_init: -2.5
