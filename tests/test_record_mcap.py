"""``--record FILE.mcap`` (simulate, flip, plan): ROS 2 messages in MCAP, read back with the
reader a user's tools share (``mcap`` with ``mcap-ros2-support``'s decoder); and
``simulate --viewer`` where there is no display."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import SHORT_MISSION_ARGS
from tetherperch.record.mcap_file import METADATA_NAME, encode_mcap
from tetherperch.record.recording import CONTACT_KINDS, Recording
from tetherperch.record.ros2 import TOPICS, messages
from tetherperch.record.ros2_msgs import DEFINITIONS, schema_text


def read_mcap(path_or_bytes, topics: list[str] | None = None) -> dict:
    """The file as a user's tool reads it: profile, schemas by topic, message counts from
    the summary, the decoded messages per topic (of ``topics``; None: all) with their log
    times, the metadata."""
    import io

    data = path_or_bytes if isinstance(path_or_bytes, bytes) else Path(path_or_bytes).read_bytes()
    r = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    summary = r.get_summary()
    counts = summary.statistics.channel_message_counts
    out = {
        "profile": r.get_header().profile,
        "types": {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()},
        "counts": {c.topic: counts[i] for i, c in summary.channels.items()},
        "encodings": {c.message_encoding for c in summary.channels.values()},
        "messages": {},
        "times": {},
        "metadata": {m.name: dict(m.metadata) for m in r.iter_metadata()},
    }
    for _, ch, msg, dec in r.iter_decoded_messages(topics=topics, log_time_order=True):
        out["messages"].setdefault(ch.topic, []).append(dec)
        out["times"].setdefault(ch.topic, []).append(msg.log_time)
    return out


def _stamp_s(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _recording(n: int = 4, **kw) -> Recording:
    """A small synthetic recording: a drone rolling about x at 1 rad/s, a 3-point rope."""
    t = 0.02 * np.arange(n) + 0.5
    roll = 1.0 * (t - t[0])
    quat = np.column_stack([np.cos(roll / 2), np.sin(roll / 2), 0 * roll, 0 * roll])
    pos = np.column_stack([0.1 * np.ones(n), -0.5 + t, 0.2 * t])
    rope = np.stack([pos - [0, 0, 0.05], pos * 0.5, np.zeros((n, 3))], axis=1)
    contacts = np.array([[1, 0.0, 0.0, 0.036, 0], [1, 0.0, 0.01, 0.035, 3], [3, 0, 0, 0.04, 0]])
    args = {
        "source": "simulate",
        "t_s": t,
        "phase": ("approach", "approach", "wrap", "flip")[:n] + ("flip",) * max(0, n - 4),
        "pos_m": pos,
        "quat_wxyz": quat,
        "vel_mps": np.tile([0.0, 1.0, 0.2], (n, 1)),
        "omega_rad_s": np.tile([1.0, 0.0, 0.0], (n, 1)),
        "thrust_n": np.arange(4 * n, dtype=float).reshape(n, 4),
        "thrust_labels": ("rotor0", "rotor1", "rotor2", "rotor3"),
        "rope_m": rope,
        "weight_m": np.zeros((n, 3)),
        "outcome": "perched",
        "branch_radius_m": 0.036,
        "branch_length_m": 1.2,
        "tether_offset_m": 0.05,
        "weight_radius_m": 0.02,
        "contacts": contacts,
        "metadata": (("seed", "7"),),
    }
    return Recording(**{**args, **kw})


# ---------------------------------------------------------------------------- the encoding


def test_every_schema_names_its_dependencies_once_and_parses() -> None:
    """Each topic's schema is ros2msg text with every type it uses once, under ``MSG:``."""
    text = schema_text("visualization_msgs/msg/MarkerArray")
    deps = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert len(deps) == len(set(deps))
    assert {"visualization_msgs/Marker", "std_msgs/Header", "builtin_interfaces/Time"} <= set(deps)
    assert "builtin_interfaces/Duration" in deps and "sensor_msgs/CompressedImage" in deps
    assert set(TOPICS.values()) <= set(DEFINITIONS)
    with pytest.raises(KeyError):
        schema_text("nav_msgs/msg/Odometry")


