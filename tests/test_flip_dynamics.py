"""Flip dynamics: conservation, closed forms, the pull-only rope, the rope's geometry (it
leaves the branch clockwise and unwinds as the drone swings under), the roll loop, and the
geometry checks on constructed states."""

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
    rope,
    rope_geometry,
    start_free_length_m,
    step,
)

# thrust and drag off, the rope taut from the start (a slack rope's catch is inelastic)
FREE = {
    "flip": {"thrust_fraction": 0.0, "start_slack_m": 0.0},
    "drone": {"drag_coefficient_kg_m": 0.0},
}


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
    # swing's energy scale m g L_free (the rope unwinds and winds back on the way).
    p = _params(paper, **FREE)
    states = _run(p, initial_state(p, np.zeros((1, 4))), p.n_steps)
    e = np.array([mechanical_energy_j(p, s)[0] for s in states])
    scale = p.mass_kg * p.gravity_mps2 * p.start_distance_m
    assert np.max(np.abs(e - e[0])) / scale < 0.01
    assert np.max(np.abs(e - e[0])) / scale < 1e-4  # in fact far better
    # it really swung: through the bottom, over to the other side and up to the start height
    z = np.array([s.pos_m[0, 1] for s in states])
    y = np.array([s.pos_m[0, 0] for s in states])
    assert z.min() < -0.8 and y.max() > 0.8
    assert z[np.argmax(y)] == pytest.approx(z[0], abs=0.02)
    # the taut rope: G = l - r psi stays the budget, the free length never below the start's
    free = np.array([s.free_length_m[0] for s in states])
    assert free.min() == pytest.approx(p.start_distance_m, abs=1e-6)
    assert free.max() > p.start_distance_m + p.branch_radius_m * math.pi / 2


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
    # hanging from the +y side of the branch, where the flip ends
    s = make_state(p, [[p.branch_radius_m, -0.75]], roll_rad=math.pi)
    s = _run(p, s, 50)[-1]
    assert s.tension_n[0] == pytest.approx(p.mass_kg * p.gravity_mps2, rel=1e-6)
    assert np.abs(s.vel_mps).max() < 1e-9


@pytest.mark.parametrize("radius", [0.005, 0.036])  # the thinnest branch allowed, the paper's
def test_small_swing_period_is_the_pendulum_limit(paper: Scenario, radius: float) -> None:
    p = _params(paper, branch={"radius_m": radius}, **FREE)
    free = 0.6
    amp = math.radians(2.0)
    # attachment at angle amp from the vertical below the rope's tangent point (+r, 0)
    ay, az = radius + free * math.sin(amp), -free * math.cos(amp)
    s = make_state(p, [[ay, az + p.attach_offset_m]])  # upright: CoM above the attachment
    states = _run(p, s, 400)
    y = np.array([x.pos_m[0, 0] for x in states]) - radius
    t = np.arange(len(y)) * p.control_dt_s
    up = np.flatnonzero((y[:-1] < 0.0) & (y[1:] >= 0.0))
    crossings = t[up] - y[up] / (y[up + 1] - y[up]) * p.control_dt_s
    period = np.mean(np.diff(crossings))
    assert period == pytest.approx(2.0 * math.pi * math.sqrt(free / p.gravity_mps2), rel=0.01)


def _finite_difference_gradient(ay, az, hint, r: float, h: float = 1e-6):
    gp = rope(ay + h, az, hint, r)[0]
    gm = rope(ay - h, az, hint, r)[0]
    hp = rope(ay, az + h, hint, r)[0]
    hm = rope(ay, az - h, hint, r)[0]
    return (gp - gm) / (2 * h), (hp - hm) / (2 * h)


