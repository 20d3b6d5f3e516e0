"""Energy figures (paper §III-C, Fig. 10): operating time against the perched share."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from tetherperch.config import Scenario
from tetherperch.io import save_figure
from tetherperch.kit.energy import energy_budget, flight_time_s, operating_time_s


def plot_operating_time(sc: Scenario, path: Path, added_mass_fraction: float | None = None) -> Path:
    """Operating time on one battery vs the share of it spent perched, kit vs free drone.

    The free drone cannot perch, so its line is flat at its hover flight time; the kit drone
    starts lower (added mass, one perch manoeuvre) and crosses it at the break-even share.
    """
    b = energy_budget(sc, added_mass_fraction)
    share = np.linspace(0.0, 0.6, 301)
    t_kit = operating_time_s(sc, share, b.added_mass_fraction)
    t_free = np.full_like(share, float(flight_time_s(sc)))
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(share * 100, t_free / 60, label="free drone (no kit, cannot perch)", color="0.4")
    ax.plot(
        share * 100,
        t_kit / 60,
        label=f"perching drone (+{b.added_mass_fraction:.0%} mass)",
        color="C0",
    )
    if np.isfinite(b.break_even_perch_share):
        x = b.break_even_perch_share * 100
        ax.axvline(x, color="C3", ls=":", lw=1)
        ax.annotate(
            f"break-even {x:.1f} % perched",
            (x, b.flight_time_free_s / 60),
            xytext=(8, -24),
            textcoords="offset points",
            color="C3",
        )
    ax.set_xlabel("share of operating time perched [%]")
    ax.set_ylabel("operating time on one battery [min]")
    ax.set_title("Energy budget (paper §III-C)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    save_figure(fig, path, dpi=120)
    return path
