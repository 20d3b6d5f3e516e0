"""Energy of tethered perching as functions of numbers (paper §III-C, Fig. 10).

Hover power from momentum (actuator-disc) theory, corrected by a figure of merit for the
propellers and an efficiency for motors and ESCs; usable battery energy from capacity, nominal
voltage and depth of discharge; the operating time on one battery and the share of it that
must be spent perched for the perching kit to pay for itself, as closed forms.

Everything broadcasts over numpy arrays (thrust, mass, perching share). The Scenario-level
budget that `tetherperch energy` prints is :mod:`tetherperch.kit.energy`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "battery_operating_time_s",
    "battery_usable_energy_j",
    "break_even_share",
    "hover_electrical_power_w",
    "ideal_induced_power_w",
    "rotor_disk_area_m2",
    "thrust_electrical_power_w",
]


def rotor_disk_area_m2(rotor_count: int, rotor_radius_m: float) -> float:
    """Total rotor disc area A = n pi r^2 of ``rotor_count`` rotors [m^2] (§III-C)."""
    return rotor_count * np.pi * rotor_radius_m**2


def ideal_induced_power_w(
    thrust_n: ArrayLike, disk_area_m2: float, air_density_kg_m3: float
) -> np.ndarray:
    """Momentum theory: ideal power to make ``thrust_n`` over a total disc area.

    P = T^(3/2) / sqrt(2 rho A) for thrust shared equally by the rotors (A is the sum of the
    rotor disc areas). Negative thrust is not physical here and is clipped to zero.
    """
    t = np.clip(np.asarray(thrust_n, dtype=float), 0.0, None)
    return t**1.5 / np.sqrt(2.0 * air_density_kg_m3 * disk_area_m2)


def thrust_electrical_power_w(
    thrust_n: ArrayLike,
    *,
    disk_area_m2: float,
    air_density_kg_m3: float,
    figure_of_merit: float,
    motor_esc_efficiency: float,
    avionics_power_w: float,
) -> np.ndarray:
    """Electrical power drawn from the battery for a collective thrust [W] (§III-C).

    P_el = P_ideal(T) / (FM * eta_motor_esc) + P_avionics, P_ideal from
    :func:`ideal_induced_power_w`.
    """
    ideal = ideal_induced_power_w(thrust_n, disk_area_m2, air_density_kg_m3)
    return ideal / (figure_of_merit * motor_esc_efficiency) + avionics_power_w


def hover_electrical_power_w(
    mass_kg: ArrayLike,
    *,
    gravity_mps2: float,
    disk_area_m2: float,
    air_density_kg_m3: float,
    figure_of_merit: float,
    motor_esc_efficiency: float,
    avionics_power_w: float,
) -> np.ndarray:
    """Electrical hover power of a drone of ``mass_kg`` [W] (§III-C).

    P_hover = (m g)^(3/2) / sqrt(2 rho A) / (FM * eta_motor_esc) + P_avionics: the thrust
    T = m g through :func:`thrust_electrical_power_w`.
    """
    return thrust_electrical_power_w(
        np.asarray(mass_kg, dtype=float) * gravity_mps2,
        disk_area_m2=disk_area_m2,
        air_density_kg_m3=air_density_kg_m3,
        figure_of_merit=figure_of_merit,
        motor_esc_efficiency=motor_esc_efficiency,
        avionics_power_w=avionics_power_w,
    )


def battery_usable_energy_j(
    capacity_mah: float, voltage_v: float, depth_of_discharge: float
) -> float:
    """Usable battery energy E = capacity x nominal voltage x depth of discharge [J] (§III-C)."""
    return capacity_mah * 1e-3 * 3600.0 * voltage_v * depth_of_discharge


def battery_operating_time_s(
    usable_energy_j: float,
    flying_power_w: ArrayLike,
    perched_power_w: float,
    perch_share: ArrayLike,
    perch_energy_j: float = 0.0,
    perches: ArrayLike = 0.0,
) -> np.ndarray:
    """Total operating time (flying + perched) on one battery [s] (§III-C).

    The time splits into a share ``p`` perched (at ``perched_power_w``) and ``1 - p`` flying
    (at ``flying_power_w``); each of the ``perches`` perches also costs ``perch_energy_j``.
    The energy left after the perches is clipped at zero.

        T = (E - k E_perch) / ((1 - p) P_fly + p P_perched)
    """
    p = np.asarray(perch_share, dtype=float)
    k = np.asarray(perches, dtype=float)
    energy = usable_energy_j - k * perch_energy_j
    fly = np.asarray(flying_power_w, dtype=float)
    return np.clip(energy, 0.0, None) / ((1.0 - p) * fly + p * perched_power_w)


def break_even_share(
    free_power_w: float,
    kit_power_w: float,
    usable_energy_j: float,
    perched_power_w: float,
    perch_energy_j: float = 0.0,
    perches: float = 0.0,
) -> float:
    """The perched share of operating time at which the kit drone lasts as long as the free one.

    Solves T_kit(p) = T_free for p, with T from :func:`battery_operating_time_s` (linear in p
    in its denominator): the free drone hovers at ``free_power_w`` on the whole energy, the kit
    drone flies at ``kit_power_w`` and perches ``perches`` times. Paper §III-C: "at least 12 %
    perching time to achieve energy-saving benefits". Returns ``inf`` when no share can pay
    the kit back (the perch energy eats the battery, or perching draws as much as flying).
    """
    # (1 - p) P_kit + p P_perched = P_free (E - k E_perch) / E
    target = free_power_w * (usable_energy_j - perches * perch_energy_j) / usable_energy_j
    if target <= perched_power_w or kit_power_w <= perched_power_w:
        return float("inf")
    share = (kit_power_w - target) / (kit_power_w - perched_power_w)
    return float(max(share, 0.0))
