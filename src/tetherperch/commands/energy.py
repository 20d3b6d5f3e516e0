"""``tetherperch energy``: hover power, flight time with and without the kit, break-even.

The budget and Fig. 10: report/energy_outputs.py (the reproduce report reads the same); here
the options and the table.
"""

from __future__ import annotations

import argparse
import math

from tetherperch.commands._output import (
    add_common_output,
    figure_file,
    out_dir,
    print_json,
    print_table,
)
from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.report.energy_outputs import FIGURE, energy_results


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``energy``."""
    add_common_output(p)
    p.add_argument(
        "--added-mass-fraction",
        type=float,
        metavar="F",
        help="mass the kit adds, as a share of the drone (default: the Scenario's kit, "
        "(tether.weight_mass_kg + tether rope) / drone.mass_kg; the paper's 0.08 is "
        "energy.added_mass_fraction)",
    )


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Print the energy budget; figures to --out."""
    f = args.added_mass_fraction
    if f is not None and not (math.isfinite(f) and 0.0 <= f < 10.0):
        raise UserError(f"--added-mass-fraction = {f!r}: expected a finite number in [0, 10)")
    out = out_dir(args.out)
    b = energy_results(sc, out, f, args.format, "--added-mass-fraction")
    if args.json:
        print_json(b.to_dict())
        return 0
    print_table(
        f"Energy budget ({sc.name} preset, §III-C)",
        [
            ("hover power, free drone", f"{b.hover_power_w:.1f} W"),
            ("hover power, with kit", f"{b.hover_power_kit_w:.1f} W"),
            ("usable battery energy", f"{b.usable_energy_j / 3600:.1f} Wh"),
            (
                "added mass",
                f"{b.added_mass_kg * 1000:.0f} g ({b.added_mass_fraction:.1%}"
                + (", the kit)" if f is None else ", --added-mass-fraction)"),
            ),
            ("flight time, free", f"{b.flight_time_free_s / 60:.2f} min"),
            ("flight time, with kit", f"{b.flight_time_kit_s / 60:.2f} min"),
            ("flight time lost", f"{b.flight_time_loss:.1%}  (paper: about 12 % for 8 % mass)"),
            (
                "break-even perching share",
                (
                    f"{b.break_even_perch_share:.1%}"
                    if math.isfinite(b.break_even_perch_share)
                    else "never: no perched share pays the kit back"
                )
                + "  (paper: at least 12 % for 8 % mass)",
            ),
        ],
    )
    if out is not None:
        print(f"figure: {out / figure_file(FIGURE, args.format)}")
    return 0
