# PPO residual policies on controller (b) (training.rl_train; issue 11, part 2).
# The feedback experiment's task (one push per walk, IMU attitude filter), with the
# exploration, discount and checkpointing the issue asks for. One entry for every
# feedback condition: only the actor's force inputs differ between them.
SuralpWalk-v0:
  algo: ppo
  n_timesteps: 600000       # the pilot gate's budget per seed
  n_envs: 2
  vec_env: dummy            # one process per run: 2 runs fill the 2 cores
  torch_threads: 1
  normalize:
    obs: true
    reward: true
    clip_obs: 10.0
  eval:
    freq: 98304             # checkpoint + monitoring every 48 rollouts (<= 100k steps)
    episodes: 30            # monitoring episodes: selection seeds 1000000-1000029
    seed: 1000000
    pushes_per_episode: 1
  task:
    pushes_per_episode: 1
    push_window_s: [1.0, 4.6]
    push_force_range_n: [250.0, 500.0]
    push_duration_s: 0.1
    payload_mass_range_kg: [0.0, 10.0]
    friction_range: [0.7, 1.0]
    sensor_noise: realistic
    estimator_config: effort-aware
    max_episode_steps: 1010
    footstep_scale_m: 0.10
    ankle_scale_rad: 0.05
    action_filter_alpha: 0.25
    com_tolerance_m: 0.1
    fall_penalty: 20.0
    gravity_source: imu     # controller (b) reads the Mahony filter's tilt
    attitude_kp: 0.02       # replaced by (b)'s chosen gain at run time
  hyperparams:
    learning_rate: 3.0e-4
    n_steps: 1024           # per env: 2048 steps per update
    batch_size: 512
    n_epochs: 5
    gamma: 0.995            # ~2 s horizon at 100 Hz: falls come 1-5 s after the push
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    net_arch: [128, 128]
    log_std_init: -2.5      # std 0.08 per action unit: 8 mm footstep, 4 mrad ankle
