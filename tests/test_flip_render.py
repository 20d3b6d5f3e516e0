"""Rendering the flip env (gymnasium's checker, frames that follow the state, the spec), and
Fig. 7's axes holding everything it draws."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import matplotlib
import matplotlib.image
import numpy as np
import pytest

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.flip import ENV_ID, drawing, register_envs
from tetherperch.flip.dynamics import FlipParams
from tetherperch.flip.env import FlipEnv

register_envs()
matplotlib.use("agg")  # the tests' display: none, whatever the machine has
BASELINE_ACTION = np.array([2.15 * 0.02 / 0.1], dtype=np.float32)  # 2.15 rad/s at 50 Hz


@pytest.fixture
def pretend_display(monkeypatch):
    """Let ``render_mode="human"`` run on the Agg backend (its window then draws off screen)."""
    import matplotlib.pyplot as plt

    monkeypatch.setattr(drawing, "require_display", lambda: None)
    yield
    plt.close("all")


def _pixels(frame: np.ndarray, rgb: tuple[float, float, float]) -> np.ndarray:
    """(row, col) of the pixels drawn in colour ``rgb`` (antialiased edges left out)."""
    want = np.array(rgb) * 255.0
    return np.argwhere(np.all(np.abs(frame.astype(float) - want) < 12.0, axis=-1))


def _world(rows_cols: np.ndarray, frames: drawing.FlipFrames) -> np.ndarray:
    """World (y, z) of pixel centres (FlipFrames' docstring)."""
    w = frames.metres_per_px
    y = -frames.half_m + (rows_cols[:, 1] + 0.5) * w
    z = frames.half_m - (rows_cols[:, 0] + 0.5) * w
    return np.column_stack([y, z])


def test_check_env_passes_on_the_rendering_env(pretend_display) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # makes and renders every declared mode
    assert [str(w.message) for w in caught] == []
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    assert env.metadata["render_fps"] == 50.0  # one frame per control step


def test_frames_have_the_shape_and_change_with_the_state() -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (*drawing.FRAME_SIZE_PX[::-1], 3) and first.dtype == np.uint8
    assert np.array_equal(first, env.render())  # same state, same frame
    for _ in range(30):
        env.step(BASELINE_ACTION)
    later = env.render()
    assert later.shape == first.shape and later.dtype == np.uint8
    assert np.mean(np.any(later != first, axis=-1)) > 0.002
    env.close()


@pytest.mark.parametrize("steps", [0, 40, 70])
def test_the_drone_is_drawn_where_the_state_says(steps: int) -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=3)
    for _ in range(steps):
        env.step(BASELINE_ACTION)
    frame = env.render()
    core, frames = env.unwrapped.core, env.unwrapped.renderer
    pos, roll = core.state.pos_m[0], float(core.state.roll_rad[0])
    arms = _world(_pixels(frame, drawing.ARM_RGB), frames)
    rotors = _world(_pixels(frame, drawing.ROTOR_RGB), frames)
    assert len(arms) > 50 and len(rotors) > 50
    px = frames.metres_per_px
    # the arms are symmetric about the CoM; the rotor discs sit rotor_height_m up body z
    assert np.linalg.norm(arms.mean(axis=0) - pos) < 2 * px
    body_z = np.array([-math.sin(roll), math.cos(roll)])
    shift = rotors.mean(axis=0) - arms.mean(axis=0)
    assert np.linalg.norm(shift - core.params.rotor_height_m * body_z) < 3 * px
    # the drawn parts lie along body y: their spread there is the rotors' outer span
    body_y = np.array([math.cos(roll), math.sin(roll)])
    span = np.ptp((rotors - pos) @ body_y)
    assert span == pytest.approx(
        2 * (core.params.arm_span_m + core.params.rotor_radius_m), abs=4 * px
    )
    tether = _world(_pixels(frame, drawing.TETHER_RGB), frames)
    seg = drawing.tether_segments(core.params, core.state)[0]
    d = seg[1] - seg[0]
    # every tether pixel lies on the line from the tangent point to the tether point
    v = tether - seg[0]
    off_line = np.abs(d[0] * v[:, 1] - d[1] * v[:, 0]) / np.linalg.norm(d)
    assert len(tether) > 20 and np.max(off_line) < 2 * px


def test_the_view_holds_the_whole_flip() -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    half = env.unwrapped.renderer.half_m
    reach = drawing.DroneShape.from_params(env.unwrapped.core.params).reach_m
    while True:
        *_, term, trunc, _ = env.step(BASELINE_ACTION)
        assert np.all(np.abs(env.unwrapped.core.state.pos_m[0]) + reach < half)
        if term or trunc:
            break


def test_spec_carries_the_flips_step_count(paper: Scenario) -> None:
    env = gym.make(ENV_ID)
    n = FlipParams.from_scenario(paper).n_steps
    assert env.spec.max_episode_steps == n == env.unwrapped.core.params.n_steps == 500
    assert gym.spec(ENV_ID).max_episode_steps == n
    env.reset(seed=0)
    for k in range(1, n + 1):
        *_, term, trunc, _ = env.step(BASELINE_ACTION)
        assert not term and trunc == (k == n)


