"""The twin's convergence study: the wrap and capstan cases over the rope's numerics.

Run: ``.venv/bin/python benchmarks/twin_convergence.py`` (``--json``; about 1 min).

Each row is one variant of the paper preset's twin (``twin.*`` overrides, the rest the
defaults): the wrap case of ``twin.studies.wrap_study`` (the three wraps' times against the
Fig. 5 ODE, in %; ``inf``: not reached) on the 1.6 m rope and on a 2.0 m one (N scaled to
keep the capsules' lengths), and the capstan case's slip onset against exp(mu pi), with the
deepest capsule centre inside the branch (negative: none) and the widest junction opening.
docs/twin.md keeps the table.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from tetherperch.config import load_scenario
from tetherperch.twin.studies import capstan_study, wrap_study

STEP_1MS = {"timestep_s": 0.001, "contact_timeconst_s": 0.002}
STEP_05MS = {"timestep_s": 0.0005, "contact_timeconst_s": 0.001}
STEP_2MS = {"timestep_s": 0.002, "contact_timeconst_s": 0.004}

#: (label, twin overrides); the defaults are subchains of 6, 72 capsules (short
#: over the weight's 0.55 of the rope, long / short 3), 1 ms.
VARIANTS: tuple[tuple[str, dict], ...] = (
    ("defaults (1 ms)", {}),
    ("capsules equal (taper 1)", {"segment_taper": 1.0}),
    ("capsules equal, 0.5 ms", {"segment_taper": 1.0, **STEP_05MS}),
    ("0.5 ms", STEP_05MS),
    ("2 ms", STEP_2MS),
    ("N = 48 (the previous rope's count)", {"segments": 48}),
    ("N = 96", {"segments": 96}),
    ("sub-chains of 3", {"subchain_segments": 3}),
    ("sub-chains of 12", {"subchain_segments": 12}),
    ("impratio 1", {"impratio": 1.0}),
    ("impratio 10", {"impratio": 10.0}),
    ("armature 3e-5", {"rope_armature_kg_m2": 3e-5}),
    ("serial chain", {"rope_model": "chain"}),
    (
        "previous twin (serial chain, 40 equal, 0.5 ms, noslip 10, impratio 1)",
        {
            "rope_model": "chain",
            "segments": 40,
            "segment_taper": 1.0,
            "noslip_iterations": 10,
            "impratio": 1.0,
            **STEP_05MS,
        },
    ),
)


def _pct(x: np.ndarray) -> list[float]:
    return [round(float(v) * 100, 2) if math.isfinite(v) else math.inf for v in x]


def row(label: str, over: dict) -> dict:
    sc = load_scenario("paper").with_values(twin=over)
    short = wrap_study(sc)
    n_long = round(sc.twin.segments * 2.0 / sc.tether.length_m)
    long = wrap_study(sc.with_values(tether={"length_m": 2.0}, twin={"segments": n_long}))
    cap = capstan_study(sc)
    return {
        "variant": label,
        "wrap_1_6m_pct": _pct(short.relative_error),
        "wrap_2_0m_pct": _pct(long.relative_error),
        "capstan_pct": round(cap.relative_error * 100, 2),
        "deepest_centre_inside_mm": round(
            max(short.max_penetration_m, long.max_penetration_m, cap.max_penetration_m) * 1e3, 2
        ),
        "junction_gap_mm": round(max(short.max_junction_gap_m, long.max_junction_gap_m) * 1e3, 2),
        "stable": short.finite and long.finite,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    rows = [row(label, over) for label, over in VARIANTS]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    head = ["variant", "wraps, 1.6 m [%]", "wraps, 2.0 m [%]", "capstan [%]"]
    head += ["deepest centre inside [mm]", "junction gap [mm]", "stable"]
    print("| " + " | ".join(head) + " |")
    print("| --- | --- | --- | ---: | ---: | ---: | --- |")
    for r in rows:
        w1 = ", ".join(f"{v:+.1f}" for v in r["wrap_1_6m_pct"])
        w2 = ", ".join(f"{v:+.1f}" for v in r["wrap_2_0m_pct"])
        print(
            f"| {r['variant']} | {w1} | {w2} | {r['capstan_pct']:+.1f} | "
            f"{r['deepest_centre_inside_mm']:.2f} | {r['junction_gap_mm']:.2f} | {r['stable']} |"
        )


if __name__ == "__main__":
    main()
