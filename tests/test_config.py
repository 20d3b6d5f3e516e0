"""The Scenario: presets, files, --set overrides, and every class of bad input."""

from __future__ import annotations

import math
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tetherperch.config import (
    ConfigError,
    Scenario,
    available_presets,
    load_scenario,
    validate,
)


def test_paper_preset_holds_table_i(paper: Scenario) -> None:
    assert paper.name == "paper"
    assert paper.drone.mass_kg == 1.2
    assert paper.drone.diagonal_m == 0.45
    assert paper.drone.battery_cells == 4
    assert paper.drone.battery_capacity_mah == 1500.0
    assert paper.drone.motor_kv_rpm_per_v == 940.0
    assert paper.drone.propeller_diameter_m == pytest.approx(9.4 * 0.0254, abs=1e-4)
    assert paper.tether.length_m == 1.6
    assert paper.tether.weight_mass_kg == 0.15
    assert (paper.tether.weight_mass_min_kg, paper.tether.weight_mass_max_kg) == (0.1, 0.2)
    assert paper.branch.radius_m == 0.036
    assert paper.branch.diameter_m == pytest.approx(0.072)
    assert paper.tether.wraps == 3
    assert paper.flip.t_max_s == 10.0
    assert 0.0 < paper.tether.friction_coefficient < 1.0
    assert "paper" in available_presets()


def test_scenario_is_frozen(paper: Scenario) -> None:
    with pytest.raises(AttributeError):
        paper.drone.mass_kg = 2.0  # type: ignore[misc]


def test_later_overrides_win(tmp_path) -> None:
    f = tmp_path / "c.toml"
    f.write_text("[tether]\nlength_m = 2.0\nwraps = 2\n")
    sc = load_scenario("paper", f, ["tether.length_m=1.8", "tether.length_m=1.9"])
    assert sc.tether.length_m == 1.9  # last --set wins
    assert sc.tether.wraps == 2  # from the file
    assert sc.drone.mass_kg == 1.2  # from the preset


def test_a_config_saved_with_a_byte_order_mark_reads_as_without(tmp_path) -> None:
    """Some Windows editors start a UTF-8 file with a BOM; TOML's parser would stop at it
    ("line 1, column 1") though the line looks right."""
    text = "[tether]\nlength_m = 2.0\n"
    plain, marked = tmp_path / "plain.toml", tmp_path / "marked.toml"
    plain.write_text(text)
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_scenario("paper", marked) == load_scenario("paper", plain)
    assert load_scenario("paper", marked).tether.length_m == 2.0


def test_a_utf16_config_is_named_as_such(tmp_path) -> None:
    f = tmp_path / "c.toml"
    f.write_bytes("[tether]\nlength_m = 2.0\n".encode("utf-16"))  # with its BOM
    with pytest.raises(ConfigError, match=r"cannot read \(UTF-16 text: save it as UTF-8\)"):
        load_scenario("paper", f)


@pytest.mark.parametrize(
    ("item", "hint"),
    [
        ("approach.start_distance_m=\u22122.5", "the minus sign U+2212 is not '-'"),
        ("tether.wraps=\u20132", "the en dash U+2013 is not '-'"),
        ("tether.length_m=1,6", "write the decimal point as '.'"),
    ],
)
def test_a_number_copied_with_a_look_alike_says_which(item, hint) -> None:
    """A value copied from a PDF or these docs (which write the minus sign) is refused
    naming the character; a plain typo is not given a hint."""
    with pytest.raises(ConfigError, match=re.escape("expected a") + ".*" + re.escape(hint)):
        load_scenario("paper", sets=[item])
    with pytest.raises(ConfigError) as plain:
        load_scenario("paper", sets=["tether.length_m=abc"])
    assert str(plain.value).endswith("expected a number")


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("tether.length=1.6", "tether.length: unknown key (did you mean length_m?) (--set)"),
        ("tethr.length_m=1.6", "tethr: unknown section (did you mean tether?) (--set)"),
        ("tether.lenght_m=1.6", "unknown key (did you mean length_m?)"),
        ("drone.mass=2", "unknown key (did you mean mass_kg?)"),
    ],
)
def test_a_misspelt_field_names_the_closest_one(item, message) -> None:
    with pytest.raises(ConfigError) as err:
        load_scenario("paper", sets=[item])
    assert message in str(err.value) and "expected one of" in str(err.value)


