# SAC residual policies on controller (b) (training.rl_train, design `sac`; issue 11,
# part 2, the off-policy design after the two PPO designs failed the pilot gate).
# The task of design 2 (`--preset survival`: alive + fall penalty, a 10x residual
# penalty), an off-policy learner whose replay buffer reuses every fall, and the
# same asymmetric critic (training.asymmetric_sac). Budget, envs, checkpoints and
# monitoring as the PPO designs.
SuralpWalk-v0:
  algo: sac
  n_timesteps: 600000       # the pilot gate's budget per seed
  n_envs: 2
  vec_env: dummy            # one process per run: 2 runs fill the 2 cores
  torch_threads: 1
  normalize:
    obs: true
    reward: false           # SAC: raw rewards (alive 1, fall -20)
    clip_obs: 10.0
  eval:
    freq: 98304             # checkpoint + monitoring interval (<= 100k steps)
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
    com_weight: 0.0         # survival alone (design 2's reward)
    upright_weight: 0.0
    action_weight: 1.0      # 10x the pilot's residual penalty
    gravity_source: imu     # controller (b) reads the Mahony filter's tilt
    attitude_kp: 0.02       # replaced by (b)'s chosen gain at run time
  hyperparams:
    learning_rate: 3.0e-4     # the critics and the entropy coefficient
    # the actor 10x slower: at 3e-4 it left the critics' data within ~2k steps of its
    # release (residual std 0.08 -> 0.7, every training walk falling; docs/rl.md)
    actor_learning_rate: 3.0e-5
    buffer_size: 600000     # the whole run: every fall stays in the buffer
    batch_size: 256
    learning_starts: 10000  # critic updates begin after 10k steps of (b) + noise
    tau: 0.005
    gamma: 0.995            # ~2 s horizon at 100 Hz, as the PPO designs
    train_freq: 2           # one gradient step per 2 vec-env steps (4 transitions): ~300 frames/s
    gradient_steps: 1
    ent_coef: auto_0.01     # tuned from 0.01 towards target_entropy
    target_entropy: -4.32   # 4 x (0.5 ln(2 pi e) - 2.5): the entropy of std 0.082 per unit
    net_arch: [128, 128]    # actor and each of the two critics (ReLU)
    log_std_init: -2.5      # std 0.082 per action unit: 8 mm footstep, 4 mrad ankle
    actor_warmup_steps: 98304  # actor and entropy coefficient frozen for the first chunk
