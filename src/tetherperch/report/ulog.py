"""Read a flown PX4 ULog into arrays (paper §IV-V, Fig. 8-10).

The paper flew a Pixhawk 4 with PX4 in a Vicon arena: Fig. 8 is the position over the
manoeuvre with gaps where the motion capture lost the drone, Fig. 9 the angles and the
normalised thrust, Fig. 10 the battery drain. This module turns a ULog into the same series:

- ``vehicle_local_position``: x, y, z, vx, vy, vz in PX4's local NED frame [m, m/s]; samples
  whose validity flag (``xy_valid``, ``z_valid``) is false are NaN, never interpolated.
- ``vehicle_attitude``: the attitude quaternion (w, x, y, z; body FRD to NED) and its roll,
  pitch, yaw [rad].
- ``vehicle_attitude_setpoint``: roll, pitch, yaw set-points [rad] from the attitude
  set-point ``q_d`` (PX4 v1.16 dropped the Euler fields; :func:`setpoint_euler`), and the
  collective thrust normalised to [0, 1] as PX4 takes it (``thrust`` in older logs,
  ``-thrust_body[2]`` in newer).
- ``battery_status`` (where present): the pack voltage [V] of the first connected battery.

Gaps: a pause between two position samples longer than ``gap_factor`` times the median
sample interval is a gap (Fig. 8's motion-capture drop-outs); plots break their lines there.
Times are seconds from the log's start.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tetherperch.errors import UserError
from tetherperch.io import not_a_file_reason

__all__ = [
    "MAX_LOG_BYTES",
    "REQUIRED_TOPICS",
    "FlightLog",
    "LogError",
    "break_at_gaps",
    "euler_from_quaternion",
    "find_gaps",
    "log_integrity",
    "message_stream_end",
    "read_ulog",
    "setpoint_euler",
    "voltage_drop_v_per_min",
]

REQUIRED_TOPICS = ("vehicle_local_position", "vehicle_attitude", "vehicle_attitude_setpoint")
_OPTIONAL_TOPICS = ("battery_status",)


class LogError(UserError):
    """A flight log that cannot be read or lacks a topic (one line for stderr)."""


@dataclass(frozen=True)
class FlightLog:
    """The series of one PX4 flight; times in s from the log start, NED frame, SI units."""

    path: str
    duration_s: float  # from the log start to the last message of the read topics
    position_t_s: np.ndarray  # (n_p,)
    position_ned_m: np.ndarray  # (n_p, 3), NaN where the estimator flags it invalid
    velocity_ned_mps: np.ndarray  # (n_p, 3)
    attitude_t_s: np.ndarray  # (n_a,)
    quaternion_wxyz: np.ndarray  # (n_a, 4), body FRD -> NED
    euler_rad: np.ndarray  # (n_a, 3) roll, pitch, yaw
    setpoint_t_s: np.ndarray  # (n_s,)
    setpoint_euler_rad: np.ndarray  # (n_s, 3) roll, pitch, yaw set-points
    thrust_normalised: np.ndarray  # (n_s,) collective thrust set-point in [0, 1]
    battery_t_s: np.ndarray | None  # (n_b,) or None when the log has no battery_status
    battery_voltage_v: np.ndarray | None  # (n_b,)
    gaps: np.ndarray  # (n_g, 2) start and end time of each position gap [s]
    #: "complete", "truncated" (the last message is cut off: the file ends inside it) or
    #: "corrupt" (pyulog skipped bytes it could not parse); see :func:`log_integrity`
    integrity: str = "complete"
    integrity_detail: str = ""  # one line saying where, empty when complete
    #: where the set-point angles come from: "q_d", "euler" (roll_body, ...: a log without
    #: q_d) or "q_d+euler" (q_d, and the Euler fields where q_d is unset or q_d_valid is 0)
    setpoint_source: str = "q_d"


def euler_from_quaternion(q_wxyz: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (ZYX Tait-Bryan, PX4's convention) of unit quaternions (N, 4)."""
    w, x, y, z = np.moveaxis(np.asarray(q_wxyz, dtype=float), -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


_SETPOINT_EULER = ("roll_body", "pitch_body", "yaw_body")


def setpoint_euler(sp: dict, path: str = "") -> tuple[np.ndarray, str]:
    """Roll, pitch, yaw set-points (n, 3) [rad] of a ``vehicle_attitude_setpoint`` table and
    where they come from (:attr:`FlightLog.setpoint_source`).

    The quaternion ``q_d`` (w, x, y, z; FRD to NED) is what the attitude controller tracks
    and the only attitude PX4 v1.16+ logs; the Euler fields (``roll_body``, ...) of older
    logs are read only when ``q_d`` is absent, or for the samples that older logs flag with
    ``q_d_valid`` = 0. A sample with neither is NaN.

    Raises:
        LogError: the table has neither ``q_d`` nor the Euler fields.
    """
    has_q = all(f"q_d[{i}]" in sp for i in range(4))
    has_euler = all(k in sp for k in _SETPOINT_EULER)
    euler = (
        np.stack([np.asarray(sp[k], dtype=float) for k in _SETPOINT_EULER], axis=-1)
        if has_euler
        else None
    )
    if not has_q:
        if euler is None:
            raise LogError(
                f"{path}: vehicle_attitude_setpoint has no attitude set-point; expected "
                "q_d[0..3] (or roll_body, pitch_body, yaw_body in logs before PX4 v1.16)"
            )
        return euler, "euler"
    q = np.stack([np.asarray(sp[f"q_d[{i}]"], dtype=float) for i in range(4)], axis=-1)
    out = euler_from_quaternion(q)
    bad = ~np.isfinite(q).all(axis=-1) | (np.linalg.norm(q, axis=-1) < 0.5)  # unset: zeros
    if "q_d_valid" in sp:
        bad |= np.asarray(sp["q_d_valid"]) == 0
    out[bad] = euler[bad] if euler is not None else np.nan
    return out, "q_d+euler" if (bad.any() and euler is not None) else "q_d"


def find_gaps(t_s: np.ndarray, gap_factor: float = 5.0) -> np.ndarray:
    """Pauses longer than ``gap_factor`` x the median sample interval, as (start, end) rows."""
    t = np.asarray(t_s, dtype=float)
    if t.size < 3:
        return np.zeros((0, 2))
    dt = np.diff(t)
    late = dt > gap_factor * np.median(dt)
    return np.stack([t[:-1][late], t[1:][late]], axis=-1)


def break_at_gaps(
    t_s: np.ndarray, values: np.ndarray, gaps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Insert a NaN row in the middle of each gap so that a plotted line breaks there."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(values, dtype=float)
    if len(gaps) == 0:
        return t, v
    mids = gaps.mean(axis=1)
    where = np.searchsorted(t, mids)
    nan_rows = np.full((len(mids), *v.shape[1:]), np.nan)
    return np.insert(t, where, mids), np.insert(v, where, nan_rows, axis=0)


def voltage_drop_v_per_min(t_s: np.ndarray, voltage_v: np.ndarray) -> float:
    """Least-squares slope of the pack voltage, as a drop per minute [V/min] (Fig. 10)."""
    t, v = np.asarray(t_s, dtype=float), np.asarray(voltage_v, dtype=float)
    ok = np.isfinite(v) & (v > 0)
    if ok.sum() < 2 or np.ptp(t[ok]) <= 0:
        return float("nan")
    slope_v_s = np.polyfit(t[ok], v[ok], 1)[0]
    return float(-60.0 * slope_v_s)


#: The largest log read [bytes]. PX4's default logging profile writes a few MB per
#: minute of flight (the 69 s sample.ulg is 4 MB); 512 MiB is over an hour at that rate.
#: Bigger (or sparse) files are refused before pyulog reads them into memory.
MAX_LOG_BYTES = 512 * 1024**2

_MAGIC = b"ULog\x01\x12\x35"
_HEADER_BYTES = 16  # magic (7), version (1), timestamp (8)


def message_stream_end(path: str | Path) -> tuple[int, int]:
    """Walk the ULog's message headers (uint16 size, uint8 type, then ``size`` bytes) from
    the end of the file header: (where the last whole message ends, the file size). A log
    that ends inside a message was cut off (a copy that stopped, a logger that lost power);
    ULog has no end marker, so a cut exactly between two messages cannot be told apart."""
    data = Path(path).read_bytes()
    pos = _HEADER_BYTES
    while pos + 3 <= len(data):
        nxt = pos + 3 + int.from_bytes(data[pos : pos + 2], "little")
        if nxt > len(data):
            break
        pos = nxt
    return pos, len(data)


def log_integrity(path: str | Path, ulog) -> tuple[str, str]:
    """("complete" | "truncated" | "corrupt", one line why) for a parsed ``ulog``: pyulog's
    ``file_corruption`` flag, then :func:`message_stream_end`."""
    if getattr(ulog, "file_corruption", False):
        return "corrupt", "pyulog skipped unreadable bytes (file_corruption)"
    end, size = message_stream_end(path)
    if end < size:
        return "truncated", (
            f"the file ends inside a message at byte {size} (last whole message ends at "
            f"{end}): the log was cut off"
        )
    return "complete", ""


def _check_size(p: str) -> None:
    size = Path(p).stat().st_size
    if size > MAX_LOG_BYTES:
        raise LogError(
            f"{p}: {size} bytes; expected a PX4 ULog of at most {MAX_LOG_BYTES} bytes "
            f"({MAX_LOG_BYTES // 1024**2} MiB)"
        )


def _topic(ulog, name: str, path: str):
    found = [d for d in ulog.data_list if d.name == name]
    if not found:
        raise LogError(
            f"{path}: topic {name} missing; expected a PX4 ULog with {', '.join(REQUIRED_TOPICS)}"
        )
    return min(found, key=lambda d: d.multi_id).data


def _masked(data: dict, keys: tuple[str, ...], flag: str) -> np.ndarray:
    out = np.stack([np.asarray(data[k], dtype=float) for k in keys], axis=-1)
    if flag in data:
        out[np.asarray(data[flag]) == 0] = np.nan
    return out


def read_ulog(path: str | Path, gap_factor: float = 5.0) -> FlightLog:
    """Read the topics of a PX4 ULog that the comparison needs.

    A log that is cut off or corrupt is still read (what it holds is real), and says so in
    ``integrity``: every number from it covers only the part that survived.

    Raises:
        LogError: the file is missing, larger than :data:`MAX_LOG_BYTES`, not a ULog, or
            lacks a required topic.
    """
    from pyulog import ULog

    p = str(path)
    if not Path(p).is_file():
        raise LogError(f"{p}: {not_a_file_reason(p)}; expected a PX4 ULog (.ulg)")
    _check_size(p)
    with open(p, "rb") as fh:
        magic = fh.read(7)
    if magic != _MAGIC:
        raise LogError(f"{p}: not a ULog file (header {magic!r}); expected a PX4 .ulg log")
    try:
        ulog = ULog(p, list(REQUIRED_TOPICS + _OPTIONAL_TOPICS))
    except Exception as exc:  # pyulog raises bare Exceptions on corrupt files
        raise LogError(
            f"{p}: unreadable ULog ({exc.__class__.__name__}: {exc}); expected a "
            f"complete PX4 .ulg log"
        ) from None
    t0 = ulog.start_timestamp

    def secs(data: dict) -> np.ndarray:
        return (np.asarray(data["timestamp"], dtype=float) - t0) * 1e-6

    pos = _topic(ulog, "vehicle_local_position", p)
    att = _topic(ulog, "vehicle_attitude", p)
    sp = _topic(ulog, "vehicle_attitude_setpoint", p)
    xy = _masked(pos, ("x", "y"), "xy_valid")
    z = _masked(pos, ("z",), "z_valid")
    vxy = _masked(pos, ("vx", "vy"), "v_xy_valid")
    vz = _masked(pos, ("vz",), "v_z_valid")
    q = np.stack([np.asarray(att[f"q[{i}]"], dtype=float) for i in range(4)], axis=-1)
    if "thrust" in sp:
        thrust = np.asarray(sp["thrust"], dtype=float)
    elif "thrust_body[2]" in sp:
        thrust = -np.asarray(sp["thrust_body[2]"], dtype=float)  # FRD: up is -z
    else:
        raise LogError(
            f"{p}: vehicle_attitude_setpoint has no thrust field; expected "
            f"'thrust' or 'thrust_body[2]'"
        )
    sp_euler, sp_source = setpoint_euler(sp, p)
    bt = bv = None
    batteries = [d for d in ulog.data_list if d.name == "battery_status"]
    if batteries:
        b = min(batteries, key=lambda d: d.multi_id).data
        bt, bv = secs(b), np.asarray(b["voltage_v"], dtype=float)
    pos_t = secs(pos)
    integrity, detail = log_integrity(p, ulog)
    return FlightLog(
        path=p,
        duration_s=(ulog.last_timestamp - t0) * 1e-6,
        position_t_s=pos_t,
        position_ned_m=np.concatenate([xy, z], axis=-1),
        velocity_ned_mps=np.concatenate([vxy, vz], axis=-1),
        attitude_t_s=secs(att),
        quaternion_wxyz=q,
        euler_rad=euler_from_quaternion(q),
        setpoint_t_s=secs(sp),
        setpoint_euler_rad=sp_euler,
        thrust_normalised=thrust,
        battery_t_s=bt,
        battery_voltage_v=bv,
        gaps=find_gaps(pos_t, gap_factor),
        integrity=integrity,
        integrity_detail=detail,
        setpoint_source=sp_source,
    )
