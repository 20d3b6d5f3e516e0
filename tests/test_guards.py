"""Issue 18: physically impossible results are errors (one line, exit 2), never outputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.config import ConfigError, load_scenario
from tetherperch.errors import UserError
from tetherperch.guards import carried_mass_kg, require_finite, require_hover, scenario_changes


def _one_line(run, *needles: str) -> None:
    assert run.code == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    assert run.stdout == ""


def test_require_hover_names_thrust_and_weight(paper) -> None:
    require_hover(paper)  # 32 N for 13.3 N
    weak = paper.with_values(drone={"max_thrust_per_rotor_n": 0.5})
    weight = carried_mass_kg(weak) * weak.world.gravity_mps2
    with pytest.raises(UserError) as err:
        require_hover(weak)
    msg = str(err.value)
    assert "drone.max_thrust_per_rotor_n = 0.5" in msg and "full thrust 2 N" in msg
    assert f"{weight:.3g} N" in msg
    # exactly at the weight: no thrust left to climb or steer, refused too
    edge = paper.with_values(drone={"max_thrust_per_rotor_n": weight / 4})
    with pytest.raises(UserError):
        require_hover(edge)


@pytest.mark.parametrize(
    ("command", "extra"),
    [
        ("energy", []),
        ("plan", []),
        ("flip", ["--episodes", "2"]),
    ],
)
def test_every_command_that_flies_refuses_a_drone_that_cannot_hover(
    cli, tmp_path, command, extra
) -> None:
    out = tmp_path / "out"
    run = cli(command, "--set", "drone.max_thrust_per_rotor_n=0.5", "--out", str(out), *extra)
    _one_line(run, "drone.max_thrust_per_rotor_n = 0.5", "full thrust 2 N", "13.3 N")
    assert not out.exists()


def test_require_finite_names_the_field_and_the_inputs(paper) -> None:
    sc = paper.with_values(drone={"mass_kg": 0.5})
    require_finite({"a": 1.0, "b": [np.ones(3)], "never": math.inf}, "x", sc, allow_inf=("never",))
    with pytest.raises(UserError, match=r"x: b\[0\] = nan with drone\.mass_kg=0\.5"):
        require_finite({"a": 1.0, "b": [np.array([1.0, np.nan])]}, "x", sc)
    with pytest.raises(UserError, match="never = nan"):  # inf allowed there, nan is not
        require_finite({"never": math.nan}, "x", sc, allow_inf=("never",))
    with pytest.raises(UserError, match="a = inf"):
        require_finite({"a": math.inf}, "x", sc)
    assert scenario_changes(paper) == "the paper preset"


@pytest.mark.parametrize(("command", "extra"), [("flip", ["--episodes", "2"]), ("plan", [])])
def test_degenerate_dynamics_are_an_error_not_a_warning(cli, tmp_path, command, extra) -> None:
    # a 20 g drone (drone.mass_kg's floor) under 100 kg/m of drag (its bound): each step's
    # drag overshoots; the flip model and the plan's swing printed RuntimeWarnings and nan
    out = tmp_path / "out"
    sets = ["drone.mass_kg=0.02", "drone.drag_coefficient_kg_m=100"]
    run = cli(command, *(x for kv in sets for x in ("--set", kv)), "--out", str(out), *extra)
    _one_line(run, "drone.mass_kg=0.02, drone.drag_coefficient_kg_m=100.0", "degenerate inputs")
    assert "RuntimeWarning" not in run.stderr and not out.exists()


@pytest.mark.parametrize(
    ("command", "value", "floor"),
    [
        ("energy", "drone.propeller_diameter_m=1e-308", ">= 0.02 m"),
        ("energy", "drone.battery_capacity_mah=5e-324", ">= 10 mAh"),
        ("energy", "drone.cell_voltage_v=1e-300", ">= 1 V"),
        ("flip", "drone.mass_kg=1e-9", ">= 0.02 kg"),
    ],
)
def test_sizes_that_underflow_are_refused_at_their_floor(cli, tmp_path, command, value, floor):
    """Found by the property test: a 1e-308 m propeller has a disc area of 0.0 (the energy
    budget divided 0 by 0), a 1e-300 V cell printed a flight time of 1e-298 s. Every float
    has a floor now (docs/assumptions.md, "Lower bounds"): one line naming it."""
    out = tmp_path / "out"
    episodes = ["--episodes", "2"] if command == "flip" else []
    run = cli(command, "--set", value, "--out", str(out), *episodes)
    _one_line(run, f"{value.split('=')[0]} = ", f"expected {floor}")
    assert not out.exists()


@pytest.mark.parametrize("exc", [ZeroDivisionError("float division by zero"), OverflowError])
def test_float_errors_in_the_core_are_one_line(cli, tmp_path, monkeypatch, exc) -> None:
    """Python's float errors and the core's domain checks (errors.DegenerateInputError)
    inside a command's computation are one line naming the inputs, as NaN is
    (guards.numerics_checked_after): the core raising is stood in for, since no input
    within the bounds is known to reach it."""
    from tetherperch.errors import DegenerateInputError
    from tetherperch.report import energy_outputs

    for err in (exc, DegenerateInputError("the pull is 0 N")):

        def broken(*args, err=err, **kwargs):
            raise err

        monkeypatch.setattr(energy_outputs, "energy_budget", broken)
        out = tmp_path / "out"
        run = cli("energy", "--set", "drone.mass_kg=1.1", "--out", str(out))
        _one_line(run, "energy: ", "with drone.mass_kg=1.1", "degenerate inputs")
        assert not out.exists()


def test_a_baseline_rate_beyond_the_step_names_the_rate_as_a_number(cli) -> None:
    # it printed "flip.baseline_roll_rate_rad_s = np.float64(2.15)"
    run = cli("flip", "--episodes", "2", "--set", "flip.control_rate_hz=1")
    _one_line(run, "flip.baseline_roll_rate_rad_s = 2.15: expected <= ", "= 0.1 rad/s")


@pytest.mark.parametrize("mu", ["0", "1e-300"])
def test_design_says_no_number_of_wraps_holds(cli, mu) -> None:
    # it printed -1 (mu = 0) and -9223372036854775808 (mu = 1e-300)
    _one_line(cli("design", "--set", f"tether.friction_coefficient={mu}"), "no number of wraps")


def test_plan_meets_the_speed_limit_or_names_it(cli) -> None:
    # max_speed_mps = 1: the wind-up needs about 4 m/s; it planned a 3.95-4.2 m/s peak anyway
    run = cli("plan", "--set", "approach.max_speed_mps=1")
    _one_line(run, "approach.max_speed_mps = 1.0")


def test_plan_thrust_set_points_stay_in_0_1(cli) -> None:
    ok = cli("plan", "--json").json()
    assert 0.0 <= ok["approach_peak_thrust"] <= 1.0 and ok["peak_speed_mps"] <= ok["max_speed_mps"]
    # 4 x 3.8 N = 15.2 N lifts the 13.3 N drone and kit, but not through the way round
    run = cli("plan", "--set", "drone.max_thrust_per_rotor_n=3.8")
    _one_line(
        run, "drone.max_thrust_per_rotor_n = 3.8", "of full thrust", "expected set-points in [0, 1]"
    )


def test_approach_limits_are_checked_on_the_sampled_plan(paper) -> None:
    from tetherperch.approach import plan_approach

    ap = plan_approach(paper, "figure8")
    assert np.linalg.norm(ap.vel_mps, axis=1).max() <= paper.approach.max_speed_mps
    slow = load_scenario("paper", sets=["approach.max_accel_mps2=3"])
    with pytest.raises(ConfigError, match=r"approach\.max_accel_mps2 = 3\.0"):
        plan_approach(slow, "figure8")


def test_a_twin_that_diverges_is_an_error_not_an_outcome(cli, tmp_path) -> None:
    """Found by the long property test: a 1 m hub (drone.body_radius_m = 1.0) makes MuJoCo
    diverge at 8 ms. It printed an 'unstable' mission with NaN in 14 fields and exit 0, and
    MuJoCo's own handler added a second stderr line and wrote MUJOCO_LOG.TXT in the working
    folder. Now: one line naming the seeds and the Scenario, nothing written anywhere."""
    from conftest import SHORT_MISSION_ARGS

    out = tmp_path / "out"
    run = cli(
        "simulate", "--set", "drone.body_radius_m=1.0", *SHORT_MISSION_ARGS,
        "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    _one_line(run, "the twin diverged", "seeds 0", "drone.body_radius_m=1.0")
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no out, no MUJOCO_LOG.TXT


def test_a_model_mujoco_cannot_build_is_one_line(cli, tmp_path) -> None:
    """Found by the long property test: a massless rope (tether.linear_density_kg_m = 0,
    valid for the planar flip) made MuJoCo's compiler raise inside the twin: a traceback."""
    out = tmp_path / "out"
    run = cli("simulate", "--set", "tether.linear_density_kg_m=0", "--out", str(out))
    _one_line(run, "MuJoCo cannot build the model", "tether.linear_density_kg_m=0.0")
    assert not out.exists()
