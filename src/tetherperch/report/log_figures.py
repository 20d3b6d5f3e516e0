"""Figures of a flown PX4 log (paper Fig. 8: position, Fig. 9: angles and thrust).

Lines break at the position gaps (motion-capture drop-outs), which are shaded; nothing is
drawn across them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from tetherperch.io import save_figure
from tetherperch.report.style import angle_label
from tetherperch.report.ulog import FlightLog, break_at_gaps


def _shade_gaps(ax, log: FlightLog, label: bool) -> None:
    for i, (a, b) in enumerate(log.gaps):
        ax.axvspan(a, b, color="0.85", lw=0, label="position gap" if label and i == 0 else None)


def integrity_mark(log: FlightLog) -> str:
    """A title suffix for a log that is not complete: its figures show only what survived."""
    return "" if log.integrity == "complete" else f"\n{log.integrity.upper()} LOG: partial data"


def plot_position(log: FlightLog, path: Path, plan=None) -> Path:
    """Fig. 8: local position (NED) over time, broken and shaded at the gaps.

    ``plan``: a :class:`~tetherperch.report.compare.PlanComparison`, drawn dashed.
    """
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.add_subplot()
    t, p = break_at_gaps(log.position_t_s, log.position_ned_m, log.gaps)
    for k, name in enumerate(("north x", "east y", "down z")):
        if np.isfinite(p[:, k]).any():
            (line,) = ax.plot(t, p[:, k], lw=1.2, label=f"{name}, flown")
        else:
            (line,) = ax.plot([], [], lw=1.2, label=f"{name}: not valid in this log")
        if plan is not None:
            ax.plot(
                plan.t_s,
                plan.pos_ned_m[:, k],
                lw=1.0,
                ls="--",
                color=line.get_color(),
                label=f"{name}, plan",
            )
    _shade_gaps(ax, log, label=True)
    ax.set_xlabel("time since log start [s]")
    ax.set_ylabel("local position, NED [m]")
    ax.set_title(
        f"Position (cf. paper Fig. 8): {Path(log.path).name}, {len(log.gaps)} gap(s)"
        + integrity_mark(log),
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    save_figure(fig, path, dpi=120)
    return path


def plot_attitude_thrust(log: FlightLog, path: Path) -> Path:
    """Fig. 9: roll, pitch, yaw (flown solid, set-point dashed) and the normalised thrust."""
    panels = 3 if log.battery_t_s is not None else 2
    fig = Figure(figsize=(7.5, 2.4 * panels + 0.6), layout="constrained")
    axes = fig.subplots(panels, 1, sharex=True)
    ax = axes[0]
    for k, name in enumerate(("roll", "pitch", "yaw")):
        (line,) = ax.plot(log.attitude_t_s, np.degrees(log.euler_rad[:, k]), lw=1.0, label=name)
        ax.plot(
            log.setpoint_t_s,
            np.degrees(log.setpoint_euler_rad[:, k]),
            lw=0.8,
            ls="--",
            color=line.get_color(),
            label=f"{name} set-point",
        )
    ax.set_ylabel(angle_label("roll, pitch, yaw"))
    ax.legend(fontsize=7, ncol=3)
    axes[1].plot(log.setpoint_t_s, log.thrust_normalised, color="C3", lw=1.0)
    axes[1].set_ylabel("thrust set-point [0-1]")
    axes[1].set_ylim(-0.02, 1.02)
    if panels == 3:
        axes[2].plot(log.battery_t_s, log.battery_voltage_v, color="C2", lw=1.0)
        axes[2].set_ylabel("battery [V]")
    for a in axes:
        _shade_gaps(a, log, label=False)
        a.grid(alpha=0.3)
    axes[-1].set_xlabel("time since log start [s]")
    fig.suptitle(
        f"Angles and thrust (cf. paper Fig. 9): {Path(log.path).name}" + integrity_mark(log),
        fontsize=10,
    )
    save_figure(fig, path, dpi=120)
    return path
