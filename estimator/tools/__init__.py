"""The estimator's command-line tools: benches, evaluations and the log CLI.

Tools import the library (`estimator`), never the reverse, and no library
module imports a tool. The evaluations on the SURALP walk are the only place
where `estimator` code imports `suralp_env` (to get a walk) and the SURALP
adapter `wrappers.suralp` (to describe it).

- ``python -m estimator`` (`estimator.tools.cli`): estimate from a log file.
- ``python -m estimator.tools.walk_accuracy``: every variant on the scripted walk.
- ``python -m estimator.tools.contact_accuracy``: contact-state estimation.
- ``python -m estimator.tools.push_accuracy``: estimation through pushes.
- ``python -m estimator.tools.bench``: microseconds per sample.
"""
