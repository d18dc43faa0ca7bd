"""stable-baselines3 training of the three feedback conditions on a push-recovery walk.

Library (what other code imports):

- `training.config`: typed configs loaded from ``training/configs/<algo>.yml``.
- `training.actions`: the footstep + ankle action wrapper (task observation, reward).
- `training.envs`: env factories, identical for every feedback condition but the
  observation.
- `training.controllers`: the feedback experiment's hand-written controllers.
- `training.experiment`: that experiment's seeds, arms, presets, task and episode record.
- `training.train`: `train` one policy into a run folder.
- `training.policy`: load a run folder's policy (`load_run`), the zero-action walker.
- `training.evaluation`: deterministic seeded episodes (fall rate, distance, estimator RMSE).
- `training.video`: a policy's episode as a GIF or MP4.
- `training.grid`, `training.engine`, `training.resume`, `training.grid_report`: the
  condition x seed grid, the engine that runs it (Ray, a pool, or in turn), what a
  stopped grid reads back, and its report.
- `training.stats`: Wilson intervals and paired McNemar tests of fall rates.

Command-line tools are in `training.tools` (``python -m training.tools.train``,
``...compare``, ``...evaluate``, ``...play``, ``...throughput``,
``...feedback_experiment``, ``...feedback_report``, ``...ray_cluster``).

See ``docs/training.md``.
"""

from training.config import FEEDBACKS, ConfigError, TrainConfig, load_config

__all__ = ["FEEDBACKS", "ConfigError", "TrainConfig", "load_config"]
