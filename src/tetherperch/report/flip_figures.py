"""Flip figures in the style of the paper's Fig. 7 (§V-B).

The drone's path is dashed; its roll at each point is a bar (the arms, rotor to rotor) drawn
along the path; time is the grey shade of the bars, lighter early; the branch is a green
circle at the origin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from tetherperch.flip.evaluate import FlipTrajectory
from tetherperch.io import save_figure

__all__ = ["plot_flip_comparison", "plot_flip_trajectory"]


def plot_flip_trajectory(
    traj: FlipTrajectory, path: Path, title: str = "Flip trajectory", bar_every_s: float = 0.06
) -> Path:
    """Fig. 7-style plot of one flip: path, roll bars shaded by time, the branch.

    Args:
        traj: the recorded episode.
        path: PNG to write.
        title: figure title.
        bar_every_s: time between two roll bars.

    Returns:
        ``path``.
    """
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    _draw(fig.add_subplot(), traj, title, bar_every_s)
    save_figure(fig, path, dpi=120)
    return path


def plot_flip_comparison(
    trajs: list[FlipTrajectory], titles: list[str], path: Path, bar_every_s: float = 0.06
) -> Path:
    """Fig. 7 (a) vs (b): trajectories side by side on the same axes limits."""
    fig = Figure(figsize=(6.0 * len(trajs), 5.6), layout="constrained")
    axes = fig.subplots(1, len(trajs), sharex=True, sharey=True, squeeze=False)[0]
    for ax, traj, title in zip(axes, trajs, titles, strict=True):
        _draw(ax, traj, title, bar_every_s)
    save_figure(fig, path, dpi=120)
    return path


def _draw(ax, traj: FlipTrajectory, title: str, bar_every_s: float) -> None:
    """One Fig. 7 panel on ``ax``."""
    t = traj.time_s
    end = traj.disarm_time_s if np.isfinite(traj.disarm_time_s) else t[-1]
    shown = t <= end + 0.5  # the flip and a moment of hanging after the disarm
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    pick = np.flatnonzero(shown)[:: max(1, round(bar_every_s / dt))]
    half = 0.5 * traj.drone_diagonal_m / 2.0  # bars at half the real size, for legibility
    y, z, a = traj.pos_m[pick, 0], traj.pos_m[pick, 1], traj.roll_rad[pick]
    ends = np.stack(
        [
            np.column_stack([y - half * np.cos(a), z - half * np.sin(a)]),
            np.column_stack([y + half * np.cos(a), z + half * np.sin(a)]),
        ],
        axis=1,
    )
    shade = (t[pick] - t[0]) / max(end - t[0], 1e-9)
    grey = np.clip(0.8 - 0.75 * shade, 0.05, 0.8)

    ax.add_collection(
        LineCollection(
            ends,
            colors=[(g, g, g) for g in grey],
            linewidths=2.5,
            label="drone (roll), grey = time",
        )
    )
    ax.plot(
        traj.pos_m[shown, 0],
        traj.pos_m[shown, 1],
        ls="--",
        color="C0",
        lw=1.2,
        label="path of the CoM",
    )
    ax.add_patch(Circle((0.0, 0.0), traj.branch_radius_m, color="green", alpha=0.8, label="branch"))
    ax.plot(*traj.pos_m[0], "o", color="0.6", ms=5, label="start")
    ax.plot(*traj.target_m, "x", color="C3", ms=8, label="final point")
    if np.isfinite(traj.disarm_time_s):
        k = int(np.argmin(np.abs(t - traj.disarm_time_s)))
        ax.plot(
            *traj.pos_m[k], "v", color="C2", ms=7, label=f"disarm at {traj.disarm_time_s:.2f} s"
        )
    status = (
        f"failure: {traj.failure}"
        if traj.failure
        else ("success" if np.isfinite(traj.disarm_time_s) else "no disarm by t_max")
    )
    ax.set_title(f"{title}\n{status}")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("y [m] (horizontal)")
    ax.set_ylabel("z [m] (up, branch axis at 0)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
