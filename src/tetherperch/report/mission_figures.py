"""Figures of one mission in the twin, after the paper's Fig. 8 and Fig. 9 (§V-D), and its
animation.

- Fig. 8: the drone's path from the start to the perch, side view (y-z, the branch a
  circle) and top view (x-y: the figure-of-eight's sideways swing shows there), coloured by
  phase, the approach's set-points dashed, the weight's path faint.
- Fig. 9: roll, pitch and collective thrust over the mission, phases shaded.
- The animation: MuJoCo's offscreen renderer where it works (``MUJOCO_GL=egl`` here), else
  a matplotlib side view of the recorded rope; written as an animated GIF on a light
  background, the tether drawn thick and crimson, each frame's time and phase on it.

Angles on the axes are in degrees (:data:`~tetherperch.report.style.ANGLE_UNIT`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from tetherperch.config import Scenario
from tetherperch.io import save_figure
from tetherperch.report.style import angle_label
from tetherperch.twin.mission import PHASES, MissionRun

if TYPE_CHECKING:  # MuJoCo is imported where a frame is drawn, not with the module
    import mujoco

__all__ = [
    "PHASE_COLOURS",
    "RENDER_FAILED",
    "TETHER_DRAWN_RADIUS_M",
    "TETHER_RGB",
    "animate_mission",
    "frame_phases",
    "mujoco_frames",
    "plot_mission_attitude",
    "plot_mission_path",
    "render_model",
]

#: Matplotlib colours of the mission phases (paths, shading, the GIF's overlay).
PHASE_COLOURS = {
    "approach": "tab:blue",
    "wrap": "tab:orange",
    "to-flip": "tab:purple",
    "flip": "tab:red",
    "hang": "tab:green",
}


def _title(run: MissionRun) -> str:
    return (
        f"Twin mission, {run.swing} swing, seed {run.seed}: {run.outcome} "
        f"({run.wraps:.2f} turns of the weight, {run.wound_turns:.2f} wound)"
    )


def plot_mission_path(
    run: MissionRun, path: Path, branch_radius_m: float, title: str | None = None
) -> Path:
    """Fig. 8-like: the drone's path from the start to the perch (side and top views);
    ``title`` replaces the side view's default (swing, seed, outcome, turns)."""
    fig = Figure(figsize=(12.0, 5.2), layout="constrained")
    side, top = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1.0]})
    s = run.series
    for k, name in enumerate(PHASES):
        sel = s.phase == k
        if not sel.any():
            continue
        c = PHASE_COLOURS[name]
        side.plot(s.pos_m[sel, 1], s.pos_m[sel, 2], ".", ms=2.0, color=c, label=name)
        top.plot(s.pos_m[sel, 1], s.pos_m[sel, 0], ".", ms=2.0, color=c, label=name)
    plan = np.isfinite(s.setpoint_m[:, 0])
    side.plot(s.setpoint_m[plan, 1], s.setpoint_m[plan, 2], "k--", lw=0.8, label="set-point")
    top.plot(s.setpoint_m[plan, 1], s.setpoint_m[plan, 0], "k--", lw=0.8, label="set-point")
    side.plot(s.weight_pos_m[:, 1], s.weight_pos_m[:, 2], color="0.75", lw=0.6, label="weight")
    side.add_patch(Circle((0.0, 0.0), branch_radius_m, color="tab:brown", label="branch"))
    top.plot([-branch_radius_m, branch_radius_m], [0.0, 0.0], color="tab:brown", lw=4)
    for ax in (side, top):
        ax.grid(alpha=0.3)
        ax.set_aspect("equal", adjustable="datalim")
    if math.isfinite(run.contact_time_s):
        k = int(np.argmin(np.abs(s.t_s - run.contact_time_s)))
        side.plot(*s.pos_m[k, 1:], "k^", ms=7, label="first contact")
    side.plot(*s.pos_m[0, 1:], "ko", ms=6, label="start")
    side.set(xlabel="y [m] (towards the branch)", ylabel="z [m] (above the branch axis)")
    top.set(xlabel="y [m]", ylabel="x [m] (along the branch)", title="top view")
    side.set_title(title or _title(run), fontsize=10)
    side.legend(fontsize=7, loc="lower left", ncol=2)
    save_figure(fig, path, dpi=120)
    return path


