"""`tetherperch design` as a user runs it: exit codes, JSON keys, figures."""

from __future__ import annotations

import math

import pytest

KEYS = (
    "min_tether_length_m",
    "wraps_to_hold",
    "holding_margin",
    "contact_speed_mps",
    "contact_angle_rad",
    "wrap_time_s",
)


def test_design_json_paper(cli, tmp_path) -> None:
    run = cli("design", "--json", "--out", str(tmp_path))
    assert run.code == 0, run.stderr
    d = run.json()
    for key in KEYS:
        assert d[key] is not None, key
    assert d["min_tether_length_m"] == pytest.approx(2 * 3 * 0.072 * math.pi)
    assert d["wraps_to_hold"] == 2
    assert d["holding_margin"] == pytest.approx(0.15 * math.exp(0.3 * 2 * math.pi * 3) / 1.2)
    assert 0.0 <= d["contact_angle_rad"] <= math.pi / 2
    assert 1.0 < d["wrap_time_s"] < 3.0  # paper: about 1.6 s
    for name in ("design_reachable_region.png", "design_wrap_time_fig5.png"):
        assert (tmp_path / name).stat().st_size > 20_000


def test_design_follows_the_scenario(cli) -> None:
    base = cli("design", "--json").json()
    heavy = cli(
        "design",
        "--json",
        "--set",
        "drone.mass_kg=5",
        "--set",
        "tether.wraps=2",
        "--set",
        "tether.friction_coefficient=0.1",
    ).json()
    # a heavier drone on a slipperier rope needs more wraps; 2 wraps then slip
    assert heavy["wraps_to_hold"] > base["wraps_to_hold"]
    assert heavy["holding_margin"] < 1.0 and heavy["holds"] is False
    more = cli("design", "--json", "--set", "tether.length_m=2.5", "--set", "tether.wraps=4").json()
    assert more["wrap_time_s"] > base["wrap_time_s"]


def test_design_refuses_a_swing_below_the_taut_wrap_speed(cli, tmp_path) -> None:
    run = cli("design", "--json", "--out", str(tmp_path / "o"), "--set", "approach.wrap_margin=0.9")
    assert run.code == 2 and "approach.wrap_margin" in run.stderr and "0.9" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_design_json_has_no_wrap_at_the_eq1_speed(cli) -> None:
    run = cli("design", "--json")
    assert run.code == 0
    assert run.json()["wrap_time_eq1_speed_s"] is None  # JSON null: the tether goes slack
    assert run.json()["contact_angle_rad"] == pytest.approx(1.5707963, abs=1e-6)


def test_design_table(cli) -> None:
    run = cli("design")
    assert run.code == 0
    assert "Eq. 2" in run.stdout and "capstan" in run.stdout
