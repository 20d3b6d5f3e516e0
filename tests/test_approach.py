"""Approach set-points (§III-A, §V-C, §V-E) and the wind-up and throw (approach/windup.py):
continuity, limits, end points, the search's constraints, and its contact prediction against
the independent scipy pendulum of approach/swing.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.approach import plan_approach
from tetherperch.approach.swing import first_contact
from tetherperch.approach.windup import (
    ANGLE_TOLERANCE_RAD,
    contact_aim,
    max_wrap_margin,
    plan_windup,
    scaled_windup,
    windup_line,
)
from tetherperch.config import ConfigError, load_scenario

WINDUP = ("wind-up back", "wind-up forward", "brake")


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def wu(sc):
    return plan_windup(sc)


@pytest.fixture(scope="module", params=["inplane", "figure8"])
def plan(request, sc):
    return plan_approach(sc, request.param)


def test_set_points_are_continuous_and_smooth_outside_the_windup(plan):
    for a, b in zip(plan.segments[:-1], plan.segments[1:], strict=True):
        t = np.array([b.t0_s])
        assert a.t0_s + a.duration_s == pytest.approx(b.t0_s)
        for order in range(2):  # position and velocity: continuous everywhere
            np.testing.assert_allclose(a.eval(t, order), b.eval(t, order), atol=1e-9)
        if a.name not in WINDUP and b.name not in WINDUP:  # acceleration too
            np.testing.assert_allclose(a.eval(t, 2), b.eval(t, 2), atol=1e-9)


def test_limits_hold_and_the_binding_one_is_named(sc, plan):
    g = sc.world.gravity_mps2
    assert np.linalg.norm(plan.vel_mps, axis=1).max() <= sc.approach.max_speed_mps
    assert np.linalg.norm(plan.acc_mps2, axis=1).max() <= sc.approach.max_accel_mps2
    tilt = np.arctan2(np.linalg.norm(plan.acc_mps2[:, :2], axis=1), g + plan.acc_mps2[:, 2])
    assert tilt.max() <= sc.drone.max_tilt_rad
    assert plan.peak_tilt_rad == pytest.approx(tilt.max())
    assert plan.binding_limit in ("tension", "contact speed", "start distance")


def test_starts_2_5_m_before_the_branch_and_ends_at_the_flip_start(sc, plan):
    off = sc.drone.attach_offset_m
    np.testing.assert_allclose(plan.pos_m[0], [0.0, -2.5, sc.tether.length_m + off])
    L_free = sc.flip.start_distance_fraction * sc.tether.length_m
    # the flip MDP's start: the tether point level with the branch's bottom, L/2 beside it
    r = sc.branch.radius_m
    np.testing.assert_allclose(plan.pos_m[-1], [0.0, -L_free, off - r], atol=1e-9)
    np.testing.assert_allclose(plan.vel_mps[[0, -1]], 0.0, atol=1e-9)
    assert np.all(np.diff(plan.t_s) > 0)
    assert plan.pos_m.shape == plan.vel_mps.shape == plan.acc_mps2.shape == (plan.t_s.size, 3)


def test_the_rotors_keep_clear_of_the_branch(sc, plan):
    reach = 0.5 * sc.drone.diagonal_m + sc.drone.rotor_radius_m + sc.branch.radius_m
    assert np.linalg.norm(plan.pos_m[:, 1:], axis=1).min() > reach
    assert plan.brake_clears_branch


def test_the_way_round_to_the_flip_start_keeps_the_tether_length(sc, plan):
    """The arc round the branch: the tether point's distance from the axis moves
    monotonically from the drone side at the wind-up's end to L/2 at the flip start."""
    off = np.array([0.0, 0.0, sc.drone.attach_offset_m])
    arc = [s for s in plan.segments if s.name == "to-flip"]
    t = np.linspace(arc[0].t0_s, arc[-1].t0_s + arc[-1].duration_s, 400)
    idx = np.searchsorted([s.t0_s for s in arc], t, side="right") - 1
    pts = np.array(
        [arc[min(i, len(arc) - 1)].eval(np.array([ti]))[0] for i, ti in zip(idx, t, strict=True)]
    )
    radius = np.linalg.norm((pts - off)[:, 1:], axis=1)
    assert np.all(np.diff(radius) <= 1e-9) or np.all(np.diff(radius) >= -1e-9)
    assert radius.min() >= min(radius[0], radius[-1]) - 1e-9


def test_windup_meets_its_limits_and_wraps_in_the_ode(sc, wu):
    ap = sc.approach
    assert wu.margin > 1.0  # the weight is fast enough to wrap taut (Eq. 1 made sufficient)
    assert wu.min_tension_g >= ap.swing_min_tension_g
    assert wu.drone_speed_mps <= ap.swing_max_contact_speed_mps
    assert abs(wu.start_y_m + ap.start_distance_m) <= ap.swing_start_tolerance_m
    assert wu.durations_s[2] == pytest.approx(wu.durations_s[1] - wu.durations_s[0])
    assert wu.height_m == pytest.approx(contact_aim(sc)[1])
    assert math.atan2(wu.accel_mps2, sc.world.gravity_mps2) <= sc.drone.max_tilt_rad
    assert abs(wu.contact_angle_rad - ap.contact_angle_rad) <= ANGLE_TOLERANCE_RAD
    assert wu.margin >= ap.wrap_margin


