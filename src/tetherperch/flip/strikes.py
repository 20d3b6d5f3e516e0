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

import functools
from dataclasses import dataclass

import numpy as np

from tetherperch import jit
from tetherperch.config import Scenario
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.controllers import Controller
from tetherperch.flip.env import FlipCore

__all__ = ["CHUNK", "ArmedFlights", "StrikeCount", "count_propeller_strikes", "fly_while_armed"]

PROPELLER = FAILURE_CAUSES.index("propeller_tether")
#: flips flown together: 30 000 take 2.0 s in chunks of 2500 or 5000 against 2.9 s in one
#: batch here (the shipped policy, randomised; BENCHMARKS.md), and a struck check stops sooner
CHUNK = 2500


@dataclass(frozen=True)
class StrikeCount:
    """Propeller strikes among ``episodes`` flips, and how many control steps were flown."""

    episodes: int
    strikes: int
    control_steps: int  # summed over the chunks, each until its episodes disarmed or ended


@dataclass(frozen=True)
class ArmedFlights:
    """How each flip of a batch ended while armed (:func:`fly_while_armed`)."""

    disarmed: np.ndarray  # (N,) bool: disarmed before any failure
    failure: np.ndarray  # (N,) int8: the failure that ended it while armed (FAILURE_CAUSES), 0 none
    control_steps: int  # of the batch, until every episode had disarmed or ended (or the cap)


def fly_while_armed(
    sc: Scenario,
    controller: Controller,
    keys: np.ndarray,
    randomize: bool = True,
    max_steps: int | None = None,
) -> ArmedFlights:
    """Fly one episode per seed in ``keys`` together until each has disarmed or ended.

    A controller with a ``live_actions(obs, live)`` method is asked only for the rows where
    ``live`` (not yet disarmed or ended); the others' actions are ignored by the kernel. One
    with neither that nor a ``reset`` (it keeps no state, ``PolicyController``) flies on
    with the live flips alone once at most half the batch is live (``FlipCore.keep_rows``:
    each flip's numbers are its own): a batch whose last flip flies armed to t_max no longer
    steps the others' hang with it.

    Args:
        sc: the Scenario.
        controller: obs (N, 5) -> action (N, 1), with an optional ``reset(n_envs)``.
        keys: the seed of each episode (N,), N >= 1.
        randomize: under the training randomisation (``sc.learn``).
        max_steps: stop after this many control steps (flips still armed then are neither
            disarmed nor failed); None: the episode's length.
    """
    n = len(keys)
    if n < 1:
        raise ValueError(f"episodes = {n}: expected >= 1")
    core = FlipCore(sc, n, randomize)
    obs = core.reset(seeds=[int(k) for k in keys])
    if hasattr(controller, "reset"):
        controller.reset(n)
    live_actions = getattr(controller, "live_actions", None)
    compact = live_actions is None and not hasattr(controller, "reset")
    rows = np.arange(n)  # the core's envs, as indices of the batch
    ended = np.zeros(n, dtype=bool)
    disarmed = np.zeros(n, dtype=bool)
    failure = np.zeros(n, dtype=np.int8)
    limit = core.params.n_steps if max_steps is None else min(max_steps, core.params.n_steps)
    steps = 0
    while steps < limit:
        live = ~(ended[rows] | disarmed[rows])
        if compact and 2 * np.count_nonzero(live) <= rows.size:
            core.keep_rows(np.flatnonzero(live))
            rows, obs, live = rows[live], obs[live], live[live]
        action = controller(obs) if live_actions is None else live_actions(obs, live)
        obs, _, term, trunc, info = core.step(action)
        steps += 1
        failed = live & term & (info["failure"] > 0)
        failure[rows[failed]] = info["failure"][failed]
        disarmed[rows[live & ~failed & info["disarmed"]]] = True
        ended[rows[term | trunc]] = True
        if np.all(ended | disarmed):  # a disarmed episode can fail no more while armed
            break
    return ArmedFlights(disarmed=disarmed, failure=failure, control_steps=steps)


def count_propeller_strikes(
    sc: Scenario,
    controller: Controller,
    episodes: int,
    seed: int = 0,
    randomize: bool = True,
    stop_at_strike: bool = False,
    spread: bool = False,
) -> StrikeCount:
    """Fly episodes ``seed .. seed + episodes - 1``, :data:`CHUNK` at a time, each until it
    disarms or ends, and count those that ended on a propeller strike.

    An episode's flight does not depend on the others flown with it (``flip.kernel``), so
    the chunks give one batch's count (``tests/test_flip_strikes.py``).

    Args:
        sc: the Scenario.
        controller: obs (N, 5) -> action (N, 1), with an optional ``reset(n_envs)``.
        episodes: how many (>= 1).
        seed: seed of the first episode.
        randomize: under the training randomisation (``sc.learn``), as the check is flown.
        stop_at_strike: fly no chunk after one with a strike (training's check, which one
            strike decides); the count's ``episodes`` are then those flown.
        spread: fly as many chunks at once as there are cores (``jit.on_cores``) when the
            controller keeps no state (no ``reset``): the same count, chunks flown past a
            struck one left out of it.
    """
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: expected >= 1")
    at_once = jit.cores() if spread and not hasattr(controller, "reset") else 1
    flown = strikes = steps = 0
    while flown < episodes and not (stop_at_strike and strikes):
        starts = range(flown, min(episodes, flown + at_once * CHUNK), CHUNK)
        chunks = jit.on_cores(
            [
                functools.partial(_chunk, sc, controller, seed, s, episodes, randomize)
                for s in starts
            ]
        )
        for n, struck, chunk_steps in chunks:
            if stop_at_strike and strikes:
                break  # flown beside a struck chunk: the serial check never flew it
            flown, strikes, steps = flown + n, strikes + struck, steps + chunk_steps
    return StrikeCount(episodes=flown, strikes=strikes, control_steps=steps)


def _chunk(
    sc: Scenario, controller: Controller, seed: int, start: int, episodes: int, randomize: bool
) -> tuple[int, int, int]:
    """The chunk of :func:`count_propeller_strikes` from episode ``start``: (flips, propeller
    strikes, control steps)."""
    n = min(CHUNK, episodes - start)
    f = fly_while_armed(sc, controller, seed + start + np.arange(n), randomize)
    return n, int(np.sum(f.failure == PROPELLER)), f.control_steps
