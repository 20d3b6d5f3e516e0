"""Count a controller's propeller strikes over many flips, flying each only while armed.

A propeller strike (``propeller_tether``, the tether line across a rotor disc) is checked
only while the motors run: once an episode disarms, its geometry checks stop (a touch of a
stopped rotor harms nothing; ``flip.kernel.env_step``), so no strike can follow a disarm.
The count therefore needs each episode only up to its disarm or its end, not the hang to
t_max that the return and the success need: the same number as
``evaluate_controller(...).failures["propeller_tether"]`` on the same seeds, in a fraction
of the steps (``tests/test_flip_strikes.py``). Training's strike check of every would-be
best (issue 19, ``learn.callbacks.EvalCallback``) flies this.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.controllers import Controller
from tetherperch.flip.env import FlipCore

__all__ = ["StrikeCount", "count_propeller_strikes"]

PROPELLER = FAILURE_CAUSES.index("propeller_tether")


@dataclass(frozen=True)
class StrikeCount:
    """Propeller strikes among ``episodes`` flips, and how many control steps were flown."""

    episodes: int
    strikes: int
    control_steps: int  # of the batch, until every episode had disarmed or ended


def count_propeller_strikes(
    sc: Scenario, controller: Controller, episodes: int, seed: int = 0, randomize: bool = True
) -> StrikeCount:
    """Fly episodes ``seed .. seed + episodes - 1`` together until each has disarmed or
    ended, and count those that ended on a propeller strike.

    Args:
        sc: the Scenario.
        controller: obs (N, 5) -> action (N, 1), with an optional ``reset(n_envs)``.
        episodes: batch size (>= 1).
        seed: seed of the first episode.
        randomize: under the training randomisation (``sc.learn``), as the check is flown.
    """
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: expected >= 1")
    core = FlipCore(sc, episodes, randomize)
    obs = core.reset(seeds=[int(k) for k in seed + np.arange(episodes)])
    if hasattr(controller, "reset"):
        controller.reset(episodes)
    ended = np.zeros(episodes, dtype=bool)
    struck = np.zeros(episodes, dtype=bool)
    steps = 0
    while steps < core.params.n_steps:
        obs, _, term, trunc, info = core.step(controller(obs))
        steps += 1
        struck |= ~ended & term & (info["failure"] == PROPELLER)
        ended |= term | trunc
        if np.all(ended | info["disarmed"]):  # a disarmed episode can strike no more
            break
    return StrikeCount(episodes=episodes, strikes=int(struck.sum()), control_steps=steps)