def test_rope_leaves_the_branch_clockwise_with_a_unit_gradient() -> None:
    # Attachment points all round the branch: A = r e_r(psi) + l e_cw(psi), e_cw = (sin, -cos)
    # (the rope leaves clockwise), G = l - r psi, grad G = e_cw(psi) = finite differences of G.
    r = 0.036
    rng = np.random.default_rng(3)
    d = rng.uniform(1.2 * r, 1.5, 500)
    ang = rng.uniform(-math.pi, math.pi, 500)
    ay, az = d * np.cos(ang), d * np.sin(ang)
    hint = np.mod(ang, 2 * math.pi)
    g, psi, line, gy, gz = rope(ay, az, hint, r)
    assert line == pytest.approx(np.sqrt(d * d - r * r), rel=1e-12)
    # psi = theta_A + acos(r / |A|) (module docstring), taken in one atan2: to a few ulp
    assert psi == pytest.approx(hint + np.arccos(r / d), abs=1e-14)
    assert g == pytest.approx(line - r * psi, abs=1e-12)
    e_cw = np.stack([np.sin(psi), -np.cos(psi)])
    rebuilt = r * np.stack([np.cos(psi), np.sin(psi)]) + line * e_cw
    assert rebuilt == pytest.approx(np.stack([ay, az]), abs=1e-12)
    assert np.hypot(gy, gz) == pytest.approx(1.0, abs=1e-12)
    assert np.stack([gy, gz]) == pytest.approx(e_cw, abs=1e-12)
    fy, fz = _finite_difference_gradient(ay, az, hint, r)
    assert gy == pytest.approx(fy, abs=1e-6) and gz == pytest.approx(fz, abs=1e-6)
    # the compiled step (flip.kernel) runs the same function on scalars: the same bits
    import numba

    from tetherperch.flip import kernel

    kernel.compiled()  # makes the shared functions callable from compiled code
    one = numba.njit(lambda y, z, h: rope(y, z, h, r))
    for j in range(0, ay.size, 25):
        got = one(ay[j], az[j], hint[j])
        assert got == tuple(float(v[j]) for v in (g, psi, line, gy, gz))


def test_the_ropes_hint_unwraps_its_tangent_angle_from_within_pi() -> None:
    # The hint is the previous psi or the polar angle of A (psi - theta_A is in [0, pi / 2]):
    # any hint nearer psi than its neighbours psi +- 2 pi gives the same unwrapped psi.
    r = 0.036
    rng = np.random.default_rng(4)
    d = rng.uniform(1.0001 * r, 1.5, 400)
    theta = rng.uniform(0.0, 2.0 * math.pi, 400)
    ay, az = d * np.cos(theta), d * np.sin(theta)
    psi = rope(ay, az, theta, r)[1]
    assert np.all((psi >= theta - 1e-12) & (psi <= theta + 0.5 * math.pi + 1e-12))
    for turns in (-3, 0, 2):
        for off in (-0.99 * math.pi, -0.5, 0.0, 0.5, 0.99 * math.pi):
            again = rope(ay, az, psi + off + 2.0 * math.pi * turns, r)[1]
            assert again == pytest.approx(psi + 2.0 * math.pi * turns, abs=1e-12)


def test_start_is_level_with_the_branch_bottom(paper: Scenario) -> None:
    # The tether point L_free beside the branch, level with its bottom: the rope leaves the
    # branch at the bottom (psi = 3 pi / 2), level, and is L_free long; the CoM is the
    # attachment offset above the tether point; upright, at rest, taut (slack off here).
    p = FlipParams.from_scenario(paper.with_values(flip={"start_slack_m": 0.0}))
    L, r, off = p.start_distance_m, p.branch_radius_m, p.attach_offset_m
    assert L == start_free_length_m(paper) == 0.549 * paper.tether.length_m
    s = initial_state(p, np.zeros((2, 4)))
    assert s.pos_m == pytest.approx(np.array([[-L, -r + off]] * 2), abs=1e-15)
    assert np.all(s.vel_mps == 0.0) and np.all(s.roll_rad == 0.0)
    _, psi, line, grad = rope_geometry(np.array([[-L, -r]]), np.array([math.pi + 0.05]), r)
    assert psi[0] == pytest.approx(1.5 * math.pi, abs=1e-9)
    assert line[0] == pytest.approx(L, abs=1e-12)
    assert grad[0] == pytest.approx([-1.0, 0.0], abs=1e-12)  # level, away from the branch
    assert s.rope_budget_m == pytest.approx(L - r * 1.5 * math.pi, abs=1e-12)
    assert s.free_length_m == pytest.approx(L, abs=1e-12)
    # a per-env free length moves the start with it
    s = initial_state(p, np.zeros((2, 4)), start_distance_m=np.array([0.6, 0.7]))
    assert s.pos_m[:, 0] == pytest.approx([-0.6, -0.7]) and s.free_length_m == pytest.approx(
        [0.6, 0.7]
    )


