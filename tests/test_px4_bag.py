"""``plan --px4-bag FILE.mcap``: the plan as the px4_msgs stream of a PX4 offboard companion,
read back with ``mcap`` and ``mcap-ros2-support``'s decoder and checked against the plan's
rows (``plan.json``) re-derived here in closed form: topics and types, rates, frames, the
quaternion convention, the thrust range and the disarm order. No PX4 runs here."""

from __future__ import annotations

import hashlib
import io
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from tetherperch import frames
from tetherperch.mission import PlanSummary, euler_zyx
from tetherperch.record import px4_msgs
from tetherperch.record.px4 import (
    FORCE_DISARM,
    PX4_TOPICS,
    Px4Placement,
    check_px4_rate,
    encode_px4_bag,
    px4_messages,
    px4_schedule,
)

#: The topics PX4 v1.17's uXRCE-DDS client subscribes to for these types (message
#: versioning: VehicleAttitudeSetpoint is version 1 there, the others version 0).
EXPECTED_TOPICS = {
    "/fmu/in/offboard_control_mode": "px4_msgs/msg/OffboardControlMode",
    "/fmu/in/trajectory_setpoint": "px4_msgs/msg/TrajectorySetpoint",
    "/fmu/in/vehicle_attitude_setpoint_v1": "px4_msgs/msg/VehicleAttitudeSetpoint",
    "/fmu/in/vehicle_command": "px4_msgs/msg/VehicleCommand",
}
MODE, TRAJ, ATT, CMD = EXPECTED_TOPICS
FLOAT32 = dict(rtol=1e-6, atol=2e-6)  # the set-points are float32 on the wire


def read_bag(path_or_bytes) -> dict:
    """The bag as a user's tool reads it: profile, types by topic, decoded messages and
    log times per topic in log-time order, all messages in order, the metadata."""
    data = path_or_bytes if isinstance(path_or_bytes, bytes) else Path(path_or_bytes).read_bytes()
    r = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    summary = r.get_summary()
    out = {
        "profile": r.get_header().profile,
        "types": {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()},
        "encodings": {c.message_encoding for c in summary.channels.values()},
        "msgs": {},
        "times": {},
        "order": [],
        "metadata": {m.name: dict(m.metadata) for m in r.iter_metadata()},
    }
    for _, ch, msg, dec in r.iter_decoded_messages(log_time_order=True):
        out["msgs"].setdefault(ch.topic, []).append(dec)
        out["times"].setdefault(ch.topic, []).append(msg.log_time)
        out["order"].append((msg.log_time, ch.topic))
    return out


# ---------------------------------------------------------------------------- definitions


def test_embedded_definitions_are_px4_msgs_own_files_byte_for_byte() -> None:
    """Each text hashes to the git blob id px4_msgs has at the named commit."""
    assert px4_msgs.PX4_VERSION == "v1.17.0"
    assert set(px4_msgs.TEXT) == set(px4_msgs.BLOBS) == set(EXPECTED_TOPICS.values())
    for name, text in px4_msgs.TEXT.items():
        raw = text.encode()
        blob = hashlib.sha1(b"blob %d\0" % len(raw) + raw).hexdigest()
        assert blob == px4_msgs.BLOBS[name], name
    assert PX4_TOPICS == EXPECTED_TOPICS
    att = px4_msgs.schema_text("px4_msgs/msg/VehicleAttitudeSetpoint")
    assert att.splitlines() == [
        "uint32 MESSAGE_VERSION = 1",
        "uint64 timestamp",
        "float32 yaw_sp_move_rate",
        "float32[4] q_d",
        "float32[3] thrust_body",
    ]
    cmd = "px4_msgs/msg/VehicleCommand"
    assert px4_msgs.constant(cmd, "VEHICLE_CMD_COMPONENT_ARM_DISARM") == 400
    assert px4_msgs.constant(cmd, "VEHICLE_CMD_DO_DIGICAM_CONTROL") == 203  # 'NAME=203'
    assert "#" not in px4_msgs.schema_text(cmd)
    with pytest.raises(KeyError):
        px4_msgs.constant(cmd, "NO_SUCH_CONSTANT")


