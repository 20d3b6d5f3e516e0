"""The perch phases in the twin: wrapped start, flip, disarm, hang (twin/perch.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from tetherperch.config import load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.twin.perch import (
    PERCH_OUTCOMES,
    perch_batch,
    perch_run,
    wrapped_rope_nodes,
)

SC = load_scenario("paper")


def test_wrapped_start_is_a_chain_of_segments_on_the_branch() -> None:
    nodes, phi = wrapped_rope_nodes(SC)
    n, seg = SC.twin.segments, SC.tether.length_m / SC.twin.segments
    assert nodes.shape == (n + 1, 3)
    np.testing.assert_allclose(np.linalg.norm(np.diff(nodes, axis=0), axis=1), seg, rtol=1e-12)
    # node 0: the tether point of the drone at the flip start (-L_free, level)
    assert nodes[0, 1] == pytest.approx(-SC.flip.start_distance_fraction * SC.tether.length_m)
    # no capsule's middle (its point nearest the axis) inside the rope's contact radius
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    rc = SC.branch.radius_m + SC.tether.radius_m
    assert np.hypot(mid[:, 1], mid[:, 2]).min() > rc
    # wound to the -y side (3 pi / 2 from the bottom) plus whole turns, to within one
    # chord of the helix; the weight hangs straight down from there, clear of the branch
    first = round(SC.flip.start_distance_fraction * n) + 1  # first node on the helix
    chord = 2.0 * math.asin(0.5 * seg / np.hypot(*nodes[first, 1:]))
    turns = (phi - 1.5 * math.pi) / (2.0 * math.pi)
    assert turns >= 1.0
    assert 0.0 <= (round(turns) - turns) * 2.0 * math.pi < chord
    assert nodes[-1, 2] < nodes[-2, 2] < 0.0
    np.testing.assert_allclose(nodes[-1, :2], nodes[-2, :2], atol=1e-6)
    weight_gap = np.hypot(*nodes[-1, 1:]) - SC.branch.radius_m - SC.tether.weight_radius_m
    assert weight_gap > 0.0


def test_too_short_a_tether_for_the_wrapped_start_is_refused() -> None:
    with pytest.raises(ValueError, match=r"tether\.length_m"):
        wrapped_rope_nodes(SC.with_values(tether={"length_m": 0.9}, branch={"radius_m": 0.1}))


def test_baseline_flip_perches_on_the_paper_preset() -> None:
    """The N = 40 chain winds 2.75 turns (exp(0.3 x 17.3) = 180x the weight side), the
    baseline flips, disarms and the perch holds (docs/twin.md); a 1.5 s hang (its second
    half is where slip counts)."""
    sc = SC.with_values(twin={"hang_s": 1.5})
    run = perch_run(sc, BaselineController.from_scenario(sc), seed=0)
    assert run.outcome == "perched"
    assert run.wrap_angle_rad == pytest.approx(5.5 * math.pi, abs=0.05)
    assert 1.0 < run.disarm_time_s < 3.0
    assert run.max_penetration_m < 0.0  # never inside the branch
    # hangs upside down under the branch, thrust off
    assert abs(run.roll_rad[-1] - math.pi) < SC.flip.success_roll_tolerance_rad
    assert run.pos_m[-1, 2] < -0.5 * SC.tether.length_m
    assert run.thrust_n[-1] == 0.0 and run.energy_j > 0.0


def test_a_controller_that_never_rolls_never_disarms() -> None:
    sc = SC.with_values(flip={"t_max_s": 1.0, "t_i_s": 0.5})
    run = perch_run(sc, lambda obs: np.zeros((1, 1)), seed=1)
    assert run.outcome == "no_disarm" and run.outcome in PERCH_OUTCOMES
    assert math.isnan(run.disarm_time_s)
    assert np.all(np.abs(run.roll_setpoint_rad) == 0.0)


def test_a_wrap_that_holds_too_little_is_reported_as_slip() -> None:
    """mu = 0.1: 2.75 turns hold exp(0.1 x 17.3) = 5.6x the weight side, less than the
    inverted drone pulls at the bottom of its swing: the weight is pulled up round the
    branch during the flip."""
    sc = SC.with_values(tether={"friction_coefficient": 0.1})
    run = perch_run(sc, BaselineController.from_scenario(sc), seed=0)
    assert run.outcome == "slip"
    assert math.isnan(run.disarm_time_s)
    assert run.weight_pos_m[-1, 2] - run.weight_pos_m[0, 2] > 0.5 * sc.twin.slip_tolerance_m


def test_batches_in_two_processes_equal_one_process() -> None:
    """Seeded runs are the same in a worker process as in this one (N = 20: fast)."""
    sc = SC.with_values(twin={"segments": 20})
    keys = ("seed", "outcome", "disarm_time_s", "energy_j", "simulated_s")
    one = perch_batch(sc, [0, 1], jobs=1)
    two = perch_batch(sc, [0, 1], jobs=2)
    assert [r["seed"] for r in two] == [0, 1]
    for a, b in zip(one, two, strict=True):
        assert {k: a[k] for k in keys} == pytest.approx({k: b[k] for k in keys}, nan_ok=True)
        assert a["outcome"] in PERCH_OUTCOMES
