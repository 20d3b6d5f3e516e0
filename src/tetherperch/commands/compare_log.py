"""``tetherperch compare-log FLIGHT.ulg``: what a flown PX4 log shows (paper Fig. 8-10).

Reads position, attitude, attitude set-points (the angles from ``q_d``; the old Euler fields
only in logs without it) and battery (where present), reports the
position gaps, the peak angles, the thrust and the battery voltage drop per minute, and with
``--out`` draws Fig. 8 (position) and Fig. 9 (angles and thrust) with the gaps left open.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from tetherperch.commands._output import (
    add_common_output,
    figure_file,
    out_dir,
    print_json,
    print_table,
)
from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.guards import require_finite

FIG_POSITION = "log_position_fig8.png"
FIG_ATTITUDE = "log_attitude_thrust_fig9.png"
#: Numbers that are finite in every readable log (the voltage drop is nan without a battery
#: topic, the peaks nan where a topic has no valid sample: those say "none").
FINITE_KEYS = ("topics_span_s", "position_span_s", "gap_total_s", "longest_gap_s")


#: How the table names :attr:`~tetherperch.report.ulog.FlightLog.setpoint_source`.
_SOURCES = {
    "q_d": "q_d (quaternion)",
    "euler": "roll_body, pitch_body, yaw_body (no q_d in this log)",
    "q_d+euler": "q_d; roll_body, ... where q_d_valid is 0",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``compare-log``."""
    p.add_argument("flight", metavar="FLIGHT.ulg", help="PX4 ULog of the flight")
    p.add_argument(
        "--gap-factor",
        type=float,
        default=5.0,
        metavar="K",
        help="a pause longer than K x the median position interval is a gap (default: 5)",
    )
    p.add_argument(
        "--plan",
        metavar="PLAN",
        help="plan.json or plan_ned.csv from 'tetherperch plan --out DIR': drawn "
        "against the flown path after aligning start times and positions",
    )
    p.add_argument(
        "--plan-offset-s",
        type=float,
        default=0.0,
        metavar="S",
        help="log time of the plan's start after the first position sample (default: 0)",
    )
    add_common_output(p)


#: The numbers and figures a truncated or corrupt log leaves partial (``affected``).
AFFECTED = (
    "topics_span_s",
    "position_samples",
    "position_span_s",
    "gaps",
    "gap_total_s",
    "longest_gap_s",
    "max_abs_roll_rad",
    "max_abs_pitch_rad",
    "mean_thrust_normalised",
    "max_thrust_normalised",
    "voltage_drop_v_per_min",
    "plan",
    FIG_POSITION,
    FIG_ATTITUDE,
)