def plot_mission_attitude(run: MissionRun, path: Path, max_thrust_n: float) -> Path:
    """Fig. 9-like: roll, pitch and collective thrust (of full thrust) over the mission."""
    fig = Figure(figsize=(10.0, 6.0), layout="constrained")
    ax_r, ax_t = fig.subplots(2, 1, sharex=True)
    s = run.series
    ax_r.plot(s.t_s, np.degrees(s.roll_rad), label="roll")
    ax_r.plot(s.t_s, np.degrees(s.pitch_rad), label="pitch")
    ax_t.plot(s.t_s, s.thrust_n / max_thrust_n, color="k", lw=1.0, label="thrust")
    for ax in (ax_r, ax_t):
        for k, name in enumerate(PHASES):
            sel = np.flatnonzero(s.phase == k)
            if sel.size:
                ax.axvspan(s.t_s[sel[0]], s.t_s[sel[-1]], color=PHASE_COLOURS[name], alpha=0.12)
        ax.grid(alpha=0.3)
    for k, name in enumerate(PHASES):
        sel = np.flatnonzero(s.phase == k)
        if sel.size:
            ax_t.text(s.t_s[sel[0]], 1.02, name, fontsize=8, va="bottom")
    ax_r.set(ylabel=angle_label("roll, pitch"), title=_title(run))
    ax_r.legend(fontsize=8)
    ax_t.set(xlabel="mission time [s]", ylabel="collective thrust [of full]", ylim=(0, 1.1))
    save_figure(fig, path, dpi=120)
    return path


#: The animation's look: a light background, the tether thick and crimson (it is 3 mm thick:
#: at true size it is a pixel or less), the weight gold, each frame's time and phase drawn on
#: it. Colours as RGB in [0, 1].
TETHER_RGB = (0.84, 0.08, 0.2)
#: The tether's radius as drawn in MuJoCo's frames (the model's is ``tether.radius_m``).
TETHER_DRAWN_RADIUS_M = 0.015
_SKY_RGB = ((1.0, 1.0, 1.0), (0.9, 0.92, 0.95))  # top, horizon
_FLOOR_RGB = ((0.86, 0.88, 0.9), (0.8, 0.82, 0.85))
_FRAME_SIZE = (480, 360)

#: Set when MuJoCo's renderer failed in this process: a second try after a failed GL
#: context aborts the process (libc++abi), so it is not tried again.
RENDER_FAILED: list[str] = []


def render_model(sc: Scenario, run: MissionRun) -> mujoco.MjModel:
    """The twin's model as the animation draws it: a light sky and floor, the tether's
    capsules thick and crimson (drawing only: the frames are recorded positions, nothing
    is simulated on this model).

    Args:
        sc: the Scenario the run flew (``twin.model.build_spec`` builds from it).
        run: the mission; the drone starts at its first position.

    Returns:
        The compiled model, the tether's capsules at least :data:`TETHER_DRAWN_RADIUS_M`
        thick and :data:`TETHER_RGB`, a skybox of ``_SKY_RGB``.
    """
    import mujoco

    from tetherperch.twin.model import build_spec

    spec = build_spec(sc, drone_pos_m=tuple(run.series.pos_m[0]))
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        width=256,
        height=256,
        rgb1=list(_SKY_RGB[0]),
        rgb2=list(_SKY_RGB[1]),
    )
    floor = spec.texture("grid")
    floor.rgb1, floor.rgb2 = list(_FLOOR_RGB[0]), list(_FLOOR_RGB[1])
    # emissive: the tether keeps its colour on the side the light does not reach
    spec.add_material(name="tether", rgba=[*TETHER_RGB, 1.0], emission=0.6, specular=0.0)
    for i in range(sc.twin.segments):
        seg = spec.geom(f"seg{i}")
        seg.size[0] = max(seg.size[0], TETHER_DRAWN_RADIUS_M)
        seg.material = "tether"
        seg.rgba = [*TETHER_RGB, 1.0]  # a geom's own colour overrides its material's
    return spec.compile()


def mujoco_frames(sc: Scenario, run: MissionRun, size: tuple[int, int]) -> list[np.ndarray] | None:
    """The run's recorded frames drawn by MuJoCo's offscreen renderer on
    :func:`render_model`, or None where it does not work (its GL backend is chosen at
    import: ``tetherperch._headless_gl_default``).

    A renderer that failed once is not tried again in the process: a second try after a
    failed GL context aborts it (libc++abi).

    Args:
        sc: the Scenario the run flew.
        run: the mission, with its recorded frames (``series.frame_qpos``).
        size: (width, height) of a frame in pixels.

    Returns:
        One RGB frame (height, width, 3) per recorded frame, or None.
    """
    if RENDER_FAILED:
        return None
    try:
        import mujoco

        model = render_model(sc, run)
        data = mujoco.MjData(model)
        renderer = mujoco.Renderer(model, height=size[1], width=size[0])
        cam = mujoco.MjvCamera()
        cam.lookat[:] = [0.0, -0.8, 0.2]
        cam.distance, cam.azimuth, cam.elevation = 4.2, 0.0, -10.0
        frames = []
        # shadows and reflections triple the cost of a frame in a software GL (mesa's
        # llvmpipe here: 180 ms against 52 ms at 480 x 360) and tell nothing about the mission
        off = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION)
        for q in run.series.frame_qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            for flag in off:
                renderer.scene.flags[flag] = False
            frames.append(renderer.render().copy())
        renderer.close()
        return frames
    except Exception as exc:  # no GL context on this machine: the matplotlib fallback draws it
        RENDER_FAILED.append(f"{type(exc).__name__}: {exc}")
        return None


