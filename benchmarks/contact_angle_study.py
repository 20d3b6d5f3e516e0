"""The contact-angle study of issue 17 (docs/geometry.md): the twin's approach aimed at
contact angles across [0, pi/2], each at the largest wrap margin its wind-up reaches within
the limits, and at pi/2 at smaller margins, over perturbed runs; writes the evidence file
the design's default is checked against (src/tetherperch/evidence/contact_angle_study.json).

    .venv/bin/python benchmarks/contact_angle_study.py [--runs 50] [--jobs 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import mujoco

from tetherperch.approach.windup import max_wrap_margin
from tetherperch.config import load_scenario
from tetherperch.io import write_text_atomic
from tetherperch.twin.approach_record import angle_case

OUT = Path(__file__).resolve().parents[1] / "src/tetherperch/evidence/contact_angle_study.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--margin-runs", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--swing", default="figure8", help="inplane or figure8 (default)")
    ap.add_argument("--table", action="store_true", help="print the stored result as markdown")
    args = ap.parse_args()
    if args.table:
        print_table(json.loads(OUT.read_text()))
        return
    sc = load_scenario("paper")
    cases = []
    t0 = time.perf_counter()
    angles = [0.0, math.pi / 8, math.pi / 4, 3 * math.pi / 8, math.pi / 2]
    plan = []
    for a in angles:
        s = replace(sc, approach=replace(sc.approach, contact_angle_rad=a))
        plan.append((a, math.floor(max_wrap_margin(s) * 100) / 100, args.runs))
    plan += [(math.pi / 2, m, args.margin_runs) for m in (1.15, 1.25, 1.3)]
    for a, m, n in plan:
        c = angle_case(sc, a, m, range(n), swing=args.swing, jobs=args.jobs)
        cases.append(c)
        print(
            f"theta {a:.3f} margin {m:.2f} v {c.planned_speed_mps:.2f}: {c.wrapped}/{c.runs} "
            f"wrap {c.mean_wrap_time_s:.2f} s turns {c.mean_wound_turns:.2f} "
            f"E {c.mean_energy_j:.0f} J peak {c.mean_peak_speed_mps:.2f} m/s {c.outcomes} "
            f"[{time.perf_counter() - t0:.0f} s]",
            flush=True,
        )
    doc = {
        "command": "python benchmarks/contact_angle_study.py "
        f"--runs {args.runs} --margin-runs {args.margin_runs} --swing {args.swing}",
        "swing": args.swing,
        "date": datetime.date.today().isoformat(),
        "mujoco": mujoco.__version__,
        "preset": "paper",
        "cases": [dataclasses.asdict(c) for c in cases],
    }
    write_text_atomic(OUT, json.dumps(doc, indent=1) + "\n")
    print(f"wrote {OUT}")


def print_table(doc: dict) -> None:
    """The stored study as the markdown table of docs/geometry.md."""
    print(f"{doc['command']} ({doc['date']}, mujoco {doc['mujoco']}):\n")
    print(
        "| θ aimed [rad] | margin | weight's speed [m/s] | wound the capstan's turns | "
        "failures | wrap time [s] | turns wound | drone's energy [J] | drone's peak speed [m/s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for c in doc["cases"]:
        fails = ", ".join(f"{k} {v}" for k, v in sorted(c["outcomes"].items())) or "-"
        wt = c["mean_wrap_time_s"]
        print(
            f"| {c['contact_angle_rad']:.3f} | {c['wrap_margin']:.2f} | "
            f"{c['planned_speed_mps']:.2f} | {c['wrapped']}/{c['runs']} | {fails} | "
            f"{'-' if wt is None or wt != wt else f'{wt:.2f}'} | {c['mean_wound_turns']:.2f} | "
            f"{c['mean_energy_j']:.0f} | {c['mean_peak_speed_mps']:.2f} |"
        )


if __name__ == "__main__":
    main()
