"""The flight plan replayed in the twin (twin/mission.py ``plan_replay``/``replay_plan``,
``tetherperch plan --twin``): the rows as written, and the nominal plan perches (issue 6)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from conftest import SHORT_MISSION_ARGS
from tetherperch.approach import plan_approach
from tetherperch.commands.simulate import require_twin
from tetherperch.errors import UserError
from tetherperch.mission import plan_flight, to_ned
from tetherperch.twin.mission import plan_replay
from tetherperch.twin.phases import FlipSchedule

needs_mujoco = pytest.mark.skipif(
    importlib.util.find_spec("mujoco") is None, reason="needs the twin extra (mujoco)"
)


@pytest.fixture(scope="module")
def plan(paper):
    return plan_flight(paper, "baseline", swing="figure8")


def test_replay_reads_the_rows_as_written(paper, plan) -> None:
    """Approach rows become the loop's set-points, flip rows the roll and collective, the
    first disarm row the disarm; the wrap hover ends where the approach plan's does."""
    track, sched = plan_replay(paper, plan)
    app = (plan.phase != "flip") & (plan.phase != "disarm")
    flip = plan.phase == "flip"
    np.testing.assert_array_equal(track.pos_m, plan.pos_m[app])
    np.testing.assert_array_equal(track.acc_mps2, plan.acc_mps2[app])
    np.testing.assert_array_equal(sched.roll_setpoint_rad, plan.euler_rad[flip, 0])
    np.testing.assert_allclose(
        sched.thrust_n, paper.flip.thrust_fraction * paper.drone.max_thrust_n
    )
    assert sched.disarms
    assert track.t_flip_s == pytest.approx(plan.summary.approach_duration_s)
    # the disarm comes when the flip rows end: the plan's disarm time
    t_disarm = track.t_flip_s + sched.thrust_n.size / paper.flip.control_rate_hz
    assert t_disarm == pytest.approx(plan.summary.disarm_time_s, abs=1e-9)
    ap = plan_approach(paper, "figure8")
    wrap = next(s for s in ap.segments if s.name == "wrap")
    assert track.t_wrap_end_s == pytest.approx(
        wrap.t0_s + wrap.duration_s, abs=1.0 / paper.control.rate_hz
    )
    # the frame it comes in does not matter: PX4's NED rows replay the same
    t2, s2 = plan_replay(paper, to_ned(plan))
    np.testing.assert_allclose(t2.pos_m, track.pos_m, atol=1e-12)
    np.testing.assert_allclose(s2.roll_setpoint_rad, sched.roll_setpoint_rad, atol=1e-9)


def test_replay_refuses_a_plan_for_other_rates_or_without_a_flip(paper, plan) -> None:
    faster = paper.with_values(
        control={"rate_hz": 2.0 * paper.control.rate_hz},
        twin={"coarse_timestep_s": 0.5 / paper.control.rate_hz},
    )
    with pytest.raises(ValueError, match=r"control\.rate_hz"):
        plan_replay(faster, plan)
    slow_flip = paper.with_values(flip={"control_rate_hz": 0.5 * paper.flip.control_rate_hz})
    with pytest.raises(ValueError, match=r"flip\.control_rate_hz"):
        plan_replay(slow_flip, plan)
    from dataclasses import replace

    keep = (plan.phase != "flip") & (plan.phase != "disarm")
    cut = replace(plan, time_s=plan.time_s[keep], phase=plan.phase[keep], pos_m=plan.pos_m[keep])
    with pytest.raises(ValueError, match="'flip' rows"):
        plan_replay(paper, cut)
    with pytest.raises(ValueError, match=r"\(K,\)"):
        FlipSchedule(np.zeros(3), np.zeros(4), True)


def test_plan_without_a_disarm_replays_without_one(paper, plan) -> None:
    from dataclasses import replace

    keep = plan.phase != "disarm"
    cut = replace(
        plan,
        **{
            k: getattr(plan, k)[keep]
            for k in (
                "time_s",
                "phase",
                "pos_m",
                "vel_mps",
                "acc_mps2",
                "euler_rad",
                "quat_wxyz",
                "thrust",
            )
        },
    )
    _, sched = plan_replay(paper, cut)
    assert not sched.disarms


def test_require_twin_names_the_extra(monkeypatch) -> None:
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None)
    with pytest.raises(UserError, match=r"plan --twin: needs mujoco; expected the twin extra"):
        require_twin("plan --twin")


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (("--swing", "loop"), "--swing 'loop': expected one of inplane, figure8"),
        (("--controller", "pid", "--twin"), "--controller 'pid': expected one of"),
    ],
)
def test_plan_bad_options_exit_2_in_one_line(cli, tmp_path, extra, needle) -> None:
    out = tmp_path / "plan"
    r = cli("plan", "--out", str(out), *extra)
    assert r.code == 2 and r.stderr.count("\n") == 1 and needle in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not out.exists()


@needs_mujoco
@pytest.mark.slow
def test_replaying_the_plan_in_the_twin_perches(cli, tmp_path) -> None:
    """Issue 6: the plan's rows flown as written (no re-planned way round, the flip open
    loop, disarm at the plan's row) on the nominal paper preset perch the drone."""
    r = cli("plan", "--twin", "--json", "--out", str(tmp_path), *SHORT_MISSION_ARGS, timeout=900)
    assert r.code == 0, r.stderr
    d = r.json()
    tw = d["twin"]
    assert tw["outcome"] == "perched", tw
    assert tw["wound_turns"] >= 2.0  # the capstan's wraps_to_hold on the paper preset
    assert tw["disarm_time_s"] == pytest.approx(d["disarm_time_s"], abs=1e-6)
    assert tw["contact_time_s"] < d["approach_duration_s"] < tw["disarm_time_s"]
    assert tw["max_penetration_m"] <= 0.005
    assert d["swing"] == "figure8"
    assert (tmp_path / "plan_twin.png").stat().st_size > 0
    assert not list(tmp_path.glob(".*.tmp*"))