def test_rope_unwinds_as_the_drone_swings_under(paper: Scenario) -> None:
    # Thrust and drag off, from the start: at the bottom of the swing the rope leaves the
    # branch at its +y side (psi = 2 pi), r pi / 2 longer than at the start.
    p = _params(paper, **FREE)
    s0 = initial_state(p, np.zeros((1, 4)))
    states = _run(p, s0, 40)
    r = p.branch_radius_m
    budget = s0.rope_budget_m[0]
    bottom = min(states, key=lambda s: s.pos_m[0, 1])
    assert bottom.free_length_m[0] == pytest.approx(budget + r * 2 * math.pi, abs=2e-3)
    assert bottom.free_length_m[0] - s0.free_length_m[0] == pytest.approx(r * math.pi / 2, rel=0.05)
    assert bottom.pos_m[0, 0] == pytest.approx(r, abs=0.02)


def test_drone_swung_down_comes_to_rest_hanging_from_the_plus_y_side(paper: Scenario) -> None:
    # Thrust off, strong (quadratic) drag: the drone swings down from the start and settles
    # under the branch, the rope straight down from the +y side (tangent point (r, 0)),
    # unwound by a quarter turn: free length L_free + r pi / 2 (closed form). The roll is
    # held upright, so the CoM is the attachment offset above the tether point. (Hanging
    # from the -y side, the old sense, would put it 2 r = 7 cm to the other side.)
    p = _params(paper, flip={"thrust_fraction": 0.0}, drone={"drag_coefficient_kg_m": 10.0})
    r, L, off = p.branch_radius_m, p.start_distance_m, p.attach_offset_m
    states = _run(p, initial_state(p, np.zeros((1, 4))), 2000)  # 40 s
    s = states[-1]
    free = L + r * math.pi / 2 + p.start_slack_m  # the start's slack is rope too
    assert s.free_length_m[0] == pytest.approx(free, abs=2e-4)
    assert s.pos_m[0] == pytest.approx([r, -free + off], abs=2e-3)
    assert np.hypot(*s.vel_mps[0]) < 0.01
    assert s.tension_n[0] == pytest.approx(p.mass_kg * p.gravity_mps2, rel=1e-3)
    # the rope never wound on past the start: the free length only grew
    assert min(x.free_length_m[0] for x in states) == pytest.approx(L + p.start_slack_m, abs=1e-9)


def test_rest_position_agrees_with_the_rope_geometry(paper: Scenario) -> None:
    # The final point hangs upside down from the +y side: psi = 2 pi, the same budget
    # (G = l - r psi) as the start, the rope straight down, and it holds still there.
    p = _params(paper, **FREE)
    r, off = p.branch_radius_m, p.attach_offset_m
    s0 = initial_state(p, np.zeros((1, 4)))
    rest = rest_position(p, s0.rope_budget_m)
    free = p.start_distance_m + r * math.pi / 2
    assert rest[0] == pytest.approx([r, -free - off], abs=1e-12)
    s = make_state(p, rest, roll_rad=math.pi)
    assert s.rope_budget_m == pytest.approx(s0.rope_budget_m, abs=1e-12)
    assert s.free_length_m == pytest.approx([free], abs=1e-12)
    attach = rest + off * np.array([[0.0, 1.0]])  # body z points down: A above the CoM
    _, psi, _, grad = rope_geometry(attach, s.tangent_angle_rad, r)
    assert psi[0] == pytest.approx(2 * math.pi, abs=1e-12)
    assert grad[0] == pytest.approx([0.0, -1.0], abs=1e-12)
    end = _run(p, s, 50)[-1]
    assert end.pos_m == pytest.approx(rest, abs=1e-9)
    assert end.tension_n[0] == pytest.approx(p.mass_kg * p.gravity_mps2, rel=1e-6)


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
        g, _, line, _ = rope_geometry(attach, s.tangent_angle_rad, p.branch_radius_m)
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
    beta_inner = math.atan((h + off) / (span - p.rotor_radius_m))
    # With the tether point where the flip starts it, (-L_free, -r), the tether runs level
    # to the branch's bottom, so a roll of -beta (the CoM placed off along body z from the
    # tether point) puts it at beta above body y.
    attach = np.array([[-p.start_distance_m, -p.branch_radius_m]])
    _, _, _, grad = rope_geometry(attach, np.array([math.pi]), p.branch_radius_m)
    assert grad[0] == pytest.approx([-1.0, 0.0], abs=1e-12)
    for beta, expected in (
        (beta_outer - 0.01, ""),
        (beta_outer + 0.01, "propeller_tether"),
        (beta_inner - 0.01, "propeller_tether"),
        (beta_inner + 0.01, "body_tether"),
    ):
        com = attach + off * np.array([[math.sin(beta), math.cos(beta)]])  # body z at -beta
        s = make_state(p, com, roll_rad=-beta)
        assert cause(check_failures(p, s)[0]) == expected, beta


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


