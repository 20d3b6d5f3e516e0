"""The flight plan as the messages a PX4 offboard companion sends (``plan --px4-bag``).

A companion computer flies PX4 in offboard mode over the uXRCE-DDS bridge by publishing
px4_msgs on ``/fmu/in/...`` (record/px4_msgs.py: PX4 v1.17.0's definitions and topic
names). :func:`px4_messages` turns a plan (mission.py, §III-A approach, §III-B flip) into
that stream, every message stamped with the plan's own clock:

- ``OffboardControlMode`` at every tick (the proof of life PX4 wants at > 2 Hz): ``position``
  during the approach, ``attitude`` during the flip, every other flag false;
- ``TrajectorySetpoint`` at every approach tick: NED position, velocity and acceleration,
  yaw [rad]; ``jerk`` and ``yawspeed`` NaN (NaN: not controlled; jerk is for logging only);
- ``VehicleAttitudeSetpoint`` at every flip tick: ``q_d`` (w, x, y, z; body FRD in NED),
  ``thrust_body = (0, 0, -T / T_max)`` (normalised, up is -z in FRD), ``yaw_sp_move_rate`` 0
  (no yaw-rate feed-forward);
- one ``VehicleCommand`` at the disarm row's time: ``VEHICLE_CMD_COMPONENT_ARM_DISARM`` with
  param1 = 0 (disarm) and param2 = 21196 (forced: PX4 refuses a plain disarm in flight; zero
  thrust is not a disarm). Nothing follows it.

Ticks: the approach is sampled from t = 0 and the flip from its first row, both at the rate
asked; each tick carries the plan's last row at or before it (the zero-order hold a flight
stack applies to the rows). The rate is a whole multiple of ``flip.control_rate_hz``, so each
flip set-point goes out at its own time, none skipped.

Placement: the plan's NED frame has the branch axis through the origin running east; the
stream is in PX4's local NED with the branch axis through ``branch_position_ned_m`` heading
``branch_heading_rad`` from north (frames.py ``place_*_ned``: a turn about down by
heading - π/2, then the shift).
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.frames import (
    PLAN_BRANCH_HEADING_RAD,
    place_attitude_ned,
    place_points_ned,
    place_vectors_ned,
    place_yaw_ned,
)
from tetherperch.mission import FlightPlan, to_ned
from tetherperch.record import px4_msgs
from tetherperch.record.ros2 import Message

__all__ = [
    "ATTITUDE_SETPOINT",
    "FORCE_DISARM",
    "MAX_LOCAL_M",
    "METADATA_NAME",
    "OFFBOARD_MODE",
    "PX4_TOPICS",
    "SOURCE_COMPONENT",
    "SOURCE_SYSTEM",
    "TARGET_COMPONENT",
    "TARGET_SYSTEM",
    "TRAJECTORY_SETPOINT",
    "VEHICLE_COMMAND",
    "Px4Placement",
    "Px4Rows",
    "Px4Schedule",
    "check_heading_deg",
    "check_px4_rate",
    "encode_px4_bag",
    "parse_branch_position",
    "placed_rows",
    "px4_messages",
    "px4_schedule",
    "require_disarm",
]

OFFBOARD_MODE = "px4_msgs/msg/OffboardControlMode"
TRAJECTORY_SETPOINT = "px4_msgs/msg/TrajectorySetpoint"
ATTITUDE_SETPOINT = "px4_msgs/msg/VehicleAttitudeSetpoint"
VEHICLE_COMMAND = "px4_msgs/msg/VehicleCommand"

#: topic -> px4_msgs type, the names PX4 v1.17's bridge subscribes to.
PX4_TOPICS: dict[str, str] = {
    px4_msgs.topic_name(t): t
    for t in (OFFBOARD_MODE, TRAJECTORY_SETPOINT, ATTITUDE_SETPOINT, VEHICLE_COMMAND)
}
_TOPIC = {t: topic for topic, t in PX4_TOPICS.items()}

#: MAVLink's MAV_CMD_COMPONENT_ARM_DISARM param2 that forces the (dis)arm past the checks,
#: in flight included (common.xml; PX4's commander tests param2 == 21196).
FORCE_DISARM = 21196.0
_ARM_DISARM = px4_msgs.constant(VEHICLE_COMMAND, "VEHICLE_CMD_COMPONENT_ARM_DISARM")
_DISARM = px4_msgs.constant(VEHICLE_COMMAND, "ARMING_ACTION_DISARM")
#: PX4's default MAV_SYS_ID and its autopilot component (MAV_COMP_ID_AUTOPILOT1); the
#: sender's ids as PX4's ROS 2 offboard example sets them.
TARGET_SYSTEM = 1
TARGET_COMPONENT = 1
SOURCE_SYSTEM = 1
SOURCE_COMPONENT = 1

#: The largest |N|, |E|, |D| of the branch's position [m]: float32 set-points keep 1 mm there.
MAX_LOCAL_M = 10_000.0
#: The name of the bag's metadata record.
METADATA_NAME = "tetherperch"
_APPROACH_END_MARGIN_S = 1e-5  # the last approach tick stays 10 µs clear of the flip's first
_ROW_TOLERANCE_S = 1e-9  # a tick on a row's time carries that row (float noise of the grids)


@dataclass(frozen=True)
class Px4Placement:
    """Where the plan's branch axis is in PX4's local NED frame."""

    branch_position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    branch_heading_rad: float = PLAN_BRANCH_HEADING_RAD  # of the plan's +x, from north


@dataclass(frozen=True)
class Px4Schedule:
    """When each set-point is sent and which plan row it carries (times in s, plan clock)."""

    approach_t_s: np.ndarray  # (A,) from 0, at the rate, before the flip's first row
    approach_rows: np.ndarray  # (A,) index of the plan row each tick holds
    flip_t_s: np.ndarray  # (F,) from the flip's first row, before the disarm
    flip_rows: np.ndarray  # (F,)
    disarm_t_s: float  # the first disarm row's time
    disarm_row: int


@dataclass(frozen=True)
class Px4Rows:
    """The plan's rows in PX4's local NED (placed), as the messages carry them."""

    pos_m: np.ndarray  # (T, 3)
    vel_mps: np.ndarray  # (T, 3)
    acc_mps2: np.ndarray  # (T, 3)
    yaw_rad: np.ndarray  # (T,) in [-pi, pi)
    quat_wxyz: np.ndarray  # (T, 4) body FRD in local NED, w >= 0
    thrust: np.ndarray  # (T,) collective / max thrust, in [0, 1]


# ---------------------------------------------------------------------------- options


def parse_branch_position(
    text: str, option: str = "--branch-position-ned"
) -> tuple[float, float, float]:
    """``N,E,D`` [m] as three finite numbers within :data:`MAX_LOCAL_M`.

    Raises:
        UserError: one line naming ``option``, the value and what was expected.
    """
    expected = f"expected three numbers N,E,D in metres, each within ±{MAX_LOCAL_M:g} m"
    parts = str(text).split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise UserError(f"{option} {text!r}: {expected}") from None
    if len(values) != 3 or not all(math.isfinite(v) and abs(v) <= MAX_LOCAL_M for v in values):
        raise UserError(f"{option} {text!r}: {expected}")
    return values[0], values[1], values[2]


def check_heading_deg(deg: float, option: str = "--branch-heading-deg") -> float:
    """The branch axis's heading [rad] from ``deg``, finite and within [-360, 360].

    Raises:
        UserError: one line naming ``option``.
    """
    if not (math.isfinite(deg) and -360.0 <= deg <= 360.0):
        raise UserError(
            f"{option} = {deg!r}: expected a heading from north in degrees, within [-360, 360]"
        )
    return math.radians(deg)


def check_px4_rate(rate_hz: float | None, sc: Scenario, option: str = "--px4-rate-hz") -> float:
    """The bag's set-point rate [Hz]: a whole multiple of ``flip.control_rate_hz`` (each flip
    set-point is sent at its own time, none skipped) up to ``control.rate_hz`` (the approach
    rows' rate), and above PX4's 2 Hz (the offboard proof of life is sent with each
    set-point); None gives ``flip.control_rate_hz``.

    Raises:
        UserError: one line naming ``option``, the value and the allowed ones.
    """
    flip, top = sc.flip.control_rate_hz, sc.control.rate_hz
    if rate_hz is None:
        rate_hz = flip
    finite = math.isfinite(rate_hz)
    whole = finite and abs(rate_hz / flip - round(rate_hz / flip)) < 1e-9
    if not (finite and flip <= rate_hz <= top and whole and rate_hz > 2.0):
        above = ", above 2 Hz (PX4's offboard proof of life)" if flip <= 2.0 else ""
        raise UserError(
            f"{option} = {rate_hz!r}: expected a whole multiple of flip.control_rate_hz = "
            f"{flip:g} Hz from {flip:g} to control.rate_hz = {top:g} Hz{above}"
        )
    return float(rate_hz)


def require_disarm(plan: FlightPlan, option: str = "--px4-bag") -> None:
    """UserError when the plan's nominal flip never disarms: a stream without its disarm
    would leave PX4 holding the last attitude set-point."""
    if not (plan.summary.flip_success and np.any(plan.phase == "disarm")):
        raise UserError(
            f"{option}: the plan's flip does not disarm ({plan.summary.flip_failure}); expected "
            "a plan whose nominal flip disarms (see 'tetherperch plan' without --px4-bag)"
        )


# ---------------------------------------------------------------------------- the stream


def _held_rows(ticks: np.ndarray, row_t: np.ndarray, first: int) -> np.ndarray:
    """The index (from ``first``) of the last row at or before each tick (zero-order hold)."""
    return first + np.searchsorted(row_t, ticks + _ROW_TOLERANCE_S, side="right") - 1


def px4_schedule(time_s: np.ndarray, phase: np.ndarray, rate_hz: float) -> Px4Schedule:
    """The ticks of the approach (from t = 0) and of the flip (from its first row) at
    ``rate_hz``, each with the plan row it holds, and the disarm (the first disarm row).

    Raises:
        ValueError: rows without a flip or a disarm, or a non-positive rate.
    """
    if not rate_hz > 0.0:
        raise ValueError(f"rate_hz = {rate_hz!r}: expected > 0")
    flip_idx = np.flatnonzero(phase == "flip")
    disarm_idx = np.flatnonzero(phase == "disarm")
    if flip_idx.size == 0 or disarm_idx.size == 0:
        raise ValueError("plan rows: expected flip rows and a disarm row")
    f0, d0 = int(flip_idx[0]), int(disarm_idx[0])
    t_flip, t_disarm = float(time_s[f0]), float(time_s[d0])
    dt = 1.0 / rate_hz
    t_app = np.arange(math.ceil(t_flip * rate_hz) + 1) * dt
    t_app = t_app[t_app < t_flip - _APPROACH_END_MARGIN_S]
    t_flp = t_flip + np.arange(math.ceil((t_disarm - t_flip) * rate_hz) + 1) * dt
    t_flp = t_flp[t_flp < t_disarm - _APPROACH_END_MARGIN_S]
    return Px4Schedule(
        approach_t_s=t_app,
        approach_rows=_held_rows(t_app, time_s[:f0], 0),
        flip_t_s=t_flp,
        flip_rows=_held_rows(t_flp, time_s[f0:d0], f0),
        disarm_t_s=t_disarm,
        disarm_row=d0,
    )


def placed_rows(plan: FlightPlan, placement: Px4Placement) -> Px4Rows:
    """Every row of ``plan`` (ENU/FLU) in PX4's local NED/FRD with the branch placed."""
    ned = to_ned(plan)
    h = placement.branch_heading_rad
    return Px4Rows(
        pos_m=place_points_ned(ned.pos_m, h, placement.branch_position_ned_m),
        vel_mps=place_vectors_ned(ned.vel_mps, h),
        acc_mps2=place_vectors_ned(ned.acc_mps2, h),
        yaw_rad=place_yaw_ned(ned.euler_rad[:, 2], h),
        quat_wxyz=place_attitude_ned(ned.quat_wxyz, h),
        thrust=ned.thrust,
    )


def _us(t_s: float) -> int:
    return round(t_s * 1e6)


def _floats(v: Iterable[float]) -> list[float]:
    return [float(x) for x in v]


def _mode(us: int, *, position: bool = False, attitude: bool = False) -> dict:
    return {
        "timestamp": us,
        "position": position,
        "velocity": False,
        "acceleration": False,
        "attitude": attitude,
        "body_rate": False,
        "thrust_and_torque": False,
        "direct_actuator": False,
    }


def _trajectory(us: int, rows: Px4Rows, k: int) -> dict:
    nan3 = [math.nan] * 3
    return {
        "timestamp": us,
        "position": _floats(rows.pos_m[k]),
        "velocity": _floats(rows.vel_mps[k]),
        "acceleration": _floats(rows.acc_mps2[k]),
        "jerk": nan3,  # "for logging only"
        "yaw": float(rows.yaw_rad[k]),
        "yawspeed": math.nan,  # the yaw set-point alone is tracked
    }


def _attitude(us: int, rows: Px4Rows, k: int) -> dict:
    return {
        "timestamp": us,
        "yaw_sp_move_rate": 0.0,  # no yaw-rate feed-forward
        "q_d": _floats(rows.quat_wxyz[k]),
        "thrust_body": [0.0, 0.0, -float(rows.thrust[k])],  # FRD: up is -z
    }


def _disarm(us: int) -> dict:
    return {
        "timestamp": us,
        "param1": float(_DISARM),
        "param2": FORCE_DISARM,
        "param3": 0.0,
        "param4": 0.0,
        "param5": 0.0,
        "param6": 0.0,
        "param7": 0.0,
        "command": _ARM_DISARM,
        "target_system": TARGET_SYSTEM,
        "target_component": TARGET_COMPONENT,
        "source_system": SOURCE_SYSTEM,
        "source_component": SOURCE_COMPONENT,
        "confirmation": 0,
        "from_external": True,
    }


def px4_messages(
    plan: FlightPlan, placement: Px4Placement, rate_hz: float
) -> tuple[list[Message], Px4Schedule]:
    """The offboard stream of ``plan`` (ENU/FLU, a flip that disarms) in time order, and its
    schedule. Each message's ``timestamp`` [µs] is its tick on the plan's clock; its log
    time [ns] is the same instant (1000 x the timestamp).

    Raises:
        ValueError: a plan without flip rows or a disarm row (see :func:`require_disarm`).
    """
    sched = px4_schedule(plan.time_s, plan.phase, rate_hz)
    rows = placed_rows(plan, placement)
    out: list[Message] = []

    def send(typ: str, data: dict) -> None:
        out.append(Message(_TOPIC[typ], data["timestamp"] * 1000, data))

    for t, k in zip(sched.approach_t_s, sched.approach_rows, strict=True):
        us = _us(t)
        send(OFFBOARD_MODE, _mode(us, position=True))
        send(TRAJECTORY_SETPOINT, _trajectory(us, rows, int(k)))
    for t, k in zip(sched.flip_t_s, sched.flip_rows, strict=True):
        us = _us(t)
        send(OFFBOARD_MODE, _mode(us, attitude=True))
        send(ATTITUDE_SETPOINT, _attitude(us, rows, int(k)))
    send(VEHICLE_COMMAND, _disarm(_us(sched.disarm_t_s)))
    return out, sched


def encode_px4_bag(messages: Sequence[Message], metadata: Mapping[str, str]) -> bytes:
    """An MCAP file (``ros2`` profile, CDR) of ``messages`` on :data:`PX4_TOPICS`, each
    channel's schema px4_msgs' definition, and a metadata record of ``metadata``."""
    from mcap_ros2.writer import Writer

    buf = io.BytesIO()
    writer = Writer(buf)
    schemas = {t: writer.register_msgdef(t, px4_msgs.schema_text(t)) for t in PX4_TOPICS.values()}
    seq: dict[str, int] = {}
    for m in messages:
        seq[m.topic] = seq.get(m.topic, -1) + 1
        writer.write_message(
            m.topic, schemas[PX4_TOPICS[m.topic]], m.data, log_time=m.log_time_ns,
            publish_time=m.log_time_ns, sequence=seq[m.topic],
        )  # fmt: skip
    writer.add_metadata(METADATA_NAME, dict(metadata))
    writer.finish()
    return buf.getvalue()
