"""tetherperch: design, plan, learn and check tethered perching of drones on branches.

After "Learning Tethered Perching for Aerial Robots" (Hauf et al.). Importing the package
registers the gymnasium environment ``tetherperch/Flip-v0`` and the flip controllers by name
(``baseline``, ``policy``; gymnasium only: torch and stable-baselines3 load when a command
needs them).
"""

from __future__ import annotations

import os
import sys


def _headless_gl_default() -> None:
    """MuJoCo picks its GL backend once, at its first import, from ``MUJOCO_GL``: without a
    display, GLFW (its default on Linux) cannot render, and a second offscreen renderer
    after that failure aborts the process. So, before anything imports mujoco, EGL (which
    renders offscreen without a display) is the default on a Linux machine with no display;
    a user's own ``MUJOCO_GL`` and every machine with a display keep their choice."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        os.environ.setdefault("MUJOCO_GL", "egl")


_headless_gl_default()

from tetherperch.config import ConfigError, Scenario, load_scenario  # noqa: E402
from tetherperch.flip import register_envs  # noqa: E402

__all__ = ["ConfigError", "Scenario", "__version__", "load_scenario"]
__version__ = "0.1.0"

register_envs()
import tetherperch.learn  # noqa: E402, F401  (registers the "policy" controller with flip)
