"""R1 and R2 (paper §III-B), term by term against values worked out by hand."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tetherperch.config import Scenario
from tetherperch.flip import rewards
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.env import FlipCore


def a(*x: float) -> np.ndarray:
    return np.array(x, dtype=float)


def test_imitation_term_by_hand() -> None:
    # I = 3e5 (0.1 - min(|da|, 0.1))^4
    got = rewards.imitation_term(a(1.0, 1.05, 1.0, 1.0, 2.0), a(1.0, 1.0, 1.09, 1.1, 1.0))
    assert got == pytest.approx([3e5 * 0.1**4, 3e5 * 0.05**4, 3e5 * 0.01**4, 0.0, 0.0])
    assert got[0] == pytest.approx(30.0)  # the most R1 pays per step
    assert got[1] == pytest.approx(1.875)
    assert rewards.imitation_term(a(0.95), a(1.0)) == pytest.approx(1.875)  # |.|: symmetric


def test_time_decay_by_hand() -> None:
    # M(t) = (t_max - t) / (t_max - t_I) with t_max = 10, t_I = 2
    assert rewards.time_decay(a(2.0, 6.0, 10.0, 8.0), 10.0, 2.0) == pytest.approx(
        [1.0, 0.5, 0.0, 0.25]
    )


def test_r1_switches_at_t_i() -> None:
    roll, ref = a(1.0, 1.0, 1.0), a(1.0, 1.0, 1.0)
    got = rewards.r1(roll, ref, a(1.0, 2.0, 6.0), 10.0, 2.0)
    assert got == pytest.approx([30.0, 30.0, 15.0])  # t <= t_I: I; after: I M(t)


def test_r2_far_case_by_hand() -> None:
    # d_target / d_drone > 1: R_L + (dX_target - 0.005) / l_r * 50, dX = previous - new.
    got = rewards.r2(
        r_last=a(1.0, 1.0, 0.0),
        d_target_prev_m=a(1.0, 1.0, 1.0),
        d_target_m=a(0.99, 0.997, 1.01),
        d_branch_prev_m=a(0.8, 0.8, 0.8),
        d_branch_m=a(0.8, 0.8, 0.8),
        rope_length_m=1.6,
        drone_size_m=0.45,
    )
    assert got == pytest.approx([1.0 + 0.005 / 1.6 * 50, 1.0 - 0.002 / 1.6 * 50, -0.015 / 1.6 * 50])
    assert got[0] == pytest.approx(1.15625)


def test_r2_near_case_by_hand() -> None:
    # d_target / d_drone <= 1: R_L + dX_branch / d_drone * 100, dX = new - previous.
    got = rewards.r2(
        r_last=a(2.0, 2.0, 2.0),
        d_target_prev_m=a(0.3, 0.3, 0.5),
        d_target_m=a(0.3, 0.3, 0.45),
        d_branch_prev_m=a(0.70, 0.70, 0.70),
        d_branch_m=a(0.71, 0.69, 0.72),
        rope_length_m=1.6,
        drone_size_m=0.45,
    )
    assert got == pytest.approx(
        [2.0 + 0.01 / 0.45 * 100, 2.0 - 0.01 / 0.45 * 100, 2.0 + 0.02 / 0.45 * 100]
    )  # d/d_drone = 1 is the near case


def test_r2_near_case_is_latched() -> None:
    # Once the near case was taken, a step back beyond d_drone stays in the near case.
    kw = dict(
        r_last=a(2.0, 2.0),
        d_target_prev_m=a(0.44, 0.44),
        d_target_m=a(0.46, 0.46),
        d_branch_prev_m=a(0.70, 0.70),
        d_branch_m=a(0.69, 0.69),
        rope_length_m=1.6,
        drone_size_m=0.45,
    )
    got = rewards.r2(**kw, near_reached=np.array([True, False]))
    far = 2.0 + (-0.02 - 0.005) / 1.6 * 50
    assert got == pytest.approx([2.0 - 0.01 / 0.45 * 100, far])
    assert rewards.r2(**kw) == pytest.approx([far, far])  # no latch given: printed condition
    assert rewards.near_case(
        a(0.46, 0.45, 0.46), 0.45, np.array([True, False, False])
    ).tolist() == [
        True,
        True,
        False,
    ]


def _bob(cycles: int, latch: bool) -> np.ndarray:
    """R2 along a path that bobs across d_target = d_drone (branch at 0, final point below)."""
    target, d_drone, l_r = np.array([0.0, -0.8]), 0.45, 1.6
    inside, outside = np.array([-0.3, -0.5]), np.array([-0.3, -0.46])  # 0.424 m / 0.453 m
    path = [np.array([-0.8, 0.0]), outside] + [inside, outside] * cycles
    level, reached, levels = np.zeros(1), np.zeros(1, dtype=bool), []
    for p0, p1 in itertools.pairwise(path):
        d_t0, d_t1 = np.linalg.norm(p0 - target), np.linalg.norm(p1 - target)
        d_b0, d_b1 = np.linalg.norm(p0), np.linalg.norm(p1)
        level = rewards.r2(
            level, a(d_t0), a(d_t1), a(d_b0), a(d_b1), l_r, d_drone, reached if latch else None
        )
        reached = rewards.near_case(a(d_t1), d_drone, reached)
        levels.append(level[0])
    return np.array(levels)


def test_bobbing_across_the_boundary_gains_nothing() -> None:
    # docs/learning.md: read per step, each in-and-out cycle raises the R2 level (a pump);
    # latched, the near case telescopes and a closed cycle returns R2 to where it was.
    pumped = _bob(50, latch=False)
    assert pumped[-1] - pumped[1] > 300.0  # > 6 per cycle without the latch
    latched = _bob(50, latch=True)
    assert latched[3::2] == pytest.approx(np.full(50 - 1, latched[1]), abs=1e-9)
    assert latched.max() - latched[1] < 8.0  # bounded: one entry's worth


def test_total_is_the_weighted_sum() -> None:
    w = np.array([[1.0, 0.0], [0.2, 0.8], [0.0, 1.0]])
    assert rewards.total_reward(a(30, 30, 30), a(5, 5, 5), w) == pytest.approx([30, 10, 5])


def test_baseline_scores_the_r1_maximum_until_it_disarms(paper: Scenario) -> None:
    core = FlipCore(paper, 8)
    obs = core.reset(seeds=list(range(8)))
    ctrl = BaselineController.from_scenario(paper)
    ctrl.reset(8)
    for _ in range(40):  # 0.8 s, before the disarm
        obs, _, _, _, info = core.step(ctrl(obs))
        assert info["r1"] == pytest.approx(np.full(8, 30.0), abs=1e-9)


def test_env_r2_is_the_running_sum_of_the_printed_increments(paper: Scenario) -> None:
    core = FlipCore(paper, 1)
    core.reset(seeds=[3])
    target = core.target[0].copy()
    pos = [core.state.pos_m[0].copy()]
    got = []
    ctrl = BaselineController.from_scenario(paper)
    ctrl.reset(1)
    obs = core.observe()
    for _ in range(120):
        obs, _, _, _, info = core.step(ctrl(obs))
        pos.append(core.state.pos_m[0].copy())
        got.append(info["r2"][0])
    r_last, expected, near = 0.0, [], False
    l_r, d_drone = paper.tether.length_m, paper.drone.diagonal_m
    for p0, p1 in itertools.pairwise(pos):
        d0, d1 = np.linalg.norm(p0 - target), np.linalg.norm(p1 - target)
        near = near or d1 / d_drone <= 1.0  # latched (rewards.near_case)
        if not near:
            r_last += ((d0 - d1) - 0.005) / l_r * 50.0
        else:
            r_last += (np.linalg.norm(p1) - np.linalg.norm(p0)) / d_drone * 100.0
        expected.append(r_last)
    assert got == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert min(np.linalg.norm(np.array(pos) - target, axis=1)) < d_drone  # both cases seen
    assert core.r2_near[0]  # latched for the rest of the episode
    core.reset()
    assert not core.r2_near[0]  # a new episode starts in the far case
    assert math.isfinite(got[-1])