def frame_phases(run: MissionRun) -> list[str]:
    """The phase of each recorded frame (:data:`~tetherperch.twin.mission.PHASES`): the
    phase of the sample nearest the frame's time."""
    s = run.series
    if s.t_s.size == 0:
        return ["" for _ in s.frame_t_s]
    k = np.abs(s.t_s[None, :] - np.asarray(s.frame_t_s)[:, None]).argmin(axis=1)
    return [PHASES[int(p)] for p in s.phase[k]]


def _font(size_px: int):
    """DejaVu Sans (matplotlib ships it) at ``size_px``; Pillow's own font without it."""
    from matplotlib import font_manager
    from PIL import ImageFont

    try:
        return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size_px)
    except OSError:
        return ImageFont.load_default(size_px)


def _overlay(frame: np.ndarray, t_s: float, phase: str, font):
    """The frame as a PIL image with its time and phase in a box at the top left, a swatch
    of the phase's colour (Fig. 8's) beside the name."""
    from matplotlib.colors import to_rgb
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    text = f"t = {t_s:5.2f} s   {phase}"
    _, y0, x1, y1 = draw.textbbox((10, 8), text, font=font)
    draw.rectangle((4, 4, x1 + 24, y1 + 4), fill=(255, 255, 255), outline=(60, 60, 60))
    draw.text((10, 8), text, fill=(0, 0, 0), font=font)
    if phase in PHASE_COLOURS:
        rgb = tuple(round(255 * c) for c in to_rgb(PHASE_COLOURS[phase]))
        draw.rectangle((x1 + 6, y0, x1 + 18, y1), fill=rgb)
    return img


def animate_mission(sc, run: MissionRun, path: Path, renderer: str = "auto") -> tuple[Path, str]:
    """An animated GIF of the mission at the recorded frame rate: a light background, the
    tether thick and crimson, each frame's mission time and phase at the top left.

    Args:
        sc: the Scenario the run flew (MuJoCo rebuilds its model from it).
        run: the mission, with its recorded frames.
        path: the GIF to write.
        renderer: ``"mujoco"``, ``"matplotlib"`` or ``"auto"`` (MuJoCo if it works).

    Returns:
        (``path``, the renderer used).
    """
    from PIL import Image

    ft = run.series.frame_t_s
    fps = 1.0 / np.median(np.diff(ft)) if ft.size > 1 else 25.0
    frames = mujoco_frames(sc, run, _FRAME_SIZE) if renderer in ("auto", "mujoco") else None
    used = "mujoco"
    if frames is None:
        used = "matplotlib"
        frames = _matplotlib_frames(sc, run)
    font = _font(16)
    phases = frame_phases(run)
    # each frame's palette by fast octree: 6x quicker than Pillow's median cut for a GIF's
    # save (0.5 s against 3 s for 168 frames), a file 40 % smaller, the same picture
    fast = Image.Quantize.FASTOCTREE
    images = [
        _overlay(f, float(t), p, font).quantize(256, method=fast)
        for f, t, p in zip(frames, ft, phases, strict=True)
    ]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000.0 / fps),
        loop=0,
        optimize=False,
    )
    return path, used


def _matplotlib_frames(sc, run: MissionRun) -> list[np.ndarray]:
    """Side view (y-z) of the recorded rope, drone and branch, one RGB array per frame."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=(_FRAME_SIZE[0] / 100, _FRAME_SIZE[1] / 100), dpi=100)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.13, top=0.88)  # the overlay on top
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    half = 0.5 * sc.drone.diagonal_m
    out = []
    s = run.series
    ys, zs = s.rope_m[..., 1], s.rope_m[..., 2]
    lim_y = (min(ys.min(), -0.5) - 0.3, max(ys.max(), 0.5) + 0.3)
    lim_z = (min(zs.min(), -0.5) - 0.3, max(zs.max(), 0.5) + 0.5)
    for i, t in enumerate(s.frame_t_s):
        ax.clear()
        ax.add_patch(Circle((0.0, 0.0), sc.branch.radius_m, color="tab:brown"))
        pts = s.rope_m[i]
        ax.plot(pts[:, 1], pts[:, 2], "-", color=TETHER_RGB, lw=2.5)
        ax.plot(pts[-1, 1], pts[-1, 2], "o", color="goldenrod", ms=6)
        k = int(np.argmin(np.abs(s.t_s - t)))
        p, roll = s.pos_m[k], s.roll_rad[k]
        arm = half * np.array([math.cos(roll), math.sin(roll)])
        ax.plot([p[1] - arm[0], p[1] + arm[0]], [p[2] - arm[1], p[2] + arm[1]], "k-", lw=3)
        ax.set(xlim=lim_y, ylim=lim_z, aspect="equal", xlabel="y [m]", ylabel="z [m]")
        ax.grid(alpha=0.3)
        canvas.draw()
        out.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return out
