"""The constant-roll-rate baseline and the batch evaluation (paper §III-B)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.config import ConfigError, Scenario
from tetherperch.flip.baseline import BaselineController, baseline_rolls, sweep_roll_rate
from tetherperch.flip.controllers import make_controller
from tetherperch.flip.dynamics import FlipParams
from tetherperch.flip.evaluate import evaluate_controller
from tetherperch.kit.energy import electrical_power_w


@pytest.fixture(scope="module")
def baseline200(paper: Scenario):
    return evaluate_controller(paper, "baseline", 200, seed=0)


def test_baseline_succeeds_on_the_paper_preset(paper: Scenario, baseline200) -> None:
    assert paper.flip.position_noise_std_m > 0 and paper.flip.start_position_jitter_m > 0
    assert baseline200.success_rate >= 0.95
    assert baseline200.mean_time_to_disarm_s < paper.flip.t_i_s
    assert baseline200.max_peak_tension_n < baseline200.capstan_limit_n
    assert sum(baseline200.failures.values()) == round(200 * (1 - baseline200.success_rate))


def test_energy_is_the_power_integral(paper: Scenario, baseline200) -> None:
    b = baseline200.batch
    thrust = paper.flip.thrust_fraction * paper.drone.max_thrust_n
    p_on = float(electrical_power_w(np.array(thrust), paper))
    p_off = float(electrical_power_w(np.array(0.0), paper))
    ok = b.success
    expected = p_on * b.disarm_time_s[ok] + p_off * (paper.flip.t_max_s - b.disarm_time_s[ok])
    assert b.energy_j[ok] == pytest.approx(expected, rel=1e-9)


def test_baseline_rolls_at_its_rate_then_holds_pi(paper: Scenario) -> None:
    p = FlipParams.from_scenario(paper)
    rolls = baseline_rolls(p, paper.flip.baseline_roll_rate_rad_s)
    t = (np.arange(p.n_steps) + 1) * p.control_dt_s
    lag = paper.drone.attitude_time_constant_s
    mid = (t > 0.5) & (t < 1.2)  # past the lag's transient, before pi
    rate = np.diff(rolls)[mid[1:]] / p.control_dt_s
    assert rate == pytest.approx(paper.flip.baseline_roll_rate_rad_s, rel=1e-3)
    # a ramp through a first-order lag trails by tau; the set-point staircase leads by dt/2
    expected = paper.flip.baseline_roll_rate_rad_s * (t[mid] - lag + 0.5 * p.control_dt_s)
    assert rolls[mid] == pytest.approx(expected, abs=2e-3)
    assert rolls[-1] == pytest.approx(math.pi, abs=1e-9)


def test_roll_rate_sweep_brackets_the_band(paper: Scenario) -> None:
    rates = sweep_roll_rate(paper, np.array([1.0, 2.15, 3.2]), episodes=40)
    assert rates[2.15] >= 0.95
    assert rates[1.0] < 0.5 and rates[3.2] < 0.5  # too slow: rotors; too fast: swinging


def test_any_callable_is_a_controller(paper: Scenario) -> None:
    ev = evaluate_controller(paper, lambda obs: np.zeros((obs.shape[0], 1)), 8, seed=0)
    assert ev.success_rate == 0.0
    assert ev.failures["propeller_tether"] == 8  # no roll: the swing sweeps the rotors
    assert ev.controller == "function"


def test_evaluation_is_deterministic_and_seeded(paper: Scenario) -> None:
    a = evaluate_controller(paper, "baseline", 16, seed=3).to_dict()
    b = evaluate_controller(paper, "baseline", 16, seed=3).to_dict()
    c = evaluate_controller(paper, "baseline", 16, seed=4).to_dict()
    assert a == b and a != c
    for key in (
        "success_rate",
        "mean_return",
        "mean_time_to_disarm_s",
        "mean_energy_j",
        "max_peak_tension_n",
        "failures",
    ):
        assert key in a


def test_trajectory_records_the_first_episode(paper: Scenario, tmp_path) -> None:
    ev = evaluate_controller(paper, "baseline", 4, seed=0)
    tr = ev.batch.trajectory
    assert tr.time_s[0] == 0.0 and tr.time_s[-1] == pytest.approx(paper.flip.t_max_s)
    assert tr.rows().shape == (len(tr.time_s), len(tr.COLUMNS))
    path = tr.to_csv(tmp_path / "t.csv")
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == list(tr.COLUMNS) and len(lines) == len(tr.time_s) + 1


def test_bad_controllers(paper: Scenario) -> None:
    with pytest.raises(ValueError, match="controller 'nope'"):
        make_controller("nope", paper)
    with pytest.raises(ValueError, match="episodes"):
        evaluate_controller(paper, "baseline", 0)
    with pytest.raises(ConfigError, match="baseline_roll_rate_rad_s"):
        BaselineController.from_scenario(paper, 50.0)
