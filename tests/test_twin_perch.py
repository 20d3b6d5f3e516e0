"""The perch phases in the twin: wrapped start, flip, disarm, hang (twin/perch.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from tetherperch.config import load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.twin.outcome import Outcome
from tetherperch.twin.perch import (
    PERCH_OUTCOMES,
    perch_batch,
    perch_run,
    wrapped_rope_nodes,
)
from tetherperch.twin.recorder import Phase

SC = load_scenario("paper")


def test_wrapped_start_is_a_chain_of_segments_on_the_branch() -> None:
    from tetherperch.twin.model import segment_lengths_m

    nodes, phi = wrapped_rope_nodes(SC)
    lengths = segment_lengths_m(SC)
    n = SC.twin.segments
    assert nodes.shape == (n + 1, 3)
    np.testing.assert_allclose(np.linalg.norm(np.diff(nodes, axis=0), axis=1), lengths, rtol=1e-9)
    # node 0: the tether point of the drone at the flip start (-L_free, level), to within
    # a capsule (the level run ends at the branch's bottom in whole capsules)
    free = SC.flip.start_distance_fraction * SC.tether.length_m
    assert nodes[0, 1] == pytest.approx(-free, abs=lengths.max())
    # no capsule's middle (its point nearest the axis) inside the rope's contact radius
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    rc = SC.branch.radius_m + SC.tether.radius_m
    assert np.hypot(mid[:, 1], mid[:, 2]).min() > rc
    # wound at least 3 pi / 2 from the bottom, its end in the lower quarter on the -y side
    # (pi to 3 pi / 2 from +y): what is left, the weight last, is the helix's or hangs below
    assert phi >= 1.5 * math.pi
    end = (phi - 0.5 * math.pi) % (2.0 * math.pi)
    assert math.pi - 1e-9 <= end < 1.5 * math.pi
    assert nodes[-1, 2] < 0.0 and nodes[-1, 1] < 0.0


def test_too_short_a_tether_for_the_wrapped_start_is_refused() -> None:
    with pytest.raises(ValueError, match=r"tether\.length_m"):
        wrapped_rope_nodes(SC.with_values(tether={"length_m": 0.9}, branch={"radius_m": 0.1}))


def test_baseline_flip_perches_on_the_paper_preset() -> None:
    """The rope winds what the flip start leaves of it, within a quarter turn (the end in the
    lower -y quarter), far more than the capstan needs; the baseline flips, disarms and the
    perch holds (docs/twin.md); a 1.5 s hang (its second half is where slip counts)."""
    sc = SC.with_values(twin={"hang_s": 1.5})
    run = perch_run(sc, BaselineController.from_scenario(sc), seed=0)
    assert run.outcome is Outcome.PERCHED
    assert run.wrap_angle_rad == wrapped_rope_nodes(sc)[1]
    t = sc.tether
    rc = sc.branch.radius_m + t.radius_m
    left = t.length_m * (1.0 - sc.flip.start_distance_fraction)  # the rope beyond the bottom
    turns = run.wrap_angle_rad / (2 * math.pi)
    assert left / (2 * math.pi * rc) - 0.25 - 0.1 < turns <= left / (2 * math.pi * rc)
    assert turns > 2.5  # exp(0.3 x 2 pi x 2.5) = 111x the weight side's pull
    assert 1.0 < run.disarm_time_s < 3.0
    assert run.max_penetration_m < 0.0  # never inside the branch
    s = run.series
    # hangs upside down under the branch, thrust off; the phases in flight order
    assert abs(s.roll_rad[-1] - math.pi) < SC.flip.success_roll_tolerance_rad
    assert s.pos_m[-1, 2] < -0.5 * SC.tether.length_m
    assert s.thrust_n[-1] == 0.0 and run.energy_j > 0.0
    assert list(dict.fromkeys(s.phase)) == [Phase.TO_FLIP, Phase.FLIP, Phase.HANG]
    assert run.t_s[s.phase == Phase.FLIP][0] == pytest.approx(0.0)
    assert run.sim_s == pytest.approx(0.5 + run.disarm_time_s + 1.5, abs=0.03)


def test_a_controller_that_never_rolls_never_disarms() -> None:
    sc = SC.with_values(flip={"t_max_s": 1.0, "t_i_s": 0.5})
    run = perch_run(sc, lambda obs: np.zeros((1, 1)), seed=1)
    assert run.outcome == "no_disarm" and run.outcome in PERCH_OUTCOMES
    assert math.isnan(run.disarm_time_s)
    flip = run.series.phase == Phase.FLIP
    assert np.all(run.series.roll_setpoint_rad[flip] == 0.0)
    assert flip.sum() == round(sc.flip.t_max_s * sc.flip.control_rate_hz)


def test_a_wrap_that_holds_too_little_is_reported_as_slip() -> None:
    """mu = 0.1: 2.7 turns hold exp(0.1 x 17) = 5.5x the weight side, less than the
    inverted drone pulls at the bottom of its swing: the weight is pulled up round the
    branch during the flip."""
    sc = SC.with_values(tether={"friction_coefficient": 0.1})
    run = perch_run(sc, BaselineController.from_scenario(sc), seed=0)
    assert run.outcome is Outcome.SLIP
    assert math.isnan(run.disarm_time_s)
    z = run.series.weight_pos_m[run.series.phase == Phase.FLIP, 2]
    assert z[-1] - z.min() > 0.5 * sc.twin.slip_tolerance_m


def test_batches_in_two_processes_equal_one_process() -> None:
    """Seeded runs are the same in a worker process as in this one."""
    sc = SC.with_values(twin={"hang_s": 0.5})
    keys = ("seed", "outcome", "disarm_time_s", "energy_j", "sim_s")
    one = perch_batch(sc, [0, 1], jobs=1)
    two = perch_batch(sc, [0, 1], jobs=2)
    assert [r["seed"] for r in two] == [0, 1]
    for a, b in zip(one, two, strict=True):
        assert {k: a[k] for k in keys} == pytest.approx({k: b[k] for k in keys}, nan_ok=True)
        assert a["outcome"] in PERCH_OUTCOMES