def _same(sent, decoded, where: str) -> None:
    """Every field of a message dict as sent is the decoded message's (a misspelt field
    would be written as the type's default by the encoder: this catches it)."""
    if isinstance(sent, dict):
        for k, v in sent.items():
            assert hasattr(decoded, k), f"{where}.{k}: not a field of the type"
            _same(v, getattr(decoded, k), f"{where}.{k}")
    elif isinstance(sent, list):
        assert len(sent) == len(decoded), where
        for i, (a, b) in enumerate(zip(sent, decoded, strict=True)):
            _same(a, b, f"{where}[{i}]")
    elif isinstance(sent, float):
        assert decoded == pytest.approx(sent, rel=1e-6, abs=1e-7), where  # float32 colours
    else:
        assert decoded == sent, where


def test_every_message_reads_back_as_sent_in_time_order() -> None:
    rec = _recording()
    got = read_mcap(encode_mcap(rec))
    sent: dict[str, list] = {}
    for m in messages(rec):
        sent.setdefault(m.topic, []).append(m)
    assert got["profile"] == "ros2" and got["encodings"] == {"cdr"}
    assert set(got["messages"]) == set(TOPICS) and got["types"] == TOPICS
    for topic, ms in sent.items():
        assert [m.log_time_ns for m in ms] == got["times"][topic]
        for m, dec in zip(ms, got["messages"][topic], strict=True):
            _same(m.data, dec, topic)


def test_counts_stamps_pose_tf_and_outcome_of_a_recording() -> None:
    rec = _recording(n=60)  # 0.5 .. 1.68 s: the branch once in each of its two seconds
    got = read_mcap(encode_mcap(rec))
    c = got["counts"]
    for topic in ("/tf", "/drone/pose", "/drone/twist", "/drone/thrust", "/rope", "/contacts"):
        assert c[topic] == 60, topic
    assert c["/branch"] == 2 and c["/mission/outcome"] == 1
    assert [m.data for m in got["messages"]["/mission/phase"]] == ["approach", "wrap", "flip"]
    assert got["times"]["/mission/phase"][1] == round(rec.t_s[2] * 1e9)
    t = np.array(got["times"]["/drone/pose"]) * 1e-9
    np.testing.assert_allclose(t, rec.t_s, atol=1e-9)
    poses = got["messages"]["/drone/pose"]
    for k in (0, 31, 59):
        p = poses[k]
        assert p.header.frame_id == "map" and _stamp_s(p.header) == pytest.approx(rec.t_s[k])
        xyz = [p.pose.position.x, p.pose.position.y, p.pose.position.z]
        np.testing.assert_allclose(xyz, rec.pos_m[k], rtol=0, atol=0)
        o = p.pose.orientation
        np.testing.assert_allclose([o.w, o.x, o.y, o.z], rec.quat_wxyz[k], rtol=0, atol=0)
    tf = got["messages"]["/tf"][10].transforms
    edges = {(x.header.frame_id, x.child_frame_id): x.transform for x in tf}
    assert set(edges) == {("map", "base_link"), ("base_link", "tether_point"), ("map", "weight")}
    tr = edges[("base_link", "tether_point")].translation
    assert (tr.x, tr.y, tr.z) == (0.0, 0.0, -0.05)
    assert edges[("map", "base_link")].translation.y == rec.pos_m[10, 1]
    thrust = got["messages"]["/drone/thrust"][2]
    assert list(thrust.data) == list(rec.thrust_n[2]) and thrust.layout.dim[0].label == "rotor"
    assert got["messages"]["/mission/outcome"][0].data == "perched"
    assert got["times"]["/mission/outcome"][0] == round(rec.t_s[-1] * 1e9)
    assert got["metadata"][METADATA_NAME]["seed"] == "7"
    assert got["metadata"][METADATA_NAME]["source"] == "simulate"


