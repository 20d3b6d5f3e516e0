"""The PX4 ULog reader and `tetherperch compare-log` on the real logs in shared/data/px4."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from tetherperch.report.ulog import (
    MAX_LOG_BYTES,
    LogError,
    break_at_gaps,
    euler_from_quaternion,
    find_gaps,
    message_stream_end,
    read_ulog,
    voltage_drop_v_per_min,
)

PX4 = Path(__file__).resolve().parents[2] / "shared" / "data" / "px4"  # beside the repo
SMALL, SAMPLE = PX4 / "sample_log_small.ulg", PX4 / "sample.ulg"
TOPICS = ["vehicle_local_position", "vehicle_attitude", "vehicle_attitude_setpoint"]


def test_euler_of_known_quaternions() -> None:
    h = math.sqrt(0.5)
    c, s = math.cos(0.15), math.sin(0.15)  # a 0.3 rad pitch, away from the gimbal lock
    q = np.array([[1, 0, 0, 0], [h, h, 0, 0], [c, 0, s, 0], [h, 0, 0, h], [0, 1, 0, 0]])
    e = euler_from_quaternion(q)
    np.testing.assert_allclose(
        e[:4], [[0, 0, 0], [np.pi / 2, 0, 0], [0, 0.3, 0], [0, 0, np.pi / 2]], atol=1e-12
    )
    assert abs(e[4, 0]) == pytest.approx(np.pi)  # upside down: the perched drone


def test_find_and_break_gaps() -> None:
    t = np.r_[np.arange(0, 1, 0.1), np.arange(2, 3, 0.1)]
    gaps = find_gaps(t)
    np.testing.assert_allclose(gaps, [[0.9, 2.0]])
    tt, v = break_at_gaps(t, np.ones((t.size, 2)), gaps)
    assert tt.size == t.size + 1 and np.isnan(v[10]).all() and tt[10] == pytest.approx(1.45)
    assert find_gaps(np.arange(0, 5, 0.1)).shape == (0, 2)  # regular sampling: no gap


def test_voltage_drop_is_the_fitted_slope() -> None:
    t = np.linspace(0, 600, 50)
    assert voltage_drop_v_per_min(t, 16.8 - 0.1 * t / 60) == pytest.approx(0.1)
    assert math.isnan(voltage_drop_v_per_min(t[:1], np.array([16.0])))


def test_small_log_has_battery_and_a_gap() -> None:
    log = read_ulog(SMALL)
    assert log.position_t_s.size == 636 and log.battery_t_s is not None
    assert np.all(np.diff(log.position_t_s) > 0)
    assert len(log.gaps) == 1 and log.gaps[0, 1] - log.gaps[0, 0] == pytest.approx(0.16, abs=0.01)
    assert np.isnan(log.position_ned_m[:, :2]).all()  # xy_valid is false in this log
    assert np.isfinite(log.position_ned_m[:, 2]).all()
    assert log.thrust_normalised.min() >= 0.0 and log.thrust_normalised.max() <= 1.0
    assert 20 < np.nanmedian(log.battery_voltage_v) < 30  # a 6S pack
    np.testing.assert_allclose(np.linalg.norm(log.quaternion_wxyz, axis=1), 1.0, atol=1e-5)


def test_sample_log_without_battery() -> None:
    log = read_ulog(SAMPLE)
    assert log.battery_t_s is None and len(log.gaps) == 0
    assert log.attitude_t_s.size == 6461 and log.setpoint_t_s.size == 3272


def test_synthetic_motion_capture_gap(tmp_path) -> None:
    ulog = ULog(str(SAMPLE), TOPICS)
    pos = next(d for d in ulog.data_list if d.name == "vehicle_local_position")
    t = (pos.data["timestamp"] - ulog.start_timestamp) * 1e-6
    keep = ~((t > 20.0) & (t < 23.0))
    for key in pos.data:
        pos.data[key] = pos.data[key][keep]
    path = tmp_path / "gap.ulg"
    ulog.write_ulog(str(path))
    log = read_ulog(path)
    assert len(log.gaps) == 1
    start, end = log.gaps[0]
    assert 19.8 < start <= 20.0 and 23.0 <= end < 23.2
    tt, p = break_at_gaps(log.position_t_s, log.position_ned_m, log.gaps)
    inside = (tt > start) & (tt < end)
    assert inside.sum() == 1 and np.isnan(p[inside]).all()  # the line is broken, not bridged


def test_missing_topic_not_ulog_truncated(tmp_path) -> None:
    no_att = tmp_path / "no_attitude.ulg"
    ULog(str(SAMPLE), ["vehicle_local_position", "vehicle_attitude_setpoint"]).write_ulog(
        str(no_att)
    )
    with pytest.raises(LogError, match="topic vehicle_attitude missing"):
        read_ulog(no_att)
    text = tmp_path / "notes.ulg"
    text.write_text("not a log")
    with pytest.raises(LogError, match="not a ULog"):
        read_ulog(text)
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(SAMPLE.read_bytes()[:3000])
    with pytest.raises(LogError):
        read_ulog(cut)
    with pytest.raises(LogError, match="no such file"):
        read_ulog(tmp_path / "absent.ulg")
    with pytest.raises(LogError, match=r": a folder; expected a PX4 ULog"):
        read_ulog(tmp_path)  # there, but not a file: said so, not "no such file"
    with pytest.raises(LogError, match=r": not a regular file; expected a PX4 ULog"):
        read_ulog("/dev/null")


def test_compare_log_command(cli, tmp_path) -> None:
    run = cli("compare-log", str(SMALL), "--json", "--out", str(tmp_path))
    assert run.code == 0, run.stderr
    d = run.json()
    assert d["gaps"] == 1 and d["battery"] is True and d["position_samples"] == 636
    assert math.isfinite(d["voltage_drop_v_per_min"])
    assert d["horizontal_position_valid"] is False
    for png in ("log_position_fig8.png", "log_attitude_thrust_fig9.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    plain = cli("compare-log", str(SAMPLE))
    assert plain.code == 0 and "no battery_status" in plain.stdout
    assert cli("compare-log", str(SAMPLE), "--json").json()["voltage_drop_v_per_min"] is None


@pytest.mark.parametrize("bad", ["absent.ulg", "text.ulg"])
def test_compare_log_bad_files(cli, tmp_path, bad) -> None:
    (tmp_path / "text.ulg").write_text("hello")
    out = tmp_path / "out"
    run = cli("compare-log", str(tmp_path / bad), "--out", str(out))
    assert run.code == 2 and len(run.stderr.strip().splitlines()) == 1
    assert "Traceback" not in run.stderr and bad in run.stderr
    assert not out.exists()


def test_compare_log_bad_gap_factor(cli) -> None:
    run = cli("compare-log", str(SMALL), "--gap-factor", "0.5")
    assert run.code == 2 and "--gap-factor" in run.stderr


def test_whole_logs_are_complete() -> None:
    for path in (SMALL, SAMPLE):
        log = read_ulog(path)
        assert log.integrity == "complete" and log.integrity_detail == ""
        assert message_stream_end(path) == (path.stat().st_size, path.stat().st_size)


def test_a_log_cut_inside_a_message_is_marked_truncated(tmp_path) -> None:
    # cut at 460 kB the small log's battery fit gives -1.74 V/min (whole file: -0.29)
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(SMALL.read_bytes()[:460_000])
    log = read_ulog(cut)
    assert log.integrity == "truncated" and "byte 460000" in log.integrity_detail
    end, size = message_stream_end(cut)
    assert size == 460_000 and end < size
    # cut exactly where a message ends: ULog has no end marker, so it reads as complete
    clean = tmp_path / "clean.ulg"
    clean.write_bytes(SMALL.read_bytes()[:end])
    assert read_ulog(clean).integrity == "complete"


def test_compare_log_marks_a_truncated_log(cli, tmp_path) -> None:
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(SMALL.read_bytes()[:460_000])
    d = cli("compare-log", str(cut), "--json").json()
    assert d["log_integrity"] == "truncated"
    assert "voltage_drop_v_per_min" in d["affected"] and "log_position_fig8.png" in d["affected"]
    whole = cli("compare-log", str(SMALL), "--json").json()
    assert whole["log_integrity"] == "complete" and whole["affected"] == []
    table = cli("compare-log", str(cut))
    assert table.code == 0 and "TRUNCATED" in table.stdout


def test_a_huge_sparse_log_is_refused_before_reading(cli, tmp_path) -> None:
    huge = tmp_path / "huge.ulg"
    with open(huge, "wb") as fh:
        fh.write(SMALL.read_bytes()[:16])  # a valid ULog header
        fh.truncate(20 * 1024**3)  # 20 GB, sparse: nothing is written
    out = tmp_path / "out"
    t0 = time.perf_counter()
    run = cli("compare-log", str(huge), "--out", str(out))
    assert time.perf_counter() - t0 < 5.0
    assert run.code == 2 and len(run.stderr.strip().splitlines()) == 1
    assert f"at most {MAX_LOG_BYTES} bytes" in run.stderr and not out.exists()
