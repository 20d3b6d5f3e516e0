"""The energy budget's results and figure (paper §III-C, Fig. 10): what ``tetherperch energy``
prints and writes, and what the reproduce report reads."""

from __future__ import annotations

from pathlib import Path

from tetherperch.config import Scenario
from tetherperch.guards import numerics_checked_after, require_finite
from tetherperch.io import figure_file
from tetherperch.kit.energy import EnergyBudget, energy_budget

__all__ = ["FIGURE", "energy_results"]

FIGURE = "energy_operating_time.png"


def energy_results(
    sc: Scenario,
    out: Path | None = None,
    added_mass_fraction: float | None = None,
    fmt: str = "png",
    name: str = "energy.added_mass_fraction",
) -> EnergyBudget:
    """The budget (§III-C; ``added_mass_fraction`` None: the Scenario's kit, else the override
    the user gave as ``name``), and its figure (Fig. 10, ``fmt``: png, pdf or svg) in ``out``
    when given.

    Raises:
        UserError: a non-finite number other than the break-even share (a degenerate
            Scenario).
    """
    with numerics_checked_after("energy", sc):
        b = energy_budget(sc, added_mass_fraction, name)
    require_finite(b, "energy", sc, allow_inf=("break_even_perch_share",))
    if out is not None:
        from tetherperch.report.energy_figures import plot_operating_time

        plot_operating_time(sc, out / figure_file(FIGURE, fmt), added_mass_fraction)
    return b
