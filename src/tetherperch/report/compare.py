"""A flown log against its flight plan (paper Fig. 8: the flown path and the planned one).

The plan (``tetherperch plan --out``: ``plan.json`` or ``plan_ned.csv``) is in PX4's NED
frame relative to the branch; a log's local NED origin is wherever the estimator started.
So the comparison aligns two things and says so: the plan's t = 0 is put at the log's first
valid position sample (plus ``offset_s``), and the plan is shifted so that its first position
equals the log's position at that time. Deviations are then taken only where the log has a
valid sample inside the plan's time span; gaps are never bridged.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tetherperch.errors import UserError
from tetherperch.io import read_small_text
from tetherperch.report.ulog import FlightLog

__all__ = ["PlanComparison", "PlanTrack", "compare_to_plan", "read_plan_track"]


@dataclass(frozen=True)
class PlanTrack:
    """The planned position over time, NED [s, m]."""

    t_s: np.ndarray  # (n,)
    pos_ned_m: np.ndarray  # (n, 3)


@dataclass(frozen=True)
class PlanComparison:
    """The plan placed on the log's clock and origin, and the deviations [m]."""

    t_s: np.ndarray  # (n,) plan times on the log's clock
    pos_ned_m: np.ndarray  # (n, 3) plan positions in the log's local frame
    time_offset_s: float  # log time of the plan's t = 0
    samples_compared: int  # log samples inside the plan's span with a valid value
    rms_deviation_m: tuple[float, float, float]  # per axis (north, east, down); nan: none valid
    max_deviation_m: float  # largest 3D (or per valid axis) distance


#: The largest plan read [bytes]: a 60 s plan at 500 Hz in both frames is about 30 MB.
MAX_PLAN_BYTES = 256 * 1024**2


def read_plan_track(path: str | Path) -> PlanTrack:
    """Read ``plan.json`` (its ``ned`` table) or ``plan_ned.csv`` written by ``plan --out``.

    Raises:
        UserError: missing file, not a plan, or a plan in the ENU frame.
    """
    p = Path(path)
    expected = "plan.json or plan_ned.csv from 'tetherperch plan --out DIR'"
    text = read_small_text(p, "--plan", MAX_PLAN_BYTES, expected, UserError)
    try:
        if p.suffix == ".json":
            cols = json.loads(text)["ned"]["columns"]
        else:
            rows = list(csv.DictReader(io.StringIO(text, newline="")))
            cols = {k: [r[k] for r in rows] for k in ("time_s", "x_m", "y_m", "z_m")}
            if "plan_enu" in p.name:
                raise KeyError("enu")
        t = np.asarray(cols["time_s"], dtype=float)
        pos = np.stack([np.asarray(cols[k], dtype=float) for k in ("x_m", "y_m", "z_m")], -1)
    except (KeyError, TypeError, ValueError, json.JSONDecodeError, UnicodeDecodeError):
        raise UserError(
            f"--plan {str(p)!r}: not a NED flight plan; expected plan.json or "
            f"plan_ned.csv from 'tetherperch plan --out DIR'"
        ) from None
    if t.size < 2 or not np.all(np.diff(t) >= 0):
        raise UserError(
            f"--plan {str(p)!r}: {t.size} rows or unsorted times; expected a "
            f"plan with increasing time_s"
        )
    return PlanTrack(t, pos)


def compare_to_plan(log: FlightLog, plan: PlanTrack, offset_s: float = 0.0) -> PlanComparison:
    """Align the plan on the log (time and start position) and measure the deviation."""
    t_log, p_log = log.position_t_s, log.position_ned_m
    t0 = float(t_log[0]) + offset_s
    start = np.array(
        [
            np.interp(t0, t_log[np.isfinite(p_log[:, k])], p_log[np.isfinite(p_log[:, k]), k])
            if np.isfinite(p_log[:, k]).any()
            else np.nan
            for k in range(3)
        ]
    )
    shift = np.where(np.isfinite(start), start - plan.pos_ned_m[0], 0.0)
    t_plan = plan.t_s + t0
    pos_plan = plan.pos_ned_m + shift
    inside = (t_log >= t_plan[0]) & (t_log <= t_plan[-1])
    want = np.stack([np.interp(t_log[inside], t_plan, pos_plan[:, k]) for k in range(3)], -1)
    diff = p_log[inside] - want
    valid_axis = np.isfinite(diff)
    with np.errstate(invalid="ignore"):
        rms_k = [
            float(np.sqrt(np.mean(diff[valid_axis[:, k], k] ** 2)))
            if valid_axis[:, k].any()
            else float("nan")
            for k in range(3)
        ]
    rms = (rms_k[0], rms_k[1], rms_k[2])
    dist = np.sqrt(np.nansum(np.where(valid_axis, diff, 0.0) ** 2, axis=1))
    return PlanComparison(
        t_s=t_plan,
        pos_ned_m=pos_plan,
        time_offset_s=t0,
        samples_compared=int(valid_axis.any(axis=1).sum()),
        rms_deviation_m=rms,
        max_deviation_m=float(dist.max()) if dist.size else float("nan"),
    )
