"""One Scenario: every physical and numerical parameter of tetherperch.

A :class:`Scenario` is built from a preset (``presets/NAME.toml``), then an optional user
TOML file, then ``--set section.key=value`` overrides, later ones winning. Every module
reads its numbers from here; no other module keeps a physical constant of its own.

Bounds live next to each field (``field(metadata=...)``) so that validation, the docs and
the error messages read the same source. Errors a user can cause raise
:class:`ConfigError` whose message is one line naming the field, the value and the bound.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from tetherperch.constants import STANDARD_GRAVITY_MPS2
from tetherperch.physics.tether import min_tether_length

__all__ = [
    "ALIASES",
    "SECTIONS",
    "ApproachConfig",
    "BranchConfig",
    "ConfigError",
    "ControlConfig",
    "DroneConfig",
    "EnergyConfig",
    "FlipConfig",
    "LearnConfig",
    "Scenario",
    "TetherConfig",
    "TwinConfig",
    "WorldConfig",
    "available_presets",
    "did_you_mean",
    "load_scenario",
    "parse_set",
]


class ConfigError(ValueError):
    """A user-caused configuration error; its message is one line for stderr."""


#: Most environment steps of one training run (learn.timesteps; train's --timesteps).
MAX_STEPS = 100_000_000
#: Largest configuration file read (--config): a Scenario is a few kB of TOML.
MAX_CONFIG_BYTES = 1 << 20
#: Longest Scenario name (it titles every table).
MAX_NAME_CHARS = 200
#: Other names of Scenario fields, accepted wherever a value is given (preset, --config,
#: --set, with_values, sweep files): name -> (stored field, factor: field = factor x value).
#: The paper states branches by diameter (Eq. 1-2); the Scenario stores the radius.
ALIASES: dict[str, tuple[str, float]] = {"branch.diameter_m": ("branch.radius_m", 0.5)}


def _p(
    default: float,
    *,
    gt: float | None = 0.0,
    ge: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    unit: str = "",
) -> Any:
    """A float field with bounds and a unit for the docs. Positive quantities name their
    floor (``ge``, docs/assumptions.md, "Lower bounds"), which replaces the open ``> 0``."""
    if ge is not None and gt == 0.0 and ge > 0.0:
        gt = None
    return field(default=default, metadata={"gt": gt, "ge": ge, "le": le, "lt": lt, "unit": unit})


def _i(default: int, *, ge: int = 1, le: int | None = None) -> Any:
    """An integer field with bounds."""
    return field(default=default, metadata={"ge": ge, "le": le, "int": True})


def _b(default: bool) -> Any:
    """A flag: ``true`` or ``false`` (files written before issue 21 gave 0 or 1: still read)."""
    return field(default=default, metadata={"bool": True})


def _c(default: str, choices: tuple[str, ...]) -> Any:
    """A field that takes one of a few names (``--set twin.rope_model=chain``)."""
    return field(default=default, metadata={"choices": choices})


@dataclass(frozen=True)
class WorldConfig:
    """The environment the drone flies in."""

    # Bounds: 10 g, 8x sea-level air; far beyond any perch (docs/assumptions.md, "Upper bounds").
    # Below: half the Moon's gravity and half the air at Mars' surface (0.020 kg/m^3), where
    # drones have flown; near 0 the wrap and swing times grow without bound (1e154 s).
    gravity_mps2: float = _p(STANDARD_GRAVITY_MPS2, gt=None, ge=0.8, unit="m/s^2", le=100.0)
    air_density_kg_m3: float = _p(1.225, gt=None, ge=0.01, unit="kg/m^3", le=10.0)  # ISA sea level


@dataclass(frozen=True)
class DroneConfig:
    """The drone of Table I (paper §IV)."""

    # Bounds: the largest heavy-lift multirotors and more (docs/assumptions.md, "Upper bounds").
    # Table I total take-off weight, without the kit
    mass_kg: float = _p(1.2, ge=0.02, unit="kg", le=100.0)
    diagonal_m: float = _p(0.45, ge=0.05, unit="m", le=5.0)  # Table I, motor-to-motor
    rotor_count: int = _i(4, ge=2, le=16)
    propeller_diameter_m: float = _p(0.2388, ge=0.02, unit="m", le=2.0)  # Table I: 9450, 9.4 in
    propeller_pitch_m: float = _p(0.127, ge=0.005, unit="m", le=2.0)  # Table I: 9450, 5.0 in
    # Table I: DJI 2312E 940 KV
    motor_kv_rpm_per_v: float = _p(940.0, ge=10.0, unit="rpm/V", le=50_000.0)
    # 2312E + 9450 on 4S: ~820 gf (DJI E305 data; docs/assumptions.md)
    max_thrust_per_rotor_n: float = _p(8.0, ge=0.05, unit="N", le=5_000.0)
    battery_cells: int = _i(4, le=24)  # Table I: 4S
    battery_capacity_mah: float = _p(1500.0, ge=10.0, unit="mAh", le=1e6)  # Table I: 1500 mAh
    cell_voltage_v: float = _p(3.7, ge=1.0, unit="V", le=5.0)  # LiPo nominal
    # central hub, for branch collisions
    body_radius_m: float = _p(0.06, ge=0.005, unit="m", le=2.0)
    # tether point below the CoM
    attach_offset_m: float = _p(0.05, ge=0.0, gt=None, unit="m", le=2.0)
    # roll axis (F450-class frame)
    inertia_xx_kg_m2: float = _p(0.011, ge=1e-06, unit="kg*m^2", le=1_000.0)
    inertia_yy_kg_m2: float = _p(0.011, ge=1e-06, unit="kg*m^2", le=1_000.0)
    inertia_zz_kg_m2: float = _p(0.021, ge=1e-06, unit="kg*m^2", le=1_000.0)
    drag_coefficient_kg_m: float = _p(0.03, ge=0.0, gt=None, unit="kg/m", le=100.0)  # F = -c |v| v
    # roll loop first-order lag
    attitude_time_constant_s: float = _p(0.05, ge=0.001, unit="s", le=10.0)
    # PX4 MC_ROLLRATE_MAX ~ 220 deg/s
    max_roll_rate_rad_s: float = _p(6.0, ge=0.1, unit="rad/s", le=100.0)
    max_tilt_rad: float = _p(0.6, ge=0.05, le=math.pi / 2, unit="rad")  # free-flight tilt limit
    # X frame: arms at 45 deg, rotor centres +-0.159 m in the roll plane (docs/assumptions.md).
    arm_angle_rad: float = _p(math.pi / 4, ge=0.01, le=math.pi / 2, unit="rad")
    # Propeller discs above the CoM: an F450's motor and prop adapter (docs/assumptions.md).
    rotor_plane_height_m: float = _p(0.03, ge=0.0, gt=None, unit="m", le=2.0)

    @property
    def max_thrust_n(self) -> float:
        """Collective thrust at full throttle [N]."""
        return self.rotor_count * self.max_thrust_per_rotor_n

    @property
    def battery_voltage_v(self) -> float:
        """Nominal pack voltage [V]."""
        return self.battery_cells * self.cell_voltage_v

    @property
    def rotor_radius_m(self) -> float:
        """Propeller radius [m]."""
        return 0.5 * self.propeller_diameter_m


@dataclass(frozen=True)
class TetherConfig:
    """The tether and the sensor weight at its end (paper §IV)."""

    # Bounds: 20 m, 20 wraps, mu <= 2, 50 kg weights (docs/assumptions.md, "Upper bounds").
    length_m: float = _p(1.6, ge=0.05, unit="m", le=20.0)  # §IV
    weight_mass_kg: float = _p(0.15, ge=0.001, unit="kg", le=50.0)  # §IV: 100-200 g
    weight_mass_min_kg: float = _p(0.10, ge=0.001, unit="kg", le=50.0)
    weight_mass_max_kg: float = _p(0.20, ge=0.001, unit="kg", le=50.0)
    wraps: int = _i(3, le=20)  # §V-A: three wraps
    # 3 mm braided cord
    linear_density_kg_m: float = _p(0.006, ge=0.0, gt=None, unit="kg/m", le=10.0)
    radius_m: float = _p(0.0015, ge=0.0001, unit="m", le=0.1)
    # Tether on wood: paracord on pine 0.28-0.31, synthetic ropes 0.2-0.4 (docs/assumptions.md).
    friction_coefficient: float = _p(0.3, ge=0.0, gt=None, le=2.0)
    # Bending EI of the twin's rope: a 3 mm braid is limp (docs/assumptions.md, "Bending").
    bending_stiffness_n_m2: float = _p(1e-5, ge=0.0, gt=None, unit="N*m^2", le=100.0)
    # Bending damping: small, it only takes the chain's kinks out (docs/assumptions.md, "Bending").
    bending_damping_n_m2_s: float = _p(2e-6, ge=0.0, gt=None, unit="N*m^2*s", le=100.0)
    # The twin's sensor weight: a sphere on the rope's end, ~150 g of brass (docs/assumptions.md).
    weight_radius_m: float = _p(0.02, ge=0.001, unit="m", le=1.0)

    @property
    def mass_kg(self) -> float:
        """Mass of the rope itself [kg]."""
        return self.linear_density_kg_m * self.length_m

    @property
    def kit_mass_kg(self) -> float:
        """What the perching kit adds to the drone: rope plus sensor weight [kg]."""
        return self.mass_kg + self.weight_mass_kg


@dataclass(frozen=True)
class BranchConfig:
    """The branch: a fixed horizontal cylinder along the world x axis (paper §V-A)."""

    # Bounds: a branch 2 m thick is a trunk; one under 1 cm is a wire or a twig that does not
    # hold a drone (a 5e-324 m one gave a 1.9e-322 m tether; docs/assumptions.md).
    # §V-A equivalent radius of the rectangular beam
    radius_m: float = _p(0.036, gt=None, ge=0.005, unit="m", le=1.0)

    @property
    def diameter_m(self) -> float:
        """Branch diameter d of Eq. 1-2 [m]."""
        return 2.0 * self.radius_m


@dataclass(frozen=True)
class FlipConfig:
    """The flip-over MDP (paper §III-B, §V-B); see flip/ and docs/assumptions.md."""

    # Bounds: an episode of <= 60 s x 1 kHz x 100 sub-steps (docs/assumptions.md, "Upper bounds").
    t_max_s: float = _p(10.0, ge=0.1, unit="s", le=60.0)  # §III-B: t_max = 10 s
    # policy rate (PX4 offboard set-points; docs/flip.md)
    control_rate_hz: float = _p(50.0, gt=None, ge=1.0, le=1_000.0, unit="Hz")
    # Sub-steps per control step: 10 (2 ms) keeps a free swing's energy (docs/assumptions.md).
    physics_substeps: int = _i(10, le=100)
    # "Low thrust" (§III-B): 25 % of full thrust = 8 N, 68 % of the weight (docs/assumptions.md).
    thrust_fraction: float = _p(0.25, ge=0.0, gt=None, le=1.0, unit="of max thrust")
    # action 1.0 = this set-point change
    max_roll_step_rad: float = _p(0.1, ge=0.001, unit="rad", le=math.pi)
    # §III-B sensor noise
    position_noise_std_m: float = _p(0.01, ge=0.0, gt=None, unit="m", le=10.0)
    # Share of L beside the branch at the flip start (§V-B), as the twin leaves it (docs/flip.md).
    start_distance_fraction: float = _p(0.549, ge=0.01, lt=1.0, unit="of tether length")
    # Start scatter of a Vicon-held hover, position and velocity (docs/flip.md, "MDP").
    start_position_jitter_m: float = _p(0.02, ge=0.0, gt=None, unit="m", le=10.0)
    start_velocity_jitter_mps: float = _p(0.05, ge=0.0, gt=None, unit="m/s", le=10.0)
    # Rope beyond taut at the flip start: the twin's drone holds it sagging 5 mm (docs/flip.md).
    start_slack_m: float = _p(0.005, ge=0.0, gt=None, unit="m", le=10.0)
    # t_I of R1 (§III-B), when the final point should be reached: the baseline disarms at 1.34 s.
    t_i_s: float = _p(1.5, ge=0.01, unit="s", le=60.0)
    # Disarm test: near the hanging rest point, roll near pi, slow (docs/assumptions.md, "Model").
    success_position_tolerance_m: float = _p(0.15, ge=0.001, unit="m", le=10.0)
    success_roll_tolerance_rad: float = _p(0.35, ge=0.001, unit="rad", le=math.pi)  # 20 deg
    disarm_speed_mps: float = _p(0.5, ge=0.001, unit="m/s", le=100.0)
    # Middle of the 2.0-2.3 rad/s band where the baseline succeeds >= 99 % (docs/flip.md).
    baseline_roll_rate_rad_s: float = _p(2.15, ge=0.01, unit="rad/s", le=100.0)
    # Weights of w1 R1 + w2 R2 at reset: R1 alone (Fig. 4); training sets them (docs/learning.md).
    reward_weight_r1: float = _p(1.0, ge=0.0, gt=None, le=1e6)
    reward_weight_r2: float = _p(0.0, ge=0.0, gt=None, le=1e6)


@dataclass(frozen=True)
class LearnConfig:
    """SAC training of the flip: curriculum (Fig. 4), randomisation (§V-E), SAC numbers.

    Fractions are of the run's total timesteps. See docs/learning.md, docs/assumptions.md.
    """

    # Bounds keep a run's work finite (docs/assumptions.md, "Upper bounds").

    # Curriculum (Fig. 4): R1 alone, a linear move, then the final weights (docs/assumptions.md).
    imitation_end_fraction: float = _p(0.1, ge=0.0, gt=None, le=1.0)
    transition_end_fraction: float = _p(0.4, ge=0.0, gt=None, le=1.0)
    final_weight_r1: float = _p(0.2, ge=0.0, gt=None, le=1e6)  # §III-B: "approximately 20 % R1"
    final_weight_r2: float = _p(0.8, ge=0.0, gt=None, le=1e6)  # "and 80 % R2"
    randomize: bool = _b(True)  # §V-E: per-episode draws in training
    free_length_spread: float = _p(0.2, ge=0.0, gt=None, lt=1.0)  # +-20 % free tether, §V-E
    thrust_spread: float = _p(0.2, ge=0.0, gt=None, lt=1.0)  # +-20 %: battery state, Fig. 9
    mass_spread: float = _p(0.1, ge=0.0, gt=None, lt=1.0)  # +-10 %: 100-200 g sensors, §IV
    position_noise_max_m: float = _p(0.02, ge=0.0, gt=None, unit="m", le=10.0)  # std, Fig. 8
    attitude_lag_min_s: float = _p(0.02, ge=0.001, unit="s", le=10.0)  # roll loop lag, Fig. 9
    attitude_lag_max_s: float = _p(0.10, ge=0.001, unit="s", le=10.0)
    dropout_max_fraction: float = _p(0.10, ge=0.0, gt=None, lt=1.0)  # Fig. 8 mocap gaps
    dropout_max_burst_s: float = _p(0.3, ge=0.0, gt=None, unit="s", le=60.0)
    # In a dropout the estimator that gives the velocity carries the position on with it
    # ("predicted"), or the last frame is held ("held") (docs/assumptions.md, "Mocap dropouts").
    dropout_position: str = _c("predicted", ("predicted", "held"))
    # SAC (stable-baselines3), sized for 2 CPU cores (docs/assumptions.md, BENCHMARKS.md).
    timesteps: int = _i(120_000, le=MAX_STEPS)
    # SAC's update: compiled ("numba", learn.compiled_sac) or torch's autograd (docs/learning.md)
    backend: str = _c("numba", ("numba", "torch"))
    n_envs: int = _i(16, le=256)
    hidden_units: int = _i(64, le=4096)  # two hidden layers, actor and critics
    learning_rate: float = _p(1e-3, ge=1e-07, le=1.0)
    # The rate at the run's end, falling from transition_end_fraction (docs/assumptions.md).
    learning_rate_final: float = _p(1e-3, ge=1e-07, le=1.0)
    batch_size: int = _i(256, le=16_384)
    buffer_size: int = _i(200_000, le=10_000_000)
    learning_starts: int = _i(2_000, ge=0, le=MAX_STEPS)
    gamma: float = _p(0.98, ge=0.01, lt=1.0)
    tau: float = _p(0.01, ge=1e-05, le=1.0)
    gradient_steps: int = _i(4, le=1_000)  # per vector step of n_envs transitions: 1 per 4
    # rewards of ~10-30 a step to ~0.1-0.3 for the critic
    reward_scale: float = _p(0.01, ge=1e-06, le=1e6)
    # SAC's entropy tuning: start, target (docs/assumptions.md, "Reward scale and SAC numbers")
    ent_coef_init: float = _p(1.0, ge=1e-06, le=1e6)
    target_entropy: float = _p(-3.0, gt=None, ge=-100.0, le=100.0)
    # The tail after a disarm folded into the disarm step, at tail_discount (docs/assumptions.md).
    fold_disarmed_tail: bool = _b(True)
    tail_discount: float = _p(1.0, ge=0.0, gt=None, le=1.0)
    critic_state: bool = _b(True)  # asymmetric critics (learn/critic.py; docs/learning.md)
    # Training cost per joule while armed, never in the score (docs/assumptions.md, "Energy cost")
    energy_weight: float = _p(1.0, ge=0.0, gt=None, unit="per J", le=1e6)
    torch_threads: int = _i(1, le=256)
    # Keep the best: evaluate, confirm, strike-check (docs/assumptions.md, "Best checkpoint").
    eval_interval: int = _i(5_000, le=MAX_STEPS)
    eval_episodes: int = _i(64, le=100_000)
    confirm_episodes: int = _i(500, ge=0, le=100_000)  # 0: no confirmation, no strike check
    # A would-be best meeting all five flies 30 000 flips for strikes: they see a rate of 1 in
    # 10 000 with 95 % probability, 1 - e^-3; one that misses another target the first 10 000.
    strike_check_episodes: int = _i(30_000, ge=0, le=100_000)  # 0: no strike check
    strike_screen_episodes: int = _i(10_000, ge=0, le=100_000)  # at most the check's
    checkpoint_interval: int = _i(20_000, le=MAX_STEPS)  # and on Ctrl-C (docs/learning.md)
    # The polish (learn/polish.py; docs/assumptions.md, "The polish"): OpenAI-ES on the score,
    # from the kept model of a SAC phase that met not all five targets; 0 generations: off.
    polish_generations: int = _i(80, ge=0, le=10_000)  # at most; it stops once all are met
    polish_pairs: int = _i(24, le=128)  # antithetic pairs per generation
    polish_sigma: float = _p(0.01, ge=1e-05, le=1.0)  # the perturbation's std, per weight
    polish_learning_rate: float = _p(0.003, ge=1e-06, le=1.0)  # Adam's step on the weights
    polish_nominal_episodes: int = _i(16, le=256)  # nominal flips per member (the return)
    polish_randomised_episodes: int = _i(64, le=512)  # randomised flips per member
    polish_widen: float = _p(1.25, ge=1.0, gt=None, le=3.0)  # of the randomisation ranges
    polish_eval_every: int = _i(5, le=10_000)  # generations between evaluations of the centre


@dataclass(frozen=True)
class ApproachConfig:
    """The approach and swing that wrap the tether (paper §III-A, §V-C)."""

    # Bounds: 100 m, 50 m/s, 10 g, holds <= 60 s: indoors or a garden (docs/assumptions.md).
    # §V-C: start 2.5 m from the target
    start_distance_m: float = _p(2.5, ge=0.1, unit="m", le=100.0)
    # Drone's share of the tether at first contact: 0.5 reads Eq. 2 exactly (docs/geometry.md).
    contact_fraction: float = _p(0.5, ge=0.01, lt=1.0)
    # Set-point speed limit: above the design's 4.9 m/s contact speed (docs/control_approach.md).
    max_speed_mps: float = _p(6.0, ge=0.05, unit="m/s", le=50.0)
    # Total acceleration limit; the 0.6 rad tilt limit binds first (docs/control_approach.md).
    max_accel_mps2: float = _p(8.0, ge=0.05, unit="m/s^2", le=100.0)
    # Wind-up acceleration: 0.39 rad of tilt leaves the limit room (docs/control_approach.md).
    swing_accel_mps2: float = _p(4.0, ge=0.05, unit="m/s^2", le=100.0)
    # Tether point's height in the wind-up, share of L: 0.65 clears the rotors (docs/twin.md).
    swing_height_fraction: float = _p(0.65, ge=0.01, lt=1.0)
    # Aimed theta of Eq. 1 at first contact (Fig. 3): pi/2, the twin's best (docs/geometry.md).
    contact_angle_rad: float = _p(0.5 * math.pi, ge=0.0, gt=None, le=0.5 * math.pi, unit="rad")
    # Weight's speed over the least taut-wrap speed: none short in the twin (docs/geometry.md).
    wrap_margin: float = _p(1.3, ge=1.0, gt=None, le=10.0)
    # Least tether tension before contact: a slack weight loses its speed (docs/assumptions.md).
    swing_min_tension_g: float = _p(0.3, ge=0.0, gt=None, unit="of m g", le=10.0)
    # Drone's top speed at contact: it brakes to rest in 0.5 m (docs/control_approach.md).
    swing_max_contact_speed_mps: float = _p(2.0, ge=0.0, gt=None, unit="m/s", le=50.0)
    # Wind-up start within this of start_distance_m, reached slowly (docs/control_approach.md).
    swing_start_tolerance_m: float = _p(1.5, ge=0.001, unit="m", le=100.0)
    # Sideways peak of the §V-E figure-of-eight, against §V-C's self-strike (docs/assumptions.md).
    figure8_amplitude_m: float = _p(0.1, ge=0.001, unit="m", le=10.0)
    # hover before and at the flip start
    hold_s: float = _p(1.0, ge=0.0, gt=None, unit="s", le=60.0)
    # Hover while the weight wraps: this x the Fig. 5 wrap time (docs/control_approach.md).
    wrap_wait_factor: float = _p(1.25, ge=1.0, gt=None, le=10.0)
    to_flip_s: float = _p(2.5, ge=0.1, unit="s", le=60.0)  # then round the branch to the flip start


@dataclass(frozen=True)
class EnergyConfig:
    """The energy budget (paper §III-C, Fig. 10)."""

    # Bounds: 10 kW payload, 1 GJ a perch (more than a battery holds; docs/assumptions.md).
    figure_of_merit: float = _p(0.65, ge=0.05, le=1.0)  # small multirotor props: 0.5-0.7
    motor_esc_efficiency: float = _p(0.75, ge=0.05, le=1.0)  # brushless motor x ESC at hover load
    depth_of_discharge: float = _p(0.8, ge=0.05, le=1.0)  # usable share of the LiPo capacity
    added_mass_fraction: float = _p(0.08, ge=0.0, gt=None, lt=10.0)  # §III-C: "about 8 %"
    # companion + sensor, disarmed
    perched_power_w: float = _p(2.0, ge=0.0, gt=None, unit="W", le=1e4)
    # extra per perch
    perch_manoeuvre_energy_j: float = _p(500.0, ge=0.0, gt=None, unit="J", le=1e9)
    avionics_power_w: float = _p(0.0, ge=0.0, gt=None, unit="W", le=1e4)  # added to hover power


@dataclass(frozen=True)
class TwinConfig:
    """The MuJoCo twin's model and numerics (twin/, docs/twin.md)."""

    # Bounds: steps >= 10 us, 400 capsules, 1000 iterations (docs/assumptions.md, "Upper bounds").

    # The rope: short sub-chains joined by connect equalities, or one serial chain (docs/twin.md).
    rope_model: str = _c("subchains", ("subchains", "chain"))
    subchain_segments: int = _i(6, ge=1, le=64)  # capsules per sub-chain
    # Capsules: short on the wound share, segment_taper x longer beyond it (docs/assumptions.md).
    segments: int = _i(72, ge=4, le=400)
    segment_taper: float = _p(3.0, ge=1.0, gt=None, le=100.0)
    wound_share: float = _p(0.55, ge=0.01, lt=None, le=1.0)
    # Step of the wrap, the flip and the hang: 2 ms went unstable (docs/twin.md, "Numerics").
    timestep_s: float = _p(0.001, gt=None, ge=1e-5, le=0.01, unit="s")
    # Step of the free swing and of the way round to the flip start (docs/twin.md, "Numerics").
    coarse_timestep_s: float = _p(0.002, gt=None, ge=1e-5, le=0.01, unit="s")
    # Step of the first contact's slap, with speculative contacts (docs/twin.md, "Numerics").
    impact_timestep_s: float = _p(0.0005, gt=None, ge=1e-5, le=0.01, unit="s")
    # the impact step within this of it
    approach_reach_m: float = _p(0.1, ge=0.001, unit="m", le=10.0)
    # How long the impact step lasts after the rope's first touch (docs/twin.md).
    impact_s: float = _p(0.3, ge=0.0, gt=None, unit="s", le=60.0)
    solver_iterations: int = _i(50, le=1_000)
    # Solver of the free swing: PGS 11 us against Newton's 85 (docs/twin.md, "Numerics").
    free_solver: str = _c("pgs", ("pgs", "newton"))
    # MuJoCo's noslip pass, 0: off; it made missions 30 % slower (docs/twin.md, "Numerics").
    noslip_iterations: int = _i(0, ge=0, le=1_000)
    # Friction rows 3x harder than normal ones: capstan onset -6 % (docs/twin.md, "Numerics").
    impratio: float = _p(3.0, ge=1.0, gt=None, le=100.0)
    # Armature of each rope joint: slows the chain's fastest modes (docs/twin.md, "Numerics").
    rope_armature_kg_m2: float = _p(1e-5, ge=0.0, gt=None, unit="kg*m^2", le=1.0)
    # Hard contacts: two steps, the least MuJoCo resolves; follows the step (docs/assumptions.md).
    contact_timeconst_s: float = _p(0.002, ge=2e-05, unit="s", le=1.0)
    # Contact impedance from 1 mm deep: the rope sinks about 0.5 mm at most (docs/assumptions.md).
    contact_dmax: float = _p(0.9999, ge=0.01, lt=1.0)
    # a straight piece of branch along x
    branch_length_m: float = _p(1.2, ge=0.05, unit="m", le=20.0)
    # Yaw reaction torque per newton of rotor thrust: 9-10 in props, ~0.016 m (docs/assumptions.md).
    rotor_torque_coefficient_m: float = _p(0.016, ge=0.0001, unit="m", le=1.0)
    # Axial EA of the rope, chain model only: 0 keeps it inextensible (docs/twin.md, "Numerics").
    rope_axial_stiffness_n: float = _p(0.0, ge=0.0, gt=None, unit="N", le=1e7)
    # Armature of the axial slide joints: slows the axial mode below the step (docs/twin.md).
    rope_axial_armature_kg: float = _p(5e-4, ge=0.0, gt=None, unit="kg", le=10.0)
    # The hang after the disarm; slip is judged over its second half (docs/assumptions.md, "Slip").
    hang_s: float = _p(3.0, ge=0.1, unit="s", le=60.0)
    # the wound rope's slide round the branch
    slip_tolerance_m: float = _p(0.03, ge=0.0001, unit="m", le=10.0)
    # A mission's Monte Carlo per run, uniform within these (docs/twin.md, "Perturbations").
    perturb_start_m: float = _p(0.1, ge=0.0, gt=None, unit="m", le=10.0)
    perturb_timing_spread: float = _p(0.03, ge=0.0, gt=None, lt=0.5)
    perturb_speed_spread: float = _p(0.05, ge=0.0, gt=None, lt=0.5)
    perturb_gust_n: float = _p(1.0, ge=0.0, gt=None, unit="N", le=1_000.0)
    perturb_gust_s: float = _p(0.5, ge=0.01, unit="s", le=60.0)
    perturb_position_noise_m: float = _p(0.005, ge=0.0, gt=None, unit="m", le=10.0)


