"""The swing's pendulum and its first contact with the branch (approach/swing.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.approach.swing import first_contact, pendulum_frequency_rad_s
from tetherperch.config import load_scenario
from tetherperch.physics.wrapping import taut_wrap_speed

SC = load_scenario("paper")


def _cruise(y0: float, z: float, v: float):
    """Tether point moving at constant speed v along +y at height z."""

    def pivot(t: np.ndarray, order: int) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if order == 0:
            return np.stack([y0 + v * t, np.full(t.shape, z)], axis=1)
        if order == 1:
            return np.stack([np.full(t.shape, v), np.zeros(t.shape)], axis=1)
        return np.zeros((t.size, 2))

    return pivot


def _accelerate(a: float, z: float, y0: float = -20.0):
    """Tether point from rest with constant acceleration a along +y (branch far ahead)."""

    def pivot(t: np.ndarray, order: int) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        y = [y0 + 0.5 * a * t**2, a * t, np.full(t.shape, a)][order]
        return np.stack([y, np.full(t.shape, z) if order == 0 else np.zeros(t.shape)], axis=1)

    return pivot


def test_massless_rope_is_the_simple_pendulum() -> None:
    sc = SC.with_values(tether={"linear_density_kg_m": 0.0})
    assert pendulum_frequency_rad_s(sc) == pytest.approx(
        math.sqrt(sc.world.gravity_mps2 / sc.tether.length_m), rel=1e-12
    )
    # the rope's own mass raises the centre of mass: a compound pendulum swings faster
    assert pendulum_frequency_rad_s(SC) > pendulum_frequency_rad_s(sc)


def test_a_still_tether_far_from_the_branch_never_touches_it() -> None:
    c = first_contact(SC, _cruise(-5.0, 1.0, 0.0), 0.0, 2.0)
    assert not c.found and c.margin == 0.0


def test_cruising_over_the_branch_touches_it_vertically_at_cruise_speed() -> None:
    """Hanging still, moving at v: first contact with the vertical tether, theta = pi/2,
    at depth z below the tether point, the weight at v (Eq. 1's reading, docs/geometry.md)."""
    z, v = 0.8, 6.5
    c = first_contact(SC, _cruise(-1.0, z, v), 0.0, 0.5, sample_s=1e-4)
    rc = SC.branch.radius_m + SC.tether.radius_m
    assert c.found
    assert c.time_s == pytest.approx((1.0 - rc) / v, abs=2e-4)
    assert c.contact_angle_rad == pytest.approx(0.5 * math.pi, abs=1e-6)
    assert c.drone_side_m == pytest.approx(z, abs=1e-6)
    assert c.weight_side_m == pytest.approx(SC.tether.length_m - z, abs=1e-6)
    assert c.weight_speed_mps == pytest.approx(v, rel=1e-6)
    taut = float(taut_wrap_speed(rc, SC.tether.length_m - z, SC.tether.wraps, 0.5 * math.pi))
    assert c.taut_speed_mps == pytest.approx(taut, rel=1e-9)
    assert c.margin == pytest.approx(v / taut, rel=1e-6)


def test_constant_acceleration_swings_about_the_tilted_equilibrium() -> None:
    """Under a constant pivot acceleration a the tether swings between 0 and twice the
    equilibrium angle atan(a / g) behind the drone; never forward of the vertical."""
    a = 3.0
    sc = SC.with_values(branch={"radius_m": 0.02})
    # the branch sits where the swinging tether would reach only if it swung forward
    period = 2.0 * math.pi / pendulum_frequency_rad_s(sc)
    c = first_contact(sc, _accelerate(a, 1.0, y0=-0.5), 0.0, 0.9 * period)
    # the drone starts 0.5 m before the branch and passes it: the tether, trailing
    # behind, must touch it on its drone side of vertical: theta < pi/2 measured
    # from the trailing side means |phi| <= 2 atan(a / g)
    assert c.found
    tilt = 0.5 * math.pi - c.contact_angle_rad
    assert 0.0 <= tilt <= 2.0 * math.atan(a / sc.world.gravity_mps2) + 1e-3
