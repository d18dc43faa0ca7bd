"""Can a ``render_mode="human"`` window open here? Asked before GLFW is touched.

Gymnasium's MuJoCo viewer opens its window with GLFW. Without a display GLFW's
initialisation fails with only a warning, and the viewer's next call
(``glfwGetVideoMode`` on a NULL monitor) fails a C assertion: SIGABRT, the whole
interpreter dies with nothing to catch. So the env asks here first and raises
`gymnasium.error.DependencyNotInstalled` instead, naming what is missing.
"""

from __future__ import annotations

import os
import sys
import warnings

from gymnasium.error import DependencyNotInstalled

ALTERNATIVES = (
    "Render off-screen instead with render_mode='rgb_array' (or 'depth_array') and "
    "MUJOCO_GL=egl (no display needed), or run under a virtual display (xvfb-run -a python ...)"
)


def display_variable_missing() -> str | None:
    """Cheap check (no GLFW): on Linux and BSD a window needs ``DISPLAY`` or
    ``WAYLAND_DISPLAY``; returns what is missing, or None."""
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            return "no display: neither DISPLAY nor WAYLAND_DISPLAY is set"
    return None


def human_window_problem() -> str | None:
    """Why a GLFW window cannot open in this process, or None if it can.

    Checks the display variables, that the ``glfw`` package imports, that GLFW
    initialises (it connects to the display) and that the display has a monitor.
    """
    missing = display_variable_missing()
    if missing:
        return missing
    try:
        import glfw
    except ImportError as exc:  # also raised when the GLFW shared library is missing
        return f"the glfw package does not import ({exc}); pip install glfw"
    with warnings.catch_warnings(record=True) as caught:  # GLFW reports errors as warnings
        warnings.simplefilter("always")
        ok = bool(glfw.init())
        monitor = glfw.get_primary_monitor() if ok else None
    said = "; ".join(str(w.message) for w in caught)
    if not ok:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or "default"
        return f"GLFW could not initialise on display {where!r} ({said or 'no reason given'})"
    if not monitor:
        return f"the display has no monitor for GLFW to open a window on ({said})"
    return None


def require_human_window() -> None:
    """Raise `DependencyNotInstalled` unless a human-mode window can open here."""
    problem = human_window_problem()
    if problem is not None:
        raise DependencyNotInstalled(
            f'render_mode="human" needs a display to open an OpenGL window on: {problem}. '
            f"{ALTERNATIVES}."
        )


class TrackingRenderer:
    """Gymnasium's MuJoCo renderer on the tracking camera, opened on the first frame.

    A copy (pickle, deepcopy) holds no GL context: it opens its own when it renders.
    """

    def __init__(self, model, data, width: int, height: int, camera: str) -> None:
        self.args = (model, data, width, height, camera)
        self._renderer = None

    def render(self, mode: str):
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            model, data, width, height, camera = self.args
            self._renderer = MujocoRenderer(
                model, data, width=width, height=height, camera_name=camera
            )
        return self._renderer.render(mode)

    @property
    def viewer(self):
        """The open viewer (its GLFW window in "human" mode), or None before a frame."""
        return None if self._renderer is None else self._renderer.viewer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_renderer": None}


def render_modes_for(render_mode: str | None, modes: list[str]) -> list[str]:
    """Check an env's ``render_mode`` against its ``modes`` (and, for "human", that a
    window can open: a clean error, not a GLFW abort); returns `available_render_modes`."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be one of {modes}, got {render_mode!r}")
    if render_mode == "human":
        require_human_window()
    return available_render_modes(modes)


def available_render_modes(modes: list[str]) -> list[str]:
    """``modes`` without "human" where `display_variable_missing` says no window can
    open, so `gymnasium.utils.env_checker.check_env` skips it on a headless machine."""
    if display_variable_missing():
        return [m for m in modes if m != "human"]
    return list(modes)
