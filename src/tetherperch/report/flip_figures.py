"""Flip figures in the style of the paper's Fig. 7 (§V-B).

The drone's path is dashed; its roll at each point is a bar (the arms, rotor to rotor) drawn
along the path; time is the grey shade of the bars, lighter early; the branch is a green
circle at the origin (drawn with ``flip.drawing``, as the env's frames are). The axes limits
hold everything drawn, the bars' half length round it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from tetherperch.flip.drawing import add_branch, bounds, roll_bars
from tetherperch.flip.evaluate import FlipTrajectory
from tetherperch.io import save_figure

__all__ = ["flip_comparison_figure", "plot_flip_comparison", "plot_flip_trajectory"]

_PANEL_WIDTH_IN = 6.0
_TEXT_HEIGHT_IN = 1.5  # two-line title, x label and tick labels around a panel


@dataclass(frozen=True)
class _Panel:
    """What one Fig. 7 panel draws, in metres (y, z)."""

    bars: np.ndarray  # (M, 2, 2) roll bars
    grey: np.ndarray  # (M,) grey level of each bar, lighter early
    path: np.ndarray  # (K, 2) the CoM while shown
    start: np.ndarray  # (2,)
    target: np.ndarray  # (2,) the final point
    disarm: np.ndarray | None  # (2,) where it disarmed
    branch_radius_m: float
    margin_m: float  # the bars' half length: room round the drawing

    def points(self) -> np.ndarray:
        """Every drawn point, the branch's extremes included (N, 2)."""
        r = self.branch_radius_m
        branch = np.array([[-r, -r], [r, r]])
        extra = [self.start, self.target] + ([] if self.disarm is None else [self.disarm])
        return np.vstack([self.bars.reshape(-1, 2), self.path, np.array(extra), branch])


def _panel(traj: FlipTrajectory, bar_every_s: float) -> _Panel:
    t = traj.time_s
    end = traj.disarm_time_s if np.isfinite(traj.disarm_time_s) else t[-1]
    shown = t <= end + 0.5  # the flip and a moment of hanging after the disarm
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    pick = np.flatnonzero(shown)[:: max(1, round(bar_every_s / dt))]
    half = 0.5 * traj.drone_diagonal_m / 2.0  # bars at half the real size, for legibility
    shade = (t[pick] - t[0]) / max(end - t[0], 1e-9)
    disarm = None
    if np.isfinite(traj.disarm_time_s):
        disarm = traj.pos_m[int(np.argmin(np.abs(t - traj.disarm_time_s)))]
    return _Panel(
        bars=roll_bars(traj.pos_m[pick], traj.roll_rad[pick], half),
        grey=np.clip(0.8 - 0.75 * shade, 0.05, 0.8),
        path=traj.pos_m[shown],
        start=traj.pos_m[0],
        target=np.asarray(traj.target_m, dtype=float),
        disarm=disarm,
        branch_radius_m=traj.branch_radius_m,
        margin_m=half,
    )


def _figure(panels: list[_Panel], trajs, titles: list[str]) -> Figure:
    """The panels side by side on shared limits that hold everything drawn; the figure's
    height follows the drawing's aspect, so equal axes fill it and no text is cut."""
    margin = max(p.margin_m for p in panels)
    y_lo, y_hi, z_lo, z_hi = bounds(np.vstack([p.points() for p in panels]), margin)
    aspect = (z_hi - z_lo) / (y_hi - y_lo)
    height = _PANEL_WIDTH_IN * 0.85 * aspect + _TEXT_HEIGHT_IN
    fig = Figure(figsize=(_PANEL_WIDTH_IN * len(panels), height), layout="constrained")
    axes = fig.subplots(1, len(panels), sharex=True, sharey=True, squeeze=False)[0]
    for ax, panel, traj, title in zip(axes, panels, trajs, titles, strict=True):
        _draw(ax, panel, traj, title)
        ax.set_xlim(y_lo, y_hi)
        ax.set_ylim(z_lo, z_hi)
    return fig


def flip_comparison_figure(
    trajs: list[FlipTrajectory], titles: list[str], bar_every_s: float = 0.06
) -> Figure:
    """Fig. 7-style panels of ``trajs`` side by side, on the same axes limits."""
    return _figure([_panel(t, bar_every_s) for t in trajs], trajs, titles)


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
    save_figure(flip_comparison_figure([traj], [title], bar_every_s), path, dpi=120)
    return path


def plot_flip_comparison(
    trajs: list[FlipTrajectory], titles: list[str], path: Path, bar_every_s: float = 0.06
) -> Path:
    """Fig. 7 (a) vs (b): trajectories side by side on the same axes limits."""
    save_figure(flip_comparison_figure(trajs, titles, bar_every_s), path, dpi=120)
    return path


def _draw(ax, panel: _Panel, traj: FlipTrajectory, title: str) -> None:
    """One Fig. 7 panel on ``ax``."""
    ax.add_collection(
        LineCollection(
            list(panel.bars),
            colors=[(g, g, g) for g in panel.grey],
            linewidths=2.5,
            label="drone (roll), grey = time",
        )
    )
    ax.plot(*panel.path.T, ls="--", color="C0", lw=1.2, label="path of the CoM")
    add_branch(ax, panel.branch_radius_m, label="branch")
    ax.plot(*panel.start, "o", color="0.6", ms=5, label="start")
    ax.plot(*panel.target, "x", color="C3", ms=8, label="final point")
    if panel.disarm is not None:
        ax.plot(*panel.disarm, "v", color="C2", ms=7, label=f"disarm at {traj.disarm_time_s:.2f} s")
    status = (
        f"failure: {traj.failure}"
        if traj.failure
        else ("success" if np.isfinite(traj.disarm_time_s) else "no disarm by t_max")
    )
    ax.set_title(f"{title}\n{status}")
    ax.set_aspect("equal")
    ax.set_xlabel("y [m] (horizontal)")
    ax.set_ylabel("z [m] (up, branch axis at 0)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