def summarise(log) -> dict[str, Any]:
    """The numbers of a :class:`~tetherperch.report.ulog.FlightLog` (the ``--json`` keys)."""
    from tetherperch.report.ulog import voltage_drop_v_per_min

    gap_len = np.diff(log.gaps, axis=1)[:, 0] if len(log.gaps) else np.zeros(0)
    drop = (
        voltage_drop_v_per_min(log.battery_t_s, log.battery_voltage_v)
        if log.battery_t_s is not None
        else math.nan
    )
    return {
        "path": log.path,
        "topics_span_s": log.duration_s,
        "position_samples": int(log.position_t_s.size),
        "position_span_s": float(np.ptp(log.position_t_s)) if log.position_t_s.size else 0.0,
        "horizontal_position_valid": bool(np.isfinite(log.position_ned_m[:, :2]).any()),
        "gaps": len(log.gaps),
        "gap_total_s": float(gap_len.sum()),
        "longest_gap_s": float(gap_len.max()) if gap_len.size else 0.0,
        "max_abs_roll_rad": float(np.nanmax(np.abs(log.euler_rad[:, 0]))),
        "max_abs_pitch_rad": float(np.nanmax(np.abs(log.euler_rad[:, 1]))),
        "setpoint_attitude_source": log.setpoint_source,
        "mean_thrust_normalised": float(np.nanmean(log.thrust_normalised)),
        "max_thrust_normalised": float(np.nanmax(log.thrust_normalised)),
        "battery": log.battery_t_s is not None,
        "voltage_drop_v_per_min": drop,
        # a cut-off or corrupt log: every number above covers only what survived
        "log_integrity": log.integrity,
        "log_integrity_detail": log.integrity_detail,
        "affected": [] if log.integrity == "complete" else list(AFFECTED),
    }


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Read the log, print its summary, draw the figures."""
    from tetherperch.report.ulog import read_ulog

    if not (math.isfinite(args.gap_factor) and args.gap_factor > 1.0):
        raise UserError(f"--gap-factor = {args.gap_factor!r}: expected a number > 1")
    if not math.isfinite(args.plan_offset_s):
        raise UserError(f"--plan-offset-s = {args.plan_offset_s!r}: expected a finite number")
    log = read_ulog(args.flight, args.gap_factor)  # before --out: nothing written on error
    plan = None
    if args.plan is not None:
        from tetherperch.report.compare import compare_to_plan, read_plan_track

        plan = compare_to_plan(log, read_plan_track(args.plan), args.plan_offset_s)
    summary = summarise(log)
    require_finite({k: summary[k] for k in FINITE_KEYS}, f"compare-log {args.flight}", sc)
    out = out_dir(args.out)
    if plan is not None:
        summary["plan"] = {
            "path": args.plan,
            "time_offset_s": plan.time_offset_s,
            "samples_compared": plan.samples_compared,
            "rms_deviation_ned_m": list(plan.rms_deviation_m),
            "max_deviation_m": plan.max_deviation_m,
        }
    if out is not None:
        from tetherperch.report.log_figures import plot_attitude_thrust, plot_position

        plot_position(log, out / figure_file(FIG_POSITION, args.format), plan)
        plot_attitude_thrust(log, out / figure_file(FIG_ATTITUDE, args.format))
    if args.json:
        print_json(summary)
        return 0
    drop = summary["voltage_drop_v_per_min"]
    partial = "" if log.integrity == "complete" else f"  ({log.integrity.upper()} LOG: partial)"
    print_table(
        f"Flight log {summary['path']}",
        [
            (
                "log",
                "complete"
                if log.integrity == "complete"
                else f"{log.integrity.upper()}: {log.integrity_detail}; the numbers below "
                "cover only what survived",
            ),
            ("span of the read topics", f"{summary['topics_span_s']:.1f} s"),
            (
                "position samples",
                f"{summary['position_samples']} over {summary['position_span_s']:.1f} s",
            ),
            (
                "horizontal position",
                "valid"
                if summary["horizontal_position_valid"]
                else "not valid (no GPS / motion capture)",
            ),
            (
                "position gaps",
                f"{summary['gaps']} ({summary['gap_total_s']:.2f} s, longest "
                f"{summary['longest_gap_s']:.2f} s)",
            ),
            (
                "max |roll| / |pitch|",
                f"{math.degrees(summary['max_abs_roll_rad']):.1f} / "
                f"{math.degrees(summary['max_abs_pitch_rad']):.1f} deg",
            ),
            ("attitude set-points from", _SOURCES.get(log.setpoint_source, log.setpoint_source)),
            (
                "thrust set-point mean / max",
                f"{summary['mean_thrust_normalised']:.2f} / {summary['max_thrust_normalised']:.2f}",
            ),
            (
                "battery voltage drop",
                f"{drop:.3f} V/min{partial}"
                if summary["battery"] and math.isfinite(drop)
                else "no battery_status in this log",
            ),
        ],
    )
    if plan is not None:
        rms = ", ".join("n/a" if not math.isfinite(v) else f"{v:.2f}" for v in plan.rms_deviation_m)
        print(
            f"plan {args.plan}: starts at log time {plan.time_offset_s:.2f} s; "
            f"{plan.samples_compared} samples compared; RMS deviation N, E, D = {rms} m"
        )
    if out is not None:
        position, attitude = (
            out / figure_file(f, args.format) for f in (FIG_POSITION, FIG_ATTITUDE)
        )
        print(f"figures: {position}, {attitude}")
    return 0
