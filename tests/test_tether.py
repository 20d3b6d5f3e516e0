"""Eq. 1 and Eq. 2, the Fig. 3 geometry, the optimal contact angle, capstan, reach region."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tetherperch.physics import tether, wrapping
from tetherperch.physics.tether import (
    ContactObjective,
    capstan_ratio,
    contact_energy_j_kg,
    contact_geometry,
    contact_height,
    contact_speed,
    exact_wraps_to_hold,
    holding_margin,
    min_tether_length,
    optimal_contact_angle,
    reachable_region,
    wraps_to_hold,
)

G = 9.81

# ---------------------------------------------------------------------------- Eq. 2 and Eq. 1


def test_eq2_closed_form_and_broadcast():
    assert min_tether_length(0.072, 3) == pytest.approx(2 * 3 * 0.072 * math.pi)
    out = min_tether_length(np.array([[0.05], [0.1]]), np.array([1, 2, 3]))
    assert out.shape == (2, 3)
    assert out[1, 2] == pytest.approx(2 * 3 * 0.1 * math.pi)


def test_eq1_terms_by_hand():
    # sqrt(L2^2 + (d/2)^2) + L1 sin(theta) + (d/2) cos(theta), d/2 = 0.05
    assert contact_height(0.8, 0.6, 0.1, 0.0) == pytest.approx(math.sqrt(0.3625) + 0.05)
    assert contact_height(0.8, 0.6, 0.1, math.pi / 2) == pytest.approx(math.sqrt(0.3625) + 0.8)
    assert contact_height(0.8, 0.6, 0.1, math.pi / 6) == pytest.approx(
        0.602079728939615 + 0.4 + 0.05 * math.sqrt(3) / 2
    )
    h = contact_height(0.8, 0.6, 0.1, math.pi / 6)
    assert contact_speed(0.8, 0.6, 0.1, math.pi / 6, 9.81) == pytest.approx(math.sqrt(2 * 9.81 * h))
    assert contact_speed(0.8, 0.6, 0.1, 0.3, 3.71) < contact_speed(0.8, 0.6, 0.1, 0.3, 9.81)


@settings(max_examples=60, deadline=None)
@given(l1=st.floats(0.0, 3.0), l2=st.floats(0.0, 3.0), d=st.floats(0.01, 0.5))
def test_eq1_ends_differ_by_l1_minus_radius(l1, l2, d):
    # At fixed L1, L2 the right side is concave in theta, so its minimum on [0, pi/2] is an
    # end; pi/2 is the cheaper end only when L1 < d/2 (any reading of Fig. 3).
    ends = contact_height(l1, l2, d, np.array([0.0, math.pi / 2]))
    assert ends[1] - ends[0] == pytest.approx(l1 - d / 2, abs=1e-12)
    mid = contact_height(l1, l2, d, np.linspace(0, math.pi / 2, 41))
    assert mid.min() >= min(ends) - 1e-12


# ---------------------------------------------------------------------------- Fig. 3 geometry


@pytest.mark.parametrize("theta", [0.0, 0.4, 1.0, math.pi / 2])
def test_contact_geometry_is_consistent(theta):
    L, d = 1.6, 0.3
    r = d / 2
    geo = contact_geometry(theta, L, d)
    assert float(geo.l1_m + geo.drone_side_m) == pytest.approx(L)
    # Contact point on the branch, tether straight through it and tangent there.
    c = np.array([geo.contact_y_m, geo.contact_z_m], dtype=float)
    assert np.hypot(*c) == pytest.approx(r)
    drone = np.array([geo.drone_y_m, geo.drone_z_m], dtype=float)
    weight = np.array([geo.weight_y_m, geo.weight_z_m], dtype=float)
    assert np.linalg.norm(weight - drone) == pytest.approx(L)
    assert np.dot(c, weight - drone) == pytest.approx(0.0, abs=1e-12)
    # Eq. 1's second and third terms are the weight's depth below the axis at first contact.
    assert -float(geo.weight_z_m) == pytest.approx(
        float(geo.l1_m) * math.sin(theta) + r * math.cos(theta)
    )
    # No slip: the rope wrapped between contact and over-the-top is L1 - L2.
    assert float(geo.l1_m - geo.l2_m) == pytest.approx(r * float(geo.wrap_to_top_rad))
    # Over the top: tangent segment L2 from polar angle atan(r/L2) ends on the z axis.
    a = math.atan(r / float(geo.l2_m))
    top = r * np.array([math.cos(a), math.sin(a)]) + float(geo.l2_m) * np.array(
        [-math.sin(a), math.cos(a)]
    )
    assert top == pytest.approx([0.0, float(geo.top_z_m)], abs=1e-12)
    # Eq. 1 is then the weight's height gain, an energy balance v^2/(2g) = dz.
    assert float(contact_height(geo.l1_m, geo.l2_m, d, theta)) == pytest.approx(
        float(geo.top_z_m - geo.weight_z_m)
    )


def test_contact_geometry_matches_the_wrap_model():
    # The weight at first contact in both modules is the same point.
    theta, L, d = 0.7, 1.6, 0.072
    geo = contact_geometry(theta, L, d)
    tr = wrapping.wrap_trajectory(d / 2, float(geo.l1_m), 6.0, 0.1, contact_angle_rad=theta)
    assert tr.weight_y_m[0] == pytest.approx(float(geo.weight_y_m))
    assert tr.weight_z_m[0] == pytest.approx(float(geo.weight_z_m))


def test_l2_solves_its_no_slip_equation_from_far_out_to_the_ropes_end():
    """L2 + r atan(r/L2) = L1 - r (pi/2 + theta), solved per element: long tethers, and
    weight sides just past r (pi + theta), where g(x) = x + r atan(r/x) is flat (g' -> 0)."""
    rng = np.random.default_rng(3)
    r, theta = 0.05, rng.uniform(0.0, 0.5 * np.pi, 400)
    spare = np.concatenate([10.0 ** rng.uniform(-7, -2, 200), rng.uniform(0.01, 40.0, 200)])
    l1 = r * (np.pi + theta) + spare * r
    geo = contact_geometry(theta, 2.0 * l1, 2.0 * r, 0.5)
    l2 = np.asarray(geo.l2_m)
    assert np.all(l2 > 0.0)
    residual = l2 + r * np.arctan(r / l2) - (l1 - r * (0.5 * np.pi + theta))
    assert np.max(np.abs(residual)) < 1e-12 * r
    one = contact_geometry(theta[7], 2.0 * l1[7], 2.0 * r, 0.5)  # alone as in the batch
    assert float(one.l2_m) == l2[7]


def test_l2_is_nan_when_the_weight_side_cannot_reach_over_the_top():
    geo = contact_geometry(0.0, 0.2, 0.072, contact_fraction=0.5)  # L1 = 0.1 < r pi
    assert np.isnan(geo.l2_m)


# ---------------------------------------------------------------------------- optimal angle


def test_energy_optimal_angle_for_the_paper_design_is_pi_over_2():
    """§III-A: the energy of the weight at contact (kinetic + potential) is least at pi/2:
    0.686 m g against 0.743 m g at theta = 0 (metres of height over the axis)."""
    opt = optimal_contact_angle(1.6, 0.072, G)
    assert opt.objective is ContactObjective.ENERGY
    assert float(opt.contact_angle_rad) == pytest.approx(math.pi / 2, abs=1e-9)
    assert float(opt.contact_energy_j_kg) / G == pytest.approx(0.686, abs=5e-4)
    at_zero = float(contact_energy_j_kg(0.0, 1.6, 0.072, 0.5, G)) / G
    assert at_zero == pytest.approx(0.743, abs=5e-4)


def test_contact_energy_at_the_eq1_speed_is_the_height_over_the_top():
    """Eq. 1 is the energy balance: at its speed the energy is g sqrt(L2^2 + r^2)."""
    theta = np.linspace(0.0, math.pi / 2, 9)
    geo = contact_geometry(theta, 1.6, 0.072)
    e = contact_energy_j_kg(theta, 1.6, 0.072, 0.5, G)
    np.testing.assert_allclose(e, G * np.sqrt(geo.l2_m**2 + 0.036**2), rtol=1e-12)
    # and kinetic plus potential by hand at a given speed
    e5 = contact_energy_j_kg(0.3, 1.6, 0.072, 0.5, G, speed_mps=5.0)
    z = -(0.036 * math.cos(0.3) + 0.8 * math.sin(0.3))
    assert float(e5) == pytest.approx(12.5 + G * z, rel=1e-12)


def test_least_speed_angle_for_the_paper_design_is_zero():
    opt = optimal_contact_angle(1.6, 0.072, G, objective="speed")
    assert float(opt.contact_angle_rad) == pytest.approx(0.0, abs=1e-9)
    geo = contact_geometry(math.pi / 2, 1.6, 0.072)
    at_paper = float(contact_speed(geo.l1_m, geo.l2_m, 0.072, math.pi / 2, G))
    assert float(opt.contact_speed_mps) < at_paper - 1.0  # 3.91 vs 5.40 m/s
    with pytest.raises(ValueError, match="objective"):
        optimal_contact_angle(1.6, 0.072, G, objective="time")


@pytest.mark.parametrize("objective", list(ContactObjective))
def test_optimal_angle_beats_a_dense_grid_and_broadcasts(objective):
    L = np.array([1.2, 1.6, 2.4])[:, None]
    d = np.array([0.04, 0.072, 0.1])[None, :]
    opt = optimal_contact_angle(L, d, G, contact_fraction=0.6, objective=objective)
    assert opt.contact_angle_rad.shape == (3, 3)
    theta = np.linspace(0, math.pi / 2, 2001)
    geo = contact_geometry(theta[:, None, None], L, d, 0.6)
    if objective is ContactObjective.SPEED:
        dense = contact_speed(geo.l1_m, geo.l2_m, d, theta[:, None, None], G)
        assert np.all(opt.contact_speed_mps <= dense.min(axis=0) + 1e-12)
    else:
        dense = contact_energy_j_kg(theta[:, None, None], L, d, 0.6, G)
        assert np.all(opt.contact_energy_j_kg <= dense.min(axis=0) + 1e-12)


def test_optimal_angle_is_nan_when_no_angle_wraps():
    opt = optimal_contact_angle(1.6, 0.072, G, contact_fraction=0.97)
    assert np.isnan(opt.contact_angle_rad) and np.isnan(opt.contact_speed_mps)


# ---------------------------------------------------------------------------- capstan


def test_capstan_ratio_by_hand_and_without_friction():
    assert capstan_ratio(0.0, 5) == 1.0
    assert capstan_ratio(0.3, 3) == pytest.approx(math.exp(0.3 * 2 * math.pi * 3))
    assert capstan_ratio(0.3, 0) == 1.0


def test_wraps_to_hold_paper_and_zero_friction():
    assert wraps_to_hold(1.2 * G, 0.15 * G, 0.3) == 2  # ln 8 / (0.6 pi) = 1.10
    assert wraps_to_hold(0.1, 0.2, 0.0) == 1  # the weight outweighs the load: one wrap
    with pytest.raises(ValueError, match="friction_coefficient"):
        wraps_to_hold(1.0, 0.5, 0.0)


def test_wraps_to_hold_refuses_counts_no_integer_holds():
    # mu = 1e-300 needs ln 2 / (2 pi 1e-300) = 1.1e299 wraps: it cast to int64's minimum.
    assert exact_wraps_to_hold(1.0, 0.5, 1e-300) == pytest.approx(math.log(2) / (2e-300 * math.pi))
    assert exact_wraps_to_hold(1.0, 0.5, 0.0) == math.inf
    assert exact_wraps_to_hold(0.5, 1.0, 0.0) == 0.0
    with pytest.raises(ValueError, match="no number of wraps up to 1e\\+06"):
        wraps_to_hold(1.0, 0.5, 1e-300)


@settings(max_examples=100, deadline=None)
@given(load=st.floats(0.1, 1e3), hold=st.floats(0.1, 10.0), mu=st.floats(0.05, 1.0))
def test_wraps_to_hold_is_the_fewest_that_hold(load, hold, mu):
    n = int(wraps_to_hold(load, hold, mu))
    assert n >= 1
    assert holding_margin(load, hold, mu, n) >= 1.0 - 1e-9
    if n > 1:
        assert holding_margin(load, hold, mu, n - 1) < 1.0


@settings(max_examples=60, deadline=None)
@given(m=st.floats(0.2, 20.0), extra=st.floats(0.0, 20.0), mu=st.floats(0.05, 1.0))
def test_heavier_drone_needs_no_fewer_wraps(m, extra, mu):
    light = wraps_to_hold(m * G, 0.15 * G, mu)
    heavy = wraps_to_hold((m + extra) * G, 0.15 * G, mu)
    assert heavy >= light


def test_wraps_to_hold_grows_with_drone_mass():
    n = wraps_to_hold(np.array([0.5, 1.2, 5.0, 50.0]) * G, 0.15 * G, 0.3)
    assert list(n) == sorted(n) and n[-1] > n[0]


def test_holding_margin_by_hand():
    assert holding_margin(1.2 * G, 0.15 * G, 0.3, 3) == pytest.approx(
        0.15 * math.exp(0.6 * math.pi * 3) / 1.2
    )


# ---------------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: contact_height(-0.1, 0.5, 0.07, 0.3), "l1_m"),
        (lambda: contact_height(0.1, 0.5, 0.0, 0.3), "diameter_m"),
        (lambda: contact_speed(0.1, 0.5, 0.07, 0.3, -9.81), "gravity_mps2"),
        (lambda: contact_geometry(2.0, 1.6, 0.07), "theta_rad"),
        (lambda: contact_geometry(0.5, -1.6, 0.07), "tether_length_m"),
        (lambda: contact_geometry(0.5, 1.6, 0.07, contact_fraction=1.5), "contact_fraction"),
        (lambda: optimal_contact_angle(1.6, -0.07), "diameter_m"),
        (lambda: capstan_ratio(-0.1, 2), "friction_coefficient"),
        (lambda: capstan_ratio(0.3, -2), "wraps"),
        (lambda: wraps_to_hold(0.0, 1.0, 0.3), "load_n"),
        (lambda: holding_margin(1.0, float("nan"), 0.3, 2), "hold_n"),
        (lambda: reachable_region([0.07], [1.6], [3], -1.0, 0.15, 0.3), "drone_mass_kg"),
    ],
)
def test_bad_inputs_name_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


