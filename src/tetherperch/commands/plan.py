"""``tetherperch plan``: one flight plan for the whole manoeuvre (approach, flip, disarm).

Composes the approach set-points (§III-A, §V-C) with the chosen flip controller's roll and
thrust set-points rolled out on the nominal flip model (§III-B), then disarm; see
``tetherperch.mission`` and docs/plan.md. Prints the limits and margins; ``--out DIR`` writes
``plan_enu.csv``, ``plan_ned.csv`` (PX4's NED/FRD), ``plan.json`` (both frames and the
summary) and ``plan.png``. Files are written to temporary names and renamed once all are
ready, so an error leaves no half-written plan behind.

``--twin`` then flies the plan in the MuJoCo twin row by row as written (the approach rows
as position set-points, the flip rows as roll and collective set-points, disarm at the first
disarm row; ``twin.mission.replay_plan``) and reports how it ends: the check before the
plan is flown (about 5 s of one core). With ``--out`` it adds ``plan_twin.png``, the
replay's path round the branch (Fig. 8's view).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

from tetherperch.commands._output import _clean, add_common_output, out_dir, print_json, print_table
from tetherperch.commands.simulate import add_swing_argument, check_swing, require_twin
from tetherperch.config import Scenario
from tetherperch.guards import numerics_checked_after, require_finite
from tetherperch.io import atomic_path, write_text_atomic
from tetherperch.mission import COLUMNS, PLAN_CONTROLLERS, FlightPlan, plan_flight, to_ned

FILES = {
    "enu_csv": "plan_enu.csv",
    "ned_csv": "plan_ned.csv",
    "json": "plan.json",
    "figure": "plan.png",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``plan``."""
    add_common_output(p, json_help="print the summary and the file paths as one JSON object")
    p.add_argument(
        "--controller",
        default="baseline",
        help=f"flip controller: {' or '.join(PLAN_CONTROLLERS)} (default: baseline)",
    )
    add_swing_argument(p)
    p.add_argument(
        "--twin",
        action="store_true",
        help="fly the plan as written in the MuJoCo twin and report its outcome (about 1 min)",
    )


def write_csv(plan: FlightPlan, path: Path) -> Path:
    """The plan's rows under a header of :data:`~tetherperch.mission.COLUMNS`."""
    cols = plan.columns()
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for i in range(plan.time_s.size):
            w.writerow([cols[c][i] if c == "phase" else f"{cols[c][i]:.9g}" for c in COLUMNS])
    return path


def _frame_dict(plan: FlightPlan) -> dict[str, Any]:
    cols = plan.columns()
    return {
        "frame": plan.frame,
        "columns": {
            c: [str(v) for v in cols[c]] if c == "phase" else cols[c].tolist() for c in COLUMNS
        },
    }


def write_json(enu: FlightPlan, ned: FlightPlan, path: Path) -> Path:
    """Summary plus both frames, column-oriented (one list per column)."""
    obj = {"summary": enu.summary.to_dict(), "enu": _frame_dict(enu), "ned": _frame_dict(ned)}
    write_text_atomic(path, json.dumps(_clean(obj)) + "\n")
    return path


def write_plan(
    enu: FlightPlan, out: Path, twin=None, branch_radius_m: float = 0.0
) -> dict[str, str]:
    """Write the four files to ``out`` (and ``plan_twin.png`` of a twin replay
    ``twin``, a ``MissionRun``); returns their paths by key."""
    from tetherperch.report.plan_figures import plot_plan

    names = dict(FILES) if twin is None else {**FILES, "twin_figure": TWIN_FIGURE}
    ned = to_ned(enu)
    # every file to a temporary name (io.atomic_path); all renamed only when all are whole
    with contextlib.ExitStack() as stack:
        tmp = {k: stack.enter_context(atomic_path(out / name)) for k, name in names.items()}
        write_csv(enu, tmp["enu_csv"])
        write_csv(ned, tmp["ned_csv"])
        write_json(enu, ned, tmp["json"])
        plot_plan(enu, tmp["figure"], title=f"Flight plan, {enu.summary.controller} flip")
        if twin is not None:
            from tetherperch.report.mission_figures import plot_mission_path

            title = (
                f"The plan ({enu.summary.swing} swing, {enu.summary.controller} flip) flown "
                f"in the twin: {twin.outcome} ({twin.wound_turns:.2f} turns wound)"
            )
            plot_mission_path(twin, tmp["twin_figure"], branch_radius_m, title=title)
    return {k: str(out / name) for k, name in names.items()}