def test_a_field_like_no_other_gets_no_guess() -> None:
    with pytest.raises(ConfigError) as err:
        load_scenario("paper", sets=["tether.zzz=1"])
    assert "did you mean" not in str(err.value)


def test_set_accepts_integer_for_float_and_integral_float_for_int() -> None:
    sc = load_scenario(sets=["drone.mass_kg=2", "tether.wraps=2.0"])
    assert sc.drone.mass_kg == 2.0 and isinstance(sc.drone.mass_kg, float)
    assert sc.tether.wraps == 2 and isinstance(sc.tether.wraps, int)


def test_with_values_validates(paper: Scenario) -> None:
    assert paper.with_values(tether={"wraps": 2}).tether.wraps == 2
    with pytest.raises(ConfigError, match=r"tether\.wraps"):
        paper.with_values(tether={"wraps": 0})


@pytest.mark.parametrize(
    ("sets", "field", "expected"),
    [
        (["drone.mass_kg=0"], "drone.mass_kg", ">= 0.02 kg"),
        (["drone.mass_kg=-1.2"], "drone.mass_kg", ">= 0.02"),
        (["drone.mass_kg=nan"], "drone.mass_kg", "finite"),
        (["drone.mass_kg=inf"], "drone.mass_kg", "finite"),
        (["branch.radius_m=0"], "branch.radius_m", ">= 0.005"),
        (["world.gravity_mps2=1e-308"], "world.gravity_mps2", ">= 0.8"),
        (["world.air_density_kg_m3=1e-300"], "world.air_density_kg_m3", ">= 0.01"),
        (["tether.length_m=-1"], "tether.length_m", ">= 0.05 m"),
        (["tether.wraps=0"], "tether.wraps", ">= 1"),
        (["tether.wraps=1.5"], "tether.wraps", "integer"),
        (["tether.friction_coefficient=-0.1"], "tether.friction_coefficient", ">= 0"),
        (["tether.weight_mass_kg=0.3"], "tether.weight_mass_kg", "within"),
        (["energy.figure_of_merit=1.5"], "energy.figure_of_merit", "<= 1"),
        (["learn.tail_discount=1.01"], "learn.tail_discount", "<= 1"),
        (["learn.tail_discount=-0.1"], "learn.tail_discount", ">= 0"),
        (["learn.confirm_episodes=-1"], "learn.confirm_episodes", ">= 0"),
        (["learn.confirm_episodes=2.5"], "learn.confirm_episodes", "integer"),
        (["tether.length_m=1.0"], "tether.length_m", "Eq. 2"),
        (["tether.wraps=4"], "tether.length_m", "Eq. 2"),
        (["twin.contact_timeconst_s=0.0009"], "twin.contact_timeconst_s", ">= 2 x"),
        (["twin.timestep_s=0.002"], "twin.contact_timeconst_s", "0.004 s"),
        (["twin.impact_timestep_s=0.0003"], "twin.impact_timestep_s", "whole fraction"),
        (["twin.coarse_timestep_s=0.004"], "twin.coarse_timestep_s", "control period"),
        (["twin.rope_model=flex"], "twin.rope_model", "expected one of subchains, chain"),
        (["twin.rope_model=3"], "twin.rope_model", "expected a name"),
        (["twin.subchain_segments=0"], "twin.subchain_segments", ">= 1"),
        (["drone.wingspan_m=1"], "drone.wingspan_m", "unknown key"),
        (["rotor.count=1"], "rotor", "unknown section"),
        (["drone.mass_kg=heavy"], "drone.mass_kg", "expected a number"),
        (["drone.mass_kg=true"], "drone.mass_kg", "expected a number"),
        (["drone.mass_kg="], "drone.mass_kg = '' (--set)", "expected a number"),
        (["learn.timesteps=1 2"], "learn.timesteps = '1 2' (--set)", "expected an integer"),
        (["twin.rope_model="], "twin.rope_model = '' (--set)", "expected a name"),
        (["twin.rope_model=a b"], "twin.rope_model = 'a b' (--set)", "expected a name"),
        (["learn.critic_state=2"], "learn.critic_state", "expected true or false"),
        (["mass_kg=1"], "mass_kg", "section.key=value"),
    ],
)
def test_bad_values_name_field_value_and_bound(sets, field, expected) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario(sets=sets)
    msg = str(info.value)
    assert "\n" not in msg
    assert field in msg
    assert expected in msg


