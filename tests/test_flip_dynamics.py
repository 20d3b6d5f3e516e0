"""Flip dynamics: conservation, closed forms, the pull-only rope, wrapping, the roll loop,
and the geometry checks on constructed states."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tetherperch.config import ConfigError, Scenario
from tetherperch.flip.checks import FAILURE_CAUSES, check_failures
from tetherperch.flip.dynamics import (
    FlipParams,
    initial_state,
    inverted_and_slow,
    make_state,
    mechanical_energy_j,
    rest_position,
    roll_response,
    rope_geometry,
    step,
)

FREE = {"flip": {"thrust_fraction": 0.0}, "drone": {"drag_coefficient_kg_m": 0.0}}


def _params(sc: Scenario, **sections) -> FlipParams:
    return FlipParams.from_scenario(sc.with_values(**sections) if sections else sc)


def _run(p: FlipParams, state, steps: int, roll_step: float = 0.0):
    out = [state]
    for _ in range(steps):
        state = step(p, state, np.full(state.n, roll_step))
        out.append(state)
    return out


def cause(code) -> str:
    return FAILURE_CAUSES[int(code)]


def test_free_swing_keeps_its_energy(paper: Scenario) -> None:
    # 10 s of swinging from the flip's start point, thrust and drag off: drift < 1 % of the
    # swing's energy scale m g L_free (the rope winds on and off the branch on the way).
    p = _params(paper, **FREE)
    states = _run(p, initial_state(p, np.zeros((1, 4))), p.n_steps)
    e = np.array([mechanical_energy_j(p, s)[0] for s in states])
    scale = p.mass_kg * p.gravity_mps2 * p.start_distance_m
    assert np.max(np.abs(e - e[0])) / scale < 0.01
    assert np.max(np.abs(e - e[0])) / scale < 1e-3  # in fact far better
    # it really swung: through the bottom, over to the other side
    z = np.array([s.pos_m[0, 1] for s in states])
    y = np.array([s.pos_m[0, 0] for s in states])
    assert z.min() < -0.65 and y.max() > 0.5


def test_free_swing_energy_with_roll_held_and_other_start(paper: Scenario) -> None:
    p = _params(paper, **FREE)
    s0 = make_state(p, [[-0.5, -0.4], [0.3, -0.6]], [[0.5, -0.2], [0.0, 0.0]], [0.4, 2.0])
    states = _run(p, s0, p.n_steps)
    e = np.array([mechanical_energy_j(p, s) for s in states])
    scale = p.mass_kg * p.gravity_mps2 * 0.7
    assert np.max(np.abs(e - e[0]), axis=0).max() / scale < 0.01


def test_free_fall_with_slack_rope_is_the_closed_form(paper: Scenario) -> None:
    p = _params(paper, **FREE)
    y0, z0, vz0 = -0.5, 0.1, 0.3
    s = make_state(p, [[y0, z0]], [[0.0, vz0]], slack_m=0.6)
    states = _run(p, s, 10)  # 0.2 s, still slack
    for k, st_ in enumerate(states):
        t = k * p.control_dt_s
        assert st_.pos_m[0, 1] == pytest.approx(
            z0 + vz0 * t - 0.5 * p.gravity_mps2 * t * t, abs=1e-12
        )
        assert st_.pos_m[0, 0] == pytest.approx(y0, abs=1e-12)
        assert st_.vel_mps[0, 1] == pytest.approx(vz0 - p.gravity_mps2 * t, abs=1e-12)
        assert st_.tension_n[0] == 0.0


def test_rope_pulls_only(paper: Scenario) -> None:
    p = _params(paper, **FREE)
    # Moving towards the branch on a taut rope: the rope goes slack, no tension, no push.
    s = make_state(p, [[-0.8, 0.0]], [[3.0, 0.0]])
    s1 = step(p, s, np.zeros(1))
    assert s1.tension_n[0] == 0.0
    assert s1.vel_mps[0, 0] == pytest.approx(3.0)
    # Moving away: the rope holds, tension > 0, no outward speed left at the attachment.
    s = make_state(p, [[-0.8, 0.0]], [[-1.0, 0.0]])
    s1 = step(p, s, np.zeros(1))
    assert s1.tension_n[0] > 0.0 and s1.vel_mps[0, 0] > -0.05


def test_hanging_at_rest_holds_the_weight(paper: Scenario) -> None:
    p = _params(paper, **FREE)
    s = make_state(p, [[-p.branch_radius_m, -0.75]], roll_rad=math.pi)
    s = _run(p, s, 50)[-1]
    assert s.tension_n[0] == pytest.approx(p.mass_kg * p.gravity_mps2, rel=1e-6)
    assert np.abs(s.vel_mps).max() < 1e-9


@pytest.mark.parametrize("radius", [1e-4, 0.036])
def test_small_swing_period_is_the_pendulum_limit(paper: Scenario, radius: float) -> None:
    p = _params(paper, branch={"radius_m": radius}, **FREE)
    free = 0.6
    amp = math.radians(2.0)
    # attachment at angle amp from the vertical below the rope's tangent point (-r, 0)
    ay, az = -radius + free * math.sin(amp), -free * math.cos(amp)
    s = make_state(p, [[ay, az + p.attach_offset_m]])  # upright: CoM above the attachment
    states = _run(p, s, 400)
    y = np.array([x.pos_m[0, 0] for x in states]) + radius
    t = np.arange(len(y)) * p.control_dt_s
    up = np.flatnonzero((y[:-1] < 0.0) & (y[1:] >= 0.0))
    crossings = t[up] - y[up] / (y[up + 1] - y[up]) * p.control_dt_s
    period = np.mean(np.diff(crossings))
    assert period == pytest.approx(2.0 * math.pi * math.sqrt(free / p.gravity_mps2), rel=0.01)


def test_rope_winds_on_as_the_drone_swings_under(paper: Scenario) -> None:
    p = _params(paper, **FREE)
    s0 = initial_state(p, np.zeros((1, 4)))
    states = _run(p, s0, 40)
    budget = s0.rope_budget_m[0]
    bottom = min(states, key=lambda s: s.pos_m[0, 1])
    # at the bottom the rope leaves the branch at its -y side: wound on by r * (pi - psi0)
    assert bottom.free_length_m[0] == pytest.approx(budget - p.branch_radius_m * math.pi, abs=2e-3)
    assert s0.free_length_m[0] - bottom.free_length_m[0] == pytest.approx(
        p.branch_radius_m * math.pi / 2, rel=0.1
    )
    rest = rest_position(p, s0.rope_budget_m)[0]
    assert rest[0] == -p.branch_radius_m
    assert rest[1] == pytest.approx(-(budget - p.branch_radius_m * math.pi) - p.attach_offset_m)


def test_roll_loop_is_a_rate_limited_first_order_lag(paper: Scenario) -> None:
    sc = paper.with_values(drone={"attitude_time_constant_s": 0.05, "max_roll_rate_rad_s": 6.0})
    p = FlipParams.from_scenario(sc)
    small = roll_response(p, np.full(20, 0.05))  # never rate-limited
    t = (np.arange(20) + 1) * p.control_dt_s
    assert small == pytest.approx(0.05 * (1.0 - np.exp(-t / 0.05)), rel=1e-9)
    big = roll_response(p, np.full(20, math.pi))  # rate-limited at first
    assert big[0] == pytest.approx(6.0 * p.control_dt_s, rel=1e-9)
    assert np.all(np.diff(big) <= 6.0 * p.control_dt_s + 1e-12)
    # step() has exactly these rolls
    s = make_state(p, [[-0.8, 0.0]])
    rolls = [x.roll_rad[0] for x in _run(p, s, 20, roll_step=math.pi)[1:]]
    assert rolls == pytest.approx(list(np.minimum(big, 1.5 * math.pi)), abs=0)


@settings(max_examples=25, deadline=None)
@given(
    y=st.floats(-1.0, -0.3),
    z=st.floats(-0.6, 0.3),
    vy=st.floats(-2, 2),
    vz=st.floats(-2, 2),
    roll=st.floats(-0.5, 3.5),
    slack=st.floats(0.0, 0.2),
    act=st.floats(-0.1, 0.1),
)
def test_tension_never_negative_and_rope_never_longer(
    paper, y, z, vy, vz, roll, slack, act
) -> None:
    p = FlipParams.from_scenario(paper)
    s = make_state(p, [[y, z]], [[vy, vz]], [roll], slack_m=slack)
    for _ in range(20):
        s = step(p, s, np.array([act]))
        assert s.tension_n[0] >= 0.0
        # the inextensible rope: the straight part never outgrows the free length
        c, sn = math.cos(s.roll_rad[0]), math.sin(s.roll_rad[0])
        attach = s.pos_m - p.attach_offset_m * np.array([[-sn, c]])
        g, _, line, _, _ = rope_geometry(attach, s.attach_angle_rad, p.branch_radius_m)
        assert g[0] <= s.rope_budget_m[0] + 1e-6  # a micron: the projection residual
        assert line[0] <= s.free_length_m[0] + 1e-6
        assert np.all(np.isfinite(s.pos_m))


# ------------------------------------------------------------------------ the checks


def test_start_state_is_safe(paper: Scenario) -> None:
    p = FlipParams.from_scenario(paper)
    assert check_failures(p, initial_state(p, np.zeros((3, 4)))).tolist() == [0, 0, 0]


@pytest.mark.parametrize(
    ("roll", "expected"),
    [
        (0.3, ""),  # tether below the rotor plane
        (-0.35, "propeller_tether"),  # tether 20 deg above body y: through the rotor disc
        (-1.3, "body_tether"),  # steep: crosses the centre plate inside the discs
    ],
)
def test_tether_against_rotors_and_body(paper: Scenario, roll: float, expected: str) -> None:
    p = FlipParams.from_scenario(paper)
    s = make_state(p, [[-0.8, 0.0]], roll_rad=roll)
    assert cause(check_failures(p, s)[0]) == expected


def test_tether_geometry_by_hand(paper: Scenario) -> None:
    # The rotor disc band on body y is [span - r_p, span + r_p] at body z = h; a tether at
    # angle beta above body y from (0, -off) crosses z = h at (h + off) / tan(beta).
    p = FlipParams.from_scenario(paper)
    span = 0.5 * paper.drone.diagonal_m * math.sin(paper.drone.arm_angle_rad)
    assert p.arm_span_m == pytest.approx(0.45 / 2 * math.sqrt(0.5))
    h, off = p.rotor_height_m, p.attach_offset_m
    beta_outer = math.atan((h + off) / (span + p.rotor_radius_m))  # just reaches the tip
    # world direction of the tether, attachment -> tangent point (it rises to the branch top)
    s = make_state(p, [[-0.8, 0.0]])
    attach = s.pos_m - [[0.0, off]]
    _, _, _, grad, _ = rope_geometry(attach, s.attach_angle_rad, p.branch_radius_m)
    phi = math.atan2(-grad[0, 1], -grad[0, 0])
    assert 0.05 < phi < 0.15
    for beta, hit in ((beta_outer - 0.01, False), (beta_outer + 0.01, True)):
        s = make_state(p, [[-0.8, 0.0]], roll_rad=phi - beta)
        assert (cause(check_failures(p, s)[0]) != "") is hit


@pytest.mark.parametrize(
    ("pos", "roll"),
    [
        ((0.0, -0.08), 0.0),  # hub disc on the branch
        ((-0.2, 0.0), 0.0),  # the arm line through the branch
        ((-0.2, 0.0), math.pi),  # upside down: rotor plane below the CoM, arm still through
    ],
)
def test_drone_against_branch(paper: Scenario, pos, roll) -> None:
    p = FlipParams.from_scenario(paper)
    s = make_state(p, [pos], roll_rad=roll, slack_m=0.5)
    assert cause(check_failures(p, s)[0]) == "branch_collision"


def test_rotor_disc_alone_against_branch(paper: Scenario) -> None:
    p = FlipParams.from_scenario(paper)
    # rotor plane 3 cm above the CoM: CoM 0.2 m left of and 0.01 m below the branch axis ->
    # disc line at z = +0.02 spans y in [-0.16, 0.078] (hits), arm line at z = -0.01 ends at
    # y = -0.041 (misses by more than r), hub far.
    s = make_state(p, [[-0.2, -0.01]], slack_m=0.5)
    assert cause(check_failures(p, s)[0]) == "branch_collision"
    s = make_state(p, [[-0.2, -0.08]], slack_m=0.5)
    assert cause(check_failures(p, s)[0]) != "branch_collision"


def test_capstan_limit_is_euler_eytelwein(paper: Scenario) -> None:
    sc = paper.with_values(tether={"wraps": 1, "friction_coefficient": 0.1})
    p = FlipParams.from_scenario(sc)
    limit = 0.15 * 9.81 * math.exp(0.1 * 2 * math.pi * 1)
    assert p.capstan_limit_n == pytest.approx(limit)
    from dataclasses import replace

    s = make_state(p, [[-0.8, 0.0]])
    assert cause(check_failures(p, replace(s, tension_n=np.array([limit * 0.99])))[0]) == ""
    assert (
        cause(check_failures(p, replace(s, tension_n=np.array([limit * 1.01])))[0])
        == "capstan_slip"
    )


def test_start_must_leave_rope_for_the_wraps(paper: Scenario) -> None:
    with pytest.raises(ConfigError, match=r"flip\.start_distance_fraction"):
        FlipParams.from_scenario(paper.with_values(flip={"start_distance_fraction": 0.9}))


def test_inverted_and_slow_is_the_disarm_tests_roll_and_speed_half(paper) -> None:
    """§III-B: roll within the tolerance of pi and speed under the disarm speed, both strict;
    the twin and the MDP read this one rule."""
    p = FlipParams.from_scenario(paper)
    tol, v = p.success_roll_tolerance_rad, p.disarm_speed_mps
    roll = np.array([math.pi, math.pi + 0.99 * tol, math.pi - 1.01 * tol, math.pi, 0.0])
    speed = np.array([0.0, 0.99 * v, 0.0, v, 0.0])
    assert inverted_and_slow(p, roll, speed).tolist() == [True, True, False, False, False]
    assert bool(inverted_and_slow(p, math.pi, 0.0))
