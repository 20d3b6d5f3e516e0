"""flip.strikes: the strike check flies each episode only until it disarms or ends, and
counts what a whole evaluation counts; an evaluation calls its controller only while a flip
of the batch is armed and running (issue 19). Both rest on a disarmed drone's action being
ignored, which the first test asserts."""

from __future__ import annotations

import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.dynamics import FlipParams
from tetherperch.flip.env import FlipCore
from tetherperch.flip.evaluate import evaluate_controller, run_episodes
from tetherperch.flip.strikes import count_propeller_strikes

EPISODES = 600


class Perturbed:
    """The baseline plus a fixed function of the observation: some episodes disarm, some
    strike a propeller, some fly armed to t_max (all three ways an episode ends)."""

    def __init__(self, sc, amplitude: float) -> None:
        self.base = BaselineController.from_scenario(sc)
        self.w = np.random.default_rng(0).normal(size=(6, 5, 1))[3]
        self.amplitude = amplitude

    def reset(self, n: int) -> None:
        if hasattr(self.base, "reset"):
            self.base.reset(n)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.base(obs) + self.amplitude * np.tanh(obs @ self.w), -1.0, 1.0)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.mark.parametrize(
    ("amplitude", "randomize"),
    [(0.0, False), (0.0, True), (0.4, True), (1.0, True)],  # all disarm; some; mixed; most strike
)
def test_the_count_is_a_whole_evaluations(paper, amplitude, randomize) -> None:
    ctrl = Perturbed(paper, amplitude)
    whole = evaluate_controller(paper, ctrl, EPISODES, 300_000, record=None, randomize=randomize)
    got = count_propeller_strikes(paper, Perturbed(paper, amplitude), EPISODES, 300_000, randomize)
    assert got.strikes == whole.failures["propeller_tether"]
    assert got.episodes == EPISODES
    n_steps = FlipParams.from_scenario(paper).n_steps
    if whole.success_rate == 1.0:  # every episode disarmed: the hang to t_max is not flown
        assert got.control_steps < n_steps / 2
    assert got.control_steps <= n_steps


@pytest.mark.parametrize("amplitude", [0.0, 0.4, 1.0])
def test_chunks_give_one_batchs_count_and_a_check_stops_after_a_struck_chunk(
    paper, amplitude, monkeypatch
) -> None:
    from tetherperch.flip import strikes

    whole = count_propeller_strikes(paper, Perturbed(paper, amplitude), EPISODES, 300_000)
    monkeypatch.setattr(strikes, "CHUNK", 100)
    got = count_propeller_strikes(paper, Perturbed(paper, amplitude), EPISODES, 300_000)
    assert (got.episodes, got.strikes) == (EPISODES, whole.strikes)
    stop = count_propeller_strikes(
        paper, Perturbed(paper, amplitude), EPISODES, 300_000, stop_at_strike=True
    )
    if whole.strikes == 0:  # nothing to stop at: every chunk flies
        assert (stop.episodes, stop.strikes) == (EPISODES, 0)
    else:  # the chunk of the first strike is the last flown
        assert stop.strikes >= 1 and stop.episodes % 100 == 0
        if stop.episodes > 100:  # the chunks before it saw none
            before = count_propeller_strikes(
                paper, Perturbed(paper, amplitude), stop.episodes - 100, 300_000
            )
            assert before.strikes == 0
    if amplitude == 1.0:  # most flips strike: the first chunk ends the check
        assert stop.episodes == 100


def test_the_mixed_case_is_mixed(paper) -> None:
    """The perturbed controller at 0.4 strikes in some randomised episodes, disarms in some,
    flies armed to t_max in others: the test above covers each ending."""
    ev = evaluate_controller(paper, Perturbed(paper, 0.4), EPISODES, 300_000, None, True)
    strikes = ev.failures["propeller_tether"]
    assert 0 < strikes < EPISODES and 0 < ev.success_rate < 1
    assert strikes + ev.success_rate * EPISODES < EPISODES  # the rest time out armed


def test_no_episodes_is_refused(paper) -> None:
    with pytest.raises(ValueError, match="episodes = 0: expected >= 1"):
        count_propeller_strikes(paper, Perturbed(paper, 0.0), 0)


def test_a_disarmed_drone_ignores_its_action(paper) -> None:
    """Two batches of the same flips, one given random actions wherever the drone has
    disarmed: every output of every step is the same bits."""
    keys = [int(k) for k in 300_000 + np.arange(200)]
    a, b = FlipCore(paper, 200, True), FlipCore(paper, 200, True)
    obs, obs_b = a.reset(seeds=keys), b.reset(seeds=keys)
    ctrl, junk = Perturbed(paper, 0.0), np.random.default_rng(1)
    ctrl.reset(200)
    disarmed = np.zeros(200, dtype=bool)
    for _ in range(FlipParams.from_scenario(paper).n_steps):
        act = ctrl(obs)
        other = np.where(disarmed[:, None], junk.uniform(-1, 1, act.shape), act)
        obs, *out_a, info_a = a.step(act)
        obs_b, *out_b, info_b = b.step(other)
        assert np.array_equal(obs, obs_b)
        assert all(np.array_equal(x, y) for x, y in zip(out_a, out_b, strict=True))
        assert all(np.array_equal(info_a[k], info_b[k], equal_nan=True) for k in info_a)
        disarmed = info_a["disarmed"]
    assert 0 < disarmed.mean() < 1  # both cases were flown: disarmed and not


