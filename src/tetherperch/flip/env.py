"""The flip MDP as environments: a batched core, a gymnasium Env and a VectorEnv.

- :class:`FlipCore` steps N flips in one call of the compiled step (``flip.kernel``,
  numba; compiled on the first reset or step, spread over numba's threads from
  ``kernel.PARALLEL_MIN_ENVS`` envs); it never resets on its own.
- :class:`FlipEnv` is the single env of ``gymnasium.make("tetherperch/Flip-v0")``.
- :class:`FlipVectorEnv` is the natively batched ``gymnasium.vector.VectorEnv`` of
  ``gymnasium.make_vec("tetherperch/Flip-v0", num_envs=N,
  vectorization_mode="vector_entry_point")``, with gymnasium's default next-step autoreset:
  the step after an episode ends resets that env (its action is ignored, reward 0, and its
  info's r2 0 and failure '', the new episode's).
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
from dataclasses import fields, replace
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from tetherperch.config import Scenario, load_scenario
from tetherperch.errors import UserError
from tetherperch.flip import ENV_ID, kernel, register_envs, rewards, rules
from tetherperch.flip.baseline import baseline_rolls
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.dynamics import FlipParams, FlipState, initial_state, rest_position
from tetherperch.flip.randomize import N_UNIFORMS, draw_domain, nominal_domain
from tetherperch.flip.rng import STREAM_DOMAIN, as_keys, counter_uniforms, episode_hash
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

    The state of every env lives in packed arrays that the compiled step (``flip.kernel``,
    numba, compiled on the first step or reset) updates in place; the attributes below are
    copies taken when read.

    Args:
        scenario: the Scenario.
        n_envs: number of envs.
        randomize: draw the physical parameters of each episode from the ranges of
            ``scenario.learn`` (``flip.randomize``); False: the nominal scenario.

    Attributes:
        params: the flip's numbers. state: the dynamic state (a FlipState; assigning one
        sets every env's). weights: (N, 2) reward weights (assign into it).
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
        f = scenario.flip
        self.weights = np.tile([f.reward_weight_r1, f.reward_weight_r2], (n_envs, 1))
        self.baseline_roll = baseline_rolls(p, f.baseline_roll_rate_rad_s)
        self._t_max = f.t_max_s
        self.obs_low, self.obs_high = rules.observation_bounds(scenario)
        self._power_nominal = float(self._power(np.array([p.thrust_n]))[0])
        self._P = kernel.core_params(
            p,
            t_max_s=f.t_max_s,
            t_i_s=f.t_i_s,
            rope_length_m=scenario.tether.length_m,
            drone_size_m=scenario.drone.diagonal_m,
            power_off_w=float(self._power(np.zeros(1))[0]),
            predict_dropped=scenario.learn.dropout_position == "predicted",
        )
        self._X = np.zeros((n_envs, kernel.NX))
        self._F = np.zeros((n_envs, kernel.NF), dtype=bool)
        self._K = np.zeros((n_envs, kernel.NK), dtype=np.int64)
        self._U = np.zeros((n_envs, kernel.NU), dtype=np.uint64)
        self._U[:, kernel.U_HASH] = episode_hash(self._U[:, 0], self._U[:, 1])
        self._X[:, kernel.C_DISARM_T] = np.nan
        self._set_physics()
        self._snapshot: FlipState | None = None
        self._write_state(initial_state(p, np.zeros((n_envs, 4))))
        self._buffers: tuple[np.ndarray, ...] | None = None  # FlipEnv's step, reused

    # -- the packed state, read as arrays

    @property
    def state(self) -> FlipState:
        """The dynamic state of every env (copies; assign a FlipState to set it)."""
        if self._snapshot is None:
            X, k = self._X, kernel
            self._snapshot = FlipState(
                pos_m=X[:, k.S_PY : k.S_PZ + 1].copy(),
                vel_mps=X[:, k.S_VY : k.S_VZ + 1].copy(),
                roll_rad=X[:, k.S_ROLL].copy(),
                roll_rate_rad_s=X[:, k.S_RATE].copy(),
                roll_setpoint_rad=X[:, k.S_SP].copy(),
                thrust_n=X[:, k.S_THRUST].copy(),
                rope_budget_m=X[:, k.S_BUDGET].copy(),
                tangent_angle_rad=X[:, k.S_PSI].copy(),
                free_length_m=X[:, k.S_FREE].copy(),
                tension_n=X[:, k.S_TENSION].copy(),
                time_s=X[:, k.S_TIME].copy(),
                disarmed=self._F[:, k.F_DISARMED].copy(),
            )
        return self._snapshot

    @state.setter
    def state(self, state: FlipState) -> None:
        self._write_state(state)

    def _write_state(self, s: FlipState) -> None:
        X, k = self._X, kernel
        X[:, k.S_PY : k.S_PZ + 1] = s.pos_m
        X[:, k.S_VY : k.S_VZ + 1] = s.vel_mps
        for col, arr in (
            (k.S_ROLL, s.roll_rad),
            (k.S_RATE, s.roll_rate_rad_s),
            (k.S_SP, s.roll_setpoint_rad),
            (k.S_THRUST, s.thrust_n),
            (k.S_BUDGET, s.rope_budget_m),
            (k.S_PSI, s.tangent_angle_rad),
            (k.S_FREE, s.free_length_m),
            (k.S_TENSION, s.tension_n),
            (k.S_TIME, s.time_s),
        ):
            X[:, col] = arr
        self._F[:, k.F_DISARMED] = s.disarmed
        self._F[:, k.F_ROPE] = False  # the kept rope is the old state's
        X[:, k.C_POWER] = self._power(s.thrust_n)
        self._snapshot = None

    def _power(self, thrust_n: np.ndarray) -> np.ndarray:
        """Electrical power at ``thrust_n`` (kit.energy): a step's energy is this x dt."""
        return electrical_power_w(thrust_n, self.scenario)

    def _column(self, col: int) -> np.ndarray:
        return self._X[:, col].copy()

    @property
    def target(self) -> np.ndarray:
        """(N, 2) each episode's final point (the hanging rest position)."""
        return self._X[:, kernel.C_TARGET_Y : kernel.C_TARGET_Z + 1].copy()

    @property
    def energy_j(self) -> np.ndarray:
        """(N,) electrical energy of each episode so far [J]."""
        return self._column(kernel.C_ENERGY)

    @property
    def peak_tension_n(self) -> np.ndarray:
        """(N,) the largest step tension of each episode so far [N]."""
        return self._column(kernel.C_PEAK)

    @property
    def disarm_time_s(self) -> np.ndarray:
        """(N,) when each episode disarmed (nan: not yet) [s]."""
        return self._column(kernel.C_DISARM_T)

    @property
    def r2_last(self) -> np.ndarray:
        """(N,) R2 of the last step (R_L of the next, rewards.py)."""
        return self._column(kernel.C_R2)

    @property
    def d_target(self) -> np.ndarray:
        """(N,) distance to the final point after the last step [m]."""
        return self._column(kernel.C_DTARGET)

    @property
    def d_branch(self) -> np.ndarray:
        """(N,) distance to the branch axis after the last step [m]."""
        return self._column(kernel.C_DBRANCH)

    @property
    def r2_near(self) -> np.ndarray:
        """(N,) bool, R2's near case latched (rewards.py)."""
        return self._F[:, kernel.F_NEAR].copy()

    @property
    def dropped(self) -> np.ndarray:
        """(N,) bool, whether the last frame was a dropout."""
        return self._F[:, kernel.F_DROPPED].copy()

    @property
    def failure(self) -> np.ndarray:
        """(N,) int8 the last step's failure code (FAILURE_CAUSES)."""
        return self._K[:, kernel.K_FAILURE].astype(np.int8)

    @property
    def steps(self) -> np.ndarray:
        """(N,) int64 control steps of each episode so far."""
        return self._K[:, kernel.K_STEPS].copy()

    @property
    def dropped_frames(self) -> np.ndarray:
        """(N,) int64 frames dropped in each episode so far."""
        return self._K[:, kernel.K_DROPPED].copy()

    @property
    def keys(self) -> np.ndarray:
        """(N,) uint64 each env's seed key."""
        return self._U[:, kernel.U_KEY].copy()

    @property
    def episode(self) -> np.ndarray:
        """(N,) uint64 each env's episode number under its key."""
        return self._U[:, kernel.U_EPISODE].copy()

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
        idx = np.arange(self.n)[np.flatnonzero(mask)]  # IndexError past n: no bounds checks
        n = idx.size
        keys = np.zeros(n, dtype=np.uint64) if seeds is None else as_keys(seeds)
        if keys.shape != idx.shape:
            raise ValueError(f"reset: {keys.size} seeds for {n} envs")
        new = kernel.NEW_EPISODE if seeds is None else kernel.NEW_KEY
        p = self.params
        if self.randomize:
            self._episodes(idx, new, keys)  # the episode's hash, for its draws
            zero = np.zeros(n, dtype=np.uint64)
            u = counter_uniforms(self._U[idx, kernel.U_HASH], zero, STREAM_DOMAIN, N_UNIFORMS)
            self._redraw(idx, u)
            d = self.domain
            free = p.start_distance_m * d.free_length_scale[idx]
            thrust = p.thrust_n * d.thrust_scale[idx]
            power = self._power(thrust)
            new = 0
        else:
            free = np.full(n, p.start_distance_m)
            thrust = np.full(n, p.thrust_n)
            power = np.full(n, self._power_nominal)
        return self._episodes(idx, new | kernel.RESET, keys, free, thrust, power)

    def _episodes(self, idx: np.ndarray, what: int, keys=None, free=None, thrust=None, power=None):
        """``kernel._episodes`` on the envs ``idx``; returns their observations."""
        n = idx.size
        keys = np.zeros(n, dtype=np.uint64) if keys is None else keys
        free = np.zeros(n) if free is None else free
        thrust = np.zeros(n) if thrust is None else thrust
        power = np.zeros(n) if power is None else power
        obs = np.empty((n, OBS_DIM), dtype=np.float32)
        kernel.compiled().episodes(
            self._P, self._X, self._F, self._K, self._U, idx, what, keys, free, thrust, power,
            self.obs_low, self.obs_high, obs, self.randomize,
        )  # fmt: skip
        self._snapshot = None
        return obs

    def place(self, state: FlipState) -> np.ndarray:
        """Start every env from ``state`` (N envs) instead of the drawn start, after
        :meth:`reset` (e.g. the flip starts the twin's approaches recorded); its rest point
        follows from its rope. Returns the observations (N, 5)."""
        if state.n != self.n:
            raise ValueError(f"place: {state.n} states for {self.n} envs")
        self._write_state(state)
        X, k = self._X, kernel
        target = rest_position(self.params, state.rope_budget_m)
        X[:, k.C_TARGET_Y : k.C_TARGET_Z + 1] = target
        X[:, k.C_DTARGET] = rules.distance_m(state.pos_m, target)
        X[:, k.C_DBRANCH] = rules.distance_m(state.pos_m, 0.0)
        return self.observe()

    def _redraw(self, idx: np.ndarray, u: np.ndarray) -> None:
        """New per-episode parameters for the envs ``idx`` from uniforms ``u`` (len(idx), k)."""
        new = draw_domain(self.scenario, u)
        d = self.domain
        for name in d.__dataclass_fields__:
            if name != "dropout_max_burst_steps":
                getattr(d, name)[idx] = getattr(new, name)
        self.domain = replace(d, dropout_max_burst_steps=new.dropout_max_burst_steps)
        self._step_params = self._drawn_params()
        self._set_physics()

    def _drawn_params(self) -> FlipParams:
        """The step params of each env's drawn physics (``domain``)."""
        p, d = self.params, self.domain
        return replace(
            p,
            mass_kg=d.mass_kg.copy(),
            drag_per_mass_1_m=p.drag_per_mass_1_m * p.mass_kg / d.mass_kg,
            roll_lag_gain=d.roll_lag_gain(p.dt_s),
        )

    def _set_physics(self) -> None:
        """The episode's physics (step params and draws) into the packed rows."""
        X, k, sp, d = self._X, kernel, self._step_params, self.domain
        X[:, k.D_MASS] = sp.mass_kg
        X[:, k.D_DRAG] = sp.drag_per_mass_1_m
        X[:, k.D_GAIN] = sp.roll_lag_gain
        X[:, k.D_NOISE] = d.position_noise_std_m
        self._K[:, k.K_DROP_BUDGET] = d.dropout_budget_steps
        self._P[k.P_MAX_BURST] = d.dropout_max_burst_steps

    def observe(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Observations (N, 5) float32 with sensor noise (or of the envs ``idx`` only).

        Under randomisation a dropped frame (Fig. 8) carries the last observed position on
        with the velocity, or repeats it (``learn.dropout_position``).
        """
        every = np.arange(self.n)
        # numpy's indexing (masks, negative indices, IndexError): the kernel checks no bounds
        return self._episodes(every if idx is None else every[idx].ravel(), kernel.OBSERVE)

    def critic_state(self) -> np.ndarray:
        """The state the critic sees besides the observation (N, len(CRITIC_NAMES)) float32.

        Not an observation of the flight computer: the true position, roll rate and set-point,
        time, R2's level and latch, whether disarmed, the distance to the final point and the
        episode's physical draws (``CRITIC_NAMES``).
        """
        X, F, k, d, sc = self._X, self._F, kernel, self.domain, self.scenario
        out = np.column_stack(
            [
                X[:, k.S_PY : k.S_PZ + 1],
                X[:, k.S_RATE] / self.params.max_roll_rate_rad_s,
                X[:, k.S_SP],
                X[:, k.S_TIME] / self._t_max,
                X[:, k.C_R2] / rewards.R1_MAX,
                F[:, k.F_NEAR],
                F[:, k.F_DISARMED],
                X[:, k.C_DTARGET],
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

    def keep_rows(self, rows: np.ndarray) -> None:
        """Go on with the envs ``rows`` (indices, in order) alone: their packed state, weights
        and draws, as they are. Each env's step is its own (``flip.kernel``: the same bits
        whatever the batch), so the kept envs fly on as they would have."""
        rows = np.asarray(rows, dtype=np.int64)
        if rows.ndim != 1 or rows.size < 1 or rows.min() < 0 or rows.max() >= self.n:
            raise ValueError(f"rows: expected 1 to {self.n} indices of this core's envs")
        self._X, self._F = self._X[rows], self._F[rows]
        self._K, self._U = self._K[rows], self._U[rows]
        self.weights = self.weights[rows]
        d = self.domain
        self.domain = replace(
            d,
            **{
                f.name: getattr(d, f.name)[rows]
                for f in fields(d)
                if isinstance(getattr(d, f.name), np.ndarray)
            },
        )
        if self._step_params is not self.params:  # drawn per env: of the kept envs
            self._step_params = self._drawn_params()
        self.n = int(rows.size)
        self._snapshot, self._buffers = None, None

    # -- stepping

    def _run_step(self, a: np.ndarray, out: tuple[np.ndarray, ...]) -> None:
        """The compiled step of every env with actions ``a`` (N,) into the arrays ``out``."""
        if self.weights.shape != (self.n, 2):  # the kernel checks no bounds
            raise ValueError(f"weights: shape {self.weights.shape}, expected ({self.n}, 2)")
        k = kernel.compiled()
        run = k.step_parallel if self.n >= kernel.PARALLEL_MIN_ENVS else k.step
        run(
            self._P, self._X, self._F, self._K, self._U, self.weights, a, self.baseline_roll,
            self.obs_low, self.obs_high, self.randomize, *out,
        )  # fmt: skip
        self._snapshot = None

    def _new_outputs(self) -> tuple[np.ndarray, ...]:
        """(obs, reward, r1, r2, failure, disarmed, tension_n, energy_j, step_energy_j,
        time_s, terminated, truncated) to be written by the step."""
        n, f = self.n, np.empty
        return (
            f((n, OBS_DIM), dtype=np.float32), f(n), f(n), f(n), f(n, dtype=np.int8),
            f(n, dtype=bool), f(n), f(n), f(n), f(n), f(n, dtype=bool), f(n, dtype=bool),
        )  # fmt: skip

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
        a = np.ascontiguousarray(np.asarray(action, dtype=float).reshape(self.n))
        if not np.all(np.isfinite(a)):
            raise ValueError("action: expected finite numbers in [-1, 1]")
        out = self._new_outputs()
        self._run_step(a, out)
        obs, reward, r1, r2, code, disarmed, tension, energy, step_energy, time, term, trunc = out
        info = {
            "r1": r1,
            "r2": r2,
            "failure": code,
            "disarmed": disarmed,
            "tension_n": tension,
            "energy_j": energy,
            "step_energy_j": step_energy,
            "time_s": time,
        }
        return obs, reward, term, trunc, info

    def step_one(self, action: float) -> tuple[np.ndarray, ...]:
        """:meth:`step` of a one-env core into buffers reused by every call (``FlipEnv``'s
        path): the arrays of :meth:`_new_outputs`, valid until the next call."""
        if self._buffers is None:
            self._buffers = (np.zeros(1), *self._new_outputs())
        a, *out = self._buffers
        if not math.isfinite(action):
            raise ValueError("action: expected finite numbers in [-1, 1]")
        a[0] = action
        self._run_step(a, tuple(out))
        return tuple(out)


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
        c = self._core
        obs = c.reset(seeds=None if seed is None else [seed])
        self._trail = [c._X[0, 0:2].copy()]  # the CoM (kernel.S_PY, S_PZ)
        if self.render_mode == "human":
            self.render()
        x = c._X[0]
        info = {
            "failure": "",
            "disarmed": bool(c._F[0, kernel.F_DISARMED]),
            "tension_n": float(x[kernel.S_TENSION]),
            "energy_j": float(x[kernel.C_ENERGY]),
            "time_s": float(x[kernel.S_TIME]),
        }
        return obs[0], info

    def step(self, action):
        """One control step; info has r1, r2, failure ('' or the cause), tension, energy."""
        a = np.asarray(action, dtype=float).reshape(1)
        obs, reward, r1, r2, code, disarmed, tension, energy, _, time, term, trunc = (
            self._core.step_one(float(a[0]))
        )
        if self.render_mode is not None:
            self._trail.append(self._core._X[0, 0:2].copy())
        if self.render_mode == "human":
            self.render()
        info = {
            "failure": FAILURE_CAUSES[int(code[0])],
            "disarmed": bool(disarmed[0]),
            "tension_n": float(tension[0]),
            "energy_j": float(energy[0]),
            "time_s": float(time[0]),
            "r1": float(r1[0]),
            "r2": float(r2[0]),
        }
        return obs[0].copy(), float(reward[0]), bool(term[0]), bool(trunc[0]), info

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
    """N flips as a natively batched gymnasium VectorEnv (one compiled step for all envs).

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
            # the reset episode's R2 and failure start at 0 (its R_L and code are reset)
            info["r2"][again] = 0.0
            info["failure"][again] = 0
        self._autoreset = term | trunc
        infos: dict[str, Any] = {}
        masks = np.ones((len(info), self.num_envs), dtype=bool)  # one block: 8 rows of views
        for (key, value), mask in zip(info.items(), masks, strict=True):
            infos[key] = failure_names(value) if key == "failure" else value
            infos[f"_{key}"] = mask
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
