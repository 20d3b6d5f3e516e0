"""The design's results and figures (paper §III-A, Eq. 1-2, capstan, Fig. 5): what
``tetherperch design`` prints and writes, and what the reproduce report reads.

The summary is :func:`tetherperch.kit.design.design_summary`; with a folder, the reachable
region and Fig. 5 (wrap time vs branch diameter and wraps) are drawn there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tetherperch.config import Scenario, load_scenario
from tetherperch.guards import numerics_checked_after, require_finite
from tetherperch.io import figure_file
from tetherperch.kit.design import DesignSummary, design_summary
from tetherperch.physics.design import PAPER_WRAP_TIME_S

__all__ = ["FIG_REGION", "FIG_WRAP_TIME", "NEVER_FIELDS", "design_results"]

FIG_REGION = "design_reachable_region.png"
FIG_WRAP_TIME = "design_wrap_time_fig5.png"

# Grids of the figures: branches a perching drone meets (20-200 mm), tethers it can carry.
_DIAMETERS_M = np.linspace(0.02, 0.20, 91)
_LENGTHS_M = np.linspace(0.5, 3.0, 101)
_WRAPS = np.arange(1, 6)


#: Fields of the summary where inf is the answer: the wraps never complete (the tether
#: goes slack) and so no taut-wrap speed exists. Any other non-finite value is an error.
NEVER_FIELDS = (
    "taut_contact_speed_mps",
    "contact_speed_used_mps",
    "paper_taut_contact_speed_mps",
    "wrap_time_s",
    "wrap_time_taut_s",
    "wrap_time_eq1_speed_s",
    "wrap_time_gravity_free_s",
    "paper_wrap_time_gravity_free_s",
    "paper_angle_wrap_time_s",
)


def design_results(sc: Scenario, out: Path | None = None, fmt: str = "png") -> DesignSummary:
    """The design summary (§III-A), and its figures (``fmt``: png, pdf or svg) in ``out``
    when given: the reachable region and Fig. 5.

    Raises:
        UserError: a non-finite number outside :data:`NEVER_FIELDS` (a degenerate Scenario).
    """
    with numerics_checked_after("design", sc):
        summary = design_summary(sc)
    require_finite(summary, "design", sc, allow_inf=NEVER_FIELDS)
    if out is not None:
        _figures(sc, out, fmt)
    return summary


def _figures(sc: Scenario, out: Path, fmt: str) -> None:
    from tetherperch.physics.tether import optimal_contact_angle, reachable_region
    from tetherperch.report.design_figures import plot_reachable_region

    g, a = sc.world.gravity_mps2, sc.approach
    region = reachable_region(
        _DIAMETERS_M,
        _LENGTHS_M,
        _WRAPS[:4],
        sc.drone.mass_kg,
        sc.tether.weight_mass_kg,
        sc.tether.friction_coefficient,
        g,
        contact_fraction=a.contact_fraction,
        taut_margin=a.wrap_margin,
    )
    plot_reachable_region(region, out / figure_file(FIG_REGION, fmt))
    # Fig. 5: the scenario's tether on each branch, at its swing speed and best contact angle.
    opt = optimal_contact_angle(
        sc.tether.length_m, _DIAMETERS_M, g, contact_fraction=a.contact_fraction
    )
    _fig5(sc, out, fmt, opt.contact_angle_rad)


def _fig5(sc: Scenario, out: Path, fmt: str, contact_angle_rad: np.ndarray) -> None:
    """Fig. 5: the wait from first contact to n wraps on each branch of the grid."""
    from tetherperch.physics.wrapping import taut_wrap_speed, wrap_time_grid
    from tetherperch.report.design_figures import plot_wrap_time

    g, a = sc.world.gravity_mps2, sc.approach
    l1 = (1.0 - a.contact_fraction) * sc.tether.length_m
    # the least taut-wrap speed binds at the first top, so one turn's bound holds for all
    taut = np.array(
        [
            taut_wrap_speed(0.5 * d, l1, 1, th, g) if np.isfinite(th) else np.nan
            for d, th in zip(_DIAMETERS_M, contact_angle_rad, strict=True)
        ]
    )
    ok = np.isfinite(taut)  # a branch too thick for the tether to reach over: no wrap
    wraps = np.union1d(_WRAPS, [sc.tether.wraps])  # the kit's star sits on its own curve
    times = wrap_time_grid(
        0.5 * _DIAMETERS_M,
        wraps,
        l1,
        np.where(ok, a.wrap_margin * taut, 1.0)[:, None],
        contact_angle_rad=np.where(ok, contact_angle_rad, 0.0)[:, None],
        gravity_mps2=g,
    )
    times = np.where(ok[:, None], times, np.inf)
    t = sc.tether
    paper = load_scenario("paper")  # the kit the paper flew (§V-A) and timed at 1.6 s
    same = (sc.branch.radius_m, t.length_m, t.wraps) == (
        paper.branch.radius_m,
        paper.tether.length_m,
        paper.tether.wraps,
    )
    kit = "the paper's kit (§V-A)" if same else "this kit"
    plot_wrap_time(
        _DIAMETERS_M,
        wraps,
        times,
        out / figure_file(FIG_WRAP_TIME, fmt),
        title=f"Fig. 5: wait from first contact to n wraps\n({t.length_m:g} m tether, "
        f"{a.wrap_margin:g} x the least taut-wrap speed, best contact angle)",
        kit=(
            sc.branch.diameter_m,
            t.wraps,
            f"{kit}: d = {sc.branch.diameter_m * 1e3:.0f} mm, L = {t.length_m:g} m, n = {t.wraps}",
        ),
        reference=(
            paper.branch.diameter_m,
            PAPER_WRAP_TIME_S,
            f"paper's flights (§V-A): ~{PAPER_WRAP_TIME_S:g} s for {paper.tether.wraps} wraps",
        ),
    )
