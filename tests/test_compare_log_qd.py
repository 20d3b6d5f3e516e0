"""``compare-log`` reads the roll, pitch and yaw set-points from ``q_d`` of
``vehicle_attitude_setpoint`` (PX4 v1.16+ logs no Euler set-points), and the old
``roll_body``, ``pitch_body``, ``yaw_body`` only where ``q_d`` is absent (or flagged invalid).

The shared logs (/work/shared/data/px4, pyulog's test data) hold both: there q_d and the
Euler fields agree to 3e-8 rad. The other cases are those logs rewritten with pyulog's own
writer, fields dropped or changed, and read back by the command."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SHARED
from tetherperch.report.ulog import REQUIRED_TOPICS, euler_from_quaternion, read_ulog

PX4 = SHARED / "data" / "px4"
SMALL = PX4 / "sample_log_small.ulg"  # q_d, roll_body, ...; thrust_body
SAMPLE = PX4 / "sample.ulg"  # q_d, q_d_valid, roll_body, ...; thrust
EULER = ("roll_body", "pitch_body", "yaw_body")

pytestmark = pytest.mark.skipif(not SMALL.is_file(), reason="no shared PX4 logs")


def _setpoints(path):
    from pyulog import ULog

    (d,) = [x for x in ULog(str(path), ["vehicle_attitude_setpoint"]).data_list]
    return d.data


def rewritten(src, dst, drop=(), edit=None):
    """``src`` written again by pyulog without the fields ``drop`` of
    vehicle_attitude_setpoint (format and data), after ``edit(data)`` on its arrays."""
    from pyulog import ULog

    u = ULog(str(src), [*REQUIRED_TOPICS, "battery_status"])
    fmt = u.message_formats["vehicle_attitude_setpoint"]
    (d,) = [x for x in u.data_list if x.name == "vehicle_attitude_setpoint"]
    if edit is not None:
        edit(d.data)
    fmt.fields[:] = [f for f in fmt.fields if f[2] not in drop]
    d.field_data[:] = [f for f in d.field_data if f.field_name.split("[")[0] not in drop]
    for k in [k for k in d.data if k.split("[")[0] in drop]:
        del d.data[k]
    u.write_ulog(str(dst))
    return dst


def _q(data) -> np.ndarray:
    return np.stack([np.asarray(data[f"q_d[{i}]"], dtype=float) for i in range(4)], -1)


@pytest.mark.parametrize("path", [SMALL, SAMPLE], ids=["small", "sample"])
def test_the_shared_logs_set_points_are_read_from_q_d(path) -> None:
    log = read_ulog(path)
    data = _setpoints(path)
    assert log.setpoint_source == "q_d"
    np.testing.assert_array_equal(log.setpoint_euler_rad, euler_from_quaternion(_q(data)))
    old = np.stack([np.asarray(data[k], dtype=float) for k in EULER], -1)
    wrapped = np.angle(np.exp(1j * (log.setpoint_euler_rad - old)))
    assert np.abs(wrapped).max() < 1e-6  # the two agree in these logs: both readings hold


def test_q_d_wins_over_euler_fields_that_say_otherwise(tmp_path) -> None:
    def lie(data):
        data["roll_body"] = np.full_like(data["roll_body"], 0.5)

    log = read_ulog(rewritten(SMALL, tmp_path / "lie.ulg", edit=lie))
    assert log.setpoint_source == "q_d"
    assert np.abs(log.setpoint_euler_rad[:, 0]).max() < 0.05  # q_d's ~1 deg, not 0.5 rad


def test_without_q_d_the_old_euler_fields_are_read(tmp_path) -> None:
    def mark(data):
        data["roll_body"] = np.full_like(data["roll_body"], 0.25)

    log = read_ulog(rewritten(SMALL, tmp_path / "old.ulg", drop={"q_d"}, edit=mark))
    assert log.setpoint_source == "euler"
    np.testing.assert_array_equal(log.setpoint_euler_rad[:, 0], np.float32(0.25))


def test_a_log_without_euler_fields_reads_as_before(cli, tmp_path) -> None:
    """A PX4 v1.16+ log: q_d only. The command reads it and says where the angles come from."""
    path = rewritten(SMALL, tmp_path / "new.ulg", drop=set(EULER))
    log = read_ulog(path)
    assert log.setpoint_source == "q_d"
    np.testing.assert_allclose(
        log.setpoint_euler_rad, euler_from_quaternion(_q(_setpoints(SMALL))), atol=1e-12
    )
    r = cli("compare-log", str(path), "--json")
    assert r.code == 0, r.stderr
    assert r.json()["setpoint_attitude_source"] == "q_d"
    r = cli("compare-log", str(path))
    assert r.code == 0 and "q_d (quaternion)" in r.stdout


def test_samples_flagged_q_d_valid_0_take_the_euler_fields(tmp_path) -> None:
    def invalid(data):
        data["q_d_valid"][:100] = 0
        data["roll_body"][:100] = 0.3

    log = read_ulog(rewritten(SAMPLE, tmp_path / "valid.ulg", edit=invalid))
    assert log.setpoint_source == "q_d+euler"
    np.testing.assert_array_equal(log.setpoint_euler_rad[:100, 0], np.float32(0.3))
    np.testing.assert_allclose(log.setpoint_euler_rad[100:, 0], 0.0, atol=1e-9)


def test_a_log_with_neither_is_one_line_exit_2(cli, tmp_path) -> None:
    path = rewritten(SMALL, tmp_path / "none.ulg", drop={"q_d", *EULER})
    r = cli("compare-log", str(path), "--out", str(tmp_path / "o"))
    assert r.code == 2 and "vehicle_attitude_setpoint has no attitude set-point" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()