def test_contact_time_constant_of_exactly_two_steps_is_allowed() -> None:
    """The default is the least: 2 ms at the 1 ms step (MuJoCo clamps below two steps)."""
    sc = load_scenario()
    assert sc.twin.contact_timeconst_s == pytest.approx(2.0 * sc.twin.timestep_s)
    twice = load_scenario(sets=["twin.timestep_s=0.002", "twin.contact_timeconst_s=0.004"])
    assert twice.twin.contact_timeconst_s == 0.004


def test_a_name_field_takes_a_bare_word_or_a_toml_string() -> None:
    """``--set twin.rope_model=chain`` and ``="chain"`` alike; numbers still parse as TOML."""
    assert load_scenario(sets=["twin.rope_model=chain"]).twin.rope_model == "chain"
    assert load_scenario(sets=['twin.rope_model="chain"']).twin.rope_model == "chain"
    assert load_scenario().twin.rope_model == "subchains"
    with pytest.raises(ConfigError, match=r"drone\.mass_kg = 'heavy'"):
        load_scenario(sets=["drone.mass_kg=heavy"])


def test_eq2_bound_is_exact() -> None:
    # 3 wraps on a 0.072 m branch need 2*3*0.072*pi = 1.3572 m
    need = 2 * 3 * 0.072 * math.pi
    assert load_scenario(sets=[f"tether.length_m={need + 1e-9}"]).tether.length_m > need
    with pytest.raises(ConfigError, match=r"Eq\. 2"):
        load_scenario(sets=[f"tether.length_m={need - 1e-6}"])


def test_unknown_preset_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown preset.*paper"):
        load_scenario("nope")


def test_malformed_and_missing_files(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[tether\nlength_m = ")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_scenario(config=bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario(config=tmp_path / "missing.toml")
    notable = tmp_path / "scalar.toml"
    notable.write_text("tether = 3\n")
    with pytest.raises(ConfigError, match=r"expected a \[tether\] table"):
        load_scenario(config=notable)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario(config=binary)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_drone_mass_accepted_iff_finite_and_within_its_bounds(x: float) -> None:
    sc = Scenario()
    candidate = Scenario(drone=type(sc.drone)(mass_kg=x))
    ok = math.isfinite(x) and 0.02 <= x <= 100.0  # drone.mass_kg's bounds
    if ok:
        assert validate(candidate).drone.mass_kg == x
    else:
        with pytest.raises(ConfigError, match=r"drone\.mass_kg"):
            validate(candidate)


@given(st.integers(min_value=-5, max_value=10), st.floats(min_value=0.001, max_value=0.3))
def test_tether_length_rule_is_eq2(wraps: int, radius: float) -> None:
    sc = Scenario()
    candidate = Scenario(
        tether=type(sc.tether)(wraps=wraps), branch=type(sc.branch)(radius_m=radius)
    )
    ok = wraps >= 1 and radius >= 0.005 and sc.tether.length_m >= 2 * wraps * 2 * radius * math.pi
    if ok:
        validate(candidate)
    else:
        with pytest.raises(ConfigError):
            validate(candidate)
