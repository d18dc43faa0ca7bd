"""stable-baselines3 training of the three feedback conditions on a push-recovery walk.

- `training.config`: typed configs loaded from ``training/configs/<algo>.yml``.
- `training.actions`: the footstep + ankle action wrapper (task observation, reward).
- `training.envs`: env factories, identical for every feedback condition but the
  observation.
- `training.train`: ``python -m training.train --algo ppo --feedback none --seed 0``.
- `training.evaluate`: deterministic seeded evaluation (fall rate, distance, estimator RMSE).
- `training.compare`: the condition x seed grid, results table, curves, videos.
- `training.throughput`: PPO frames/s per condition.
- `training.play`: run a saved policy with ``render_mode="rgb_array"``, write a GIF.

See ``docs/training.md``.
"""

from training.config import FEEDBACKS, ConfigError, TrainConfig, load_config

__all__ = ["FEEDBACKS", "ConfigError", "TrainConfig", "load_config"]