#: The twin replay's path, written by ``--twin --out``.
TWIN_FIGURE = "plan_twin.png"


def twin_summary(run) -> dict[str, Any]:
    """What a twin replay (a ``MissionRun``) says about the plan, JSON-ready."""
    from tetherperch.twin.mission import mission_row

    return mission_row(run)


def _rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    def pct(a: float, b: float) -> str:
        return f"{a / b:.0%} of limit"

    disarm = s["disarm_time_s"]
    return [
        ("duration", f"{s['duration_s']:.2f} s"),
        ("approach (flip starts at)", f"{s['approach_duration_s']:.2f} s"),
        ("first contact", f"{s['contact_time_s']:.2f} s"),
        ("disarm", "never (flip failed)" if not math.isfinite(disarm) else f"{disarm:.2f} s"),
        ("binding approach limit", s["binding_limit"]),
        (
            "approach peak tilt",
            f"{s['approach_peak_tilt_rad']:.3f} rad "
            f"({pct(s['approach_peak_tilt_rad'], s['max_tilt_rad'])})",
        ),
        (
            "peak speed",
            f"{s['peak_speed_mps']:.2f} m/s ({pct(s['peak_speed_mps'], s['max_speed_mps'])})",
        ),
        (
            "approach peak acceleration",
            f"{s['approach_peak_accel_mps2']:.2f} m/s² "
            f"({pct(s['approach_peak_accel_mps2'], s['max_accel_mps2'])})",
        ),
        (
            "approach peak thrust",
            f"{s['approach_peak_thrust']:.3f} of max (hover {s['hover_thrust']:.3f})",
        ),
        ("flip thrust", f"{s['flip_thrust']:.3f} of max"),
        (
            "flip peak tension vs capstan",
            f"{s['flip_peak_tension_n']:.1f} N / {s['capstan_limit_n']:.0f} N "
            f"(margin x{s['tension_margin']:.1f})",
        ),
        (
            "flip (nominal rollout)",
            "disarmed" if s["flip_success"] else f"FAILED: {s['flip_failure']}",
        ),
        (
            "rotors clear the branch",
            "yes" if s["brake_clears_branch"] else "NO: the approach brings a rotor to the branch",
        ),
        ("approach -> flip jump", f"{s['joint_jump_m']:.3g} m"),
    ]


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Plan, fly it in the twin with ``--twin``, write the files when ``--out`` is given,
    print the summary (table or --json)."""
    check_swing(args.swing)
    if args.twin:
        require_twin("plan --twin")
    with numerics_checked_after("plan", sc):
        plan = plan_flight(sc, args.controller, swing=args.swing)
    require_finite(plan, "plan", sc, allow_inf=("tension_margin",), allow_nan=("disarm_time_s",))
    out = out_dir(args.out)
    twin = None
    if args.twin:
        from tetherperch.twin.mission import mission_row, replay_plan, require_stable

        if not args.json:
            print("flying the plan in the twin (about 5 s) ...", file=sys.stderr)
        twin = replay_plan(sc, plan)
        require_stable([mission_row(twin)], sc, "plan --twin")
    paths = write_plan(plan, out, twin, sc.branch.radius_m) if out is not None else {}
    summary = plan.summary.to_dict()
    extra = {"twin": twin_summary(twin)} if twin is not None else {}
    if args.json:
        print_json({**summary, **extra, "rows": int(plan.time_s.size), "paths": paths})
        return 0
    rows = [("rows", f"{plan.time_s.size}"), *_rows(summary)]
    if twin is not None:
        rows.append(("twin replay", _twin_line(twin)))
    print_table(f"Flight plan, {args.controller} flip, {args.swing} swing ({sc.name})", rows)
    print(f"plan files: {out}" if out is not None else "no files written (use --out DIR)")
    return 0


def _twin_line(run) -> str:
    turns = f"{run.wound_turns:.2f} turns wound"
    if run.outcome == "perched":
        return f"perched ({turns}, disarm at {run.disarm_time_s:.2f} s)"
    return f"NOT PERCHED: {run.outcome} ({turns})"


__all__ = [
    "FILES",
    "TWIN_FIGURE",
    "add_arguments",
    "run",
    "twin_summary",
    "write_csv",
    "write_json",
    "write_plan",
]
