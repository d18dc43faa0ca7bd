# PPO hyperparameters for the push-recovery walk, in the manner of rl-baselines3-zoo.
# One entry serves all three feedback conditions (none / estimated / sensed):
# only the observation differs between them. Values from shared/training-notes.md
# (the prototype's footstep + ankle runs); override with key=value on the CLI,
# e.g. `hyperparams.learning_rate=1e-4 task.push_force_range_n=[200,400]`.
SuralpWalk-v0:
  algo: ppo
  n_timesteps: 1500000      # ~1.5M steps per run: one prototype seed in two had not learnt at 700k
  n_envs: 2
  vec_env: subproc          # or dummy (faster for the cheap envs on 2 cores, see docs/training.md)
  torch_threads: 1
  normalize:
    obs: true
    reward: true
    clip_obs: 10.0
  eval:
    freq: 100000            # checkpoint selection every 100k steps ...
    episodes: 20            # ... by deterministic episodes on fixed selection seeds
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
    n_steps: 1024           # per env: 2048 steps per update with 2 envs
    batch_size: 512
    n_epochs: 5
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    net_arch: [128, 128]
    log_std_init: -1.6
