"""The mission GIF, read back with Pillow: a light background, the tether visible, each
frame's time and phase drawn on it, one image per recorded frame (report/mission_figures.py)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image, ImageSequence

from tetherperch.config import load_scenario
from tetherperch.report import mission_figures as mf

mujoco = pytest.importorskip("mujoco")

FRAME_T = (0.0, 0.5, 1.0)
OVERLAY = (0, 0, 240, 40)  # (left, top, right, bottom) holds the time and phase box


@pytest.fixture(scope="module")
def run():
    """Three frames of the drone holding still with the rope hanging (the model's qpos0),
    the phases approach, wrap, flip at the frames' times."""
    from tetherperch.twin.model import build_model

    sc = load_scenario()
    tm = build_model(sc, drone_pos_m=(0.0, -1.0, 0.5))
    data = mujoco.MjData(tm.model)
    mujoco.mj_forward(tm.model, data)
    rope = np.vstack([data.xpos[tm.segment_bodies], data.xpos[[tm.weight_body]]])
    n = len(FRAME_T)
    series = SimpleNamespace(
        t_s=np.array([0.0, 0.5, 1.0, 1.5]),
        phase=np.array([0, 1, 3, 4]),  # approach, wrap, flip, hang
        pos_m=np.array([[0.0, -1.0, 0.5]] * 4),
        roll_rad=np.zeros(4),
        frame_t_s=np.array(FRAME_T),
        frame_qpos=np.stack([tm.model.qpos0] * n),
        rope_m=np.stack([rope] * n),
    )
    return SimpleNamespace(series=series)


def _frames(path) -> list[np.ndarray]:
    with Image.open(path) as im:
        assert im.format == "GIF"
        return [np.asarray(f.convert("RGB"), dtype=float) for f in ImageSequence.Iterator(im)]


def _near(img: np.ndarray, rgb, tol: float = 60.0) -> np.ndarray:
    return np.linalg.norm(img - 255.0 * np.asarray(rgb), axis=-1) < tol


def test_the_drawn_model_has_a_light_sky_and_a_thick_crimson_tether(run) -> None:
    sc = load_scenario()
    model = mf.render_model(sc, run)
    segs = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"seg{i}")
        for i in range(sc.twin.segments)
    ]
    assert np.allclose(model.geom_size[segs, 0], mf.TETHER_DRAWN_RADIUS_M)
    assert 5 * sc.tether.radius_m <= mf.TETHER_DRAWN_RADIUS_M
    assert np.allclose(model.geom_rgba[segs, :3], mf.TETHER_RGB)
    assert mujoco.mjtTexture.mjTEXTURE_SKYBOX in set(model.tex_type)
    assert model.nq == run.series.frame_qpos.shape[1]  # the recorded positions fit it


def test_frame_phases(run) -> None:
    assert mf.frame_phases(run) == ["approach", "wrap", "flip"]


@pytest.mark.parametrize("renderer", ["mujoco", "matplotlib"])
def test_gif_background_tether_overlay_and_frames(run, tmp_path, renderer) -> None:
    path, used = mf.animate_mission(load_scenario(), run, tmp_path / "m.gif", renderer=renderer)
    if used != renderer:
        pytest.skip(f"MuJoCo cannot render here: {mf.RENDER_FAILED}")
    frames = _frames(path)
    with Image.open(path) as im:
        assert im.n_frames == len(FRAME_T) and im.info["duration"] == 500  # 2 frames/s
    left, top, right, bottom = OVERLAY
    for k, img in enumerate(frames):
        assert img.shape == (360, 480, 3)
        # light background: the top-right corner (sky, or the figure's white) and the
        # median of the whole frame
        corner = img[:20, -20:].mean(axis=(0, 1))
        assert corner.min() > 220, corner
        assert np.median(img) > 200
        # the tether: a crimson line, dozens of pixels tall, outside the overlay
        scene = img.copy()
        scene[top:bottom, left:right] = 255
        tether = _near(scene, mf.TETHER_RGB)
        assert tether.sum() > 150, tether.sum()
        assert np.ptp(np.nonzero(tether)[0]) > 100  # it spans rows: a line, not a dot
        # the overlay: dark text in a white box, the phase's colour beside it
        box = img[top:bottom, left:right]
        assert (box.max(axis=-1) < 80).sum() > 50  # black text
        phase = mf.frame_phases(run)[k]
        assert _near(box, to_rgb(mf.PHASE_COLOURS[phase]), 40).sum() > 40, phase
    # the same scene in every frame: the frames differ where the time and phase are, and
    # elsewhere only in a few pixels of each frame's own 256-colour palette
    diff = np.abs(frames[0] - frames[2]).max(axis=-1) > 30
    assert diff[top:bottom, left:right].sum() > 50
    diff[top:bottom, left:right] = False
    assert diff.sum() < 0.001 * diff.size
