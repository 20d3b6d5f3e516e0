"""Domain randomisation in the batched core: draws within their ranges, dropouts within their
budget and burst length (the position of a dropped frame predicted or held), batches replay
single envs, nominal unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from tetherperch.config import Scenario, load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.env import FlipCore


def test_draws_stay_in_their_ranges(paper: Scenario) -> None:
    lc = paper.learn
    core = FlipCore(paper, 2000, randomize=True)
    core.reset(seeds=list(range(2000)))
    d = core.domain
    assert np.all(np.abs(d.free_length_scale - 1.0) <= lc.free_length_spread)
    assert np.all(np.abs(d.thrust_scale - 1.0) <= lc.thrust_spread)
    m = paper.drone.mass_kg
    assert np.all(np.abs(d.mass_kg / m - 1.0) <= lc.mass_spread)
    assert np.all((d.position_noise_std_m >= 0) & (d.position_noise_std_m <= 0.02))
    assert np.all((d.attitude_lag_s >= 0.02) & (d.attitude_lag_s <= 0.10))
    # the draws cover their ranges (not stuck at nominal)
    assert d.free_length_scale.min() < 0.82 and d.free_length_scale.max() > 1.18
    assert d.thrust_scale.std() > 0.1
    # the start point and the thrust follow the draws
    p = core.params
    assert np.allclose(core.state.thrust_n, p.thrust_n * d.thrust_scale)
    assert np.allclose(-core.state.pos_m[:, 0], p.start_distance_m * d.free_length_scale, atol=0.1)


@pytest.mark.parametrize("position", ["predicted", "held"])
def test_dropouts_within_budget_and_bursts(position: str) -> None:
    """Dropouts keep their budget and bursts; a dropped frame's position is the last one
    carried on by the observed velocity over the control step, or that position repeated."""
    sc = load_scenario("paper", sets=[f"learn.dropout_position={position}"])
    n, dt = 400, 1.0 / sc.flip.control_rate_hz
    core = FlipCore(sc, n, randomize=True)
    obs0 = core.reset(seeds=list(range(n)))
    burst = core.domain.dropout_max_burst_steps
    assert burst == 15  # 0.3 s at 50 Hz
    run = np.zeros(n, dtype=int)
    longest = np.zeros(n, dtype=int)
    gaps, flying, checked = [], np.ones(n, dtype=bool), 0
    base = BaselineController.from_scenario(sc)  # flights that last: disarm, then hang
    base.reset(n)
    prev = obs0
    for _ in range(core.params.n_steps):
        obs, _, term, trunc, _ = core.step(base(prev))
        run = np.where(core.dropped, run + 1, 0)
        longest = np.maximum(longest, run)
        d = core.dropped & flying  # an ended flight's position may leave the bounds: clipped
        want = prev[d, :2] + (obs[d, 3:5] * dt if position == "predicted" else 0.0)
        gaps.append(np.abs(obs[d, :2] - want).max(initial=0.0))
        checked += int(d.sum())
        flying &= ~(term | trunc)
        prev = obs
    share = core.dropped_frames / core.params.n_steps
    assert np.all(share <= sc.learn.dropout_max_fraction + 1e-12)
    assert np.all(core.dropped_frames <= core.domain.dropout_budget_steps)
    assert longest.max() <= burst and longest.max() > 1
    assert share.mean() > 0.02  # dropouts happen
    assert checked > 5000
    if position == "held":
        assert max(gaps) == 0.0  # the same float32 numbers
    else:
        assert max(gaps) < 2e-6  # float32 rounding of the position and the velocity


def test_a_second_look_at_a_dropped_frame_sees_the_same_position(paper: Scenario) -> None:
    """observe() in mid-episode changes nothing: the prediction starts from the last step's
    observation, not from the last call's."""
    a, b = FlipCore(paper, 300, randomize=True), FlipCore(paper, 300, randomize=True)
    a.reset(seeds=list(range(300)))
    b.reset(seeds=list(range(300)))
    seen = 0
    for _ in range(150):
        obs_a, *_ = a.step(np.zeros(300))
        obs_b, *_ = b.step(np.zeros(300))
        assert np.array_equal(b.observe(), obs_b) and np.array_equal(b.observe(), obs_b)
        assert np.array_equal(obs_a, obs_b)
        seen += int(b.dropped.sum())
    assert seen > 100  # dropped frames were looked at twice


def test_batch_replays_single_envs_under_randomisation(paper: Scenario) -> None:
    batch = FlipCore(paper, 3, randomize=True)
    singles = [FlipCore(paper, 1, randomize=True) for _ in range(3)]
    ob = batch.reset(seeds=[7, 8, 9])
    os_ = [s.reset(seeds=[7 + i]) for i, s in enumerate(singles)]
    assert np.array_equal(ob, np.concatenate(os_))
    acts = np.random.default_rng(0).uniform(-1, 1, (60, 3))
    for a in acts:
        ob, rb, *_ = batch.step(a)
        outs = [s.step(a[i : i + 1]) for i, s in enumerate(singles)]
        assert np.array_equal(ob, np.concatenate([o[0] for o in outs]))
        assert np.array_equal(rb, np.concatenate([o[1] for o in outs]))


def test_nominal_core_is_not_randomised(paper: Scenario) -> None:
    core = FlipCore(paper, 50)
    core.reset(seeds=list(range(50)))
    d = core.domain
    assert np.all(d.free_length_scale == 1) and np.all(d.thrust_scale == 1)
    assert np.all(d.mass_kg == paper.drone.mass_kg)
    for _ in range(100):
        core.step(np.zeros(50))
    assert not core.dropped.any() and core.dropped_frames.sum() == 0