@dataclass(frozen=True)
class ControlConfig:
    """The twin's geometric SE(3) controller (Lee et al. 2010; twin/control.py).

    Gains are closed-loop natural frequencies and damping ratios; twin/control.py turns them
    into k_x = m w^2, k_v = 2 zeta m w (position) and k_R = J w^2, k_W = 2 zeta J w
    (attitude), so they scale with the drone's mass and inertia (docs/control_approach.md).
    """

    # Bounds: 1000 rad/s loops, damping ratios <= 100, 10 kHz (docs/assumptions.md, "Upper bounds").

    # A 1 m step asks 0.57 rad of tilt, just under the 0.6 rad limit (docs/control_approach.md).
    position_frequency_rad_s: float = _p(2.5, ge=0.01, unit="rad/s", le=1_000.0)
    position_damping_ratio: float = _p(0.9, ge=0.01, le=100.0)
    # 8x the position loop; 1 / drone.attitude_time_constant_s (docs/control_approach.md).
    attitude_frequency_rad_s: float = _p(20.0, ge=0.1, unit="rad/s", le=1_000.0)
    # critical: no overshoot past the tilt limit
    attitude_damping_ratio: float = _p(1.0, ge=0.01, le=100.0)
    # Slower: yaw torque is rotor drag only, ~0.13 N m near hover (docs/control_approach.md).
    yaw_frequency_rad_s: float = _p(6.0, ge=0.01, unit="rad/s", le=1_000.0)
    # The twin controller's rate, zero-order hold between updates (docs/control_approach.md).
    rate_hz: float = _p(500.0, ge=10.0, unit="Hz", le=10_000.0)