def test_contacts_one_sphere_list_per_kind_and_the_empty_ones_deleted() -> None:
    got = read_mcap(encode_mcap(_recording()))
    per_sample = got["messages"]["/contacts"]
    by_ns = {m.ns: m for m in per_sample[1].markers}
    assert list(by_ns) == list(CONTACT_KINDS)
    assert len(by_ns["rope_on_branch"].points) == 1 and by_ns["rope_on_branch"].action == 0
    assert by_ns["rope_on_rope"].points[0].y == 0.01
    assert by_ns["other"].action == 2  # DELETE: none of that kind now
    assert all(m.action == 2 for m in per_sample[0].markers)  # sample 0: no contact
    assert (
        len(per_sample[3].markers[0].points) == 1 and per_sample[3].markers[0].points[0].z == 0.04
    )


def test_a_recording_without_contacts_or_rope_has_no_such_topic() -> None:
    rec = _recording(contacts=None, rope_m=np.zeros((4, 0, 3)), weight_m=np.full((4, 3), np.nan))
    got = read_mcap(encode_mcap(rec))
    assert "/contacts" not in got["counts"] and "/rope" not in got["counts"]
    frames = {x.child_frame_id for x in got["messages"]["/tf"][0].transforms}
    assert frames == {"base_link", "tether_point"}  # no weight where it is not modelled


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"t_s": np.array([0.0, 0.02, 0.02, 0.04])}, "strictly increasing"),
        ({"pos_m": np.zeros((3, 3))}, "Recording.pos_m"),
        ({"thrust_n": np.zeros((4, 3))}, "thrust_n"),
        ({"contacts": np.array([[2, 0, 0, 0, 0], [1, 0, 0, 0, 0.0]])}, "by row"),
    ],
)
def test_a_malformed_recording_is_refused(change, needle) -> None:
    with pytest.raises(ValueError, match=needle):
        _recording(**change)


def test_a_run_flown_without_frames_is_refused_by_the_recording() -> None:
    from types import SimpleNamespace

    from tetherperch.record.sources import from_mission

    series = SimpleNamespace(t_s=np.zeros(3), sample_rope_m=np.zeros((0, 4, 3)))
    run = SimpleNamespace(series=series)
    with pytest.raises(ValueError, match="frames=False"):
        from_mission(run, None)


# ---------------------------------------------------------------------------- bad paths


def _bad_paths(tmp_path: Path) -> list[tuple[str, str]]:
    folder = tmp_path / "a_folder.mcap"
    folder.mkdir()
    return [
        (str(folder), "is a folder"),
        (str(tmp_path / "missing" / "run.mcap"), "its folder does not exist"),
        (str(tmp_path / "run.bag"), "ending in .mcap"),
    ]


