"""flip.strikes: the strike check flies each episode only until it disarms or ends, and
counts what a whole evaluation counts (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.dynamics import FlipParams
from tetherperch.flip.evaluate import evaluate_controller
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
