"""The paper's baseline: a constant roll rate over the whole flip, picked by hand (§III-B).

How the rate was picked (``sweep_roll_rate``; the full table is in docs/flip.md): on the
paper preset, sensor noise and start scatter on, 200 seeded episodes (seeds 0-199) per rate,
rates 1.0 to 3.0 rad/s, from the start the twin's approaches leave (the rope leaving the
branch clockwise from its bottom, 0.878 m long with 5 mm of slack, docs/flip.md). At
1.0-1.1 rad/s the swing overtakes the roll and the tether sweeps into a rotor disc
(``propeller_tether``); from 1.2 to 1.95 rad/s, and above 2.3 rad/s, nothing fails but the
drone reaches the bottom swinging too much to slow below the disarm speed near the final
point before t_max. From 2.0 to 2.3 rad/s at least 99 % of the episodes disarm; the
default 2.15 rad/s (``flip.baseline_roll_rate_rad_s``) is the middle of that band. The
baseline is open loop: it ignores the observation, so sensor noise does not change it; only
the start scatter does.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from tetherperch.config import ConfigError, Scenario
from tetherperch.flip.dynamics import FlipParams, next_setpoint, roll_response

__all__ = ["BaselineController", "baseline_rolls", "sweep_roll_rate"]


@dataclass
class BaselineController:
    """Constant roll rate until the set-point reaches pi, then hold (a controller).

    A controller is a callable ``obs (N, 5) -> action (N, 1)`` in [-1, 1]; it may have a
    ``reset(n_envs)`` that the evaluation calls at the start of a batch. This one keeps its
    own copy of each env's set-point, so it needs the batch to start together.

    Args:
        roll_rate_rad_s: the constant roll rate (scalar, or one per env).
        control_dt_s: control period.
        max_roll_step_rad: set-point change of action 1.0.
    """

    roll_rate_rad_s: float | np.ndarray
    control_dt_s: float
    max_roll_step_rad: float
    _setpoint: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    @classmethod
    def from_scenario(
        cls, sc: Scenario, roll_rate_rad_s: float | np.ndarray | None = None
    ) -> BaselineController:
        """The baseline of ``sc`` (rate ``flip.baseline_roll_rate_rad_s`` unless given).

        Raises:
            ConfigError: the rate needs set-point steps larger than action 1.0 gives.
        """
        rate = sc.flip.baseline_roll_rate_rad_s if roll_rate_rad_s is None else roll_rate_rad_s
        dt = 1.0 / sc.flip.control_rate_hz
        if np.max(rate) * dt > sc.flip.max_roll_step_rad:
            raise ConfigError(
                f"flip.baseline_roll_rate_rad_s = {float(np.max(rate))!r}: expected <= "
                f"flip.max_roll_step_rad x flip.control_rate_hz = "
                f"{sc.flip.max_roll_step_rad / dt:g} rad/s"
            )
        return cls(rate, dt, sc.flip.max_roll_step_rad)

    def reset(self, n_envs: int) -> None:
        """Start a batch of ``n_envs`` flips, upright (set-point 0)."""
        self._setpoint = np.zeros(n_envs)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action (N, 1): the set-point step that keeps the rate, stopping at pi."""
        n = obs.shape[0]
        if self._setpoint.shape != (n,):
            self.reset(n)
        step = np.minimum(
            np.asarray(self.roll_rate_rad_s) * self.control_dt_s, math.pi - self._setpoint
        )
        action = np.clip(step / self.max_roll_step_rad, -1.0, 1.0)
        self._setpoint = next_setpoint(self._setpoint, action * self.max_roll_step_rad)
        return action[:, None]


@functools.lru_cache(maxsize=32)
def _baseline_rolls(params: FlipParams, roll_rate_rad_s: float) -> np.ndarray:
    ctrl = BaselineController(roll_rate_rad_s, params.control_dt_s, params.max_roll_step_rad)
    ctrl.reset(1)
    setpoints = np.empty(params.n_steps)
    dummy = np.zeros((1, 5))
    for k in range(params.n_steps):
        ctrl(dummy)
        setpoints[k] = ctrl._setpoint[0]
    rolls = roll_response(params, setpoints)
    rolls.flags.writeable = False
    return rolls


def baseline_rolls(params: FlipParams, roll_rate_rad_s: float) -> np.ndarray:
    """s'_alpha of R1: the baseline's roll after each control step k+1 (n_steps,), read-only.

    The baseline run through the same attitude loop as the env, so an env driven by
    :class:`BaselineController` has exactly these rolls.
    """
    return _baseline_rolls(params, float(roll_rate_rad_s))


def sweep_roll_rate(
    sc: Scenario, rates_rad_s: np.ndarray, episodes: int = 200, seed: int = 0
) -> dict[float, float]:
    """Success rate of the baseline at each roll rate, same seeds for every rate.

    All rates run in one batch (``len(rates) * episodes`` envs).

    Returns:
        rate -> share of the ``episodes`` that succeeded.
    """
    from tetherperch.flip.evaluate import run_episodes

    rates = np.asarray(rates_rad_s, dtype=float)
    per_env = np.repeat(rates, episodes)
    keys = np.tile(seed + np.arange(episodes), len(rates))
    ctrl = BaselineController.from_scenario(sc, per_env)
    result = run_episodes(sc, ctrl, keys)
    ok = result.success.reshape(len(rates), episodes)
    return {float(r): float(s) for r, s in zip(rates, ok.mean(axis=1), strict=True)}
