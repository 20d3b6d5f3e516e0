"""Energy budget of one Scenario's drone and perching kit (paper §III-C, Fig. 10).

Reads the Scenario's drone, world and energy sections and calls the functions of numbers in
:mod:`tetherperch.physics.energy`: hover power, usable battery energy, flight and operating
time, the kit's mass and the break-even perching share. What `tetherperch energy` prints.

Everything broadcasts over numpy arrays (thrust, mass, perching share).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from tetherperch.config import Scenario
from tetherperch.guards import require_hover
from tetherperch.physics import energy

__all__ = [
    "EnergyBudget",
    "break_even_perch_share",
    "electrical_power_w",
    "energy_budget",
    "flight_time_s",
    "hover_power_w",
    "kit_mass_fraction",
    "operating_time_s",
    "usable_energy_j",
]


def electrical_power_w(thrust_n: ArrayLike, sc: Scenario) -> np.ndarray:
    """Electrical power drawn from the battery for a collective thrust [W].

    :func:`~tetherperch.physics.energy.thrust_electrical_power_w` with the Scenario's rotors,
    air and efficiencies. Used for hover (thrust = m g) and for the flip's energy integral
    (thrust as commanded each step).
    """
    d, e = sc.drone, sc.energy
    return energy.thrust_electrical_power_w(
        thrust_n,
        disk_area_m2=energy.rotor_disk_area_m2(d.rotor_count, d.rotor_radius_m),
        air_density_kg_m3=sc.world.air_density_kg_m3,
        figure_of_merit=e.figure_of_merit,
        motor_esc_efficiency=e.motor_esc_efficiency,
        avionics_power_w=e.avionics_power_w,
    )


def hover_power_w(sc: Scenario, mass_kg: ArrayLike | None = None) -> np.ndarray:
    """Electrical hover power of a drone of ``mass_kg`` (default: the Scenario's drone) [W].

    :func:`~tetherperch.physics.energy.hover_electrical_power_w` with the Scenario's gravity,
    rotors, air and efficiencies.
    """
    d, e = sc.drone, sc.energy
    return energy.hover_electrical_power_w(
        d.mass_kg if mass_kg is None else np.asarray(mass_kg, dtype=float),
        gravity_mps2=sc.world.gravity_mps2,
        disk_area_m2=energy.rotor_disk_area_m2(d.rotor_count, d.rotor_radius_m),
        air_density_kg_m3=sc.world.air_density_kg_m3,
        figure_of_merit=e.figure_of_merit,
        motor_esc_efficiency=e.motor_esc_efficiency,
        avionics_power_w=e.avionics_power_w,
    )


def usable_energy_j(sc: Scenario) -> float:
    """Usable battery energy of the Scenario's drone [J]
    (:func:`~tetherperch.physics.energy.battery_usable_energy_j`)."""
    d = sc.drone
    return energy.battery_usable_energy_j(
        d.battery_capacity_mah, d.battery_voltage_v, sc.energy.depth_of_discharge
    )


def flight_time_s(sc: Scenario, mass_kg: ArrayLike | None = None) -> np.ndarray:
    """Hover flight time on the usable energy, t = E / P_hover [s]."""
    return usable_energy_j(sc) / hover_power_w(sc, mass_kg)


def operating_time_s(
    sc: Scenario, perch_share: ArrayLike, added_mass_fraction: float, perches: ArrayLike = 1.0
) -> np.ndarray:
    """Total operating time (flying + perched) on one battery [s].

    :func:`~tetherperch.physics.energy.battery_operating_time_s` with the hover power of the
    drone with the added mass, the Scenario's perched power and manoeuvre energy; the
    manoeuvre energy is counted even at ``p = 0`` so that the curve is continuous. With
    ``added_mass_fraction = 0``, ``p = 0`` and ``perches = 0`` this is the free drone's
    flight time.
    """
    e = sc.energy
    return energy.battery_operating_time_s(
        usable_energy_j(sc),
        hover_power_w(sc, sc.drone.mass_kg * (1.0 + added_mass_fraction)),
        e.perched_power_w,
        perch_share,
        e.perch_manoeuvre_energy_j,
        perches,
    )


def break_even_perch_share(sc: Scenario, added_mass_fraction: float, perches: float = 1.0) -> float:
    """The perched share of operating time at which the kit drone lasts as long as the free one.

    :func:`~tetherperch.physics.energy.break_even_share` for the Scenario's drone, with and
    without the added mass (§III-C: "at least 12 % perching time to achieve energy-saving
    benefits"). Returns ``inf`` when no share can pay the kit back.
    """
    e = sc.energy
    return energy.break_even_share(
        float(hover_power_w(sc)),
        float(hover_power_w(sc, sc.drone.mass_kg * (1.0 + added_mass_fraction))),
        usable_energy_j(sc),
        e.perched_power_w,
        e.perch_manoeuvre_energy_j,
        perches,
    )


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


def energy_budget(
    sc: Scenario,
    added_mass_fraction: float | None = None,
    name: str = "energy.added_mass_fraction",
) -> EnergyBudget:
    """The whole budget (§III-C). The added mass is the Scenario's kit
    (:func:`kit_mass_fraction`) unless ``added_mass_fraction`` overrides it (the paper's
    8 % is ``energy.added_mass_fraction``; ``name`` is what the user set it as).

    Raises:
        UserError: the drone cannot hover with that mass (:func:`tetherperch.guards.require_hover`;
            an override past what the thrust lifts is named).
    """
    f = kit_mass_fraction(sc) if added_mass_fraction is None else added_mass_fraction
    require_hover(
        sc, sc.drone.mass_kg * (1.0 + f), None if added_mass_fraction is None else (name, f)
    )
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