def test_the_start_slack_lengthens_the_rope_and_its_rest_point(paper: Scenario) -> None:
    """The start's slack (the twin's sagging rope) is rope beyond taut: the budget and the
    rest point move by it, and the catch of a free fall takes the swing's energy."""
    taut = FlipParams.from_scenario(paper.with_values(flip={"start_slack_m": 0.0}))
    slack = FlipParams.from_scenario(paper.with_values(flip={"start_slack_m": 0.02}))
    a, b = (initial_state(p, np.zeros((1, 4))) for p in (taut, slack))
    assert b.rope_budget_m[0] - a.rope_budget_m[0] == pytest.approx(0.02, abs=1e-12)
    ra, rb = rest_position(taut, a.rope_budget_m)[0], rest_position(slack, b.rope_budget_m)[0]
    assert ra[0] == rb[0] and ra[1] - rb[1] == pytest.approx(0.02, abs=1e-12)
    first = step(slack, b, np.zeros(1))
    assert first.tension_n[0] == 0.0  # it falls before the rope catches it


def test_start_must_leave_rope_for_the_wraps(paper: Scenario) -> None:
    with pytest.raises(ConfigError, match=r"flip\.start_distance_fraction.*unwinds"):
        FlipParams.from_scenario(paper.with_values(flip={"start_distance_fraction": 0.9}))
    # the capstan counts the turns the rest of the rope can lie in, at most tether.wraps
    r, length = paper.branch.radius_m, paper.tether.length_m
    p = FlipParams.from_scenario(paper.with_values(flip={"start_distance_fraction": 0.6}))
    left = (length - 0.6 * length - 0.5 * math.pi * r) / (2 * math.pi * r)
    m_w, mu = paper.tether.weight_mass_kg, paper.tether.friction_coefficient
    g = paper.world.gravity_mps2
    assert 2.0 < left < 3.0
    assert p.capstan_limit_n == pytest.approx(m_w * g * math.exp(mu * 2 * math.pi * left))
    short = FlipParams.from_scenario(paper.with_values(flip={"start_distance_fraction": 0.4}))
    assert short.capstan_limit_n == pytest.approx(m_w * g * math.exp(mu * 2 * math.pi * 3))


def test_inverted_and_slow_is_the_disarm_tests_roll_and_speed_half(paper) -> None:
    """§III-B: roll within the tolerance of pi and speed under the disarm speed, both strict;
    the twin and the MDP read this one rule."""
    p = FlipParams.from_scenario(paper)
    tol, v = p.success_roll_tolerance_rad, p.disarm_speed_mps
    roll = np.array([math.pi, math.pi + 0.99 * tol, math.pi - 1.01 * tol, math.pi, 0.0])
    speed = np.array([0.0, 0.99 * v, 0.0, v, 0.0])
    assert inverted_and_slow(p, roll, speed).tolist() == [True, True, False, False, False]
    assert bool(inverted_and_slow(p, math.pi, 0.0))
