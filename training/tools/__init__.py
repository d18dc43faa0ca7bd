"""Command-line tools of `training`: the grid comparison, the feedback experiment, and more.

Tools import the library (`training`), never the reverse, and no library module
imports a tool.

- ``python -m training.tools.train``: train one policy into a run folder.
- ``python -m training.tools.compare``: the condition x seed grid, its report.
- ``python -m training.tools.evaluate``: seeded test episodes of a saved policy.
- ``python -m training.tools.feedback_experiment``: the deterministic feedback arms.
- ``python -m training.tools.feedback_report``: rebuild that experiment's report.
- ``python -m training.tools.play``: a saved policy's episode as a GIF or MP4.
- ``python -m training.tools.throughput``: training frames/s per condition.
- ``python -m training.tools.ray_cluster``: the grid on a loopback Ray cluster against
  the local run.
- ``python -m training.tools.rl_grid``: residual policies on controller (b): train
  (resumable at checkpoint level), test on the paired episodes, report.
- ``python -m training.tools.rl_run``: train or continue one residual run.
- ``python -m training.tools.rl_explore``: does the initial policy's exploration fall?
"""
