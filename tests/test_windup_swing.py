"""The wind-up search's compiled swings (approach.windup_swing): the compiled code is its
Python source's numbers, plan by plan, in either pass and in any batch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.approach import windup, windup_swing
from tetherperch.approach.swing import pendulum_frequency_rad_s
from tetherperch.config import load_scenario


@pytest.fixture(scope="module")
def search():
    sc = load_scenario("paper")
    g = sc.world.gravity_mps2
    aim_y, height = windup.contact_aim(sc)
    params = windup_swing.swing_params(
        accel_mps2=sc.approach.swing_accel_mps2, gravity_mps2=g,
        w2g=pendulum_frequency_rad_s(sc) ** 2 / g,
        phi_aim_rad=0.5 * math.pi - sc.approach.contact_angle_rad,
        length_m=sc.tether.length_m, height_m=height,
        contact_radius_m=sc.branch.radius_m + sc.tether.radius_m, dt_s=windup._DT_S,
    )  # fmt: skip
    rng = np.random.default_rng(5)
    t1 = rng.uniform(0.1, 1.6, 24)
    t2 = t1 + rng.uniform(0.1, 1.5, 24)
    return params, t1, t2, aim_y


def _python(params, t1, t2, offset=None):
    """The same source run by Python (``prange`` is ``range`` in the module)."""
    n = t1.size
    out, tmin, early = np.full((5, n), np.nan), np.full(n, np.inf), np.zeros(n, dtype=bool)
    where = np.zeros(n) if offset is None else offset
    windup_swing._swing_all(params, t1, t2, where, offset is not None, out, tmin, early)
    return out, tmin, early


def test_the_compiled_swings_are_their_python_sources_numbers(search) -> None:
    params, t1, t2, aim_y = search
    out, tmin, _ = windup_swing.swing_plans(params, t1, t2)
    py_out, py_tmin, _ = _python(params, t1, t2)
    assert np.array_equal(out, py_out, equal_nan=True) and np.array_equal(tmin, py_tmin)
    crossed = np.isfinite(out[4])
    assert 0 < crossed.sum() < t1.size  # both kinds of plan are in the batch
    offset = np.where(crossed, aim_y - out[4], np.nan)
    _, tmin2, early = windup_swing.swing_plans(params, t1, t2, offset)
    assert np.array_equal(early, _python(params, t1, t2, offset)[2])
    assert np.all(np.isinf(tmin2)) and not early[~crossed].any()  # unplaced: not swung


def test_a_plans_numbers_do_not_depend_on_its_batch(search) -> None:
    params, t1, t2, _ = search
    out, tmin, _ = windup_swing.swing_plans(params, t1, t2)
    for i in (0, 7, 23):
        one, one_tmin, _ = windup_swing.swing_plans(params, t1[i : i + 1], t2[i : i + 1])
        assert np.array_equal(one[:, 0], out[:, i], equal_nan=True) and one_tmin[0] == tmin[i]
    empty = windup_swing.swing_plans(params, t1[:0], t2[:0])
    assert empty[0].shape == (5, 0) and empty[1].size == 0


def test_a_crossing_is_where_the_tether_reaches_the_aimed_inclination(search) -> None:
    """At the recorded crossing the tether's angle is the aimed contact angle within one
    step's swing, the weight moving forward, after the back-up, and the drone where its
    line puts it."""
    params, t1, t2, _ = search
    out, _, _ = windup_swing.swing_plans(params, t1, t2)
    ok = np.isfinite(out[0])
    theta_aim = 0.5 * math.pi - params[windup_swing._PHI_AIM]
    assert np.all(np.abs(out[3][ok] - theta_aim) < 0.05)
    assert np.all(out[0][ok] > t1[ok])
    y, v = windup_swing.line_at(out[0][ok], t1[ok], t2[ok], params[windup_swing._ACCEL])
    assert np.array_equal(y, out[4][ok]) and np.array_equal(np.abs(v), out[2][ok])


def test_the_line_is_one_function_for_arrays_and_one_plan() -> None:
    t1, t2, a = np.array([0.4, 0.9]), np.array([1.0, 2.2]), 2.5
    for t in (0.0, 0.3, 0.95, 1.7, 2.5, 9.0):
        y, v = windup_swing.line_at(t, t1, t2, a)
        for i in range(2):
            yi, vi = windup_swing.line_at(t, t1[i], t2[i], a)
            assert (y[i], v[i]) == (yi, vi)
    # back (-A for T1), forward (+A for T2), brake (-A for T3 = T2 - T1): the closed form
    t3 = t2 - t1
    y1, v1 = -0.5 * a * t1**2, -a * t1
    y2, v2 = y1 + v1 * t2 + 0.5 * a * t2**2, v1 + a * t2
    y_end, v_end = windup_swing.line_at(t1 + t2 + t3, t1, t2, a)
    assert np.allclose(v_end, 0.0, atol=1e-12)  # at rest
    assert np.allclose(y_end, y2 + v2 * t3 - 0.5 * a * t3**2)
