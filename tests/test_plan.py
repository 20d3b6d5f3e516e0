"""The flight plan (mission.py, ``tetherperch plan``): frames, joints, thrust, files, CLI."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from tetherperch.commands.plan import FILES
from tetherperch.mission import COLUMNS, flatness_attitude, plan_flight, to_enu, to_ned


@pytest.fixture(scope="module")
def plan(paper):
    return plan_flight(paper, "baseline")


def test_ned_enu_round_trip(plan, paper) -> None:
    ned = to_ned(plan)
    back = to_enu(ned)
    assert ned.frame == "NED/FRD" and back.frame == "ENU/FLU"
    for name in ("pos_m", "vel_mps", "acc_mps2", "quat_wxyz", "euler_rad"):
        np.testing.assert_allclose(getattr(back, name), getattr(plan, name), atol=1e-12)
    np.testing.assert_array_equal(ned.thrust, plan.thrust)
    # NED is a permutation of ENU with z flipped: north = y, east = x, down = -z.
    np.testing.assert_allclose(ned.pos_m, plan.pos_m[:, [1, 0, 2]] * [1, 1, -1])
    # Facing along the branch (east) is a PX4 yaw of +pi/2; the roll is the same number.
    # The figure-of-eight's sideways lobes tilt the thrust in x as well as y: the heading is
    # projected on the tilted plane (flatness), so its z-y-x yaw moves by about the product
    # of the two tilts, |a_x a_y| / (g + a_z)^2 (to first order; 0.86 of it at most here).
    a, g = plan.acc_mps2, paper.world.gravity_mps2
    tilts = np.abs(a[:, 0] * a[:, 1]) / (g + a[:, 2]) ** 2
    fly = (plan.phase != "flip") & (plan.phase != "disarm")
    assert np.all(np.abs(ned.euler_rad[fly, 2] - np.pi / 2) <= tilts[fly] + 1e-9)
    assert np.abs(ned.euler_rad[fly, 2] - np.pi / 2).max() > 0.0  # the lobes do tilt it
    np.testing.assert_allclose(ned.euler_rad[~fly, 2], np.pi / 2, atol=1e-9)  # planar flip
    inplane = to_ned(plan_flight(paper, "baseline", swing="inplane"))
    np.testing.assert_allclose(inplane.euler_rad[:, 2], np.pi / 2, atol=1e-9)
    np.testing.assert_allclose(ned.euler_rad[:, 0], plan.euler_rad[:, 0], atol=1e-9)
    with pytest.raises(ValueError):
        to_enu(plan)


def test_joint_is_continuous(plan, paper) -> None:
    """The approach ends at rest where the flip MDP's nominal start is, no jump."""
    from tetherperch.flip.dynamics import FlipParams, initial_state

    first = int(np.flatnonzero(plan.phase == "flip")[0])
    mdp = initial_state(FlipParams.from_scenario(paper), np.zeros((1, 4)))
    start = np.array([0.0, *mdp.pos_m[0]])
    np.testing.assert_allclose(plan.pos_m[first - 1], start, atol=1e-9)
    np.testing.assert_allclose(plan.pos_m[first], start, atol=1e-9)
    np.testing.assert_allclose(plan.vel_mps[first - 1 : first + 1], 0.0, atol=1e-9)
    assert plan.summary.joint_jump_m == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(plan.time_s) > 0)
    assert plan.time_s[first] == pytest.approx(plan.summary.approach_duration_s)


def test_thrust_and_phases(plan, paper) -> None:
    assert np.all((plan.thrust >= 0.0) & (plan.thrust <= 1.0))
    disarm = plan.phase == "disarm"
    assert disarm.any() and np.all(plan.thrust[disarm] == 0.0)
    # disarm is the tail: nothing after it is armed again
    assert np.all(disarm[int(np.flatnonzero(disarm)[0]) :])
    np.testing.assert_allclose(plan.thrust[plan.phase == "flip"], paper.flip.thrust_fraction)
    s = plan.summary
    assert s.flip_success and s.flip_failure == ""
    assert s.approach_peak_tilt_rad <= paper.drone.max_tilt_rad * 1.002
    assert s.flip_peak_tension_n < s.capstan_limit_n and s.tension_margin > 1.0
    assert s.brake_clears_branch  # the wind-up stops above the branch: the rotors stay clear


def test_flip_rows_are_the_setpoints_flown_from_each_row(plan, paper) -> None:
    """Row k of the flip is what the stack flies from t_k to t_k+1: the set-point of the
    nominal rollout's step k + 1 (the rollout records a step's set-point where it ends)."""
    from tetherperch.flip.evaluate import run_episodes
    from tetherperch.mission import flip_controller, nominal_flip_scenario

    nominal = nominal_flip_scenario(paper)
    traj = run_episodes(nominal, flip_controller("baseline", nominal), np.array([0])).trajectory
    flip = np.flatnonzero(plan.phase == "flip")
    k = np.arange(flip.size)
    np.testing.assert_allclose(plan.euler_rad[flip, 0], traj.roll_setpoint_rad[k + 1], atol=1e-9)
    # the first row already turns: the baseline's first step is a roll step, not a hold at 0
    assert plan.euler_rad[flip[0], 0] > 0.0


def test_flatness_hover_and_tilt() -> None:
    """Hover: upright at m g; a sideways a: tilt atan(a/g) towards it, thrust m sqrt(a²+g²)."""
    acc = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    q, f = flatness_attitude(acc, np.zeros(2), 2.0, 9.81)
    np.testing.assert_allclose(q[0], [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(f, 2.0 * np.hypot([0.0, 3.0], 9.81))
    # +y acceleration needs body z tilted to +y: a negative roll about x (DESIGN.md)
    np.testing.assert_allclose(2.0 * np.arctan2(q[1, 1], q[1, 0]), -np.arctan2(3.0, 9.81))


def test_cli_files_and_json(cli, tmp_path) -> None:
    out = tmp_path / "plan"
    run = cli("plan", "--out", str(out), "--json")
    assert run.code == 0, run.stderr
    obj = run.json()
    for key in (
        "duration_s",
        "approach_peak_tilt_rad",
        "peak_speed_mps",
        "flip_peak_tension_n",
        "capstan_limit_n",
        "tension_margin",
        "binding_limit",
        "brake_clears_branch",
        "flip_success",
        "rows",
        "paths",
    ):
        assert key in obj
    assert set(obj["paths"]) == set(FILES)
    for key in ("enu_csv", "ned_csv"):
        with open(obj["paths"][key], newline="") as fh:
            rows = list(csv.reader(fh))
        assert tuple(rows[0]) == COLUMNS
        assert len(rows) - 1 == obj["rows"]
    assert (out / "plan.png").stat().st_size > 10_000
    assert not list(out.glob(".*.tmp"))


def test_cli_bad_input(cli, tmp_path) -> None:
    bad = cli("plan", "--controller", "nope")
    assert bad.code == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "--controller" in bad.stderr
    afile = tmp_path / "afile"
    afile.write_text("x")
    bad = cli("plan", "--out", str(afile))
    assert bad.code == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert afile.read_text() == "x"


def test_cli_policy_works_or_says_so(cli, tmp_path) -> None:
    """Policy: a plan when one is shipped, else one line saying none is (exit 2)."""
    run = cli("plan", "--controller", "policy", "--json", "--out", str(tmp_path / "p"))
    if run.code == 0:
        assert run.json()["controller"] == "policy"
    else:
        assert run.code == 2 and len(run.stderr.strip().splitlines()) == 1
        assert "policy" in run.stderr
        assert not (tmp_path / "p").exists()
