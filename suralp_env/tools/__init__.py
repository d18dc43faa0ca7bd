"""Command-line tools of `suralp_env`: the scripted walk and the env bench.

- ``python -m suralp_env.tools.walk``: the scripted walk's figures, GIF and summary.
- ``python -m suralp_env.tools.bench``: env steps per second against Humanoid-v5.
"""