class Counted(Perturbed):
    calls = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        return super().__call__(obs)


@pytest.mark.parametrize(
    ("amplitude", "randomize", "all_disarm"), [(0.0, False, True), (0.4, True, False)]
)
def test_the_controller_flies_only_while_a_flip_is_armed(
    paper, amplitude, randomize, all_disarm
) -> None:
    ctrl = Counted(paper, amplitude)
    batch = run_episodes(paper, ctrl, 300_000 + np.arange(EPISODES), None, randomize)
    n_steps = FlipParams.from_scenario(paper).n_steps
    assert bool(batch.success.all()) is all_disarm  # the case the row is for
    if all_disarm:  # all disarm by about 1.3 s: the hang to 10 s needs no controller
        assert ctrl.calls < n_steps / 2
        assert np.all(batch.length_s == batch.length_s.max())  # yet every hang was flown
    else:  # some fly armed to t_max (the mixed case above): called every step
        assert ctrl.calls == n_steps


class _Stateless:
    """The shipped policy plus a fixed function of the observation: no state, no reset, so
    its chunks may fly at once (count_propeller_strikes(spread=True)); at amplitude 1 about
    1 flip in 36 strikes."""

    def __init__(self, amplitude: float) -> None:
        from tetherperch.learn.policy import PolicyController, shipped_policy_path

        self.policy = PolicyController.load(shipped_policy_path())
        self.amplitude = amplitude

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.policy(obs) + self.amplitude * np.sin(40 * obs[:, :1]), -1.0, 1.0)


def test_chunks_flown_at_once_count_as_chunks_flown_in_turn(paper, monkeypatch) -> None:
    """spread=True: rounds of as many chunks as cores (three here, over 7 chunks), the count
    and the episodes flown as in turn, a struck chunk still the last one counted."""
    from tetherperch import jit
    from tetherperch.flip import strikes

    monkeypatch.setattr(strikes, "CHUNK", 100)
    monkeypatch.setattr(jit, "cores", lambda: 3)
    struck = 0
    for amplitude in (0.0, 1.0):
        ctrl = _Stateless(amplitude)
        for stop in (False, True):
            turn = count_propeller_strikes(paper, ctrl, 650, 300_000, True, stop)
            once = count_propeller_strikes(paper, ctrl, 650, 300_000, True, stop, spread=True)
            assert once == turn
            struck += turn.strikes
    assert struck > 0  # the struck case was flown


class _WithReset(_Stateless):
    """The same controller declaring state: its batch is never narrowed."""

    def reset(self, n: int) -> None:
        pass


def test_a_stateless_controllers_flights_go_on_without_the_finished_ones(
    paper, monkeypatch
) -> None:
    """fly_while_armed narrows the batch to its live flips (FlipCore.keep_rows) for a
    controller without state: every flip ends as in the whole batch, at the same steps."""
    from tetherperch.flip.strikes import fly_while_armed

    kept, keep = [], FlipCore.keep_rows
    monkeypatch.setattr(FlipCore, "keep_rows", lambda self, r: kept.append(r.size) or keep(self, r))
    keys = 300_000 + np.arange(400)
    for amplitude in (0.0, 1.0):  # all disarm but stragglers; some strike
        kept.clear()
        narrowed = fly_while_armed(paper, _Stateless(amplitude), keys, True)
        assert kept and kept[0] <= 200 and kept == sorted(kept, reverse=True)
        whole = fly_while_armed(paper, _WithReset(amplitude), keys, True)
        assert np.array_equal(narrowed.disarmed, whole.disarmed)
        assert np.array_equal(narrowed.failure, whole.failure)
        assert narrowed.control_steps == whole.control_steps
    assert whole.failure.any() and whole.disarmed.any()


def test_kept_rows_step_as_they_did_in_the_whole_core(paper) -> None:
    keys = [int(k) for k in 300_000 + np.arange(50)]
    a, b = FlipCore(paper, 50, True), FlipCore(paper, 50, True)
    obs_a, _ = a.reset(seeds=keys), b.reset(seeds=keys)
    act = np.random.default_rng(3).uniform(-1, 1, (30, 50))
    for t in range(10):
        obs_a, *_ = a.step(act[t])
        b.step(act[t])
    rows = np.array([1, 7, 8, 30, 49])
    b.keep_rows(rows)
    for t in range(10, 30):
        obs_a, ra, *_ = a.step(act[t])
        obs_b, rb, *_ = b.step(act[t][rows])
        assert np.array_equal(obs_a[rows], obs_b) and np.array_equal(ra[rows], rb)
    with pytest.raises(ValueError, match="rows: expected 1 to 5 indices"):
        b.keep_rows(np.array([5]))