#: The Scenario's sections by name, in file order (each a frozen dataclass of fields).
SECTIONS: dict[str, type] = {
    "world": WorldConfig,
    "drone": DroneConfig,
    "tether": TetherConfig,
    "branch": BranchConfig,
    "flip": FlipConfig,
    "approach": ApproachConfig,
    "energy": EnergyConfig,
    "learn": LearnConfig,
    "twin": TwinConfig,
    "control": ControlConfig,
}


@dataclass(frozen=True)
class Scenario:
    """Everything one perching problem needs; every module reads only this."""

    world: WorldConfig = field(default_factory=WorldConfig)
    drone: DroneConfig = field(default_factory=DroneConfig)
    tether: TetherConfig = field(default_factory=TetherConfig)
    branch: BranchConfig = field(default_factory=BranchConfig)
    flip: FlipConfig = field(default_factory=FlipConfig)
    approach: ApproachConfig = field(default_factory=ApproachConfig)
    energy: EnergyConfig = field(default_factory=EnergyConfig)
    learn: LearnConfig = field(default_factory=LearnConfig)
    twin: TwinConfig = field(default_factory=TwinConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    name: str = "default"

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain dict, TOML-shaped (sections of scalars)."""
        return {s: dataclasses.asdict(getattr(self, s)) for s in SECTIONS}

    def with_values(self, **sections: dict[str, Any]) -> Scenario:
        """A validated copy with some fields changed: ``sc.with_values(tether={"wraps": 2})``."""
        return validate(_apply(self, sections, source="with_values"))


# ---------------------------------------------------------------------------- building


def available_presets() -> list[str]:
    """Names of the presets shipped in ``tetherperch/presets``."""
    root = resources.files("tetherperch") / "presets"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _read_toml_text(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer beyond Python's 4300 digits
        raise ConfigError(
            f"{source}: malformed TOML ({exc}); expected a TOML file of [section] tables"
        ) from None


def _show(value: Any) -> str:
    """``repr(value)``, cut to 40 characters (a 400-digit number stays one short line)."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:37]}..."


def _read_config(path: Path) -> str:
    """The text of a --config file: a regular file of at most MAX_CONFIG_BYTES, UTF-8."""
    from tetherperch.io import read_small_text

    return read_small_text(
        path, "--config", MAX_CONFIG_BYTES, "a TOML file of a Scenario (a few kB)", ConfigError
    )


def _number_hint(value: Any) -> str:
    """What makes a typed number text, where a look-alike is why (a value copied from a PDF
    or a web page: a Unicode minus or dash, a decimal comma); else ""."""
    if not isinstance(value, str):
        return ""
    for ch, name in (("\u2212", "the minus sign U+2212"), ("\u2013", "the en dash U+2013")):
        if ch in value:
            return f" ({name} is not '-')"
    if re.fullmatch(r"[+-]?\d+,\d+", value.strip()):
        return " (write the decimal point as '.')"
    return ""


def _coerce(section: str, key: str, value: Any, target: Any, source: str) -> Any:
    """Convert a TOML or --set value to the field's type, or raise ConfigError."""
    name = f"{section}.{key}"
    if isinstance(target, str):
        if not isinstance(value, str) or (
            isinstance(value, _SetText) and not _BARE_NAME.fullmatch(value)
        ):
            raise ConfigError(f"{name} = {_show(value)} ({source}): expected a name")
        return str(value)
    if isinstance(target, bool):
        return _coerce_flag(name, value, source)
    if isinstance(value, bool):
        raise ConfigError(f"{name} = {_show(value)} ({source}): expected a number")
    if isinstance(target, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise ConfigError(
                f"{name} = {_show(value)} ({source}): expected an integer{_number_hint(value)}"
            )
        return value
    if isinstance(value, int | float):
        try:
            return float(value)
        except OverflowError:  # an integer of hundreds of digits
            raise ConfigError(
                f"{name} = {_show(value)} ({source}): too large for a float; expected a "
                "finite number"
            ) from None
    raise ConfigError(f"{name} = {_show(value)} ({source}): expected a number{_number_hint(value)}")


#: What a flag reads from a --set text that TOML left a string (``learn.randomize=True``).
_FLAG_WORDS = {"true": True, "false": False, "0": False, "1": True}


def _coerce_flag(name: str, value: Any, source: str) -> bool:
    """A flag's value: a bool, or the 0 / 1 of files and checkpoints from before issue 21
    (and, from --set, the words of :data:`_FLAG_WORDS`); anything else a ConfigError."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):  # a preset, --config or state.json of old
        return bool(value)
    if source == "--set" and isinstance(value, str) and value in _FLAG_WORDS:
        return _FLAG_WORDS[value]
    raise ConfigError(f"{name} = {_show(value)} ({source}): expected true or false")


def _bound_words(md: Mapping[str, Any], scale: float) -> str:
    """The bounds of a field's metadata, each times ``scale``: ``"> 0 and <= 2 m"``."""
    unit = f" {md['unit']}" if md.get("unit") else ""
    words = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    parts = [f"{w} {md[k] * scale:g}" for k, w in words.items() if md.get(k) is not None]
    return " and ".join(parts) + unit


def _from_alias(section: str, key: str, value: Any, current: Any, source: str) -> tuple[str, float]:
    """``(field, value)`` of an :data:`ALIASES` name, its bounds checked as the alias's own
    (``branch.diameter_m = 3``: expected <= 2 m, not radius_m's <= 1 m)."""
    target, factor = ALIASES[f"{section}.{key}"]
    name = target.split(".", 1)[1]
    given = _coerce(section, key, value, getattr(current, name), source)
    f = next(f for f in fields(current) if f.name == name)
    try:
        _check_field(section, f, given * factor)
    except ConfigError:
        expected = (
            "a finite number"
            if not math.isfinite(given)
            else _bound_words(f.metadata, 1.0 / factor)
        )
        raise ConfigError(
            f"{section}.{key} = {_show(given)} ({source}): expected {expected} "
            f"({section}.{key} = {1.0 / factor:g} x {target})"
        ) from None
    return name, given * factor


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean X?)`` for the choice closest to a misspelt ``word``, else "": the
    one that is ``word`` and a unit (``mass`` -> ``mass_kg``), or one a few letters off."""
    choices = sorted(choices)
    with_unit = [c for c in choices if c.startswith(f"{word}_")]
    close = with_unit[:1] if len(with_unit) == 1 else []
    close = close or difflib.get_close_matches(word, choices, n=1, cutoff=0.75)
    return f" (did you mean {close[0]}?)" if close else ""


def _apply(sc: Scenario, data: dict[str, Any], source: str) -> Scenario:
    """Overlay a TOML-shaped dict on a Scenario (unknown sections/keys are errors).

    An :data:`ALIASES` name sets its field; a table that gives both is an error."""
    changes: dict[str, Any] = {}
    for section, values in data.items():
        if section == "name":
            if not isinstance(values, str) or len(values) > MAX_NAME_CHARS:
                raise ConfigError(
                    f"name = {_show(values)} ({source}): expected a string of at most "
                    f"{MAX_NAME_CHARS} characters"
                )
            changes["name"] = values
            continue
        if section not in SECTIONS:
            raise ConfigError(
                f"{section}: unknown section{did_you_mean(section, SECTIONS)} ({source}); "
                f"expected one of {', '.join(SECTIONS)}"
            )
        if not isinstance(values, dict):
            raise ConfigError(f"{section} = {values!r} ({source}): expected a [{section}] table")
        current = changes.get(section, getattr(sc, section))
        known = {f.name for f in fields(current)}
        aliases = {a.split(".", 1)[1] for a in ALIASES if a.startswith(f"{section}.")}
        names = known | aliases
        updates = {}
        for key, value in values.items():
            if key in aliases:
                target, factor = ALIASES[f"{section}.{key}"]
                if target.split(".", 1)[1] in values:  # one quantity, given twice
                    raise ConfigError(
                        f"{section}.{key} and {target} ({source}): both given; expected "
                        f"one of the two ({section}.{key} = {1.0 / factor:g} x {target})"
                    )
                name, updates[name] = _from_alias(section, key, value, current, source)
                continue
            if key not in known:
                raise ConfigError(
                    f"{section}.{key}: unknown key{did_you_mean(key, names)} ({source}); "
                    f"expected one of {', '.join(sorted(names))}"
                )
            updates[key] = _coerce(section, key, value, getattr(current, key), source)
        changes[section] = replace(current, **updates)
    return replace(sc, **changes)


def parse_set(item: str) -> dict[str, Any]:
    """``section.key=value`` -> ``{section: {key: value}}`` with a TOML-parsed value."""
    lhs, eq, rhs = item.partition("=")
    section, dot, key = (s.strip() for s in lhs.partition("."))
    if not (eq and dot and section and key):
        raise ConfigError(f"--set {item!r}: expected section.key=value, e.g. tether.wraps=2")
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except ValueError:  # TOMLDecodeError, or an integer beyond Python's 4300 digits
        # the field's type names what was expected (_coerce): a bare name for the fields
        # that take one (twin.rope_model=chain), a number, true or false
        value = _SetText(rhs.strip())
    return {section: {key: value}}


class _SetText(str):
    """A ``--set`` value that is not TOML: the text as typed, for :func:`_coerce`."""


_BARE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")


def load_scenario(
    preset: str = "paper", config: str | Path | None = None, sets: list[str] | tuple[str, ...] = ()
) -> Scenario:
    """Build and validate a Scenario: preset, then the TOML file, then ``--set`` items.

    Raises:
        ConfigError: unknown preset, unreadable or malformed file, unknown key, bad value.
    """
    if preset not in available_presets():
        raise ConfigError(
            f"--preset {preset!r}: unknown preset; expected one of {', '.join(available_presets())}"
        )
    text = (resources.files("tetherperch") / "presets" / f"{preset}.toml").read_text()
    sc = _apply(
        Scenario(name=preset), _read_toml_text(text, f"preset {preset}"), f"preset {preset}"
    )
    if config is not None:
        path = Path(config)
        text = _read_config(path)
        sc = _apply(sc, _read_toml_text(text, repr(str(path))), repr(str(path)))
    for item in sets:
        sc = _apply(sc, parse_set(item), "--set")
    return validate(sc)


# ---------------------------------------------------------------------------- validation


def _check_field(section: str, f: dataclasses.Field, value: Any) -> None:
    name = f"{section}.{f.name}"
    md = f.metadata
    if not md:
        return
    if "bool" in md:
        if not isinstance(value, bool):  # a Scenario built by hand, not through _coerce
            raise ConfigError(f"{name} = {_show(value)}: expected true or false")
        return
    if "choices" in md:
        if value not in md["choices"]:
            raise ConfigError(f"{name} = {value!r}: expected one of {', '.join(md['choices'])}")
        return
    if not isinstance(value, int) and not math.isfinite(value):  # ints: exact, never inf
        raise ConfigError(f"{name} = {value!r}: expected a finite number")
    unit = f" {md['unit']}" if md.get("unit") else ""
    for key, ok, word in (
        ("gt", lambda b: value > b, ">"),
        ("ge", lambda b: value >= b, ">="),
        ("lt", lambda b: value < b, "<"),
        ("le", lambda b: value <= b, "<="),
    ):
        bound = md.get(key)
        if bound is not None and not ok(bound):
            raise ConfigError(f"{name} = {_show(value)}: expected {word} {bound:g}{unit}")


def validate(sc: Scenario) -> Scenario:
    """Check every field's bounds and the cross-field rules; return ``sc`` unchanged.

    Cross-field rules: the weight's range must contain its nominal mass, the tether must be
    at least as long as Eq. 2 asks for the wraps (L >= 2 n d pi, paper §III-A), and the
    twin's contact time constant must span two of its steps.
    """
    for section in SECTIONS:
        obj = getattr(sc, section)
        for f in fields(obj):
            _check_field(section, f, getattr(obj, f.name))
    t = sc.tether
    if not t.weight_mass_min_kg <= t.weight_mass_kg <= t.weight_mass_max_kg:
        raise ConfigError(
            f"tether.weight_mass_kg = {t.weight_mass_kg!r}: expected within "
            f"[tether.weight_mass_min_kg, tether.weight_mass_max_kg] = "
            f"[{t.weight_mass_min_kg:g}, {t.weight_mass_max_kg:g}] kg"
        )
    need = float(min_tether_length(sc.branch.diameter_m, t.wraps))  # Eq. 2
    if t.length_m < need:
        raise ConfigError(
            f"tether.length_m = {t.length_m!r}: expected >= {need:.4g} m, "
            f"Eq. 2 (L = 2 n d pi) for {t.wraps} wraps on a "
            f"{sc.branch.diameter_m:g} m branch"
        )
    if sc.flip.t_i_s >= sc.flip.t_max_s:
        raise ConfigError(
            f"flip.t_i_s = {sc.flip.t_i_s!r}: expected < flip.t_max_s = {sc.flip.t_max_s:g} s"
        )
    tw = sc.twin
    period = 1.0 / sc.control.rate_hz
    for key in ("timestep_s", "coarse_timestep_s", "impact_timestep_s"):
        dt = getattr(tw, key)
        steps = period / dt
        if dt > period or abs(steps - round(steps)) > 1e-6 * steps:
            raise ConfigError(
                f"twin.{key} = {dt!r}: expected a whole fraction of the control period "
                f"1 / control.rate_hz = {period:g} s"
            )
    if tw.contact_timeconst_s < 2.0 * tw.timestep_s:
        # MuJoCo clamps a contact time constant below two steps to two steps without a word.
        raise ConfigError(
            f"twin.contact_timeconst_s = {tw.contact_timeconst_s!r}: expected >= 2 x "
            f"twin.timestep_s = {2.0 * tw.timestep_s:g} s (MuJoCo resolves no faster contact)"
        )
    lc = sc.learn
    if lc.transition_end_fraction < lc.imitation_end_fraction:
        raise ConfigError(
            f"learn.transition_end_fraction = {lc.transition_end_fraction!r}: expected >= "
            f"learn.imitation_end_fraction = {lc.imitation_end_fraction:g}"
        )
    if lc.attitude_lag_max_s < lc.attitude_lag_min_s:
        raise ConfigError(
            f"learn.attitude_lag_max_s = {lc.attitude_lag_max_s!r}: expected >= "
            f"learn.attitude_lag_min_s = {lc.attitude_lag_min_s:g} s"
        )
    return sc
