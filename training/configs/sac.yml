# SAC hyperparameters for the push-recovery walk, in the manner of rl-baselines3-zoo.
# Same task, normalisation and evaluation as ppo.yml; only the algorithm differs.
# Untested at scale: the prototype measured SAC at ~35-200 steps/s on 2 cores and
# never trained it (shared/training-notes.md).
SuralpWalk-v0:
  algo: sac
  n_timesteps: 300000
  n_envs: 1
  vec_env: dummy
  torch_threads: 1
  normalize:
    obs: true
    reward: false
    clip_obs: 10.0
  eval:
    freq: 50000
    episodes: 20
    seed: 1000000
    pushes_per_episode: 1    # selection and test episodes: one push each
  task:
    pushes_per_episode: 1                # one push per episode, as in selection and test
    push_window_s: [1.0, 4.6]            # two strides: every gait phase; >= 5.4 s left to fall
    push_force_range_n: [250.0, 500.0]   # zero action fell in ~42% of single-push episodes (prototype)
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
  hyperparams:
    learning_rate: 3.0e-4
    buffer_size: 300000
    batch_size: 256
    learning_starts: 10000
    tau: 0.005
    gamma: 0.99
    train_freq: 1
    gradient_steps: 1
    ent_coef: auto
    net_arch: [256, 256]
    log_std_init: -3.0
