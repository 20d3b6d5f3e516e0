"""The rope's measures on the branch (twin/rope.py): pure functions of capsule end points,
checked on polylines whose answers are known by construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.twin import rope
from tetherperch.twin.model import segment_lengths_m

SC = load_scenario("paper")
RC = SC.branch.radius_m + SC.tether.radius_m


def _arc(turns: float, n: int, radius: float) -> np.ndarray:
    """Points of a circle round the x axis, from the bottom, counter-clockwise seen from +x:
    chords whose middles lie at ``radius``."""
    a = -0.5 * math.pi + np.linspace(0.0, 2.0 * math.pi * turns, n + 1)
    node_r = radius / math.cos(0.5 * (a[1] - a[0]))
    return np.stack([np.zeros_like(a), node_r * np.cos(a), node_r * np.sin(a)], axis=1)


def test_longest_run_of_flags():
    assert rope.longest_run(np.array([0, 1, 1, 0, 1, 1, 1, 0], bool)) == (4, 7)
    assert rope.longest_run(np.array([1, 1, 0], bool)) == (0, 2)
    assert rope.longest_run(np.zeros(5, bool)) == (0, 0)
    assert rope.longest_run(np.ones(3, bool)) == (0, 3)


@pytest.mark.parametrize("turns", [0.25, 1.0, 2.7])
def test_wound_turns_of_an_arc_on_the_branch_read_back(turns):
    ends = _arc(turns, 60, RC + 0.001)
    assert rope.wound_turns(ends, RC) == pytest.approx(turns, rel=1e-9)
    # the same arc lifted 1 cm off the branch is not on it
    assert rope.wound_turns(_arc(turns, 60, RC + 0.01), RC) == 0.0


def test_drone_side_is_the_rope_to_the_first_capsule_on_the_branch():
    lengths = np.array([0.3, 0.2, 0.05, 0.05, 0.05])
    ends = np.zeros((6, 3))
    ends[:, 1] = -1.0 + np.concatenate([[0.0], np.cumsum(lengths)])  # far from the branch
    assert rope.drone_side_m(ends, RC, lengths) == pytest.approx(lengths.sum())
    ends[2:, 1:] = _arc(0.3, 3, RC)[:, 1:]  # capsules 2.. on the branch
    assert rope.drone_side_m(ends, RC, lengths) == pytest.approx(0.5 + 0.025)


def test_penetration_of_capsule_centres():
    r, length = SC.branch.radius_m, SC.twin.branch_length_m
    centres = np.array([[0.0, 0.0, -r - 0.002], [0.1, r - 0.001, 0.0]])
    assert rope.penetration_m(centres, r, length) == pytest.approx(0.001)
    # beyond the branch's end a point on its axis line is not inside it
    assert rope.penetration_m(np.array([[length, 0.0, 0.0]]), r, length) == -math.inf


def test_polar_turns_is_signless_and_unwrapped():
    pts = _arc(1.5, 40, 0.1)[:, 1:]
    assert rope.polar_turns(pts) == pytest.approx(1.5)
    assert rope.polar_turns(pts[::-1]) == pytest.approx(1.5)
    assert rope.polar_turns(pts[:1]) == 0.0


def test_segment_lengths_are_long_then_short_summing_to_the_tether():
    lengths = segment_lengths_m(SC)
    tw = SC.twin
    assert lengths.size == tw.segments
    assert lengths.sum() == pytest.approx(SC.tether.length_m, rel=1e-12)
    long_m, short_m = lengths[0], lengths[-1]
    assert long_m / short_m == pytest.approx(tw.segment_taper, rel=0.05)  # whole capsules
    assert set(np.round(lengths, 12)) == {round(long_m, 12), round(short_m, 12)}
    assert np.all(np.diff(lengths) <= 0.0)  # the drone's side first
    fine = np.cumsum(lengths[::-1]) <= tw.wound_share * SC.tether.length_m * (1 + 1e-9)
    assert np.all(lengths[::-1][fine] == short_m) and fine.sum() == (lengths == short_m).sum()
    for flat_twin in ({"segment_taper": 1.0}, {"wound_share": 1.0}):
        flat = segment_lengths_m(SC.with_values(twin=flat_twin))
        np.testing.assert_allclose(flat, SC.tether.length_m / tw.segments, rtol=1e-12)


def test_wound_chords_hold_nearly_a_cords_friction():
    """The short capsules' polygon holds within 2 % of a cord of the same thickness."""
    from tetherperch.physics.tether import polygon_friction_coefficient

    t, rb = SC.tether, SC.branch.radius_m
    cord = t.friction_coefficient * rb / (rb + t.radius_m)
    short = polygon_friction_coefficient(
        t.friction_coefficient, rb, t.radius_m, segment_lengths_m(SC)[-1]
    )
    assert cord * 0.98 < short < cord


def test_spare_wrap_is_what_may_slide_before_the_capstan_fails():
    from tetherperch.kit.design import design_summary

    need = design_summary(SC).wraps_to_hold
    assert rope.spare_wrap_m(SC, need) == pytest.approx(0.0, abs=1e-12)
    assert rope.spare_wrap_m(SC, need + 1.0) == pytest.approx(2.0 * math.pi * RC)