@pytest.mark.parametrize("mode", ["rgb", "Human", "ansi", ""])
def test_a_bad_render_mode_is_one_value_error(mode: str) -> None:
    with (
        pytest.warns(UserWarning, match="not in the possible render_modes"),  # gymnasium's
        pytest.raises(ValueError) as err,
    ):
        gym.make(ENV_ID, render_mode=mode)
    msg = str(err.value)
    assert "\n" not in msg and f"render_mode = {mode!r}" in msg
    assert "'human'" in msg and "'rgb_array'" in msg
    with pytest.raises(UserError, match=f"render_mode = {mode!r}"):
        FlipEnv(render_mode=mode)


def test_the_vector_env_refuses_rendering_and_sync_renders_each_env() -> None:
    with pytest.raises(ValueError, match="render_mode = 'rgb_array': FlipVectorEnv does not"):
        gym.make_vec(
            ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array"
        )
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and all(f.shape == (480, 480, 3) for f in frames)
    venv.close()


def test_human_without_a_display_is_one_clear_error() -> None:
    with pytest.raises(UserError) as err:
        gym.make(ENV_ID, render_mode="human")
    msg = str(err.value)
    assert "\n" not in msg and "render_mode = 'human'" in msg and "'agg'" in msg
    assert "rgb_array" in msg


def test_human_draws_a_window_like_the_frames(pretend_display) -> None:
    import matplotlib.pyplot as plt

    human = gym.make(ENV_ID, render_mode="human")
    frames = gym.make(ENV_ID, render_mode="rgb_array")
    human.reset(seed=1)
    frames.reset(seed=1)
    for _ in range(5):
        human.step(BASELINE_ACTION)
        frames.step(BASELINE_ACTION)
    assert human.render() is None
    window = human.unwrapped.renderer.fig
    assert plt.fignum_exists(window.number)
    assert np.array_equal(drawing.figure_rgb(window), frames.render())
    human.close()
    assert not plt.fignum_exists(window.number)
    human.close()  # twice is fine


def test_render_without_a_mode_warns_and_returns_none() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert env.render() is None


# ------------------------------------------------------------------------------ Fig. 7


def _inside(ax, xy: np.ndarray) -> bool:
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return bool(np.all((xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)))


def _fig7(paper: Scenario):
    from tetherperch.flip.evaluate import evaluate_controller
    from tetherperch.report.flip_figures import flip_comparison_figure

    base = evaluate_controller(paper, "baseline", 1).batch.trajectory
    assert np.isfinite(base.disarm_time_s)
    # a slow roll: the swing overtakes it and the tether sweeps a rotor (docs/flip.md)
    slow = evaluate_controller(
        paper, lambda obs: np.full((len(obs), 1), 0.2), 1, name="slow"
    ).batch.trajectory
    assert slow.failure
    titles = ["(a) baseline, seed 0", "(b) a slow roll, seed 0"]
    return flip_comparison_figure([base, slow], titles), (base, slow)


def test_fig7_axes_hold_every_drawn_artist(paper: Scenario) -> None:
    fig, trajs = _fig7(paper)
    for ax, traj in zip(fig.axes, trajs, strict=True):
        assert ax.lines and ax.collections and ax.patches
        for line in ax.lines:
            assert _inside(ax, line.get_xydata()), line.get_label()
        for coll in ax.collections:
            assert _inside(ax, np.vstack(coll.get_segments())), coll.get_label()
        for patch in ax.patches:  # the branch: its extent in data coordinates
            ext = patch.get_path().get_extents(patch.get_patch_transform())
            assert _inside(ax, [[ext.x0, ext.y0], [ext.x1, ext.y1]])
        # the bars are the drone's (half size) and the dashed path is the whole shown CoM
        (bars,) = ax.collections
        assert len(bars.get_segments()) > 10
        path = next(line for line in ax.lines if line.get_label() == "path of the CoM")
        assert len(path.get_xydata()) > 10
        assert np.array_equal(path.get_xydata()[0], traj.pos_m[0])


def test_fig7_text_is_not_cut_at_the_top_or_bottom(paper: Scenario) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, _ = _fig7(paper)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    inner = fig.get_tightbbox(canvas.get_renderer())  # inches
    w, h = fig.get_size_inches()
    assert inner.y0 >= 0 and inner.y1 <= h and inner.x0 >= 0 and inner.x1 <= w
    for ax in fig.axes:
        for text in (ax.title, ax.xaxis.label):
            box = text.get_window_extent(canvas.get_renderer())
            assert box.y0 >= 0 and box.y1 <= fig.bbox.height, text.get_text()


def test_fig7_png_is_written(paper: Scenario, tmp_path) -> None:
    from tetherperch.flip.evaluate import evaluate_controller
    from tetherperch.report.flip_figures import plot_flip_trajectory

    traj = evaluate_controller(paper, "baseline", 1).batch.trajectory
    path = plot_flip_trajectory(traj, tmp_path / "f.png")
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 400