@pytest.mark.parametrize("command", ["simulate", "flip", "plan"])
def test_a_bad_record_path_is_one_line_exit_2_and_nothing_written(cli, tmp_path, command):
    for path, needle in _bad_paths(tmp_path):
        before = sorted(p.name for p in tmp_path.rglob("*"))
        r = cli(command, "--record", path)
        assert r.code == 2, (command, path, r.stderr)
        assert needle in r.stderr and "--record" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_record_without_the_ros_extra_says_which_extra(cli, tmp_path, monkeypatch) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "mcap_ros2" else real(n, *a)
    )
    r = cli("flip", "--episodes", "1", "--record", str(tmp_path / "f.mcap"))
    assert r.code == 2 and "tetherperch[ros]" in r.stderr and len(r.stderr.splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_flip_record_with_both_controllers_is_refused(cli, tmp_path) -> None:
    r = cli("flip", "--controller", "both", "--record", str(tmp_path / "f.mcap"))
    assert r.code == 2 and "--controller both" in r.stderr and len(r.stderr.splitlines()) == 1
    assert not any(tmp_path.iterdir())


# ---------------------------------------------------------------------------- flip and plan


def test_flip_record_is_the_episode_of_its_trajectory_csv(cli, tmp_path, write_audit) -> None:
    """The first episode, as ``--out``'s flip_trajectory.csv has it, in the y-z plane."""
    import csv

    path = tmp_path / "rec" / "flip.mcap"
    path.parent.mkdir()
    r = cli("flip", "--episodes", "2", "--seed", "3", "--out", str(tmp_path / "o"),
            "--record", str(path))  # fmt: skip
    assert r.code == 0, r.stderr
    write_audit.check(path.parent)
    rows = list(csv.DictReader((tmp_path / "o" / "flip_trajectory.csv").open()))
    got = read_mcap(path)
    n = len(rows)
    for topic in ("/tf", "/drone/pose", "/drone/twist", "/drone/thrust", "/rope"):
        assert got["counts"][topic] == n, topic
    assert "/contacts" not in got["counts"]
    poses = got["messages"]["/drone/pose"]
    for k in (0, n // 2, n - 1):
        p, row = poses[k].pose, rows[k]
        assert _stamp_s(poses[k].header) == pytest.approx(float(row["time_s"]), abs=1e-6)
        assert p.position.x == 0.0
        assert p.position.y == pytest.approx(float(row["y_m"]), rel=1e-5, abs=1e-6)
        assert p.position.z == pytest.approx(float(row["z_m"]), rel=1e-5, abs=1e-6)
        roll = 2.0 * math.atan2(p.orientation.x, p.orientation.w)  # a rotation about x only
        assert math.remainder(roll - float(row["roll_rad"]), 2 * math.pi) == pytest.approx(
            0.0, abs=1e-5
        )
        f = got["messages"]["/drone/thrust"][k]
        assert f.layout.dim[0].label == "collective"
        assert f.data[0] == pytest.approx(float(row["thrust_n"]), rel=1e-5)
    # the roll rate: the rotation from each row to the next over its step, about x
    k = n // 3
    dt = float(rows[k + 1]["time_s"]) - float(rows[k]["time_s"])
    rate = (float(rows[k + 1]["roll_rad"]) - float(rows[k]["roll_rad"])) / dt
    w = got["messages"]["/drone/twist"][k].twist.angular
    assert w.x == pytest.approx(rate, rel=1e-3, abs=1e-3) and abs(w.y) + abs(w.z) < 1e-9
    # the rope leaves the branch on its surface (the MDP's taut rope)
    leave = got["messages"]["/rope"][n // 2].markers[0].points[-1]
    from tetherperch.config import load_scenario
    from tetherperch.flip.dynamics import FlipParams

    radius = FlipParams.from_scenario(load_scenario("paper")).branch_radius_m
    assert math.hypot(leave.y, leave.z) == pytest.approx(radius, rel=1e-9)
    assert got["messages"]["/mission/outcome"][0].data == "disarmed"
    assert got["metadata"][METADATA_NAME]["controller"] == "baseline"


@pytest.mark.slow
def test_plan_record_is_the_plan_row_by_row(cli, tmp_path) -> None:
    import json

    path = tmp_path / "plan.mcap"
    r = cli("plan", "--json", "--out", str(tmp_path / "o"), "--record", str(path))
    assert r.code == 0, r.stderr
    d = r.json()
    assert d["paths"]["record"] == str(path)
    cols = json.loads((tmp_path / "o" / "plan.json").read_text())["enu"]["columns"]
    got = read_mcap(path, topics=["/drone/pose", "/mission/phase"])
    n = d["rows"]
    assert got["counts"]["/drone/pose"] == n == len(cols["time_s"])
    t = np.array(got["times"]["/drone/pose"]) * 1e-9
    np.testing.assert_allclose(t, cols["time_s"], atol=1e-9)
    k = n - 100
    p = got["messages"]["/drone/pose"][k].pose
    assert [p.position.x, p.position.y, p.position.z] == [cols[c][k] for c in ("x_m", "y_m", "z_m")]
    phases = [m.data for m in got["messages"]["/mission/phase"]]
    assert phases[-2:] == ["flip", "disarm"] and "wrap" in phases
    assert got["counts"]["/branch"] == len(np.unique(np.floor(cols["time_s"])))


# ---------------------------------------------------------------------------- simulate


@pytest.fixture(scope="module")
def mission_recording(tmp_path_factory):
    """One short mission (seed 1, ~20-45 s of one core) through ``simulate --record``, with
    the run the command recorded caught on its way to the writer."""
    pytest.importorskip("mujoco")
    from conftest import run_cli_in_process
    from tetherperch.record import sources

    caught = []
    real = sources.from_mission

    def spy(run, sc, *a, **kw):
        caught.append((run, sc))
        return real(run, sc, *a, **kw)

    folder = tmp_path_factory.mktemp("mission")
    path = folder / "mission.mcap"
    sources.from_mission = spy
    try:
        r = run_cli_in_process(
            "simulate", "--seed", "1", "--json", "--record", str(path), *SHORT_MISSION_ARGS
        )
    finally:
        sources.from_mission = real
    assert r.code == 0, r.stderr
    return r.json(), read_mcap(path), caught[0], path


@pytest.mark.slow
def test_simulate_record_has_every_topic_once_per_sample(mission_recording) -> None:
    d, got, (run, sc), path = mission_recording
    assert d["paths"]["record"] == str(path)
    n = run.series.t_s.size
    assert n > 100
    for topic in ("/tf", "/drone/pose", "/drone/twist", "/drone/thrust", "/rope", "/contacts"):
        assert got["counts"][topic] == n, topic
    assert got["types"] == TOPICS and got["profile"] == "ros2"
    # the samples are the twin's: every flip.control_rate_hz from t = 0, whole control ticks
    # apart (a phase that ends between two samples starts the next one early)
    t = np.array(got["times"]["/drone/pose"]) * 1e-9
    np.testing.assert_allclose(t, run.series.t_s, atol=1e-9)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    gap = np.diff(t)
    assert np.mean(np.isclose(gap, 1.0 / sc.flip.control_rate_hz, atol=1e-6)) > 0.99
    ticks = gap * sc.control.rate_hz
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-5)
    assert gap.max() < 1.0 / sc.flip.control_rate_hz + 1e-6
    assert got["messages"]["/mission/outcome"][0].data == d["runs_detail"][0]["outcome"]
    assert got["metadata"][METADATA_NAME]["seed"] == "1"


@pytest.mark.slow
def test_simulate_record_pose_tf_and_rope_are_the_twins_state(mission_recording) -> None:
    _, got, (run, sc), _ = mission_recording
    s = run.series
    for k in (0, s.t_s.size // 3, s.t_s.size - 1):
        p = got["messages"]["/drone/pose"][k].pose
        np.testing.assert_array_equal([p.position.x, p.position.y, p.position.z], s.pos_m[k])
        o = p.orientation
        np.testing.assert_array_equal([o.w, o.x, o.y, o.z], s.quat_wxyz[k])
        tf = {x.child_frame_id: x for x in got["messages"]["/tf"][k].transforms}
        assert tf["base_link"].header.frame_id == "map"
        assert tf["tether_point"].header.frame_id == "base_link"
        assert tf["tether_point"].transform.translation.z == -sc.drone.attach_offset_m
        w = tf["weight"].transform.translation
        np.testing.assert_array_equal([w.x, w.y, w.z], s.weight_pos_m[k])
        rope = got["messages"]["/rope"][k].markers[0].points
        assert len(rope) == len(run.series.sample_rope_m[k])  # tether point ... weight
        np.testing.assert_array_equal([rope[-1].x, rope[-1].y, rope[-1].z], s.weight_pos_m[k])
        thrust = got["messages"]["/drone/thrust"][k].data
        np.testing.assert_array_equal(thrust, s.rotor_thrust_n[k])
    # the rope's first point is the tether point, attach_offset_m below the CoM along body z,
    # where it was a physics step before the pose (MuJoCo's body positions of the last step)
    from scipy.spatial.transform import Rotation

    tops = [m.markers[0].points[0] for m in got["messages"]["/rope"]]
    first = np.array([[p.x, p.y, p.z] for p in tops])
    off = sc.drone.attach_offset_m
    down = Rotation.from_quat(s.quat_wxyz[:, [1, 2, 3, 0]]).apply([0, 0, -off])
    lag = np.linalg.norm(first - (s.pos_m + down), axis=1)
    step_s = max(sc.twin.timestep_s, sc.twin.coarse_timestep_s)
    reach = np.linalg.norm(s.vel_mps, axis=1) + np.linalg.norm(s.omega_rad_s, axis=1) * off
    assert np.all(lag <= reach * step_s + 1e-6), np.max(lag - reach * step_s)


@pytest.mark.slow
def test_simulate_record_phases_and_contacts_follow_the_mission(mission_recording) -> None:
    d, got, (_, sc), _ = mission_recording
    row = d["runs_detail"][0]
    phases = [m.data for m in got["messages"]["/mission/phase"]]
    assert phases == ["approach", "wrap", "to-flip", "flip", "hang"], phases
    t_wrap = got["times"]["/mission/phase"][1] * 1e-9
    # the wrap phase starts at the first sample after the rope first touched the branch
    assert 0.0 <= t_wrap - row["contact_time_s"] <= 1.0 / sc.flip.control_rate_hz + 1e-9
    on_branch = [
        [(p.x, p.y, p.z) for p in m.points]
        for msg in got["messages"]["/contacts"]
        for m in msg.markers
        if m.ns == "rope_on_branch" and m.action == 0
    ]
    assert len(on_branch) > 100  # the rope lies on the branch from the wrap on
    radius = np.hypot(*np.array([p for pts in on_branch for p in pts])[:, 1:].T)
    assert np.all(np.abs(radius - sc.branch.radius_m) < 0.01)  # on the branch's surface
    before = [
        msg for msg, t in zip(got["messages"]["/contacts"], got["times"]["/contacts"], strict=True)
        if t * 1e-9 < row["contact_time_s"] - 0.05
    ]  # fmt: skip
    assert before and all(
        m.action == 2 for msg in before for m in msg.markers if m.ns == "rope_on_branch"
    )


# ---------------------------------------------------------------------------- the viewer


def test_simulate_viewer_without_a_display_is_one_line_exit_2_before_any_work(
    cli, tmp_path, monkeypatch
) -> None:
    from tetherperch.twin import mission

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")

    def no_work(*a, **kw):
        raise AssertionError("a mission was flown")

    monkeypatch.setattr(mission, "mission_batch", no_work)
    r = cli("simulate", "--viewer", "--out", str(tmp_path / "o"))
    assert r.code == 2, r.stderr
    assert "--viewer" in r.stderr and "no display" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


class _FakeViewer:
    """``mujoco.viewer.launch_passive``'s handle, counting what the loop shows."""

    def __init__(self, data, close_after: int | None = None) -> None:
        self.data, self.close_after, self.shown = data, close_after, []

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass

    def is_running(self) -> bool:
        return self.close_after is None or len(self.shown) < self.close_after

    def sync(self) -> None:
        self.shown.append((self.data.time, self.data.qpos.copy()))


@pytest.mark.slow
def test_the_viewer_shows_each_frame_at_its_time_until_closed(mission_recording, monkeypatch):
    import mujoco.viewer

    from tetherperch.commands import simulate

    _, _, (run, sc), _ = mission_recording
    made = []

    def launch(model, data, close_after=None):
        made.append(_FakeViewer(data, close_after))
        return made[-1]

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch)
    monkeypatch.setattr("time.sleep", lambda s: None)
    simulate.play_in_viewer(sc, run)
    shown = made[0].shown
    assert [t for t, _ in shown] == list(run.series.frame_t_s)
    np.testing.assert_array_equal(shown[-1][1], run.series.frame_qpos[-1])
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda m, d: launch(m, d, 3))
    simulate.play_in_viewer(sc, run)
    assert len(made[1].shown) == 3  # the window closed: the replay stops


def test_a_viewer_that_does_not_open_is_one_line(monkeypatch, paper) -> None:
    pytest.importorskip("mujoco")
    import mujoco.viewer

    from tetherperch.commands import simulate
    from tetherperch.errors import UserError

    def fail(model, data):
        raise RuntimeError("could not create window\nGLFW error 65544")

    monkeypatch.setattr(mujoco.viewer, "launch_passive", fail)

    class Run:  # the viewer reads only the first position of the run's series
        class series:  # noqa: N801
            pos_m = np.array([[0.0, -2.5, 1.65]])

    with pytest.raises(UserError, match=r"^--viewer: MuJoCo's viewer did not open \(Runtime") as e:
        simulate.play_in_viewer(paper, Run)
    assert "\n" not in str(e.value) and "65544" not in str(e.value)
