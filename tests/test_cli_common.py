"""CLI: the Scenario options and bad input on every command (exit 2, one line, no traceback)."""

from __future__ import annotations

import pytest

from conftest import run_cli
from tetherperch.cli import COMMANDS

BAD_SCENARIO = [
    (["--preset", "nope"], "--preset 'nope'"),
    (["--set", "drone.mass_kg=-1"], "drone.mass_kg = -1.0"),
    (["--set", "drone.mass_kg=nan"], "drone.mass_kg = nan"),
    (["--set", "tether.wraps=0"], "tether.wraps = 0"),
    (["--set", "tether.length_m=0.5"], "Eq. 2"),
    (["--set", "drone.colour=1"], "drone.colour: unknown key"),
    (["--set", "nodot=1"], "section.key=value"),
    (["--set", ".=1"], "--set '.=1': expected section.key=value"),
    (["--set", "tether. =1"], "--set 'tether. =1': expected section.key=value"),
]


def _assert_one_line_error(run, needle: str) -> None:
    assert run.code == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert "Traceback" not in run.stderr
    assert needle in lines[0]
    assert run.stdout == ""


@pytest.mark.parametrize("command", ["design", "energy", "flip", "demo"])
@pytest.mark.parametrize(("extra", "needle"), BAD_SCENARIO)
def test_bad_scenario_on_every_command(cli, tmp_path, command, extra, needle) -> None:
    out = tmp_path / "out"
    args = [command, *extra] if command == "demo" else [command, *extra, "--out", str(out)]
    if command == "demo":
        args += ["--out", str(out)]
    _assert_one_line_error(cli(*args), needle)
    assert not out.exists()  # nothing written half-way


def test_malformed_config_file(cli, tmp_path) -> None:
    f = tmp_path / "broken.toml"
    f.write_text("[tether]\nlength_m = = 2\n")
    _assert_one_line_error(cli("energy", "--config", str(f)), "malformed TOML")
    _assert_one_line_error(cli("energy", "--config", str(tmp_path / "none.toml")), "cannot read")


def test_config_file_and_set_order(cli, tmp_path) -> None:
    f = tmp_path / "heavy.toml"
    f.write_text("[drone]\nmass_kg = 2.4\n")
    light = cli("energy", "--json").json()["hover_power_w"]
    heavy = cli("energy", "--json", "--config", str(f)).json()["hover_power_w"]
    back = cli("energy", "--json", "--config", str(f), "--set", "drone.mass_kg=1.2").json()
    assert heavy == pytest.approx(light * 2**1.5, rel=1e-6)
    assert back["hover_power_w"] == pytest.approx(light)


def test_out_is_a_file(cli, tmp_path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    _assert_one_line_error(cli("energy", "--out", str(f)), "is a file")


def test_unknown_option_is_usage_error(cli) -> None:
    run = cli("energy", "--bogus")
    assert run.code == 2 and "Traceback" not in run.stderr


def test_bad_input_in_a_real_process_is_one_line() -> None:
    """The in-process runner sees what ``main`` writes; this checks a whole interpreter too:
    a bad value exits 2 with one line on stderr, nothing on stdout and no traceback."""
    _assert_one_line_error(run_cli("design", "--set", "drone.mass_kg=-1"), "drone.mass_kg = -1.0")


def test_every_command_has_help(capsys) -> None:
    """In process (one interpreter start instead of one per command); the console entry
    point itself runs as a subprocess once."""
    from tetherperch.cli import main

    for name in COMMANDS:
        with pytest.raises(SystemExit) as stop:
            main([name, "--help"])
        out = capsys.readouterr().out
        assert stop.value.code == 0 and "--preset" in out and "--set" in out, name
    run = run_cli("plan", "--help")  # a real process: the module entry point
    assert run.code == 0 and "--twin" in run.stdout and "--swing" in run.stdout


def test_energy_json_keys_and_values(cli, tmp_path) -> None:
    run = cli("energy", "--json", "--out", str(tmp_path))
    assert run.code == 0, run.stderr
    d = run.json()
    for key in (
        "hover_power_w",
        "flight_time_free_s",
        "flight_time_kit_s",
        "flight_time_loss",
        "break_even_perch_share",
    ):
        assert isinstance(d[key], float)
    # the kit's own mass, (0.15 kg + 1.6 m x 6 g/m) / 1.2 kg = 13.3 %: P ~ m^1.5
    assert d["added_mass_fraction"] == pytest.approx(0.1596 / 1.2)
    assert d["flight_time_loss"] == pytest.approx(1 - (1 + 0.1596 / 1.2) ** -1.5)
    assert d["flight_time_kit_s"] < d["flight_time_free_s"]
    assert (tmp_path / "energy_operating_time.png").stat().st_size > 10_000


def test_energy_added_mass_fraction(cli) -> None:
    none = cli("energy", "--json", "--added-mass-fraction", "0").json()
    assert none["flight_time_loss"] == pytest.approx(0.0, abs=1e-12)
    twice = cli("energy", "--json", "--added-mass-fraction", "0.16").json()
    assert twice["flight_time_loss"] > cli("energy", "--json").json()["flight_time_loss"]
    paper = cli("energy", "--json", "--added-mass-fraction", "0.08").json()
    assert paper["flight_time_loss"] == pytest.approx(1 - 1.08**-1.5)  # §III-C's 8 %: 10.9 %
    for bad in ("-0.1", "nan", "inf"):
        _assert_one_line_error(cli("energy", "--added-mass-fraction", bad), "--added-mass-fraction")
    run = cli("energy", "--added-mass-fraction", "lots")
    assert run.code == 2 and "Traceback" not in run.stderr


def test_energy_table_for_people(cli) -> None:
    run = cli("energy")
    assert run.code == 0
    assert "break-even" in run.stdout and "min" in run.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["flip", "--controler", "baseline"], "--controler baseline (did you mean --controller?)"),
        (["flip", "--episods=3"], "(did you mean --episodes?)"),
        (["flp"], "invalid choice: 'flp'"),
        (["simulate", "--runz", "2"], "(did you mean --runs?)"),
    ],
)
def test_a_misspelt_command_or_option_names_the_nearest(cli, args, needle) -> None:
    run = cli(*args)
    _assert_one_line_error(run, needle)
    if args == ["flp"]:
        assert run.stderr.rstrip().endswith("(did you mean flip?)")


def test_an_option_like_none_is_refused_without_a_guess(cli) -> None:
    run = cli("flip", "--zzz")
    _assert_one_line_error(run, "unrecognized arguments: --zzz")
    assert "did you mean" not in run.stderr
