"""The oracle's and the distillation's test walks: short, with one hard push.

On walks of 150 control steps with one 700 N push at 0.3-0.4 s, controller (b)
(gains ``B``) falls on some seeds and not on others: on seeds 1000000-1000002 it
falls and a one-candidate search rescues it, falls unrescued, and survives.
"""

from __future__ import annotations

import dataclasses

from training.experiment import PRESETS
from training.oracle import ResidualSequence

B = {"attitude_kp": 0.02, "kp": 0.5, "kd_s": 0.4}
HARD = dataclasses.replace(
    PRESETS["quick"],
    task_overrides=(
        ("max_episode_steps", 150),
        ("push_window_s", (0.3, 0.4)),
        ("push_force_range_n", (700.0, 700.0)),
    ),
)
SEQ = ResidualSequence(segments=4, segment_s=0.2)
