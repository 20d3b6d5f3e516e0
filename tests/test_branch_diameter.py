"""``branch.diameter_m``: another name for 2 x ``branch.radius_m``, wherever a value is given."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import ROOT
from tetherperch.config import ALIASES, ConfigError, load_scenario
from tetherperch.errors import UserError
from tetherperch.sweep.spec import expand_points, load_spec, parse_spec
from tetherperch.sweep.trials import trial_scenario

EXAMPLE = ROOT / "examples" / "paper_question.toml"


def test_the_scenario_stores_the_radius(paper) -> None:
    assert ALIASES["branch.diameter_m"] == ("branch.radius_m", 0.5)
    sc = load_scenario("paper", sets=["branch.diameter_m=0.08"])
    assert sc.branch.radius_m == 0.04 and sc.branch.diameter_m == 0.08  # exact: x 0.5, x 2
    assert sc == load_scenario("paper", sets=["branch.radius_m=0.04"])
    assert "diameter_m" not in sc.to_dict()["branch"]  # one stored quantity


def test_set_on_the_command_line(cli) -> None:
    by_d = cli("design", "--json", "--set", "branch.diameter_m=0.08")
    by_r = cli("design", "--json", "--set", "branch.radius_m=0.04")
    assert by_d.code == 0, by_d.stderr
    assert by_d.json() == by_r.json()
    d = cli("config", "show", "--json", "--set", "branch.diameter_m=0.072").json()
    assert d["branch"] == {"radius_m": 0.036}


@pytest.mark.parametrize(
    "text",
    [
        "[branch]\ndiameter_m = 0.08\n",
        "branch.diameter_m = 0.08\n",
        "branch = { diameter_m = 0.08 }\n",
    ],
)
def test_in_a_config_file(tmp_path, text) -> None:
    path = tmp_path / "d.toml"
    path.write_text(text)
    assert load_scenario("paper", config=path).branch.radius_m == 0.04


def test_with_values(paper) -> None:
    sc = paper.with_values(branch={"diameter_m": 0.08}, tether={"length_m": 2.0})
    assert sc.branch.radius_m == 0.04


def test_later_set_wins_across_names() -> None:
    """Each --set is its own source, applied in turn (as two --set of one key)."""
    sc = load_scenario("paper", sets=["branch.radius_m=0.03", "branch.diameter_m=0.08"])
    assert sc.branch.radius_m == 0.04
    sc = load_scenario("paper", sets=["branch.diameter_m=0.08", "branch.radius_m=0.03"])
    assert sc.branch.radius_m == 0.03


def test_both_in_one_file_is_an_error_naming_both(cli, tmp_path) -> None:
    path = tmp_path / "both.toml"
    path.write_text("[branch]\nradius_m = 0.036\ndiameter_m = 0.072\n")
    run = cli("design", "--config", str(path))
    assert run.code == 2 and len(run.stderr.strip().splitlines()) == 1
    assert "branch.diameter_m and branch.radius_m" in run.stderr and "both given" in run.stderr
    with pytest.raises(ConfigError, match=r"branch\.diameter_m and branch\.radius_m"):
        load_scenario().with_values(branch={"radius_m": 0.03, "diameter_m": 0.06})


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        ("3", "branch.diameter_m = 3.0 (--set): expected >= 0.01 and <= 2 m"),
        ("0", "branch.diameter_m = 0.0 (--set): expected >= 0.01 and <= 2 m"),
        ("5e-324", "expected >= 0.01 and <= 2 m"),
        ("-0.1", "expected >= 0.01 and <= 2 m"),
        ("inf", "branch.diameter_m = inf (--set): expected a finite number"),
        ("nan", "expected a finite number"),
        ("thick", "branch.diameter_m = 'thick' (--set): expected a number"),
        ("true", "expected a number"),
    ],
)
def test_bad_diameter_names_the_diameter(cli, value, needle) -> None:
    run = cli("design", "--set", f"branch.diameter_m={value}")
    assert run.code == 2 and needle in run.stderr, run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


def test_unknown_branch_key_lists_both_names() -> None:
    with pytest.raises(ConfigError, match="expected one of diameter_m, radius_m"):
        load_scenario(sets=["branch.thickness_m=0.1"])


def test_the_sweep_example_parses_with_diameters(paper) -> None:
    spec = load_spec(EXAMPLE)
    grid = dict(spec.grid)
    assert grid["branch.diameter_m"] == (0.04, 0.095, 0.15)
    radii = set()
    for p in expand_points(spec):
        d = dict(p)["branch.diameter_m"]
        try:
            radii.add(trial_scenario(spec.base, p).branch.radius_m)
        except ConfigError as exc:  # an invalid trial: Eq. 2 asks more tether on this branch
            assert f"on a {d:g} m branch" in str(exc)
    # 0.15 m needs L >= 2.83 m for 3 wraps (Eq. 2), more than the grid's 2 m
    assert radii == {0.02, 0.0475}


def _spec(tmp_path: Path, text: str):
    import tomllib

    return parse_spec(tomllib.loads(text + "[stages.design]\n"), tmp_path / "s.toml")


def test_sweep_base_set_and_random(tmp_path) -> None:
    spec = _spec(tmp_path, "[base.set]\nbranch.diameter_m = 0.05\n")
    assert spec.base.branch.radius_m == 0.025
    spec = _spec(tmp_path, "[random]\ncount = 3\nbranch.diameter_m = [0.04, 0.06]\n")
    for p in expand_points(spec):
        ((key, d),) = p
        assert key == "branch.diameter_m" and 0.04 <= d <= 0.06
        assert trial_scenario(spec.base, p).branch.radius_m == d * 0.5


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (
            "[base.set]\nbranch.diameter_m = 0.05\nbranch.radius_m = 0.02\n",
            "base.set.branch.diameter_m = 0.05: expected one of branch.diameter_m and "
            "branch.radius_m, not both",
        ),
        (
            "[grid]\nbranch.diameter_m = [0.1]\n"
            "[random]\ncount = 2\nbranch.radius_m = [0.02, 0.03]\n",
            "varied twice",
        ),
        ("[base.set]\nbranch.diameter_m = 5.0\n", "branch.diameter_m = 5.0 ([base.set] or --set)"),
    ],
)
def test_sweep_refusals(tmp_path, text, needle) -> None:
    with pytest.raises(UserError) as err:
        _spec(tmp_path, text)
    assert needle in str(err.value) and "\n" not in str(err.value)