# ---------------------------------------------------------------------------- reach region


@pytest.fixture(scope="module")
def region():
    return reachable_region(
        np.linspace(0.02, 0.12, 6),
        np.linspace(0.6, 2.4, 5),
        [1, 3, 5],
        1.2,
        0.15,
        0.3,
        G,
        speed_factor=1.4,
    )


def test_region_shapes_and_eq2_and_capstan(region):
    assert region.length_ok.shape == region.wrap_time_s.shape == (6, 5, 3)
    d, L, n = np.meshgrid(region.diameters_m, region.tether_lengths_m, region.wraps, indexing="ij")
    assert np.array_equal(region.length_ok, 2 * n * d * math.pi <= L)
    assert np.array_equal(region.holds[0, 0], np.array([False, True, True]))  # needs 2 wraps
    assert np.array_equal(region.reachable, region.length_ok & region.holds & region.wraps_complete)


def test_region_speeds_and_times(region):
    ok = np.isfinite(region.taut_speed_mps) & np.isfinite(region.contact_speed_mps)
    assert np.all(region.taut_speed_mps[ok] > region.contact_speed_mps[ok])
    assert np.array_equal(region.wraps_complete, region.speed_used_mps >= region.taut_speed_mps)
    assert region.reachable.any() and not region.reachable.all()
    t = region.wrap_time_s
    both = np.isfinite(t[..., 1]) & np.isfinite(t[..., 2])
    assert np.all(t[..., 2][both] > t[..., 1][both])  # more wraps, longer wait


