"""Energy budget: momentum theory, flight time, the kit's cost, break-even (§III-C)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.kit.energy import (
    break_even_perch_share,
    electrical_power_w,
    energy_budget,
    flight_time_s,
    hover_power_w,
    operating_time_s,
    usable_energy_j,
)
from tetherperch.physics.energy import ideal_induced_power_w


def test_momentum_theory_closed_form() -> None:
    # 10 N on 0.1 m^2 at rho 1.2: 10^1.5 / sqrt(0.24)
    assert ideal_induced_power_w(10.0, 0.1, 1.2) == pytest.approx(10**1.5 / math.sqrt(0.24))
    assert ideal_induced_power_w(0.0, 0.1, 1.2) == 0.0
    assert ideal_induced_power_w(-3.0, 0.1, 1.2) == 0.0  # no negative power from negative thrust


def test_power_scales_as_mass_to_three_halves(paper: Scenario) -> None:
    m = np.array([1.0, 2.0, 4.0])
    p = hover_power_w(paper, m) - paper.energy.avionics_power_w
    assert p[1] / p[0] == pytest.approx(2**1.5)
    assert p[2] / p[0] == pytest.approx(4**1.5)


def test_electrical_power_includes_losses(paper: Scenario) -> None:
    t = paper.drone.mass_kg * paper.world.gravity_mps2
    area = paper.drone.rotor_count * math.pi * paper.drone.rotor_radius_m**2
    ideal = t**1.5 / math.sqrt(2 * paper.world.air_density_kg_m3 * area)
    e = paper.energy
    expected = ideal / (e.figure_of_merit * e.motor_esc_efficiency) + e.avionics_power_w
    assert float(electrical_power_w(t, paper)) == pytest.approx(expected)


def test_usable_energy_of_4s_1500mah(paper: Scenario) -> None:
    # 1.5 Ah * 14.8 V = 22.2 Wh, times the depth of discharge
    assert usable_energy_j(paper) == pytest.approx(22.2 * 3600 * paper.energy.depth_of_discharge)


def test_paper_claims_flight_time_loss_and_break_even(paper: Scenario) -> None:
    b = energy_budget(paper, paper.energy.added_mass_fraction)  # §III-C's 8 %
    assert b.added_mass_fraction == 0.08
    assert 0.10 <= b.flight_time_loss <= 0.14  # paper: about 12 %
    assert 0.10 <= b.break_even_perch_share <= 0.14  # paper: at least 12 %
    assert 4 * 60 < b.flight_time_free_s < 15 * 60  # a 1.2 kg quad on 22 Wh: minutes, not hours


def test_flight_time_loss_is_the_mass_power_law(paper: Scenario) -> None:
    # with no avionics power the loss is exactly 1 - (1 + f)^-1.5
    b = energy_budget(paper, 0.08)
    assert b.flight_time_loss == pytest.approx(1 - 1.08**-1.5)


def test_break_even_is_where_operating_times_cross(paper: Scenario) -> None:
    f = 0.08
    p = break_even_perch_share(paper, f)
    t_free = float(flight_time_s(paper))
    assert float(operating_time_s(paper, p, f)) == pytest.approx(t_free, rel=1e-9)
    assert float(operating_time_s(paper, p + 0.01, f)) > t_free
    assert float(operating_time_s(paper, p - 0.01, f)) < t_free


def test_break_even_limits(paper: Scenario) -> None:
    # no added mass and free perching manoeuvres: any perching pays, break-even at 0
    free = paper.with_values(energy={"perch_manoeuvre_energy_j": 0.0})
    assert break_even_perch_share(free, 0.0) == 0.0
    # a perch that costs the whole battery never pays back
    costly = paper.with_values(energy={"perch_manoeuvre_energy_j": 1e9})
    assert break_even_perch_share(costly, 0.08) == math.inf
    # heavier kit -> later break-even
    assert break_even_perch_share(paper, 0.16) > break_even_perch_share(paper, 0.08)


def test_operating_time_without_kit_is_flight_time(paper: Scenario) -> None:
    assert float(operating_time_s(paper, 0.0, 0.0, perches=0)) == pytest.approx(
        float(flight_time_s(paper))
    )


def test_added_mass_is_the_kit_by_default(paper: Scenario) -> None:
    # (0.15 kg weight + 1.6 m x 6 g/m of rope) / 1.2 kg = 13.3 %, not §III-C's 8 %
    b = energy_budget(paper)
    assert b.added_mass_fraction == pytest.approx(0.1596 / 1.2)
    assert b.added_mass_kg == pytest.approx(0.1596)
    assert b.flight_time_loss == pytest.approx(1 - (1 + 0.1596 / 1.2) ** -1.5)


def test_a_heavier_weight_costs_flight_time(paper: Scenario) -> None:
    # a heavier weight used to leave the budget unchanged (a fixed 8 %)
    heavy = paper.with_values(tether={"weight_mass_max_kg": 1.0, "weight_mass_kg": 1.0})
    b = energy_budget(heavy)
    assert b.added_mass_kg == pytest.approx(1.0096)
    assert b.flight_time_kit_s < energy_budget(paper).flight_time_kit_s
    # the override still wins over the kit; 5 kg on 32 N of thrust cannot fly at all
    with pytest.raises(UserError, match="cannot lift"):
        energy_budget(heavy.with_values(tether={"weight_mass_max_kg": 5.0, "weight_mass_kg": 5.0}))
    assert energy_budget(heavy, 0.08).flight_time_loss == pytest.approx(1 - 1.08**-1.5)


def test_a_drone_that_cannot_hover_is_refused(paper: Scenario) -> None:
    # 4 x 0.5 N = 2 N of thrust for 1.36 kg x 9.81 = 13.3 N: no flight time exists
    weak = paper.with_values(drone={"max_thrust_per_rotor_n": 0.5})
    with pytest.raises(UserError, match=r"drone\.max_thrust_per_rotor_n = 0\.5: full thrust 2 N"):
        energy_budget(weak)
    # 4 x 3.3 N = 13.2 N lifts the bare drone (11.8 N) but not with the kit (13.3 N)
    marginal = paper.with_values(drone={"max_thrust_per_rotor_n": 3.3})
    with pytest.raises(UserError, match=r"13\.3 N"):
        energy_budget(marginal)
    assert energy_budget(marginal, 0.0).flight_time_loss == pytest.approx(0.0)


def test_an_added_mass_the_thrust_cannot_lift_is_refused_naming_it(paper: Scenario, cli) -> None:
    """Hover needs T > m (1 + f) g: the paper's drone (4 x 8 N, 1.2 kg) lifts at most
    32 / 11.77 - 1 = 1.72 of its mass more; the override is named as the user gave it."""
    weight_n = paper.drone.mass_kg * paper.world.gravity_mps2
    f_max = paper.drone.rotor_count * paper.drone.max_thrust_per_rotor_n / weight_n - 1.0
    assert f_max == pytest.approx(1.718, abs=1e-3)
    assert energy_budget(paper, f_max * (1 - 1e-9)).hover_power_kit_w > 0  # just lifts
    for f in (f_max, 6.0):
        with pytest.raises(UserError, match=r"^energy\.added_mass_fraction = .*less than 1\.72"):
            energy_budget(paper, f)
    run = cli("energy", "--added-mass-fraction", "6", "--json")
    assert run.code == 2 and run.stdout == ""
    assert run.stderr.count("\n") == 1 and "--added-mass-fraction = 6:" in run.stderr


def test_a_perch_that_never_pays_says_never(cli) -> None:
    """Perched power above the hover power (200 W of sensors on a drone that hovers on
    125 W): no share pays the kit back; the table says never, the JSON gives null."""
    args = ("energy", "--set", "energy.perched_power_w=200")
    table = cli(*args)
    assert table.code == 0 and "never: no perched share pays the kit back" in table.stdout
    assert "inf" not in table.stdout
    got = cli(*args, "--json").json()
    assert got["break_even_perch_share"] is None
    assert got["hover_power_w"] < got["perched_power_w"]
