"""The flight plan over time: position, attitude and thrust with the phases shaded (§V, Fig. 9).

Built on :class:`matplotlib.figure.Figure` (no pyplot state), so it is safe in tests.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from tetherperch.io import save_figure
from tetherperch.mission import FlightPlan
from tetherperch.report.style import angle_label

__all__ = ["plot_plan"]


def _spans(plan: FlightPlan) -> list[tuple[str, float, float]]:
    """(phase, start, end) of each run of equal phase along the rows."""
    change = np.flatnonzero(plan.phase[1:] != plan.phase[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [plan.time_s.size]])
    t = plan.time_s
    return [
        (str(plan.phase[a]), float(t[a]), float(t[b] if b < t.size else t[-1]))
        for a, b in zip(starts, ends, strict=True)
    ]


def plot_plan(plan: FlightPlan, path: Path, title: str = "Flight plan") -> Path:
    """Position, roll/pitch/yaw (degrees) and normalised thrust over time, phases shaded
    and named.

    Args:
        plan: the plan (either frame; the axis labels say which).
        path: the figure to write (png, pdf or svg, from the suffix; a temporary name of
            :func:`~tetherperch.io.atomic_path` keeps it).
        title: figure title.

    Returns:
        ``path``.
    """
    fig = Figure(figsize=(10.0, 7.6), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    t = plan.time_s
    world = "ENU" if plan.frame.startswith("ENU") else "NED"
    for i, name in enumerate(("x", "y", "z")):
        axes[0].plot(t, plan.pos_m[:, i], label=f"{name} ({world})")
    axes[0].set_ylabel("position [m]")
    for i, name in enumerate(("roll", "pitch", "yaw")):
        axes[1].plot(t, np.degrees(plan.euler_rad[:, i]), label=name)
    axes[1].set_ylabel(angle_label("roll, pitch, yaw"))
    axes[2].plot(t, plan.thrust, color="k", label="collective thrust")
    axes[2].set_ylabel("thrust / max thrust")
    axes[2].set_ylim(-0.05, 1.05)
    axes[2].set_xlabel("time [s]")
    shades = ("#e8eef7", "#f7efe3")
    for k, (phase, a, b) in enumerate(_spans(plan)):
        for ax in axes:
            ax.axvspan(a, b, color=shades[k % 2], zorder=0, lw=0)
        axes[0].text(
            0.5 * (a + b),
            1.0,
            phase,
            transform=axes[0].get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=8,
            rotation=30,
        )
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title} ({plan.frame})")
    save_figure(fig, path, dpi=120)
    return path