@pytest.mark.parametrize("theta", [0.0, 0.25 * math.pi, 0.5 * math.pi])
def test_the_aimed_contact_point_is_tangent_at_the_drone_side(sc, theta):
    """Fig. 3: the tether point lies the drone's side from the contact point C, along the
    tangent at C inclined pi/2 - theta from the vertical."""
    s = sc.with_values(approach={"contact_angle_rad": theta})
    rc = s.branch.radius_m + s.tether.radius_m
    y, z = contact_aim(s)
    c = rc * np.array([-math.sin(theta), -math.cos(theta)])
    arm = np.array([y, z]) - c
    assert np.linalg.norm(arm) == pytest.approx(s.approach.swing_height_fraction * 1.6)
    assert float(arm @ c) == pytest.approx(0.0, abs=1e-12)  # tangent: normal to the radius
    assert math.atan2(abs(arm[0]), arm[1]) == pytest.approx(0.5 * math.pi - theta)


@pytest.mark.parametrize("theta", [0.0, 0.25 * math.pi, 0.5 * math.pi])
def test_the_windup_meets_the_branch_at_the_aimed_angle_and_point(sc, theta):
    s = sc.with_values(approach={"contact_angle_rad": theta, "wrap_margin": 1.0})
    w = plan_windup(s)
    assert abs(w.contact_angle_rad - theta) <= ANGLE_TOLERANCE_RAD
    y, _, _ = windup_line(w, np.array([w.contact_time_s]))
    assert y[0] == pytest.approx(contact_aim(s)[0], abs=0.02)  # one 4 ms step at <= 2 m/s
    assert 1.0 <= w.margin <= max_wrap_margin(s) + 1e-12


def test_a_margin_the_windup_cannot_reach_is_refused_with_its_reach(sc):
    top = max_wrap_margin(sc)
    with pytest.raises(ConfigError, match=rf"approach\.wrap_margin = .*at most {top:.3f}"):
        plan_windup(sc.with_values(approach={"wrap_margin": top + 0.01}))


def test_windup_line_starts_and_ends_at_rest(wu):
    t = np.array([0.0, wu.duration_s, wu.duration_s + 1.0])
    y, v, a = windup_line(wu, t)
    np.testing.assert_allclose(y, [wu.start_y_m, wu.end_y_m, wu.end_y_m], atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    assert a[-1] == 0.0


def test_windup_contact_agrees_with_the_scipy_pendulum(sc, wu):
    """The grid search's RK4 (4 ms, all plans at once) against first_contact's solve_ivp."""

    def pivot(t, order):
        y, v, a = windup_line(wu, np.asarray(t, dtype=float))
        out = np.zeros((np.size(t), 2))
        out[:, 0] = (y, v, a)[order]
        if order == 0:
            out[:, 1] = wu.height_m
        return out

    c = first_contact(sc, pivot, 0.0, wu.duration_s + 1.0)
    assert c.found
    assert c.time_s == pytest.approx(wu.contact_time_s, abs=0.02)  # five 4 ms search steps
    assert c.weight_speed_mps == pytest.approx(wu.weight_speed_mps, rel=0.02)
    # the tether turns at about v / L = 5 rad/s: one 4 ms step of the search is 0.02 rad
    assert c.contact_angle_rad == pytest.approx(wu.contact_angle_rad, abs=0.05)
    assert c.weight_side_m == pytest.approx(wu.weight_side_m, abs=0.03)  # the same step


def test_scaled_windup_still_ends_at_rest_above_the_branch(wu):
    s = scaled_windup(wu, 1.03, 0.95)
    y, v, _ = windup_line(s, np.array([s.duration_s]))
    assert y[0] == pytest.approx(wu.end_y_m, abs=1e-12) and v[0] == pytest.approx(0.0, abs=1e-12)
    assert s.duration_s == pytest.approx(1.03 * wu.duration_s)
    assert s.accel_mps2 == pytest.approx(0.95 * wu.accel_mps2)


def test_figure_of_eight_leaves_the_plane_and_in_plane_does_not(sc):
    inplane, eight = plan_approach(sc, "inplane"), plan_approach(sc, "figure8")
    assert abs(inplane.pos_m[:, 0]).max() == 0.0
    amp = sc.approach.figure8_amplitude_m
    # each wind-up phase carries the lobes as one quintic (matched at its ends): within 10 %
    assert eight.pos_m[:, 0].max() == pytest.approx(amp, rel=0.1)
    assert eight.pos_m[:, 0].min() == pytest.approx(-amp, rel=0.1)
    # the same swing along y
    np.testing.assert_allclose(eight.pos_m[:, 1:], inplane.pos_m[:, 1:], atol=1e-12)


def test_bad_swing_is_a_config_error(sc):
    with pytest.raises(ConfigError, match="swing"):
        plan_approach(sc, "loop")


def test_a_windup_steeper_than_the_tilt_limit_is_refused(sc):
    with pytest.raises(ConfigError, match=r"approach\.swing_accel_mps2"):
        plan_windup(sc.with_values(approach={"swing_accel_mps2": 9.0}))


def test_no_feasible_windup_names_the_limit(sc):
    strict = sc.with_values(approach={"swing_min_tension_g": 0.95})
    with pytest.raises(ConfigError, match="no wind-up"):
        plan_windup(strict)
