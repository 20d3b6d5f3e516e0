"""The flip MDP as environments: a batched numpy core, a gymnasium Env and a VectorEnv.

- :class:`FlipCore` steps N flips in one numpy call; it never resets on its own.
- :class:`FlipEnv` is the single env of ``gymnasium.make("tetherperch/Flip-v0")``.
- :class:`FlipVectorEnv` is the natively batched ``gymnasium.vector.VectorEnv`` of
  ``gymnasium.make_vec("tetherperch/Flip-v0", num_envs=N,
  vectorization_mode="vector_entry_point")``, with gymnasium's default next-step autoreset:
  the step after an episode ends resets that env (its action is ignored, reward 0).
- ``tetherperch.flip.sb3.FlipSB3VecEnv`` is the stable-baselines3 VecEnv over the same core.

Episodes (§III-B, docs/assumptions.md): t_max = 10 s of fixed length. A failure ends
the episode (terminated). Success disarms the drone (thrust 0; it hangs) and the episode
runs on, hanging, to t_max (truncated), so an earlier arrival collects more reward.

Randomness is counter-based (``flip.rng``): env i's draws are a hash of (its seed, its
episode number, the step), so env i of a batch seeded ``s`` replays the single env seeded
``s + i`` exactly, and no Python loop over envs is needed.

Observation (float32): (y, z) of the CoM relative to the branch axis plus Gaussian noise,
roll, (vy, vz). Action (float32, [-1, 1]): roll set-point change / ``flip.max_roll_step_rad``.

Rendering (``FlipEnv`` only): ``render_mode="rgb_array"`` returns (480, 480, 3) uint8 frames
of the roll plane drawn as Fig. 7 draws it (``flip.drawing``); ``"human"`` shows them in a
matplotlib window at ``metadata["render_fps"]`` (the control rate) and is refused at
construction where matplotlib cannot open one.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from tetherperch.config import Scenario, load_scenario
from tetherperch.errors import UserError
from tetherperch.flip import ENV_ID, register_envs, rewards, rules
from tetherperch.flip.baseline import baseline_rolls
from tetherperch.flip.checks import FAILURE_CAUSES, check_failures
from tetherperch.flip.dynamics import (
    FlipParams,
    FlipState,
    initial_state,
    rest_position,
    step,
)
from tetherperch.flip.randomize import N_UNIFORMS, draw_domain, nominal_domain
from tetherperch.flip.rng import (
    STREAM_DOMAIN,
    STREAM_DROPOUT,
    STREAM_OBS,
    STREAM_RESET,
    as_keys,
    counter_normals,
    counter_uniforms,
    episode_hash,
)
from tetherperch.kit.energy import electrical_power_w

if TYPE_CHECKING:
    from tetherperch.flip.drawing import FlipFrames

__all__ = [
    "CRITIC_BOUND",
    "CRITIC_NAMES",
    "ENV_ID",
    "OBS_DIM",
    "OBS_NAMES",
    "OBS_UNITS",
    "RENDER_MODES",
    "FlipCore",
    "FlipEnv",
    "FlipVectorEnv",
    "env_spaces",
    "random_key",
    "register_envs",
]

OBS_NAMES = ("y_m", "z_m", "roll_rad", "vy_mps", "vz_mps")
OBS_UNITS = ("m", "m", "rad", "m/s", "m/s")  # of OBS_NAMES, for files read by other tools
OBS_DIM = len(OBS_NAMES)  # what the flight computer observes, the actor's and ONNX's input
# What the critic sees besides the observation under ``learn.critic_state`` (learn/critic.py):
# the MDP's state that the paper's observation leaves out (DESIGN.md, "The flip MDP"), and
# R2's running level R_L and its near-case latch, on which the reward depends. Each is scaled
# to order one by a number of the Scenario (the scale in the name's comment).
CRITIC_NAMES = (
    "y_true_m",  # without sensor noise or dropouts
    "z_true_m",
    "roll_rate_rad_s",  # / drone.max_roll_rate_rad_s
    "roll_setpoint_rad",
    "time_fraction",  # t / t_max
    "r2_level",  # R_L / rewards.R1_MAX (R1's largest step, 30)
    "r2_near_latched",
    "disarmed",
    "d_target_m",
    "free_length_scale",
    "thrust_scale",
    "mass_scale",  # mass / drone.mass_kg
    "attitude_lag_s",  # / learn.attitude_lag_max_s
)
CRITIC_BOUND = 1.0e3  # observation-space bound only
RENDER_MODES = ("human", "rgb_array")


# ---------------------------------------------------------------------------- the core


class FlipCore:
    """N flips stepped together (batch first). No autoreset: the wrappers decide.

    Args:
        scenario: the Scenario.
        n_envs: number of envs.
        randomize: draw the physical parameters of each episode from the ranges of
            ``scenario.learn`` (``flip.randomize``); False: the nominal scenario.

    Attributes:
        params: the flip's numbers. state: the dynamic state. weights: (N, 2) reward weights.
        domain: the per-episode draws (``flip.randomize.DomainDraws``) of each env.
    """

    def __init__(self, scenario: Scenario, n_envs: int, randomize: bool = False) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs = {n_envs}: expected >= 1")
        self.scenario = scenario
        self.params = p = FlipParams.from_scenario(scenario)
        self.n = n_envs
        self.randomize = bool(randomize)
        self.domain = nominal_domain(scenario, n_envs)
        self._step_params = p
        self._drop_left = np.zeros(n_envs, dtype=np.int64)
        self.dropped_frames = np.zeros(n_envs, dtype=np.int64)
        self.dropped = np.zeros(n_envs, dtype=bool)  # whether the last frame was a dropout
        self._held_pos = np.zeros((n_envs, 2))
        f = scenario.flip
        self.weights = np.tile([f.reward_weight_r1, f.reward_weight_r2], (n_envs, 1))
        self.baseline_roll = baseline_rolls(p, f.baseline_roll_rate_rad_s)
        self._t_max, self._t_i = f.t_max_s, f.t_i_s
        self._rope_length, self._drone_size = scenario.tether.length_m, scenario.drone.diagonal_m
        self.keys = np.zeros(n_envs, dtype=np.uint64)
        self.episode = np.zeros(n_envs, dtype=np.uint64)
        self._hash = episode_hash(self.keys, self.episode)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        z = np.zeros(n_envs)
        self.r2_last, self.d_target, self.d_branch = z.copy(), z.copy(), z.copy()
        self.r2_near = np.zeros(n_envs, dtype=bool)  # R2's near case latched (rewards.py)
        self.energy_j, self.peak_tension_n = z.copy(), z.copy()
        self.disarm_time_s = np.full(n_envs, np.nan)
        self.failure = np.zeros(n_envs, dtype=np.int8)
        self.target = np.zeros((n_envs, 2))
        self.state: FlipState = initial_state(p, np.zeros((n_envs, 4)))
        self.obs_low, self.obs_high = rules.observation_bounds(scenario)

    # -- episodes

    def reset(self, mask: np.ndarray | None = None, seeds=None) -> np.ndarray:
        """Start new episodes in the envs of ``mask`` (default all).

        Args:
            mask: (N,) bool, the envs to reset.
            seeds: one seed per reset env (sets its key, episode 0); None: the next episode
                of each env's key.

        Returns:
            The observations of the reset envs (len(mask true), 5).
        """
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        idx = np.flatnonzero(mask)
        if seeds is not None:
            self.keys[idx] = as_keys(seeds)
            self.episode[idx] = 0
        else:
            self.episode[idx] += np.uint64(1)
        self._hash[idx] = episode_hash(self.keys[idx], self.episode[idx])
        zero = np.zeros(idx.size, dtype=np.uint64)
        normals = counter_normals(self._hash[idx], zero, STREAM_RESET, 2)
        if self.randomize:
            self._redraw(idx, counter_uniforms(self._hash[idx], zero, STREAM_DOMAIN, N_UNIFORMS))
            d, p = self.domain, self.params
            fresh = initial_state(
                p,
                normals,
                start_distance_m=p.start_distance_m * d.free_length_scale[idx],
                thrust_n=p.thrust_n * d.thrust_scale[idx],
            )
        else:
            fresh = initial_state(self.params, normals)
        self._drop_left[idx] = 0
        self.dropped_frames[idx] = 0
        self.dropped[idx] = False
        self.state = _merge(self.state, idx, fresh)
        self.steps[idx] = 0
        self.target[idx] = rest_position(self.params, fresh.rope_budget_m)
        self.d_target[idx] = rules.distance_m(fresh.pos_m, self.target[idx])
        self.d_branch[idx] = rules.distance_m(fresh.pos_m, 0.0)
        for arr in (self.r2_last, self.energy_j, self.peak_tension_n):
            arr[idx] = 0.0
        self.r2_near[idx] = False
        self.disarm_time_s[idx] = np.nan
        self.failure[idx] = 0
        return self.observe(idx)

    def place(self, state: FlipState) -> np.ndarray:
        """Start every env from ``state`` (N envs) instead of the drawn start, after
        :meth:`reset` (e.g. the flip starts the twin's approaches recorded); its rest point
        follows from its rope. Returns the observations (N, 5)."""
        if state.n != self.n:
            raise ValueError(f"place: {state.n} states for {self.n} envs")
        self.state = state
        self.target = rest_position(self.params, state.rope_budget_m)
        self.d_target = rules.distance_m(state.pos_m, self.target)
        self.d_branch = rules.distance_m(state.pos_m, 0.0)
        return self.observe()

    def _redraw(self, idx: np.ndarray, u: np.ndarray) -> None:
        """New per-episode parameters for the envs ``idx`` from uniforms ``u`` (len(idx), k)."""
        new = draw_domain(self.scenario, u)
        d = self.domain
        for name in d.__dataclass_fields__:
            if name != "dropout_max_burst_steps":
                getattr(d, name)[idx] = getattr(new, name)
        self.domain = replace(d, dropout_max_burst_steps=new.dropout_max_burst_steps)
        p = self.params
        self._step_params = replace(
            p,
            mass_kg=d.mass_kg.copy(),
            drag_per_mass_1_m=p.drag_per_mass_1_m * p.mass_kg / d.mass_kg,
            roll_lag_gain=d.roll_lag_gain(p.dt_s),
        )

    def _dropouts(self) -> None:
        """Decide which envs lose this frame's position (bursts, within each budget)."""
        d = self.domain
        u = counter_uniforms(self._hash, self.steps.astype(np.uint64), STREAM_DROPOUT, 2)
        burst = max(d.dropout_max_burst_steps, 1)
        share = d.dropout_budget_steps / self.params.n_steps
        # Burst starts per clean frame so that the expected dropped share is the budget's.
        p_start = share / (0.5 * (1 + burst) * np.maximum(1.0 - share, 1e-9))
        room = d.dropout_budget_steps - self.dropped_frames
        going = self._drop_left > 0
        # A burst starts only after a clean frame, so gaps never merge beyond the max burst.
        start = ~self.dropped & (room > 0) & (u[:, 0] < p_start) & (d.dropout_max_burst_steps > 0)
        length = np.minimum(1 + np.floor(u[:, 1] * burst).astype(np.int64), room)
        self._drop_left = np.where(going, self._drop_left - 1, np.where(start, length - 1, 0))
        self.dropped = going | start
        self.dropped_frames += self.dropped

    def observe(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Observations (N, 5) float32 with sensor noise (or of the envs ``idx`` only).

        Under randomisation a dropped frame repeats the last observed position (Fig. 8).
        """
        s = self.state
        sel = slice(None) if idx is None else idx
        noise = counter_normals(self._hash[sel], self.steps[sel].astype(np.uint64), STREAM_OBS, 1)
        pos = s.pos_m[sel] + self.domain.position_noise_std_m[sel, None] * noise
        if self.randomize:
            pos = np.where(self.dropped[sel, None], self._held_pos[sel], pos)
            self._held_pos[sel] = pos
        return rules.observation(pos, s.roll_rad[sel], s.vel_mps[sel], self.obs_low, self.obs_high)

    def critic_state(self) -> np.ndarray:
        """The state the critic sees besides the observation (N, len(CRITIC_NAMES)) float32.

        Not an observation of the flight computer: the true position, roll rate and set-point,
        time, R2's level and latch, whether disarmed, the distance to the final point and the
        episode's physical draws (``CRITIC_NAMES``).
        """
        s, d, sc = self.state, self.domain, self.scenario
        out = np.column_stack(
            [
                s.pos_m,
                s.roll_rate_rad_s / self.params.max_roll_rate_rad_s,
                s.roll_setpoint_rad,
                s.time_s / self._t_max,
                self.r2_last / rewards.R1_MAX,
                self.r2_near,
                s.disarmed,
                self.d_target,
                d.free_length_scale,
                d.thrust_scale,
                d.mass_kg / sc.drone.mass_kg,
                d.attitude_lag_s / sc.learn.attitude_lag_max_s,
            ]
        ).astype(np.float32)
        return np.clip(out, -CRITIC_BOUND, CRITIC_BOUND)

    def set_reward_weights(self, w1: float, w2: float, indices=None) -> None:
        """Set w1 (R1) and w2 (R2) for the envs ``indices`` (default all), from the next step."""
        self.weights[slice(None) if indices is None else indices] = (float(w1), float(w2))

    # -- stepping

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """One control step of every env.

        Args:
            action: (N,) or (N, 1) in [-1, 1] (clipped): roll set-point change / maximum.

        Returns:
            obs (N, 5), reward (N,), terminated (N,), truncated (N,), info: arrays (N,) of
            r1, r2, failure (cause code, see FAILURE_CAUSES), disarmed, tension_n, energy_j,
            step_energy_j (this step's electrical energy), time_s.
        """
        p = self.params
        a = np.asarray(action, dtype=float).reshape(self.n)
        if not np.all(np.isfinite(a)):
            raise ValueError("action: expected finite numbers in [-1, 1]")
        prev = self.state
        s = step(self._step_params, prev, rules.roll_step_rad(p, a))
        self.steps += 1
        if self.randomize:
            self._dropouts()
        step_energy_j = electrical_power_w(prev.thrust_n, self.scenario) * p.control_dt_s
        self.energy_j += step_energy_j
        # Checks: geometry only while armed (motors off, a touch harms nothing); the capstan
        # always (a perch that slips is lost).
        code = check_failures(p, s)
        code = np.where(s.disarmed & (code != 1), 0, code).astype(np.int8)
        self.peak_tension_n = np.maximum(self.peak_tension_n, s.tension_n)
        d_target = rules.distance_m(s.pos_m, self.target)
        d_branch = rules.distance_m(s.pos_m, 0.0)
        speed = rules.distance_m(s.vel_mps, 0.0)
        arrive = ~s.disarmed & (code == 0) & rules.arrived(p, d_target, s.roll_rad, speed)
        if arrive.any():
            s = _disarm(s, arrive)
            self.disarm_time_s[arrive] = s.time_s[arrive]
        self.state = s
        k = np.minimum(self.steps, p.n_steps) - 1
        r1 = rewards.r1(s.roll_rad, self.baseline_roll[k], s.time_s, self._t_max, self._t_i)
        r2 = rewards.r2(
            self.r2_last,
            self.d_target,
            d_target,
            self.d_branch,
            d_branch,
            self._rope_length,
            self._drone_size,
            self.r2_near,
        )
        self.r2_near = rewards.near_case(d_target, self._drone_size, self.r2_near)
        self.r2_last, self.d_target, self.d_branch = r2, d_target, d_branch
        self.failure = code
        terminated = code != 0
        truncated = (self.steps >= p.n_steps) & ~terminated
        info = {
            "r1": r1,
            "r2": r2,
            "failure": code,
            "disarmed": s.disarmed.copy(),
            "tension_n": s.tension_n,
            "energy_j": self.energy_j.copy(),
            "step_energy_j": step_energy_j,
            "time_s": s.time_s,
        }
        return (
            self.observe(),
            rewards.total_reward(r1, r2, self.weights),
            terminated,
            truncated,
            info,
        )


def _merge(state: FlipState, idx: np.ndarray, fresh: FlipState) -> FlipState:
    """``state`` with the envs ``idx`` replaced by ``fresh`` (len(idx) envs)."""
    out = {}
    for name in state.__dataclass_fields__:
        arr = getattr(state, name).copy()
        arr[idx] = getattr(fresh, name)
        out[name] = arr
    return FlipState(**out)


def _disarm(s: FlipState, mask: np.ndarray) -> FlipState:
    """Cut the thrust of the envs in ``mask``; from now on they hang (see dynamics.step)."""
    return replace(s, thrust_n=np.where(mask, 0.0, s.thrust_n), disarmed=s.disarmed | mask)


def failure_names(codes: np.ndarray) -> np.ndarray:
    """Cause names ('' = none) for failure codes."""
    return np.asarray(FAILURE_CAUSES, dtype=object)[np.asarray(codes, dtype=int)]


def env_spaces(core: FlipCore) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(core.obs_low, core.obs_high, dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    return obs, act


def random_key(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**63))


# ----------------------------------------------------------------------- single env


class FlipEnv(gym.Env):
    """One flip (paper §III-B) with the gymnasium API.

    Args:
        scenario: the Scenario (default: the paper preset).
        render_mode: None, ``"rgb_array"`` (``render()`` returns a frame (480, 480, 3)
            uint8) or ``"human"`` (a matplotlib window, drawn at every reset and step).
        randomize: draw each episode's physics from the training ranges (``scenario.learn``).

    Raises:
        UserError: an unknown ``render_mode``, or ``"human"`` where matplotlib cannot open
            a window (``flip.drawing.require_display``).

    Reward weights change at run time: ``env.unwrapped.set_reward_weights(w1, w2)`` or
    ``env.set_wrapper_attr("reward_weights", (w1, w2))`` through gymnasium's wrappers.

    ``gym.make`` adds ``TimeLimit`` at the registered ``max_episode_steps`` (the paper
    preset's t_max x control rate); the env itself truncates at its Scenario's count.
    """

    # render_fps: one frame per control step; an instance sets its Scenario's rate
    metadata = {  # noqa: RUF012 (gymnasium declares it an instance attribute: no ClassVar)
        "render_modes": list(RENDER_MODES),
        "render_fps": load_scenario("paper").flip.control_rate_hz,
    }

    def __init__(
        self,
        scenario: Scenario | None = None,
        render_mode: str | None = None,
        randomize: bool = False,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise UserError(
                f"render_mode = {render_mode!r}: expected None or one of "
                f"{', '.join(repr(m) for m in RENDER_MODES)}"
            )
        if render_mode == "human":
            from tetherperch.flip.drawing import require_display

            require_display()
        self.render_mode = render_mode
        self._core = FlipCore(
            scenario if scenario is not None else load_scenario("paper"), 1, randomize
        )
        self.metadata = {**self.metadata, "render_fps": self._core.scenario.flip.control_rate_hz}
        self.observation_space, self.action_space = env_spaces(self._core)
        self._seeded = False
        self._frames: FlipFrames | None = None  # made at the first frame
        self._trail: list[np.ndarray] = []  # the CoM since the reset, for the frames

    @property
    def core(self) -> FlipCore:
        """The batched core (one env)."""
        return self._core

    @property
    def renderer(self):
        """The ``flip.drawing.FlipFrames`` of the frames (None before the first frame): its
        ``half_m`` and ``metres_per_px`` map pixels to metres."""
        return self._frames

    @property
    def reward_weights(self) -> tuple[float, float]:
        """(w1, w2) of the total reward w1 R1 + w2 R2."""
        w1, w2 = self._core.weights[0]
        return float(w1), float(w2)

    @reward_weights.setter
    def reward_weights(self, value: tuple[float, float]) -> None:
        self.set_reward_weights(*value)

    def set_reward_weights(self, w1: float, w2: float) -> None:
        """Weights of R1 and R2, from the next step on."""
        self._core.set_reward_weights(w1, w2)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode (seed: see the module docstring)."""
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = random_key(self.np_random)
        self._seeded = True
        obs = self._core.reset(seeds=None if seed is None else [seed])
        self._trail = [self._core.state.pos_m[0].copy()]
        if self.render_mode == "human":
            self.render()
        return obs[0], self._info(self._core.state.disarmed, np.zeros(1, dtype=np.int8))

    def _info(self, disarmed, code, extra: dict | None = None) -> dict[str, Any]:
        c = self._core
        info = {
            "failure": FAILURE_CAUSES[int(code[0])],
            "disarmed": bool(disarmed[0]),
            "tension_n": float(c.state.tension_n[0]),
            "energy_j": float(c.energy_j[0]),
            "time_s": float(c.state.time_s[0]),
        }
        if extra is not None:
            info.update(r1=float(extra["r1"][0]), r2=float(extra["r2"][0]))
        return info

    def step(self, action):
        """One control step; info has r1, r2, failure ('' or the cause), tension, energy."""
        obs, reward, term, trunc, info = self._core.step(np.asarray(action).reshape(1))
        if self.render_mode is not None:
            self._trail.append(self._core.state.pos_m[0].copy())
        if self.render_mode == "human":
            self.render()
        return (
            obs[0],
            float(reward[0]),
            bool(term[0]),
            bool(trunc[0]),
            self._info(info["disarmed"], info["failure"], info),
        )

    def render(self) -> np.ndarray | None:
        """The current frame (H, W, 3) uint8 in ``"rgb_array"`` mode; ``"human"`` draws the
        window and returns None; without a render mode, warns and returns None."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() without a render mode: make the env with render_mode='rgb_array' "
                "or 'human'"
            )
            return None
        from tetherperch.flip.drawing import FlipFrames, view_half_m

        c = self._core
        half = view_half_m(c.params, float(c.state.rope_budget_m[0]))  # fits this episode
        frames = self._frames
        if frames is None:
            frames = self._frames = FlipFrames(c.params, half, human=self.render_mode == "human")
        frames.set_view(half)
        s = c.state
        status = FAILURE_CAUSES[int(c.failure[0])] or ("disarmed" if s.disarmed[0] else "")
        caption = (
            f"t = {s.time_s[0]:.2f} s   roll = {math.degrees(s.roll_rad[0]):.0f} deg"
            f"   tension = {s.tension_n[0]:.1f} N\n{status}"
        )
        trail = np.array(self._trail) if self._trail else s.pos_m[:1]
        frames.draw(s, trail, c.target[0], caption)
        if self.render_mode == "human":
            frames.show(self.metadata["render_fps"])
            return None
        return frames.rgb()

    def close(self) -> None:
        """Close the render window, if any."""
        if self._frames is not None:
            self._frames.close()
            self._frames = None
        super().close()


# ----------------------------------------------------------------------- vector env


class FlipVectorEnv(VectorEnv):
    """N flips as a natively batched gymnasium VectorEnv (one numpy step for all envs).

    Autoreset: next-step (gymnasium's default, ``metadata["autoreset_mode"]``). Seeding:
    ``reset(seed=s)`` gives env i the seed ``s + i``, as SyncVectorEnv does. Infos: arrays
    with ``_key`` masks; ``failure`` holds cause names ('' = none).

    Args:
        num_envs: number of envs.
        scenario: the Scenario (default: the paper preset).
        render_mode: must be None: it does not render (4096 frames a step is no use);
            ``gym.make_vec(..., vectorization_mode="sync", render_mode="rgb_array")`` renders
            each ``FlipEnv``.
        randomize: as ``FlipEnv``.
    """

    metadata = {  # noqa: RUF012 (gymnasium declares it an instance attribute: no ClassVar)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Scenario | None = None,
        render_mode: str | None = None,
        randomize: bool = False,
        **_: Any,
    ) -> None:
        if render_mode is not None:
            raise UserError(
                f"render_mode = {render_mode!r}: FlipVectorEnv does not render; expected None "
                f"(for frames: gym.make_vec(..., vectorization_mode='sync', "
                f"render_mode='rgb_array'))"
            )
        self.core = FlipCore(
            scenario if scenario is not None else load_scenario("paper"), num_envs, randomize
        )
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = env_spaces(self.core)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.render_mode = None
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._seeded = False

    def set_reward_weights(self, w1: float, w2: float, indices=None) -> None:
        """Weights of R1 and R2 for the envs ``indices`` (default all)."""
        self.core.set_reward_weights(w1, w2, indices)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset all envs (or ``options["reset_mask"]``); seed: int (env i gets s + i) or list."""
        if seed is not None or not self._seeded:
            self._np_random, _ = gym.utils.seeding.np_random(
                seed if isinstance(seed, int) else None
            )
        mask = None if options is None else options.get("reset_mask")
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, bool)
        if isinstance(seed, int):
            seed = [seed + i for i in range(self.num_envs)]
        if seed is None and not self._seeded:
            seed = [None] * self.num_envs
        if seed is not None:
            seed = [random_key(self.np_random) if s is None else s for s in seed]
            seed = [s for s, m in zip(seed, mask, strict=True) if m]
        self._seeded = True
        self.core.reset(mask, seed)
        self._autoreset[mask] = False
        return self.core.observe(), {}

    def step(self, actions):
        """Step every env; envs that ended last step are reset instead (next-step mode)."""
        obs, reward, term, trunc, info = self.core.step(actions)
        again = self._autoreset
        if again.any():
            obs[again] = self.core.reset(again)
            reward = np.where(again, 0.0, reward)
            term, trunc = term & ~again, trunc & ~again
        self._autoreset = term | trunc
        infos: dict[str, Any] = {}
        for key, value in info.items():
            infos[key] = failure_names(value) if key == "failure" else value
            infos[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return obs, reward, term, trunc, infos

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """As SyncVectorEnv.call, on the batch: ``call("set_reward_weights", w1, w2)``."""
        attr = getattr(self, name)
        return (
            (attr(*args, **kwargs),) * self.num_envs if callable(attr) else (attr,) * self.num_envs
        )

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """As SyncVectorEnv.get_attr (``reward_weights`` is per env)."""
        if name == "reward_weights":
            return tuple(tuple(float(w) for w in row) for row in self.core.weights)
        return (getattr(self, name),) * self.num_envs

    def set_attr(self, name: str, values: Any) -> None:
        """As SyncVectorEnv.set_attr; ``reward_weights``: one pair, or one pair per env."""
        if name != "reward_weights":
            raise AttributeError(f"{name}: only reward_weights can be set on FlipVectorEnv")
        w = np.asarray(values, dtype=float)
        self.core.weights[:] = np.broadcast_to(w, self.core.weights.shape)
