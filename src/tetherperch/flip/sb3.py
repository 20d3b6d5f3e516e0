"""A stable-baselines3 VecEnv over the batched flip core (imports stable-baselines3 / torch).

SB3 conventions: same-step autoreset (the observation returned for a finished env is the
first of its next episode; the last one is in ``infos[i]["terminal_observation"]``),
``infos[i]["TimeLimit.truncated"]`` on time-outs, ``done = terminated or truncated``, seeds
from ``seed(s)`` (env i gets ``s + i``) used at the next ``reset()``. Env i therefore replays
``DummyVecEnv`` over the single env seeded the same way, step for step.

Reward weights change at run time from a callback: ``venv.env_method("set_reward_weights",
w1, w2)`` or ``venv.set_attr("reward_weights", (w1, w2))`` (``indices`` supported).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from tetherperch.config import Scenario, load_scenario
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.env import CRITIC_BOUND, CRITIC_NAMES, FlipCore, env_spaces, random_key

__all__ = ["FlipSB3VecEnv"]


class _SubEnv:
    """What ``get_attr``/``set_attr``/``env_method`` see as sub-env ``i`` of the batch."""

    render_mode = None

    def __init__(self, core: FlipCore, i: int) -> None:
        self._core, self._i = core, i

    @property
    def reward_weights(self) -> tuple[float, float]:
        w1, w2 = self._core.weights[self._i]
        return float(w1), float(w2)

    @reward_weights.setter
    def reward_weights(self, value: tuple[float, float]) -> None:
        self.set_reward_weights(*value)

    def set_reward_weights(self, w1: float, w2: float) -> None:
        self._core.set_reward_weights(w1, w2, [self._i])

    @property
    def scenario(self) -> Scenario:
        return self._core.scenario


class FlipSB3VecEnv(VecEnv):
    """N flips as one stable-baselines3 VecEnv, stepped in one compiled call.

    Args:
        num_envs: number of envs.
        scenario: the Scenario (default: the paper preset).
        seed: optional seed for the first reset (env i gets ``seed + i``).
        randomize: per-episode domain randomisation (``FlipCore``; ranges in ``learn``).
        critic_state: append ``FlipCore.critic_state()`` to each observation (5 + 13 values):
            for an actor that reads the first 5 only and a critic that reads all
            (``tetherperch.learn.critic``, ``learn.critic_state``).
    """

    def __init__(
        self,
        num_envs: int,
        scenario: Scenario | None = None,
        seed: int | None = None,
        randomize: bool = False,
        critic_state: bool = False,
    ) -> None:
        self.core = FlipCore(
            scenario if scenario is not None else load_scenario("paper"), num_envs, randomize
        )
        self._subs = [_SubEnv(self.core, i) for i in range(num_envs)]
        obs_space, act_space = env_spaces(self.core)
        self.critic_state = bool(critic_state)
        if self.critic_state:
            k = len(CRITIC_NAMES)
            obs_space = gym.spaces.Box(
                np.concatenate([obs_space.low, np.full(k, -CRITIC_BOUND, np.float32)]),
                np.concatenate([obs_space.high, np.full(k, CRITIC_BOUND, np.float32)]),
                dtype=np.float32,
            )
        super().__init__(num_envs, obs_space, act_space)
        self._actions: np.ndarray | None = None
        self.step_wall_s = 0.0  # wall time spent in step_wait (the env's share of a run)
        self._rng = np.random.default_rng()
        if seed is not None:
            self.seed(seed)

    def reset(self) -> np.ndarray:
        """Reset all envs; uses and clears the seeds set by ``seed()``."""
        seeds = [random_key(self._rng) if s is None else s for s in self._seeds]
        self.core.reset(seeds=seeds)
        obs = self._with_critic_state(self.core.observe())
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions (N, 1) for ``step_wait``."""
        self._actions = np.asarray(actions, dtype=float).reshape(self.num_envs)

    def step_wait(self):
        """Step all envs; finished ones are reset at once (SB3 same-step autoreset)."""
        t0 = time.perf_counter()
        try:
            return self._step()
        finally:
            self.step_wall_s += time.perf_counter() - t0

    def _step(self):
        obs, reward, term, trunc, info = self.core.step(self._actions)
        obs = self._with_critic_state(obs)
        done = term | trunc
        # one dict per env (SB3's interface), built from Python lists (tolist: no per-item
        # numpy scalars)
        columns = zip(
            info["r1"].tolist(),
            info["r2"].tolist(),
            [FAILURE_CAUSES[c] for c in info["failure"].tolist()],
            info["disarmed"].tolist(),
            info["tension_n"].tolist(),
            info["energy_j"].tolist(),
            info["step_energy_j"].tolist(),
            info["time_s"].tolist(),
            (trunc & ~term).tolist(),
            strict=True,
        )
        infos: list[dict[str, Any]] = [
            {
                "r1": r1,
                "r2": r2,
                "failure": failure,
                "disarmed": disarmed,
                "tension_n": tension,
                "energy_j": energy,
                "step_energy_j": step_energy,
                "time_s": time_s,
                "TimeLimit.truncated": timeout,
            }
            for r1, r2, failure, disarmed, tension, energy, step_energy, time_s, timeout in columns
        ]
        if done.any():
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = obs[i].copy()
            fresh = self.core.reset(done)
            obs[done, : fresh.shape[1]] = fresh
            if self.critic_state:
                obs[done, fresh.shape[1] :] = self.core.critic_state()[done]
        return obs, reward.astype(np.float32), done, infos

    def _with_critic_state(self, obs: np.ndarray) -> np.ndarray:
        """The observations, with the critic's state appended when ``critic_state``."""
        if not self.critic_state:
            return obs
        return np.concatenate([obs, self.core.critic_state()], axis=1)

    def close(self) -> None:
        """Nothing to release."""

    def _targets(self, indices: VecEnvIndices) -> Iterable[_SubEnv]:
        return [self._subs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of each sub-env (``reward_weights``, ``scenario``, ``render_mode``)."""
        return [getattr(e, attr_name) for e in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``reward_weights`` (a pair) on the sub-envs."""
        if attr_name != "reward_weights":
            raise AttributeError(f"{attr_name}: only reward_weights can be set")
        for e in self._targets(indices):
            e.reward_weights = value

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Call a sub-env method, e.g. ``env_method("set_reward_weights", 0.2, 0.8)``."""
        return [
            getattr(e, method_name)(*method_args, **method_kwargs) for e in self._targets(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """No sub-env is a gymnasium wrapper."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No rendering."""
        return [None for _ in range(self.num_envs)]
