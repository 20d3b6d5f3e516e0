"""``tetherperch design``: the perching kit's numbers (Eq. 1-2, capstan, Fig. 5).

Prints the minimum tether length, the wraps that hold, the holding margin, the contact speed
and angle and the wrap time; ``--out`` adds the reachable region and Fig. 5 (wrap time vs
branch diameter and wraps). The numbers and figures: report/design_outputs.py (the
reproduce report reads the same); here the options and the table.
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
from tetherperch.report.design_outputs import FIG_REGION, FIG_WRAP_TIME, design_results


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``design``."""
    add_common_output(p)


def _fmt_time(t: float) -> str:
    return f"{t:.2f} s" if math.isfinite(t) else "never (tether goes slack)"


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Print the design summary; figures to --out."""
    out = out_dir(args.out)
    s = design_results(sc, out, args.format)
    if args.json:
        print_json(s.to_dict())
        return 0
    print_table(
        f"Perching-kit design ({sc.name} preset, §III-A)",
        [
            ("branch diameter d", f"{sc.branch.diameter_m:.3f} m"),
            ("tether length L / wraps n", f"{sc.tether.length_m:g} m / {s.wraps}"),
            (
                "min tether length (Eq. 2)",
                f"{s.min_tether_length_m:.3f} m" + ("" if s.length_ok else "  TOO SHORT"),
            ),
            ("wraps that hold (capstan)", f"{s.wraps_to_hold}"),
            (
                "holding margin at n wraps",
                f"{s.holding_margin:.1f}x" + ("" if s.holds else "  SLIPS"),
            ),
            (
                "contact angle (least weight energy, Eq. 1)",
                f"{s.contact_angle_rad:.3f} rad  (paper: pi/2 = 1.571)",
            ),
            (
                "contact speed (Eq. 1)",
                f"{s.contact_speed_mps:.2f} m/s  (least speed, at theta = "
                f"{s.min_speed_contact_angle_rad:.2f}: {s.min_speed_contact_speed_mps:.2f} m/s)",
            ),
            ("least speed for a taut wrap", f"{s.taut_contact_speed_mps:.2f} m/s"),
            (
                "swing speed used",
                f"{s.contact_speed_used_mps:.2f} m/s "
                f"({sc.approach.wrap_margin:g} x the least taut-wrap speed)",
            ),
            ("wrap time, n wraps", f"{_fmt_time(s.wrap_time_s)}  (paper: about 1.6 s)"),
            ("free tether after wrapping", f"{s.drone_side_length_m:.2f} m"),
        ],
    )
    if out is not None:
        region, fig5 = (out / figure_file(f, args.format) for f in (FIG_REGION, FIG_WRAP_TIME))
        print(f"figures: {region}, {fig5}")
    return 0
