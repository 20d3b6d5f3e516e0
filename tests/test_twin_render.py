"""MuJoCo's GL backend and the mission animation's renderer (report/mission_figures.py).

MuJoCo chooses its GL backend once, at its first import. Without a display GLFW cannot
render, and a second offscreen renderer after that failure aborted the whole process
(libc++abi: recursive initialization) - found by the property test of issue 18 when
several missions were animated in one process. Each case runs in a process of its own, so
an abort fails the test instead of killing the suite."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytest.importorskip("mujoco")

_TWO_RENDERS = """
import numpy as np, types
from tetherperch.config import load_scenario
from tetherperch.report import mission_figures as mf
run = types.SimpleNamespace(series=types.SimpleNamespace(
    pos_m=np.array([[0.0, -1.0, 0.5]]), frame_qpos=[]))
first = mf.mujoco_frames(load_scenario(), run, (64, 48))
second = mf.mujoco_frames(load_scenario(), run, (64, 48))
print(first is None, second is None, bool(mf.RENDER_FAILED))
"""


def _python(code: str, **env: str | None) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k not in env}
    e.update({k: v for k, v in env.items() if v is not None})
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=120
    )


def test_without_a_display_egl_is_the_default_and_a_users_choice_stands() -> None:
    code = "import tetherperch, os; print(os.environ.get('MUJOCO_GL'))"
    headless = _python(code, MUJOCO_GL=None, DISPLAY=None, WAYLAND_DISPLAY=None)
    assert headless.stdout.strip() == "egl", headless.stderr
    mine = _python(code, MUJOCO_GL="osmesa", DISPLAY=None, WAYLAND_DISPLAY=None)
    assert mine.stdout.strip() == "osmesa"
    desktop = _python(code, MUJOCO_GL=None, DISPLAY=":0", WAYLAND_DISPLAY=None)
    assert desktop.stdout.strip() == "None"  # MuJoCo's own default where a display is


def test_a_failed_renderer_is_not_tried_again() -> None:
    """GLFW with no display: the first renderer fails (FatalError), the animation falls back
    to matplotlib, and the second is not attempted: the process lives and exits 0."""
    r = _python(_TWO_RENDERS, MUJOCO_GL="glfw", DISPLAY=None, WAYLAND_DISPLAY=None)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["True", "True", "True"]


_EGL_FRAMES = """
import numpy as np, types
from tetherperch.config import load_scenario
from tetherperch.report import mission_figures as mf
from tetherperch.twin.model import build_model
sc = load_scenario()
qpos0 = build_model(sc, drone_pos_m=(0.0, -1.0, 0.5)).model.qpos0.copy()
run = types.SimpleNamespace(series=types.SimpleNamespace(
    pos_m=np.array([[0.0, -1.0, 0.5]]), frame_qpos=[qpos0, qpos0]))
frames = mf.mujoco_frames(sc, run, (64, 48))
print(len(frames), frames[0].shape, int(frames[0].std() > 0), mf.RENDER_FAILED)
"""


def test_egl_renders_frames_headless() -> None:
    """EGL, the default without a display, renders MuJoCo's frames (not the fallback)."""
    r = _python(_EGL_FRAMES, MUJOCO_GL=None, DISPLAY=None, WAYLAND_DISPLAY=None)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "2 (48, 64, 3) 1 []", r.stdout
