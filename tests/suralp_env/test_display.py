"""render_mode="human": a clean error without a display, a window with one.

Each case runs in a subprocess: a regression (GLFW's C assertion) would abort
the interpreter, and it must fail this test rather than kill the test run.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import pytest

HEADLESS = r"""
import warnings
import gymnasium as gym
from gymnasium.error import DependencyNotInstalled
from gymnasium.utils.env_checker import check_env
import wrappers
for env_id in ("SuralpWalk-v0", "SuralpWalkEstimatedForces-v0"):
    try:
        gym.make(env_id, render_mode="human")
    except DependencyNotInstalled as exc:
        print("REFUSED", exc)
    env = gym.make(env_id)
    print("MODES", env.metadata["render_modes"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)  # with its render check: every listed mode
    print("CHECKED", env_id)
"""

HUMAN = r"""
import glfw, numpy as np, warnings
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import suralp_env
env = gym.make("SuralpWalk-v0", render_mode="human", width=320, height=240)
env.reset(seed=0)
for _ in range(5):
    env.step(np.zeros(12))  # renders every step
assert env.render() is None
viewer = env.unwrapped._renderer.viewer
print("WINDOW", *glfw.get_window_size(viewer.window))
env.close()
env.close()  # closing twice is allowed
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    check_env(gym.make("SuralpWalk-v0").unwrapped)  # now with the human mode too
print("MODES", gym.make("SuralpWalk-v0").metadata["render_modes"])
"""


def _run(code: str, env: dict, prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [*prefix, sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != -signal.SIGABRT, f"aborted:\n{proc.stderr[-2000:]}"
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def _headless_env(**extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(extra)
    return env


@pytest.mark.slow
def test_human_mode_without_a_display_is_refused_and_check_env_passes():
    out = _run(HEADLESS, _headless_env()).stdout
    refusals = [line for line in out.splitlines() if line.startswith("REFUSED")]
    assert len(refusals) == 2
    for line in refusals:
        assert "DISPLAY" in line and "rgb_array" in line and "MUJOCO_GL=egl" in line
    assert out.count("MODES ['rgb_array', 'depth_array']") == 2
    assert out.count("CHECKED") == 2


@pytest.mark.slow
def test_unreachable_display_is_refused_naming_glfw():
    code = (
        "import gymnasium as gym, suralp_env\n"
        "from gymnasium.error import DependencyNotInstalled\n"
        "try:\n    gym.make('SuralpWalk-v0', render_mode='human')\n"
        "except DependencyNotInstalled as exc:\n    print('REFUSED', exc)\n"
    )
    out = _run(code, _headless_env(DISPLAY=":987")).stdout
    assert "REFUSED" in out and "GLFW could not initialise" in out and "':987'" in out


@pytest.mark.slow
def test_human_window_opens_under_a_display():
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        prefix: tuple[str, ...] = ()
    elif shutil.which("xvfb-run"):
        prefix = ("xvfb-run", "-a", "-s", "-screen 0 1024x768x24")
    else:
        pytest.skip("no display and no xvfb-run (CI installs xvfb)")
    out = _run(HUMAN, dict(os.environ), prefix).stdout
    assert "WINDOW 320 240" in out
    assert "MODES ['human', 'rgb_array', 'depth_array']" in out