def test_region_at_the_eq1_speed_completes_nothing():
    reg = reachable_region([0.05, 0.072], [1.6, 2.0], [1, 3], 1.2, 0.15, 0.3, G)
    assert not reg.wraps_complete.any()
    fixed = reachable_region([0.072], [1.6], [3], 1.2, 0.15, 0.3, G, contact_speed_mps=6.5)
    assert fixed.reachable.all() and np.all(fixed.speed_used_mps == 6.5)
    # a margin over each design's least taut-wrap speed completes every design that can
    m = reachable_region([0.05, 0.072], [1.6, 2.0], [1, 3], 1.2, 0.15, 0.3, G, taut_margin=1.3)
    fin = np.isfinite(m.taut_speed_mps)
    np.testing.assert_allclose(m.speed_used_mps[fin], 1.3 * m.taut_speed_mps[fin])
    assert m.wraps_complete[fin].all()


def test_module_keeps_eq2_for_config():
    assert tether.min_tether_length is min_tether_length


def test_polygon_friction_is_the_cords_in_the_limit_and_falls_with_the_chord() -> None:
    from tetherperch.physics.tether import polygon_friction_coefficient as poly

    assert poly(0.3, 0.036, 0.0, 1e-7) == pytest.approx(0.3, rel=1e-9)
    assert poly(0.3, 0.036, 0.0015, 1e-7) == pytest.approx(0.3 * 0.036 / 0.0375, rel=1e-9)
    chords = np.linspace(0.001, 0.07, 50)
    mu = poly(0.3, 0.036, 0.0015, chords)
    assert np.all(np.diff(mu) < 0.0)
    # a square (four chords of the circle): tan(pi/4) / (pi/4) = 4 / pi
    rho = 0.0375
    assert poly(0.3, 0.036, 0.0015, rho * np.sqrt(2.0)) == pytest.approx(
        0.3 * 0.036 / rho * np.pi / 4.0, rel=1e-12
    )
    for bad in ({"chord_m": 0.0}, {"chord_m": 0.2}, {"branch_radius_m": -1.0}):
        args = {"friction_coefficient": 0.3, "branch_radius_m": 0.036, "rope_radius_m": 0.0015}
        args.update({"chord_m": 0.01, **bad})
        with pytest.raises(ValueError, match=next(iter(bad))):
            poly(**args)
