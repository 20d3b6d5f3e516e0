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

``--record FILE.mcap`` writes the plan's rows as ROS 2 messages in an MCAP file
(docs/recording.md). ``--px4-bag FILE.mcap`` writes the plan as the px4_msgs stream a PX4
offboard companion sends over the uXRCE-DDS bridge, with the branch placed in PX4's local
frame (``--branch-position-ned``, ``--branch-heading-deg``) and the set-points resampled
(``--px4-rate-hz``); ``tetherperch.record.px4``, docs/plan.md.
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

from tetherperch.commands._output import (
    add_common_output,
    json_safe,
    out_dir,
    print_json,
    print_table,
)
from tetherperch.commands.simulate import (
    add_record_argument,
    add_swing_argument,
    check_swing,
    require_twin,
)
from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.flip.controllers import controller_names
from tetherperch.guards import numerics_checked_after, require_finite
from tetherperch.io import atomic_path, write_text_atomic
from tetherperch.mission import COLUMNS, FlightPlan, plan_flight, to_ned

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
        help=f"flip controller: {' or '.join(controller_names())} (default: baseline)",
    )
    add_swing_argument(p)
    p.add_argument(
        "--twin",
        action="store_true",
        help="fly the plan as written in the MuJoCo twin and report its outcome (about 1 min)",
    )
    add_record_argument(p, "the plan's rows (the set-points, ENU)")
    p.add_argument(
        "--px4-bag",
        metavar="FILE.mcap",
        help="write the plan as PX4 offboard messages (px4_msgs of PX4 v1.17 on /fmu/in/...) "
        "in an MCAP file for ros2 bag play (docs/plan.md; needs the ros extra)",
    )
    p.add_argument(
        "--branch-position-ned",
        metavar="N,E,D",
        help="with --px4-bag: the branch axis's point in PX4's local NED frame [m] "
        "(default: 0,0,0, the plan's origin)",
    )
    p.add_argument(
        "--branch-heading-deg",
        type=float,
        metavar="DEG",
        help="with --px4-bag: the heading from north of the branch axis, the way the drone "
        "faces in the flip (default: 90, east: the plan's east-west branch)",
    )
    p.add_argument(
        "--px4-rate-hz",
        type=float,
        metavar="HZ",
        help="with --px4-bag: the set-point rate, a whole multiple of flip.control_rate_hz "
        "up to control.rate_hz (default: flip.control_rate_hz, 50 Hz)",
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
    write_text_atomic(path, json.dumps(json_safe(obj)) + "\n")
    return path


def write_plan(
    enu: FlightPlan, out: Path, twin=None, branch_radius_m: float = 0.0, fmt: str = "png"
) -> dict[str, str]:
    """Write the four files to ``out`` (and ``plan_twin.png`` of a twin replay
    ``twin``, a ``MissionRun``), the figures as ``fmt`` (png, pdf or svg); returns their
    paths by key."""
    from tetherperch.commands._output import figure_file
    from tetherperch.report.plan_figures import plot_plan

    names = dict(FILES) if twin is None else {**FILES, "twin_figure": TWIN_FIGURE}
    names = {k: figure_file(v, fmt) if k in _FIGURES else v for k, v in names.items()}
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
_FIGURES = ("figure", "twin_figure")  # the keys of the files that take --format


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
    if args.record is not None:
        from tetherperch.record.mcap_file import check_record_path

        check_record_path(args.record)
    px4 = _px4_options(args, sc)
    with numerics_checked_after("plan", sc):
        plan = plan_flight(sc, args.controller, swing=args.swing)
    require_finite(plan, "plan", sc, allow_inf=("tension_margin",), allow_nan=("disarm_time_s",))
    if px4 is not None:
        from tetherperch.record.px4 import require_disarm

        require_disarm(plan)  # before --out makes its folder: a refusal leaves nothing
    out = out_dir(args.out)
    twin = None
    if args.twin:
        from tetherperch.twin.mission import mission_row, replay_plan, require_stable

        if not args.json:
            print("flying the plan in the twin (about 5 s) ...", file=sys.stderr)
        twin = replay_plan(sc, plan)
        require_stable([mission_row(twin)], sc, "plan --twin")
    record = _recording(plan, sc) if args.record is not None else None
    bag = _px4_bag(plan, sc, args, *px4) if px4 is not None else None
    paths: dict[str, str] = {}
    if out is not None:
        paths = write_plan(plan, out, twin, sc.branch.radius_m, args.format)
    if record is not None:
        from tetherperch.io import write_bytes_atomic

        write_bytes_atomic(args.record, record)
        paths["record"] = args.record
    if bag is not None:
        from tetherperch.io import write_bytes_atomic

        write_bytes_atomic(args.px4_bag, bag[0])
        paths["px4_bag"] = args.px4_bag
    summary = plan.summary.to_dict()
    extra = {"twin": twin_summary(twin)} if twin is not None else {}
    if bag is not None:
        extra["px4_bag"] = bag[1]
    if args.json:
        print_json({**summary, **extra, "rows": int(plan.time_s.size), "paths": paths})
        return 0
    rows = [("rows", f"{plan.time_s.size}"), *_rows(summary)]
    if twin is not None:
        rows.append(("twin replay", _twin_line(twin)))
    print_table(f"Flight plan, {args.controller} flip, {args.swing} swing ({sc.name})", rows)
    print(f"plan files: {out}" if out is not None else "no files written (use --out DIR)")
    if record is not None:
        print(f"recording: {args.record}")
    if bag is not None:
        counts = ", ".join(f"{n} {t}" for t, n in bag[1]["messages"].items())
        print(f"PX4 offboard bag ({bag[1]['px4_version']}): {args.px4_bag} ({counts})")
    return 0


_PX4_OPTIONS = ("branch_position_ned", "branch_heading_deg", "px4_rate_hz")


def _px4_options(args: argparse.Namespace, sc: Scenario):
    """``(Px4Placement, rate_hz)`` of ``--px4-bag`` and its options, checked before any
    work; None without ``--px4-bag`` (its options alone are refused: they would do nothing).
    """
    if args.px4_bag is None:
        given = [o for o in _PX4_OPTIONS if getattr(args, o) is not None]
        if given:
            name = "--" + given[0].replace("_", "-")
            raise UserError(f"{name}: only with --px4-bag FILE.mcap; expected --px4-bag too")
        return None
    from tetherperch.record.mcap_file import check_record_path
    from tetherperch.record.px4 import (
        Px4Placement,
        check_heading_deg,
        check_px4_rate,
        parse_branch_position,
    )

    path = check_record_path(args.px4_bag, "--px4-bag")
    if args.record is not None and Path(args.record).resolve() == path.resolve():
        raise UserError(
            f"--px4-bag {args.px4_bag!r}: the same file as --record; expected another file"
        )
    placement = Px4Placement()
    if args.branch_position_ned is not None:
        pos = parse_branch_position(args.branch_position_ned)
        placement = Px4Placement(pos, placement.branch_heading_rad)
    if args.branch_heading_deg is not None:
        heading = check_heading_deg(args.branch_heading_deg)
        placement = Px4Placement(placement.branch_position_ned_m, heading)
    return placement, check_px4_rate(args.px4_rate_hz, sc)


def _px4_bag(plan: FlightPlan, sc: Scenario, args, placement, rate_hz: float):
    """The bag's bytes (encoded before any file is written) and its ``--json`` summary."""
    from tetherperch.record import px4_msgs
    from tetherperch.record.px4 import encode_px4_bag, px4_messages

    msgs, sched = px4_messages(plan, placement, rate_hz)
    counts: dict[str, int] = {}
    for m in msgs:
        counts[m.topic] = counts.get(m.topic, 0) + 1
    pos = ",".join(f"{v:g}" for v in placement.branch_position_ned_m)
    # the degrees as given (a round trip through radians would print 29.999999999999996)
    given = args.branch_heading_deg
    heading_deg = math.degrees(placement.branch_heading_rad) if given is None else given
    facts = {
        "source": "plan --px4-bag",
        "px4_version": px4_msgs.PX4_VERSION,
        "px4_msgs_commit": px4_msgs.PX4_MSGS_COMMIT,
        "frame": f"PX4 local NED; branch axis through N,E,D = {pos} m, heading "
        f"{heading_deg:g} deg from north",
        "clock": "timestamp [us] and log time [ns]: the plan's time from its start",
        "rate_hz": f"{rate_hz:g}",
        "disarm_time_s": f"{sched.disarm_t_s:.6f}",
        "scenario": sc.name,
        "controller": args.controller,
        "swing": args.swing,
    }
    summary = {
        "path": args.px4_bag,
        "px4_version": px4_msgs.PX4_VERSION,
        "rate_hz": rate_hz,
        "branch_position_ned_m": list(placement.branch_position_ned_m),
        "branch_heading_deg": heading_deg,
        "disarm_time_s": sched.disarm_t_s,
        "messages": counts,
    }
    return encode_px4_bag(msgs, facts), summary


def _recording(plan: FlightPlan, sc: Scenario) -> bytes:
    """The plan as an MCAP file's bytes (encoded before any file is written)."""
    from tetherperch.record.mcap_file import encode_mcap
    from tetherperch.record.sources import from_plan

    return encode_mcap(from_plan(plan, sc, scenario=sc.name))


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
