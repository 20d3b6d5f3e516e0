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
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from tetherperch.constants import STANDARD_GRAVITY_MPS2
from tetherperch.physics.tether import min_tether_length

__all__ = [
    "ALIASES",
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
    """A float field with bounds (default: strictly positive) and a unit for the docs."""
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

    # Upper bounds (le/lt, every section): far beyond any drone that perches on a branch, so
    # that no product of them overflows a float and every count, rate and duration that sets
    # the work is bounded (docs/assumptions.md, "Upper bounds"). Here: 10 g, 8x sea-level air.
    gravity_mps2: float = _p(STANDARD_GRAVITY_MPS2, unit="m/s^2", le=100.0)
    air_density_kg_m3: float = _p(1.225, unit="kg/m^3", le=10.0)  # ISA sea level


@dataclass(frozen=True)
class DroneConfig:
    """The drone of Table I (paper §IV)."""

    # Bounds: heavy-lift multirotors stop near 100 kg, 5 m, 16 rotors (coaxial octo), 2 m
    # props, 5 kN per rotor, 24S packs of up to 1000 Ah, 5 V a cell (LiPo-HV 4.35 V); 100
    # rad/s is 3x an acro drone's roll rate; a 10 s attitude lag is no longer a multirotor.
    mass_kg: float = _p(1.2, unit="kg", le=100.0)  # Table I total take-off weight, without the kit
    diagonal_m: float = _p(0.45, unit="m", le=5.0)  # Table I, motor-to-motor
    rotor_count: int = _i(4, ge=2, le=16)
    propeller_diameter_m: float = _p(0.2388, unit="m", le=2.0)  # 9450: 9.4 in
    propeller_pitch_m: float = _p(0.127, unit="m", le=2.0)  # 9450: 5.0 in
    motor_kv_rpm_per_v: float = _p(940.0, unit="rpm/V", le=50_000.0)  # DJI 2312E 940 KV
    max_thrust_per_rotor_n: float = _p(
        8.0, unit="N", le=5_000.0
    )  # 2312E + 9450 on 4S: ~820 gf (DJI E305 data)
    battery_cells: int = _i(4, le=24)  # 4S
    battery_capacity_mah: float = _p(1500.0, unit="mAh", le=1e6)
    cell_voltage_v: float = _p(3.7, unit="V", le=5.0)  # LiPo nominal
    body_radius_m: float = _p(0.06, unit="m", le=2.0)  # central hub, for branch collisions
    attach_offset_m: float = _p(
        0.05, ge=0.0, gt=None, unit="m", le=2.0
    )  # tether point below the CoM
    inertia_xx_kg_m2: float = _p(0.011, unit="kg*m^2", le=1_000.0)  # roll axis (F450-class frame)
    inertia_yy_kg_m2: float = _p(0.011, unit="kg*m^2", le=1_000.0)
    inertia_zz_kg_m2: float = _p(0.021, unit="kg*m^2", le=1_000.0)
    drag_coefficient_kg_m: float = _p(0.03, ge=0.0, gt=None, unit="kg/m", le=100.0)  # F = -c |v| v
    attitude_time_constant_s: float = _p(0.05, unit="s", le=10.0)  # roll loop first-order lag
    max_roll_rate_rad_s: float = _p(6.0, unit="rad/s", le=100.0)  # PX4 MC_ROLLRATE_MAX ~ 220 deg/s
    max_tilt_rad: float = _p(0.6, le=math.pi / 2, unit="rad")  # free-flight tilt limit
    # Flip geometry (flip/dynamics.py). X frame (Pixhawk 4 quad-X default): each arm makes 45
    # deg with the roll axis, so in the roll (y-z) plane the rotor centres sit at
    # +-(diagonal/2) sin(45 deg) = +-0.159 m; the planar checks use that silhouette.
    arm_angle_rad: float = _p(math.pi / 4, le=math.pi / 2, unit="rad")
    # Propeller discs above the CoM along body z: F450 motor + prop adapter, ~3 cm.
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

    # Bounds: a tether a drone carries and swings (20 m; the design's wrap integration and
    # the twin's capsules scale with it), 20 wraps (Eq. 2 then asks for up to 20 m on a 7 cm
    # branch; exp(mu 2 pi n) stays finite), mu <= 2 (rubber on wood is ~1), 50 kg weights.
    length_m: float = _p(1.6, unit="m", le=20.0)  # §IV
    weight_mass_kg: float = _p(0.15, unit="kg", le=50.0)  # §IV: 100-200 g
    weight_mass_min_kg: float = _p(0.10, unit="kg", le=50.0)
    weight_mass_max_kg: float = _p(0.20, unit="kg", le=50.0)
    wraps: int = _i(3, le=20)  # §V-A: three wraps
    linear_density_kg_m: float = _p(
        0.006, ge=0.0, gt=None, unit="kg/m", le=10.0
    )  # 3 mm braided cord
    radius_m: float = _p(0.0015, unit="m", le=0.1)
    # Tether on wood: paracord 550 on a pine roller measured 0.28-0.31 (capstan tilt test,
    # IGKT forum "Measurement of the coefficient of friction for the capstan equation",
    # 2021); synthetic ropes on dry surfaces 0.2-0.4 (W. E. Brown, "Friction coefficients of
    # synthetic ropes", NUC 1977). See docs/assumptions.md.
    friction_coefficient: float = _p(0.3, ge=0.0, gt=None, le=2.0)
    # Bending of the twin's rope (twin/model.py: joint stiffness EI / segment length). A 3 mm
    # braided cord is limp: EI ~ 1e-5 N m^2 (a solid nylon rod of that size would be ~4e-4;
    # a braid's strands slide), so bending barely matters next to 1 N of tension.
    bending_stiffness_n_m2: float = _p(1e-5, ge=0.0, gt=None, unit="N*m^2", le=100.0)
    # Internal damping of bending; small, it only takes the chain's high-frequency kinks out.
    bending_damping_n_m2_s: float = _p(2e-6, ge=0.0, gt=None, unit="N*m^2*s", le=100.0)
    # Sensor weight as a sphere centred on the tether's end (twin); 150 g of brass is ~1.6 cm.
    weight_radius_m: float = _p(0.02, unit="m", le=1.0)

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

    # Bound: a branch 2 m thick is a trunk.
    radius_m: float = _p(0.036, unit="m", le=1.0)  # §V-A equivalent radius of the rectangular beam

    @property
    def diameter_m(self) -> float:
        """Branch diameter d of Eq. 1-2 [m]."""
        return 2.0 * self.radius_m


@dataclass(frozen=True)
class FlipConfig:
    """The flip-over MDP (paper §III-B, §V-B); see flip/ and docs/assumptions.md."""

    # Work bounds: an episode is t_max x control_rate_hz control steps of physics_substeps
    # sub-steps each: <= 60 s x 1 kHz x 100 (the paper's 10 s x 50 Hz x 10 is 5000); a rate
    # of 1e9 Hz asked for 74.5 GiB. Below 1 Hz a control step is longer than the flip.
    t_max_s: float = _p(10.0, unit="s", le=60.0)  # §III-B: t_max = 10 s
    control_rate_hz: float = _p(
        50.0, gt=None, ge=1.0, le=1_000.0, unit="Hz"
    )  # policy rate (PX4 offboard set-points)
    # Physics sub-steps per control step: 10 (2 ms) keeps a 10 s free swing within 0.01 %
    # of its energy (tests/test_flip_dynamics.py) and is half the cost of 20.
    physics_substeps: int = _i(10, le=100)
    # "Low thrust" (§III-B): 25 % of full thrust = 8 N, 68 % of the drone's weight.
    thrust_fraction: float = _p(0.25, ge=0.0, gt=None, le=1.0, unit="of max thrust")
    max_roll_step_rad: float = _p(0.1, unit="rad", le=math.pi)  # action 1.0 = this set-point change
    position_noise_std_m: float = _p(
        0.01, ge=0.0, gt=None, unit="m", le=10.0
    )  # §III-B sensor noise
    # The flip starts with the tether point level with the branch's bottom, this share of
    # the tether beside it (§III-B/§V-B: "L/2 to the side"). Measured in the twin: 100
    # perturbed figure-of-eight missions (docs/flip.md) left the CoM at y = -0.879 m (std
    # 0.012 m): the whip of the first turn pulls the drone's side of the rope longer than
    # L/2; 0.549 L = 0.878 m.
    start_distance_fraction: float = _p(0.549, lt=1.0, unit="of tether length")
    # Where the drone holds its start point: Vicon-held position/velocity scatter.
    start_position_jitter_m: float = _p(0.02, ge=0.0, gt=None, unit="m", le=10.0)
    start_velocity_jitter_mps: float = _p(0.05, ge=0.0, gt=None, unit="m/s", le=10.0)
    # Rope on the drone's side beyond taut at the start: the twin's drone holds the start on
    # a rope that sags, 5 mm (std 4 mm) in the same 100 missions (docs/flip.md).
    start_slack_m: float = _p(0.005, ge=0.0, gt=None, unit="m", le=10.0)
    # t_I of R1, when the final point should be reached: the baseline disarms at 1.34 s.
    t_i_s: float = _p(1.5, unit="s", le=60.0)
    # Success (disarm) test: near the hanging rest point, roll near pi, slow.
    success_position_tolerance_m: float = _p(0.15, unit="m", le=10.0)
    success_roll_tolerance_rad: float = _p(0.35, unit="rad", le=math.pi)  # 20 deg
    disarm_speed_mps: float = _p(0.5, unit="m/s", le=100.0)
    # Picked by hand from a sweep (flip/baseline.py, docs/flip.md): >= 99 % success from
    # 2.0 to 2.3 rad/s on 200 seeded episodes (0.05 apart); 2.15 is the middle of that band.
    baseline_roll_rate_rad_s: float = _p(2.15, unit="rad/s", le=100.0)
    # Reward weights w1 R1 + w2 R2 at reset; training changes them at run time (Fig. 4:
    # training starts on R1 alone).
    reward_weight_r1: float = _p(1.0, ge=0.0, gt=None, le=1e6)
    reward_weight_r2: float = _p(0.0, ge=0.0, gt=None, le=1e6)


@dataclass(frozen=True)
class LearnConfig:
    """SAC training of the flip: curriculum (Fig. 4), randomisation (§V-E), SAC numbers.

    Fractions are of the run's total timesteps. See docs/learning.md, docs/assumptions.md.
    """

    # Upper bounds keep a run's work finite (docs/assumptions.md, "Upper bounds").
    # Curriculum, Fig. 4: R1 alone, a linear move, then the final weights (docs/assumptions.md).
    imitation_end_fraction: float = _p(0.1, ge=0.0, gt=None, le=1.0)
    transition_end_fraction: float = _p(0.4, ge=0.0, gt=None, le=1.0)
    final_weight_r1: float = _p(0.2, ge=0.0, gt=None, le=1e6)  # §III-B: "approximately 20 % R1"
    final_weight_r2: float = _p(0.8, ge=0.0, gt=None, le=1e6)  # "and 80 % R2"
    randomize: bool = _b(True)  # §V-E: per-episode draws in training
    free_length_spread: float = _p(0.2, ge=0.0, gt=None, lt=1.0)  # +-20 % free tether, §V-E
    thrust_spread: float = _p(0.2, ge=0.0, gt=None, lt=1.0)  # +-20 %: battery state, Fig. 9
    mass_spread: float = _p(0.1, ge=0.0, gt=None, lt=1.0)  # +-10 %: 100-200 g sensors, §IV
    position_noise_max_m: float = _p(0.02, ge=0.0, gt=None, unit="m", le=10.0)  # std, Fig. 8
    attitude_lag_min_s: float = _p(0.02, unit="s", le=10.0)  # roll loop lag, Fig. 9
    attitude_lag_max_s: float = _p(0.10, unit="s", le=10.0)
    dropout_max_fraction: float = _p(0.10, ge=0.0, gt=None, lt=1.0)  # Fig. 8 mocap gaps
    dropout_max_burst_s: float = _p(0.3, ge=0.0, gt=None, unit="s", le=60.0)
    # SAC (stable-baselines3), sized for 2 CPU cores (docs/learning.md, BENCHMARKS.md).
    timesteps: int = _i(120_000, le=MAX_STEPS)
    n_envs: int = _i(16, le=256)
    hidden_units: int = _i(64, le=4096)  # two hidden layers, actor and critics
    learning_rate: float = _p(1e-3, le=1.0)
    # linear fall from transition_end_fraction to the end (learn/schedule.py); = rate: constant
    learning_rate_final: float = _p(1e-3, le=1.0)
    batch_size: int = _i(256, le=16_384)
    buffer_size: int = _i(200_000, le=10_000_000)
    learning_starts: int = _i(2_000, ge=0, le=MAX_STEPS)
    gamma: float = _p(0.98, lt=1.0)
    tau: float = _p(0.01, le=1.0)
    gradient_steps: int = _i(4, le=1_000)  # per vector step of n_envs transitions: 1 per 4
    reward_scale: float = _p(0.01, le=1e6)  # rewards of ~10-30 a step to ~0.1-0.3 for the critic
    # SAC's entropy tuning: start value and target (docs/assumptions.md, "Reward scale and SAC")
    ent_coef_init: float = _p(1.0, le=1e6)
    target_entropy: float = _p(-3.0, gt=None, ge=-100.0, le=100.0)
    # The hanging tail after a disarm folded into the disarm step (learn/buffer.py;
    # docs/assumptions.md, "The disarmed tail of an episode"), and its discount (1: the score's).
    fold_disarmed_tail: bool = _b(True)
    tail_discount: float = _p(1.0, ge=0.0, gt=None, le=1.0)
    critic_state: bool = _b(True)  # asymmetric critics (learn/critic.py; docs/learning.md)
    # training cost per joule while armed, never in the score (docs/assumptions.md, "Energy cost")
    energy_weight: float = _p(1.0, ge=0.0, gt=None, unit="per J", le=1e6)
    torch_threads: int = _i(1, le=256)
    # Keep the best (docs/assumptions.md, "Best checkpoint"): evaluations every eval_interval
    # steps on eval_episodes, a confirmation on confirm_episodes, then the strike check's
    # randomised episodes (0: none); checkpoints every checkpoint_interval steps.
    eval_interval: int = _i(5_000, le=MAX_STEPS)
    eval_episodes: int = _i(64, le=100_000)
    confirm_episodes: int = _i(500, ge=0, le=100_000)
    strike_check_episodes: int = _i(10_000, ge=0, le=100_000)
    checkpoint_interval: int = _i(20_000, le=MAX_STEPS)


@dataclass(frozen=True)
class ApproachConfig:
    """The approach and swing that wrap the tether (paper §III-A, §V-C)."""

    # Bounds: an indoor or garden approach (100 m, 50 m/s, 10 g), holds of up to a minute.
    start_distance_m: float = _p(2.5, unit="m", le=100.0)  # §V-C: start 2.5 m from the target
    # Share of the tether on the drone's side of the first contact point: 0.5 makes Eq. 2
    # exactly "the weight's half makes n wraps" and puts the drone L/2 beside the branch
    # after wrapping (§III-B, §V-B). docs/geometry.md.
    contact_fraction: float = _p(0.5, lt=1.0)
    # Set-point limits of approach/ (tilt: drone.max_tilt_rad, tilt ~ atan(a_h / (g + a_z))).
    # 6 m/s: above the design's 4.9 m/s contact speed, an indoor-arena top speed.
    max_speed_mps: float = _p(6.0, unit="m/s", le=50.0)
    # Total acceleration; the tilt limit (0.6 rad: 6.7 m/s^2 horizontal) binds first.
    max_accel_mps2: float = _p(8.0, unit="m/s^2", le=100.0)
    # The wind-up and throw (approach/windup.py): the drone's acceleration along the swing
    # line (4 m/s^2: 0.39 rad of tilt, leaving the 0.6 rad limit room for the feedback and
    # the tether's pull), the least tether tension before contact (0.3 m g: a weight thrown
    # above the drone falls slack and loses its speed when the tether snaps taut), the
    # drone's largest speed at contact (2 m/s: it brakes at A in 0.5 m; a 7 m/s fly-over
    # yanked the wrapped chain unstable, docs/twin.md) and how far the wind-up's start may
    # sit from start_distance_m (the drone first moves there slowly, over two swing periods,
    # so that the weight hangs still when the wind-up begins).
    swing_accel_mps2: float = _p(4.0, unit="m/s^2", le=100.0)
    # The tether point's height above the branch axis through the wind-up, as a share of the
    # tether: the tether first touches the branch this far along it (the drone side), the
    # weight keeps 1 - f. 0.65 puts the drone 1.04 m above the branch on the paper design;
    # the whip of the first turn pulls it down about 0.25 m while the weight comes over the
    # top. With strikes looked for at every control tick the weight grazed a rotor in 4 of
    # 10 perturbed missions at 0.6, in none of 10 at 0.62 and none of 100 at 0.65; with the
    # design's 0.5 it struck or wound round the drone's side in most (docs/twin.md). The
    # weight's side (0.56 m) still holds the capstan's two turns; the drone's side winds on.
    swing_height_fraction: float = _p(0.65, lt=1.0)
    # The wind-up aims the tether's first contact at this theta of Eq. 1 [0, pi/2], the
    # drone's side of the tether straight from the contact point (Fig. 3), and throws the
    # weight at the least speed at or above this multiple of the least speed that keeps the
    # tether taut over the wraps (Eq. 1 made sufficient, docs/geometry.md). Both from the
    # twin (docs/geometry.md, src/tetherperch/evidence/contact_angle_study.json): aimed at
    # 0, pi/8 or pi/4 the approach wound the capstan's turns in none of 50 perturbed
    # figure-of-eight runs, at 3 pi/8 in 24, at pi/2 in 50; at pi/2 with margin 1.15 9 of
    # 30 runs fell short of speed, at 1.25 1 of 30, at 1.30 and 1.34 (its reach) none.
    contact_angle_rad: float = _p(0.5 * math.pi, ge=0.0, gt=None, le=0.5 * math.pi, unit="rad")
    wrap_margin: float = _p(1.3, ge=1.0, gt=None, le=10.0)
    swing_min_tension_g: float = _p(0.3, ge=0.0, gt=None, unit="of m g", le=10.0)
    swing_max_contact_speed_mps: float = _p(2.0, ge=0.0, gt=None, unit="m/s", le=50.0)
    swing_start_tolerance_m: float = _p(1.5, unit="m", le=100.0)
    # §V-E figure-of-eight: during the wind-up the drone also moves sideways (x) one period
    # of a sine of this amplitude, so that its path is a figure of eight seen from above and
    # the weight reaches the branch moving sideways: it passes beside the tether's drone side
    # instead of through it (the paper's in-plane self-strike, §V-C).
    figure8_amplitude_m: float = _p(0.1, unit="m", le=10.0)
    hold_s: float = _p(
        1.0, ge=0.0, gt=None, unit="s", le=60.0
    )  # hover before and at the flip start
    # Hover above the branch while the weight wraps: this multiple of the Fig. 5 wrap time
    # (design_summary), then round the branch to the flip start in to_flip_s.
    wrap_wait_factor: float = _p(1.25, ge=1.0, gt=None, le=10.0)
    to_flip_s: float = _p(2.5, unit="s", le=60.0)


@dataclass(frozen=True)
class EnergyConfig:
    """The energy budget (paper §III-C, Fig. 10)."""

    # Bounds: 10 kW of payload power, 1 GJ a perch (more than any battery holds: never pays).
    figure_of_merit: float = _p(0.65, le=1.0)  # small multirotor props: 0.5-0.7
    motor_esc_efficiency: float = _p(0.75, le=1.0)  # brushless motor x ESC at hover load
    depth_of_discharge: float = _p(0.8, le=1.0)  # usable share of the LiPo capacity
    added_mass_fraction: float = _p(0.08, ge=0.0, gt=None, lt=10.0)  # §III-C: "about 8 %"
    perched_power_w: float = _p(
        2.0, ge=0.0, gt=None, unit="W", le=1e4
    )  # companion + sensor, disarmed
    perch_manoeuvre_energy_j: float = _p(
        500.0, ge=0.0, gt=None, unit="J", le=1e9
    )  # extra per perch
    avionics_power_w: float = _p(0.0, ge=0.0, gt=None, unit="W", le=1e4)  # added to hover power


@dataclass(frozen=True)
class TwinConfig:
    """The MuJoCo twin's model and numerics (twin/, docs/twin.md)."""

    # Work bounds: a mission is ~20 s of steps of at least 10 us (2 M steps), 400 capsules
    # (the serial chain costs N^2 a step), 1000 solver iterations, holds up to a minute.
    # How the rope is built (twin/model.py, docs/twin.md): "subchains", short ball-joint
    # chains of ``subchain_segments`` capsules joined end to end by connect equalities (each
    # chain's mass matrix is small and dense, the whole sparse), or "chain", one serial chain
    # nested under the drone (a dense mass matrix of 3 N + 6 dofs: about N^2 per step).
    rope_model: str = _c("subchains", ("subchains", "chain"))
    subchain_segments: int = _i(6, ge=1, le=64)
    # Capsules of the rope (twin/model.py, docs/twin.md): short ones over the share
    # ``wound_share`` of the tether from the weight's end, where it winds on the branch (0.03-0.78
    # m of the 1.6 m rope in the paper missions), long ones on the drone's side, long / short =
    # ``segment_taper``. A wound polygon of chords of angle theta holds as if mu were
    # mu r_b / (rho tan(theta/2) / (theta/2)) (docs/flip.md): 1.56 cm chords lose 3 %, the 3.7 cm
    # of 48 tapered capsules lost 12 % (the twin slipped where a cord would hold).
    segments: int = _i(72, ge=4, le=400)
    segment_taper: float = _p(3.0, ge=1.0, gt=None, le=100.0)
    wound_share: float = _p(0.55, lt=None, le=1.0)
    # Steps (twin/phases.py, docs/twin.md): ``timestep_s`` for the wrap, the flip and the
    # hang (at 2 ms the flip went unstable in 3 of 5 missions, the hang in 1 of 100);
    # ``coarse_timestep_s`` while the rope swings free before it comes within
    # ``approach_reach_m`` of the branch and for the way round to the flip start;
    # ``impact_timestep_s``, with MuJoCo's
    # speculative contacts, from that approach until ``impact_s`` after the rope's first
    # touch (the slap of the first contact: at 1 ms steps it sank capsule centres up to
    # 2 mm into the branch, at 2 ms up to 28 mm; the speculative contacts stay on to the end
    # of the wrap). Each must divide the control period.
    timestep_s: float = _p(0.001, gt=None, ge=1e-5, le=0.01, unit="s")
    coarse_timestep_s: float = _p(0.002, gt=None, ge=1e-5, le=0.01, unit="s")
    impact_timestep_s: float = _p(0.0005, gt=None, ge=1e-5, le=0.01, unit="s")
    approach_reach_m: float = _p(0.1, unit="m", le=10.0)
    impact_s: float = _p(0.3, ge=0.0, gt=None, unit="s", le=60.0)
    solver_iterations: int = _i(50, le=1_000)
    # The solver while the rope swings free (no contact: the sub-chains' junctions alone):
    # PGS solves those 21 rows in 11 us, Newton in 85 us (docs/twin.md); every phase with
    # contacts uses Newton, which is faster and surer there.
    free_solver: str = _c("pgs", ("pgs", "newton"))
    # Friction (docs/twin.md, the capstan study): elliptic cones with impratio 3 make the
    # frictional rows 3x harder than the normal ones, so the rope creeps less round the
    # branch under load: the capstan's onset -6 % of exp(mu phi) (impratio 1: -18 %; 10:
    # -5 %, 3 % slower missions). The noslip post-pass (0: off) made missions 30 % slower.
    noslip_iterations: int = _i(0, ge=0, le=1_000)
    impratio: float = _p(3.0, ge=1.0, gt=None, le=100.0)
    # Rotor inertia added to each ball joint: the 0.24 g capsules between a 150 g weight and a
    # 1.2 kg drone make the chain stiff; 1e-5 kg m^2 slows its fastest modes (the flown wrap
    # whips the weight round at 50 rad/s: with 1e-6 it went unstable at 0.5 ms) and is
    # < 1e-2 of the weight's inertia about any joint at >= 3 cm; it also brought the wrap
    # times within 1-3 % of the ODE (docs/twin.md).
    rope_armature_kg_m2: float = _p(1e-5, ge=0.0, gt=None, unit="kg*m^2", le=1.0)
    # Hard contacts: a 0.2 g capsule bent round the branch under T feels T / m ~ 1e5 m/s^2,
    # and MuJoCo's soft contact sinks by (1 - d) a / (d k): the defaults (0.02 s, d = 0.95)
    # let the rope sink 2 cm or pass through; d = 0.9999 and a time constant of two steps
    # (the least MuJoCo's soft contacts resolve; it scales with the step, twin/sim.py) keep
    # it within about 0.5 mm. A rope pressed or sliding into the branch sinks by about its
    # speed times the time constant (docs/twin.md).
    contact_timeconst_s: float = _p(0.002, unit="s", le=1.0)
    contact_dmax: float = _p(0.9999, lt=1.0)
    branch_length_m: float = _p(1.2, unit="m", le=20.0)  # a straight piece of branch along x
    # Yaw reaction torque per newton of rotor thrust (9-10 in props: ~0.016 m).
    rotor_torque_coefficient_m: float = _p(0.016, unit="m", le=1.0)
    # Axial compliance of the tether (EA, N): 0 keeps the chain inextensible (every study and
    # test so far). > 0 adds a slide joint per capsule with stiffness EA / l and critical
    # damping, so a yank stretches the rope instead of meeting a rigid chain: a 7 m/s
    # fly-over ran stable with EA = 300 N and went unstable inextensible (docs/twin.md).
    rope_axial_stiffness_n: float = _p(0.0, ge=0.0, gt=None, unit="N", le=1e7)
    # Armature on those slide joints: slows the axial mode sqrt(k / m) below what the step
    # resolves (it acts along the rope only); 0.5 g per capsule in the fly-over probe.
    rope_axial_armature_kg: float = _p(5e-4, ge=0.0, gt=None, unit="kg", le=10.0)
    # The perch (twin/perch.py): after the disarm the drone hangs this long, and the rope has
    # slipped if the weight rose or the drone dropped by more than the tolerance over its
    # second half (the first half lets the swing after the disarm settle).
    hang_s: float = _p(3.0, unit="s", le=60.0)
    slip_tolerance_m: float = _p(0.03, unit="m", le=10.0)
    # The mission's Monte Carlo (twin/mission.py), per run, uniform within: the start
    # position off the §V-C point (horizontal), the wind-up's timing and acceleration (so its
    # contact speed) as fractions, a horizontal wind gust on the drone (force, duration: a
    # 1 N gust is 7 % of the drone's weight), and the motion-capture noise (std) on the
    # position the approach loop feeds back (a Vicon arena: millimetres).
    perturb_start_m: float = _p(0.1, ge=0.0, gt=None, unit="m", le=10.0)
    perturb_timing_spread: float = _p(0.03, ge=0.0, gt=None, lt=0.5)
    perturb_speed_spread: float = _p(0.05, ge=0.0, gt=None, lt=0.5)
    perturb_gust_n: float = _p(1.0, ge=0.0, gt=None, unit="N", le=1_000.0)
    perturb_gust_s: float = _p(0.5, unit="s", le=60.0)
    perturb_position_noise_m: float = _p(0.005, ge=0.0, gt=None, unit="m", le=10.0)


@dataclass(frozen=True)
class ControlConfig:
    """The twin's geometric SE(3) controller (Lee et al. 2010; twin/control.py).

    Gains are closed-loop natural frequencies and damping ratios; twin/control.py turns them
    into k_x = m w^2, k_v = 2 zeta m w (position) and k_R = J w^2, k_W = 2 zeta J w
    (attitude), so they scale with the drone's mass and inertia (docs/control_approach.md).
    """

    # Bounds: 1000 rad/s loops, damping ratios up to 100, a 10 kHz controller (the twin's
    # step, >= 10 us, must divide its period).
    # A 1 m step asks w^2 = 6.25 m/s^2 at first, tan^-1(6.25 / 9.81) = 0.57 rad: just under
    # the 0.6 rad tilt limit; settles (2 %) in about 4 / (zeta w) = 1.8 s.
    position_frequency_rad_s: float = _p(2.5, unit="rad/s", le=1_000.0)
    position_damping_ratio: float = _p(0.9, le=100.0)
    # 8x the position loop (cascade separation); 1 / drone.attitude_time_constant_s (0.05 s),
    # the flip MDP's roll lag. A roll step of pi/2 saturates the rotors; the mixer keeps the
    # torque's direction.
    attitude_frequency_rad_s: float = _p(20.0, unit="rad/s", le=1_000.0)
    attitude_damping_ratio: float = _p(1.0, le=100.0)  # critical: no overshoot past the tilt limit
    # Yaw torque comes from the rotor drag (twin.rotor_torque_coefficient_m): 16 mN m per N,
    # ~0.13 N m at hover spread, so yaw is slower.
    yaw_frequency_rad_s: float = _p(6.0, unit="rad/s", le=1_000.0)
    # Controller update rate in the twin (zero-order hold between updates); PX4's attitude
    # loop runs at 250-1000 Hz.
    rate_hz: float = _p(500.0, unit="Hz", le=10_000.0)


_SECTIONS: dict[str, type] = {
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
        return {s: dataclasses.asdict(getattr(self, s)) for s in _SECTIONS}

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


def _coerce(section: str, key: str, value: Any, target: Any, source: str) -> Any:
    """Convert a TOML or --set value to the field's type, or raise ConfigError."""
    name = f"{section}.{key}"
    if isinstance(target, str):
        if not isinstance(value, str):
            raise ConfigError(f"{name} = {value!r} ({source}): expected a name")
        return value
    if isinstance(target, bool):
        return _coerce_flag(name, value, source)
    if isinstance(value, bool):
        raise ConfigError(f"{name} = {_show(value)} ({source}): expected a number")
    if isinstance(target, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise ConfigError(f"{name} = {_show(value)} ({source}): expected an integer")
        return value
    if isinstance(value, int | float):
        try:
            return float(value)
        except OverflowError:  # an integer of hundreds of digits
            raise ConfigError(
                f"{name} = {_show(value)} ({source}): too large for a float; expected a "
                "finite number"
            ) from None
    raise ConfigError(f"{name} = {_show(value)} ({source}): expected a number")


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
        if section not in _SECTIONS:
            raise ConfigError(
                f"{section}: unknown section ({source}); expected one of {', '.join(_SECTIONS)}"
            )
        if not isinstance(values, dict):
            raise ConfigError(f"{section} = {values!r} ({source}): expected a [{section}] table")
        current = changes.get(section, getattr(sc, section))
        known = {f.name for f in fields(current)}
        aliases = {a.split(".", 1)[1] for a in ALIASES if a.startswith(f"{section}.")}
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
                    f"{section}.{key}: unknown key ({source}); expected one of "
                    f"{', '.join(sorted(known | aliases))}"
                )
            updates[key] = _coerce(section, key, value, getattr(current, key), source)
        changes[section] = replace(current, **updates)
    return replace(sc, **changes)


def parse_set(item: str) -> dict[str, Any]:
    """``section.key=value`` -> ``{section: {key: value}}`` with a TOML-parsed value."""
    if "=" not in item or "." not in item.split("=", 1)[0]:
        raise ConfigError(f"--set {item!r}: expected section.key=value, e.g. tether.wraps=2")
    lhs, rhs = item.split("=", 1)
    section, key = (s.strip() for s in lhs.split(".", 1))
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except ValueError:  # TOMLDecodeError, or an integer beyond Python's 4300 digits
        if not _BARE_NAME.fullmatch(rhs.strip()):
            raise ConfigError(f"--set {section}.{key}={_show(rhs)}: expected a number") from None
        value = rhs.strip()  # a bare name, for the fields that take one (twin.rope_model=chain)
    return {section: {key: value}}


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
    for section in _SECTIONS:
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
