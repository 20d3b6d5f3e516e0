"""Energy budget of tethered perching (paper §III-C, Fig. 10).

Hover power from momentum (actuator-disc) theory, corrected by a figure of merit for the
propellers and an efficiency for motors and ESCs; usable battery energy from capacity, nominal
voltage and depth of discharge; flight time; the cost of the perching kit and the share of the
operating time that must be spent perched for the kit to pay for itself.

Everything broadcasts over numpy arrays (thrust, mass, perching share).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from tetherperch.config import Scenario

__all__ = [
    "EnergyBudget",
    "break_even_perch_share",
    "electrical_power_w",
    "energy_budget",
    "flight_time_s",
    "hover_power_w",
    "ideal_induced_power_w",
    "kit_mass_fraction",
    "operating_time_s",
    "usable_energy_j",
]


def ideal_induced_power_w(
    thrust_n: ArrayLike, disk_area_m2: float, air_density_kg_m3: float
) -> np.ndarray:
    """Momentum theory: ideal power to make ``thrust_n`` over a total disc area.

    P = T^(3/2) / sqrt(2 rho A) for thrust shared equally by the rotors (A is the sum of the
    rotor disc areas). Negative thrust is not physical here and is clipped to zero.
    """
    t = np.clip(np.asarray(thrust_n, dtype=float), 0.0, None)
    return t**1.5 / np.sqrt(2.0 * air_density_kg_m3 * disk_area_m2)


def _disk_area_m2(sc: Scenario) -> float:
    return sc.drone.rotor_count * np.pi * sc.drone.rotor_radius_m**2


def electrical_power_w(thrust_n: ArrayLike, sc: Scenario) -> np.ndarray:
    """Electrical power drawn from the battery for a collective thrust [W].

    P_el = P_ideal / (FM * eta_motor_esc) + P_avionics. Used for hover (thrust = m g) and for
    the flip's energy integral (thrust as commanded each step).
    """
    e = sc.energy
    ideal = ideal_induced_power_w(thrust_n, _disk_area_m2(sc), sc.world.air_density_kg_m3)
    return ideal / (e.figure_of_merit * e.motor_esc_efficiency) + e.avionics_power_w


def hover_power_w(sc: Scenario, mass_kg: ArrayLike | None = None) -> np.ndarray:
    """Electrical hover power of a drone of ``mass_kg`` (default: the Scenario's drone) [W]."""
    m = sc.drone.mass_kg if mass_kg is None else np.asarray(mass_kg, dtype=float)
    return electrical_power_w(np.asarray(m) * sc.world.gravity_mps2, sc)


def usable_energy_j(sc: Scenario) -> float:
    """Usable battery energy: capacity x nominal voltage x depth of discharge [J]."""
    d = sc.drone
    return (
        d.battery_capacity_mah * 1e-3 * 3600.0 * d.battery_voltage_v * sc.energy.depth_of_discharge
    )


def flight_time_s(sc: Scenario, mass_kg: ArrayLike | None = None) -> np.ndarray:
    """Hover flight time on the usable energy [s]."""
    return usable_energy_j(sc) / hover_power_w(sc, mass_kg)


def operating_time_s(
    sc: Scenario, perch_share: ArrayLike, added_mass_fraction: float, perches: ArrayLike = 1.0
) -> np.ndarray:
    """Total operating time (flying + perched) on one battery [s].

    The time splits into a share ``p`` perched (at the perched power) and ``1 - p`` flying
    (at the hover power of the drone with the added mass); each perch also costs the
    manoeuvre energy (``perches`` of them per battery, counted even at ``p = 0`` so that the
    curve is continuous). With ``added_mass_fraction = 0``, ``p = 0`` and ``perches = 0`` this
    is the free drone's flight time.

        T = (E - k E_perch) / ((1 - p) P_hover(m (1 + f)) + p P_perched)
    """
    p = np.asarray(perch_share, dtype=float)
    k = np.asarray(perches, dtype=float)
    e = sc.energy
    p_fly = hover_power_w(sc, sc.drone.mass_kg * (1.0 + added_mass_fraction))
    energy = usable_energy_j(sc) - k * e.perch_manoeuvre_energy_j
    return np.clip(energy, 0.0, None) / ((1.0 - p) * p_fly + p * e.perched_power_w)


def break_even_perch_share(sc: Scenario, added_mass_fraction: float, perches: float = 1.0) -> float:
    """The perched share of operating time at which the kit drone lasts as long as the free one.

    Solves T_kit(p) = T_free for p (the operating-time expression is linear in p in its
    denominator), paper §III-C: "at least 12 % perching time to achieve energy-saving
    benefits". Returns ``inf`` when no share can pay the kit back (the perch energy eats the
    battery, or perching draws as much as flying).
    """
    e = sc.energy
    p_free = float(hover_power_w(sc))
    p_kit = float(hover_power_w(sc, sc.drone.mass_kg * (1.0 + added_mass_fraction)))
    energy = usable_energy_j(sc)
    # (1 - p) P_kit + p P_perched = P_free (E - k E_perch) / E
    target = p_free * (energy - perches * e.perch_manoeuvre_energy_j) / energy
    if target <= e.perched_power_w or p_kit <= e.perched_power_w:
        return float("inf")
    share = (p_kit - target) / (p_kit - e.perched_power_w)
    return float(max(share, 0.0))


@dataclass(frozen=True)
class EnergyBudget:
    """The energy budget of one Scenario; field names are the ``--json`` keys."""

    hover_power_w: float  # free drone
    hover_power_kit_w: float  # drone + added mass
    usable_energy_j: float
    added_mass_fraction: float
    added_mass_kg: float
    flight_time_free_s: float
    flight_time_kit_s: float
    flight_time_loss: float  # 1 - t_kit / t_free
    break_even_perch_share: float
    perched_power_w: float
    perch_manoeuvre_energy_j: float
    kit_mass_fraction_of_preset: float  # (rope + weight) / drone mass: the default added mass

    def to_dict(self) -> dict[str, float]:
        """Plain dict for JSON."""
        return asdict(self)


def kit_mass_fraction(sc: Scenario) -> float:
    """The mass the perching kit adds, over the drone's (§III-C): (sensor weight + rope of
    ``tether.length_m`` at ``tether.linear_density_kg_m``) / ``drone.mass_kg``. The paper
    preset's 0.15 kg + 9.6 g on 1.2 kg is 13.3 %; §III-C's "about 8 %" is not derived from
    its §IV kit (docs/assumptions.md)."""
    return sc.tether.kit_mass_kg / sc.drone.mass_kg


def energy_budget(sc: Scenario, added_mass_fraction: float | None = None) -> EnergyBudget:
    """The whole budget (§III-C). The added mass is the Scenario's kit
    (:func:`kit_mass_fraction`) unless ``added_mass_fraction`` overrides it (the paper's
    8 % is ``energy.added_mass_fraction``).

    Raises:
        UserError: the drone cannot hover with that mass (:func:`tetherperch.guards.require_hover`).
    """
    from tetherperch.guards import require_hover

    f = kit_mass_fraction(sc) if added_mass_fraction is None else added_mass_fraction
    require_hover(sc, sc.drone.mass_kg * (1.0 + f))
    t_free = float(flight_time_s(sc))
    t_kit = float(flight_time_s(sc, sc.drone.mass_kg * (1.0 + f)))
    return EnergyBudget(
        hover_power_w=float(hover_power_w(sc)),
        hover_power_kit_w=float(hover_power_w(sc, sc.drone.mass_kg * (1.0 + f))),
        usable_energy_j=usable_energy_j(sc),
        added_mass_fraction=f,
        added_mass_kg=sc.drone.mass_kg * f,
        flight_time_free_s=t_free,
        flight_time_kit_s=t_kit,
        flight_time_loss=1.0 - t_kit / t_free,
        break_even_perch_share=break_even_perch_share(sc, f),
        perched_power_w=sc.energy.perched_power_w,
        perch_manoeuvre_energy_j=sc.energy.perch_manoeuvre_energy_j,
        kit_mass_fraction_of_preset=kit_mass_fraction(sc),
    )