# ---------------------------------------------------------------------------- placement


def _closed_form(p_ned: np.ndarray, heading_deg: float, origin) -> np.ndarray:
    psi = math.radians(heading_deg) - math.pi / 2
    n, e, d = p_ned[..., 0], p_ned[..., 1], p_ned[..., 2]
    placed = np.stack(
        [n * math.cos(psi) - e * math.sin(psi), n * math.sin(psi) + e * math.cos(psi), d], -1
    )
    return placed + np.asarray(origin, dtype=float)


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ⊗ b of (w, x, y, z) quaternions, written out."""
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        -1,
    )


@pytest.mark.parametrize("heading_deg", [90.0, 0.0, 30.0, -135.0, 270.0])
def test_the_branch_placement_is_a_turn_about_down_then_a_shift(heading_deg) -> None:
    rng = np.random.default_rng(3)
    p = rng.normal(size=(20, 3))
    origin = (4.0, -2.5, -1.25)
    h = math.radians(heading_deg)
    np.testing.assert_allclose(
        frames.place_points_ned(p, h, origin), _closed_form(p, heading_deg, origin), atol=1e-12
    )
    np.testing.assert_allclose(
        frames.place_vectors_ned(p, h), _closed_form(p, heading_deg, (0, 0, 0)), atol=1e-12
    )
    # the plan's branch axis (east in its NED) comes out along the heading
    axis = frames.place_vectors_ned(np.array([0.0, 1.0, 0.0]), h)
    np.testing.assert_allclose(axis, [math.cos(h), math.sin(h), 0.0], atol=1e-12)
    # attitudes: the same world turn, q' = q_z(psi) ⊗ q; roll and pitch kept, yaw + psi
    q = Rotation.random(20, random_state=4).as_quat()[:, [3, 0, 1, 2]]
    psi = h - math.pi / 2
    turn = np.array([math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
    want = _hamilton(np.broadcast_to(turn, q.shape), q)
    got = frames.place_attitude_ned(q, h)
    assert np.all(got[:, 0] >= 0.0)
    np.testing.assert_allclose(np.abs(np.sum(got * want, axis=1)), 1.0, atol=1e-12)
    e0, e1 = euler_zyx(q), euler_zyx(got)
    np.testing.assert_allclose(np.cos(e1[:, :2] - e0[:, :2]), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.cos(e1[:, 2] - e0[:, 2] - psi), 1.0, atol=1e-9)
    yaw = frames.place_yaw_ned(e0[:, 2], h)
    assert np.all((yaw >= -math.pi) & (yaw < math.pi))
    np.testing.assert_allclose(np.cos(yaw - e1[:, 2]), 1.0, atol=1e-9)


def test_heading_90_at_the_origin_leaves_the_plan_as_it_is() -> None:
    p = np.array([[1.0, 2.0, -3.0]])
    q = np.array([[0.9, 0.1, -0.2, 0.3]]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])
    h = frames.PLAN_BRANCH_HEADING_RAD
    np.testing.assert_allclose(frames.place_points_ned(p, h, (0, 0, 0)), p, atol=1e-15)
    np.testing.assert_allclose(frames.place_attitude_ned(q, h), q, atol=1e-15)


# ---------------------------------------------------------------------------- a small plan


def _summary(**kw) -> PlanSummary:
    base = dict(
        controller="baseline",
        swing="figure8",
        duration_s=1.7,
        approach_duration_s=1.0,
        contact_time_s=0.5,
        disarm_time_s=1.5,
        binding_limit="speed",
        brake_clears_branch=True,
        approach_peak_tilt_rad=0.0,
        max_tilt_rad=0.6,
        peak_speed_mps=1.0,
        max_speed_mps=6.0,
        approach_peak_accel_mps2=0.0,
        max_accel_mps2=8.0,
        approach_peak_thrust=0.4,
        hover_thrust=0.4,
        flip_thrust=0.25,
        flip_peak_tension_n=10.0,
        capstan_limit_n=100.0,
        tension_margin=10.0,
        flip_success=True,
        flip_failure="",
        joint_jump_m=0.0,
    )
    return PlanSummary(**{**base, **kw})


def small_plan(t_flip: float = 1.0004, **summary):
    """A plan shaped like the real one: 500 Hz approach rows to just before ``t_flip``, a
    50 Hz flip from ``t_flip`` (roll 0 -> 3, thrust 0.25) to the disarm 0.5 s later, 50 Hz
    disarm rows; ENU/FLU, the drone facing east."""
    from tetherperch.mission import FlightPlan

    t_app = np.arange(500) * 0.002
    t_flp = t_flip + np.arange(25) * 0.02
    t_dis = t_flip + 0.5 + np.arange(10) * 0.02
    t = np.concatenate([t_app, t_flp, t_dis])
    n_app, n_flp = t_app.size, t_flp.size
    roll = np.concatenate([np.zeros(n_app), np.linspace(0.0, 3.0, n_flp), np.full(10, 3.1)])
    q = frames.quaternion_from_roll(roll)
    pos = np.column_stack([0.1 * t, -1.0 + 0.5 * t, -0.2 + 0.1 * t**2])
    vel = np.column_stack([np.full_like(t, 0.1), np.full_like(t, 0.5), 0.2 * t])
    acc = np.column_stack([0 * t, 0 * t, np.full_like(t, 0.2)])
    thrust = np.concatenate([np.full(n_app, 0.4), np.full(n_flp, 0.25), np.zeros(10)])
    phase = np.array(["hold"] * n_app + ["flip"] * n_flp + ["disarm"] * 10)
    return FlightPlan(
        frame="ENU/FLU",
        time_s=t,
        phase=phase,
        pos_m=pos,
        vel_mps=vel,
        acc_mps2=acc,
        euler_rad=euler_zyx(q),
        quat_wxyz=q,
        thrust=thrust,
        summary=_summary(disarm_time_s=float(t_dis[0]), **summary),
    )


def test_the_default_stream_is_the_plan_in_ned_at_50_hz_and_the_disarm_last() -> None:
    from tetherperch.mission import to_ned

    plan = small_plan()
    msgs, sched = px4_messages(plan, Px4Placement(), 50.0)
    got = read_bag(encode_px4_bag(msgs, {"k": "v"}))
    assert got["profile"] == "ros2" and got["encodings"] == {"cdr"}
    assert got["types"] == EXPECTED_TOPICS and got["metadata"] == {"tetherperch": {"k": "v"}}
    traj, att = got["msgs"][TRAJ], got["msgs"][ATT]
    # 50 Hz from t = 0 to before the flip (1.0004 s: 0.00 ... 1.00), then from the flip's row
    assert [m.timestamp for m in traj] == [20_000 * j for j in range(51)]
    assert [m.timestamp for m in att] == [1_000_400 + 20_000 * j for j in range(25)]
    ned = to_ned(plan)
    k = sched.approach_rows
    assert list(k) == [10 * j for j in range(50)] + [499]  # 1.00 s holds the last row, 0.998 s
    np.testing.assert_allclose([m.position for m in traj], ned.pos_m[k], **FLOAT32)
    np.testing.assert_allclose([m.q_d for m in att], ned.quat_wxyz[500:525], **FLOAT32)
    assert got["order"][-1] == (1_500_400_000, CMD)


def test_a_faster_rate_repeats_each_flip_set_point_at_its_own_time() -> None:
    plan = small_plan()
    sched = px4_schedule(plan.time_s, plan.phase, 150.0)
    assert sched.flip_rows.size == 75 and list(sched.flip_rows[:6]) == [500] * 3 + [501] * 3
    held = plan.time_s[sched.flip_rows]
    assert np.all(held <= sched.flip_t_s + 1e-9) and np.all(sched.flip_t_s - held < 0.02 - 1e-9)
    assert sched.flip_t_s[-1] < sched.disarm_t_s == plan.time_s[525]


def test_the_rate_is_a_whole_multiple_of_the_flip_rate_up_to_the_approach_rows(paper) -> None:
    assert check_px4_rate(None, paper) == paper.flip.control_rate_hz == 50.0
    assert check_px4_rate(100.0, paper) == 100.0 and check_px4_rate(500.0, paper) == 500.0
    from tetherperch.errors import UserError

    for bad in (0.0, -50.0, 25.0, 60.0, 550.0, math.nan, math.inf):
        with pytest.raises(UserError, match="--px4-rate-hz"):
            check_px4_rate(bad, paper)
    slow = paper.with_values(flip={"control_rate_hz": 2.0})  # PX4 wants more than 2 Hz
    with pytest.raises(UserError, match="above 2 Hz"):
        check_px4_rate(None, slow)
    assert check_px4_rate(4.0, slow) == 4.0


# ---------------------------------------------------------------------------- the real plan


@pytest.fixture(scope="module")
def placed_bag(tmp_path_factory):
    """The paper plan through ``plan --px4-bag`` with the branch at 1.5, -2, -3.25 m heading
    30 degrees, at 100 Hz, and its plan.json (about 5 s of one core)."""
    from conftest import run_cli_in_process

    folder = tmp_path_factory.mktemp("px4")
    bag = folder / "plan_px4.mcap"
    r = run_cli_in_process(
        "plan", "--json", "--out", str(folder / "o"), "--px4-bag", str(bag),
        "--branch-position-ned", "1.5,-2,-3.25", "--branch-heading-deg", "30",
        "--px4-rate-hz", "100",
    )  # fmt: skip
    assert r.code == 0, r.stderr
    cols = json.loads((folder / "o" / "plan.json").read_text())["ned"]["columns"]
    cols = {k: np.asarray(v) for k, v in cols.items()}
    return r.json(), read_bag(bag), cols


def _held(cols: dict, t_s: np.ndarray) -> np.ndarray:
    """The plan row a stack holds at each time (the last row at or before it)."""
    return np.searchsorted(cols["time_s"], t_s + 1e-9, side="right") - 1


@pytest.mark.slow
def test_topics_types_and_stamps_as_px4_takes_them(placed_bag) -> None:
    d, got, _ = placed_bag
    assert got["types"] == EXPECTED_TOPICS and got["profile"] == "ros2"
    assert d["paths"]["px4_bag"].endswith("plan_px4.mcap")
    assert d["px4_bag"]["messages"] == {t: len(m) for t, m in got["msgs"].items()}
    assert d["px4_bag"]["px4_version"] == "v1.17.0" and d["px4_bag"]["branch_heading_deg"] == 30
    for topic, msgs in got["msgs"].items():
        stamps = np.array([m.timestamp for m in msgs], dtype=np.int64)
        assert np.array_equal(stamps * 1000, got["times"][topic]), topic  # µs vs log ns
        assert np.all(np.diff(stamps) > 0), topic
    meta = got["metadata"]["tetherperch"]
    assert meta["px4_msgs_commit"] == px4_msgs.PX4_MSGS_COMMIT
    assert "heading 30 deg" in meta["frame"] and meta["rate_hz"] == "100"


@pytest.mark.slow
def test_offboard_mode_runs_throughout_and_names_the_set_point_in_use(placed_bag) -> None:
    _, got, cols = placed_bag
    mode = got["msgs"][MODE]
    t_mode = np.array([m.timestamp for m in mode]) * 1e-6
    assert t_mode[0] == 0.0 and np.diff(t_mode).max() <= 0.5  # > 2 Hz, no gap over 0.5 s
    assert np.diff(t_mode).max() <= 1 / 100 + 1e-6
    sent = {m.timestamp: m for m in mode}
    traj_t = [m.timestamp for m in got["msgs"][TRAJ]]
    att_t = [m.timestamp for m in got["msgs"][ATT]]
    assert sorted(sent) == sorted(traj_t + att_t)  # one mode message per set-point
    flags = ("velocity", "acceleration", "body_rate", "thrust_and_torque", "direct_actuator")
    assert all(not getattr(m, f) for m in mode for f in flags)
    assert all(sent[t].position and not sent[t].attitude for t in traj_t)
    assert all(sent[t].attitude and not sent[t].position for t in att_t)
    first_flip = cols["time_s"][np.flatnonzero(cols["phase"] == "flip")[0]]
    assert att_t[0] == round(first_flip * 1e6) and max(traj_t) < att_t[0]


@pytest.mark.slow
def test_trajectory_set_points_are_the_approach_rows_placed(placed_bag) -> None:
    _, got, cols = placed_bag
    traj = got["msgs"][TRAJ]
    t = np.array([m.timestamp for m in traj]) * 1e-6
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-6)
    k = _held(cols, t)
    assert not np.isin(cols["phase"][k], ["flip", "disarm"]).any()
    origin = (1.5, -2.0, -3.25)
    for field, names, shift in (
        ("position", ("x_m", "y_m", "z_m"), origin),
        ("velocity", ("vx_mps", "vy_mps", "vz_mps"), (0, 0, 0)),
        ("acceleration", ("ax_mps2", "ay_mps2", "az_mps2"), (0, 0, 0)),
    ):
        plan = np.column_stack([cols[c][k] for c in names])
        sent = np.array([getattr(m, field) for m in traj])
        np.testing.assert_allclose(sent, _closed_form(plan, 30.0, shift), **FLOAT32)
    yaw = np.array([m.yaw for m in traj])
    assert np.all(np.abs(yaw) <= math.pi)
    np.testing.assert_allclose(
        np.cos(yaw - cols["yaw_rad"][k] - math.radians(30 - 90)), 1.0, atol=1e-9
    )
    assert all(np.isnan(m.jerk).all() and math.isnan(m.yawspeed) for m in traj)


@pytest.mark.slow
def test_attitude_set_points_encode_the_plans_roll_and_thrust(placed_bag) -> None:
    _, got, cols = placed_bag
    att = got["msgs"][ATT]
    t = np.array([m.timestamp for m in att]) * 1e-6
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-6)
    k = _held(cols, t)
    assert set(cols["phase"][k]) == {"flip"}
    assert np.unique(k).size == k.size // 2  # 100 Hz: each 50 Hz flip row twice
    q = np.array([m.q_d for m in att], dtype=float)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    # turn q_d back by the heading (q_z(-psi) ⊗ q_d: PX4's NED with the branch east) and
    # read the roll it encodes, Hamilton (w, x, y, z), body FRD in NED
    psi = math.radians(30 - 90)
    back = np.array([math.cos(-psi / 2), 0.0, 0.0, math.sin(-psi / 2)])
    q_plan = _hamilton(np.broadcast_to(back, q.shape), q)
    roll = Rotation.from_quat(q_plan[:, [1, 2, 3, 0]]).as_euler("ZYX")[:, 2]
    np.testing.assert_allclose(np.cos(roll - cols["roll_rad"][k]), 1.0, atol=1e-9)
    assert cols["roll_rad"][k].max() > 2.5  # the flip itself, not a hover
    # the body x axis (forward) points along the branch's heading all through the flip
    fwd = Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply([1.0, 0.0, 0.0])
    heading = np.array([math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0])
    np.testing.assert_allclose(fwd @ heading, 1.0, atol=1e-5)
    thrust = np.array([m.thrust_body for m in att])
    assert np.all(thrust[:, :2] == 0.0) and np.all((thrust[:, 2] >= -1.0) & (thrust[:, 2] < 0.0))
    np.testing.assert_allclose(-thrust[:, 2], cols["thrust"][k], **FLOAT32)
    assert all(m.yaw_sp_move_rate == 0.0 for m in att)


@pytest.mark.slow
def test_the_forced_disarm_comes_last_at_the_disarm_row(placed_bag) -> None:
    d, got, cols = placed_bag
    (cmd,) = got["msgs"][CMD]
    assert cmd.command == 400 and cmd.param1 == 0.0 and cmd.param2 == FORCE_DISARM == 21196.0
    assert (cmd.target_system, cmd.target_component) == (1, 1) and cmd.from_external
    assert (cmd.source_system, cmd.source_component, cmd.confirmation) == (1, 1, 0)
    t_disarm = cols["time_s"][np.flatnonzero(cols["phase"] == "disarm")[0]]
    assert cmd.timestamp == round(t_disarm * 1e6) == round(d["disarm_time_s"] * 1e6)
    last_att = got["msgs"][ATT][-1].timestamp
    assert last_att < cmd.timestamp and cmd.timestamp - last_att <= 10_000
    assert got["order"][-1] == (cmd.timestamp * 1000, CMD)  # nothing is sent after it


# ---------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--branch-position-ned", "1,2"], "--branch-position-ned '1,2'"),
        (["--branch-position-ned", "1,nan,2"], "--branch-position-ned"),
        (["--branch-position-ned", "1,2,20000"], "within ±10000 m"),
        (["--branch-position-ned", "a,b,c"], "expected three numbers"),
        (["--branch-heading-deg", "400"], "--branch-heading-deg = 400.0"),
        (["--branch-heading-deg", "nan"], "--branch-heading-deg"),
        (["--px4-rate-hz", "60"], "whole multiple of flip.control_rate_hz = 50 Hz"),
        (["--px4-rate-hz", "20"], "--px4-rate-hz = 20.0"),
        (["--px4-rate-hz", "1000"], "control.rate_hz = 500 Hz"),
        (["--px4-rate-hz", "-50"], "--px4-rate-hz"),
        (["--px4-rate-hz", "inf"], "--px4-rate-hz"),
    ],
)
def test_a_bad_option_is_one_line_exit_2_and_nothing_written(cli, tmp_path, args, needle):
    bag = tmp_path / "b.mcap"
    r = cli("plan", "--out", str(tmp_path / "o"), "--px4-bag", str(bag), *args)
    assert r.code == 2 and needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("make_args", "needle"),
    [
        (lambda d: ["--px4-rate-hz", "100"], "--px4-rate-hz: only with --px4-bag"),
        (lambda d: ["--branch-heading-deg", "0"], "--branch-heading-deg: only with --px4-bag"),
        (lambda d: ["--px4-bag", str(d / "b.txt")], "expected a file name ending in .mcap"),
        (lambda d: ["--px4-bag", str(d / "no" / "b.mcap")], "its folder does not exist"),
        (lambda d: ["--px4-bag", str(d)], "is a folder"),
        (
            lambda d: ["--px4-bag", str(d / "b.mcap"), "--record", str(d / "b.mcap")],
            "the same file as --record",
        ),
    ],
)
def test_a_bad_bag_path_or_a_lone_option_is_refused_before_any_work(
    cli, tmp_path, make_args, needle
):
    r = cli("plan", *make_args(tmp_path))
    assert r.code == 2 and needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_plan_whose_flip_never_disarms_writes_no_bag_and_nothing_else(cli, tmp_path, monkeypatch):
    """A stream without its disarm would leave PX4 holding the last attitude set-point."""
    failed = small_plan(flip_success=False, flip_failure="capstan_slip")
    failed = replace(failed, phase=np.where(failed.phase == "disarm", "flip", failed.phase))
    monkeypatch.setattr("tetherperch.commands.plan.plan_flight", lambda *a, **k: failed)
    r = cli("plan", "--out", str(tmp_path / "o"), "--px4-bag", str(tmp_path / "b.mcap"))
    assert r.code == 2 and "--px4-bag: the plan's flip does not disarm (capstan_slip)" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and list(tmp_path.iterdir()) == []


def test_the_cli_at_the_defaults_writes_the_plan_at_50_hz_unplaced(cli, tmp_path, monkeypatch):
    plan = small_plan()
    monkeypatch.setattr("tetherperch.commands.plan.plan_flight", lambda *a, **k: plan)
    bag = tmp_path / "b.mcap"
    r = cli("plan", "--json", "--px4-bag", str(bag))
    assert r.code == 0, r.stderr
    d = r.json()["px4_bag"]
    assert d["rate_hz"] == 50.0 and d["branch_position_ned_m"] == [0.0, 0.0, 0.0]
    assert d["branch_heading_deg"] == 90.0
    got = read_bag(bag)
    from tetherperch.mission import to_ned

    traj = got["msgs"][TRAJ]
    np.testing.assert_allclose(traj[5].position, to_ned(plan).pos_m[50], **FLOAT32)
    assert np.diff([m.timestamp for m in got["msgs"][MODE]]).max() <= 20_000
