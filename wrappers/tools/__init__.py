"""Command-line tools of `wrappers`: rollout accuracy, faults, pushes, soak, bench.

- ``python -m wrappers.tools.rollout_accuracy``: estimator accuracy inside rollouts.
- ``python -m wrappers.tools.payload_accuracy``: the same with a payload, known or not.
- ``python -m wrappers.tools.fault_eval``: sensor faults and the fault-tolerant wrapper.
- ``python -m wrappers.tools.push_response``: estimates through a push.
- ``python -m wrappers.tools.soak``: random actions, pushes and bad input for 1e5 steps.
- ``python -m wrappers.tools.bench``: wrapped env steps per second against the bare env.
"""
