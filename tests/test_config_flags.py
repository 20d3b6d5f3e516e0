"""Issue 21: the ``learn.*`` flags are bools; files and checkpoints written with 0/1 still load.

Accepted: TOML's true/false everywhere; 0 and 1 (the integers older versions wrote) from
TOML, ``--set`` and JSON; the strings "true", "false", "0", "1" from ``--set`` only. Anything
else is one line naming the field, the value and "expected true or false".
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import pytest

from tetherperch.config import ConfigError, Scenario, load_scenario, validate
from tetherperch.errors import UserError
from tetherperch.learn.checkpoint import scenario_from_state, scenario_state

FLAGS = ("randomize", "fold_disarmed_tail", "critic_state")


def test_the_flags_are_bools_and_on_by_default(paper: Scenario) -> None:
    for name in FLAGS:
        assert getattr(paper.learn, name) is True, name
        (f,) = [f for f in dataclasses.fields(paper.learn) if f.name == name]
        assert f.metadata == {"bool": True}
    assert {k: v for k, v in paper.to_dict()["learn"].items() if k in FLAGS} == dict.fromkeys(
        FLAGS, True
    )


@pytest.mark.parametrize("flag", FLAGS)
@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("true", True),
        ("false", False),
        ("1", True),
        ("0", False),
        ('"true"', True),
        ('"false"', False),
        ('"1"', True),
        ('"0"', False),
    ],
)
def test_set_accepts_bools_0_1_and_their_words(flag: str, text: str, want: bool) -> None:
    got = getattr(load_scenario(sets=[f"learn.{flag}={text}"]).learn, flag)
    assert got is want


@pytest.mark.parametrize(
    ("body", "want"),
    [("true", True), ("false", False), ("1", True), ("0", False)],
)
def test_a_toml_file_gives_a_bool_or_the_old_0_or_1(tmp_path: Path, body: str, want: bool) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(f"[learn]\nrandomize = {body}\ncritic_state = {body}\n")
    sc = load_scenario(config=path)
    assert sc.learn.randomize is want and sc.learn.critic_state is want


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        ("2", "2"),
        ("-1", "-1"),
        ("0.5", "0.5"),
        ("1.0", "1.0"),  # a float is no flag, even an integral one
        ("yes", "'yes'"),
        ('"on"', "'on'"),
        ("[1]", "[1]"),
        ("True", "'True'"),  # not TOML: a bare word, and not one of the four
        ("", "''"),  # empty: the flag's own message, not a generic "expected a number"
        ("yes please", "'yes please'"),
        (str(10**30), str(10**30)),
    ],
)
def test_set_refuses_anything_else_in_one_line(value: str, shown: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario(sets=[f"learn.randomize={value}"])
    assert str(info.value) == f"learn.randomize = {shown} (--set): expected true or false"


def test_a_file_refuses_strings_and_other_numbers(tmp_path: Path) -> None:
    for body, shown in (('"true"', "'true'"), ("2", "2"), ("0.0", "0.0")):
        path = tmp_path / "mine.toml"
        path.write_text(f"[learn]\nfold_disarmed_tail = {body}\n")
        with pytest.raises(ConfigError) as info:
            load_scenario(config=path)
        assert str(info.value) == (
            f"learn.fold_disarmed_tail = {shown} ({str(path)!r}): expected true or false"
        )


def test_with_values_takes_json_bools_and_0_1(paper: Scenario) -> None:
    d = json.loads('{"randomize": false, "critic_state": 0, "fold_disarmed_tail": 1}')
    lc = paper.with_values(learn=d).learn
    assert (lc.randomize, lc.critic_state, lc.fold_disarmed_tail) == (False, False, True)
    assert all(type(getattr(lc, n)) is bool for n in FLAGS)
    with pytest.raises(ConfigError, match=r"^learn\.critic_state = 2 \(with_values\)"):
        paper.with_values(learn={"critic_state": 2})


def test_validate_refuses_a_hand_built_int_flag(paper: Scenario) -> None:
    learn = dataclasses.replace(paper.learn, randomize=1)
    with pytest.raises(ConfigError, match=r"^learn\.randomize = 1: expected true or false$"):
        validate(dataclasses.replace(paper, learn=learn))


def test_cli_refuses_a_bad_flag_with_exit_2(cli, tmp_path: Path) -> None:
    run = cli("config", "show", "--set", "learn.randomize=2", cwd=tmp_path)
    assert run.code == 2
    assert run.stderr == (
        "tetherperch config: error: learn.randomize = 2 (--set): expected true or false\n"
    )
    assert run.stdout == "" and list(tmp_path.iterdir()) == []


def test_an_old_checkpoint_with_0_and_1_still_loads(paper: Scenario) -> None:
    state = json.loads(json.dumps({"scenario": scenario_state(paper)}))
    state["scenario"]["learn"].update(randomize=0, fold_disarmed_tail=1, critic_state=0)
    sc = scenario_from_state(state)
    assert sc.learn.randomize is False and sc.learn.critic_state is False
    assert sc.learn.fold_disarmed_tail is True
    assert sc == paper.with_values(learn={"randomize": False, "critic_state": False})
    # and a new one stores bools, which read back to the same Scenario
    new = json.loads(json.dumps({"scenario": scenario_state(sc)}))
    assert new["scenario"]["learn"]["randomize"] is False
    assert scenario_from_state(new) == sc


def test_a_checkpoint_from_before_dropout_position_resumes_as_it_was_trained(paper) -> None:
    """A stored Scenario without learn.dropout_position held dropped frames: it resumes so,
    not under today's default; a stored value is kept."""
    state = json.loads(json.dumps({"scenario": scenario_state(paper)}))
    assert state["scenario"]["learn"].pop("dropout_position") == "predicted"
    assert scenario_from_state(state).learn.dropout_position == "held"
    assert scenario_from_state({"scenario": scenario_state(paper)}) == paper


def test_a_checkpoint_from_before_the_polish_resumes_without_it(paper) -> None:
    """A stored Scenario without learn.polish_generations was trained before the polish
    existed: its resumed run is not polished; a stored value is kept."""
    state = json.loads(json.dumps({"scenario": scenario_state(paper)}))
    assert state["scenario"]["learn"].pop("polish_generations") == 80
    assert scenario_from_state(state).learn.polish_generations == 0
    assert scenario_from_state({"scenario": scenario_state(paper)}).learn.polish_generations == 80


def test_a_checkpoint_from_before_the_compiled_update_resumes_on_torch(paper) -> None:
    """A stored Scenario without learn.backend was trained by torch's update (LeanSAC): its
    resumed run goes on with that learner; a stored value is kept."""
    state = json.loads(json.dumps({"scenario": scenario_state(paper)}))
    assert state["scenario"]["learn"].pop("backend") == "numba"
    assert scenario_from_state(state).learn.backend == "torch"
    assert scenario_from_state({"scenario": scenario_state(paper)}).learn.backend == "numba"


def test_a_checkpoint_with_a_bad_flag_is_one_user_error(paper: Scenario) -> None:
    state = {"scenario": scenario_state(paper)}
    state["scenario"]["learn"] = {**state["scenario"]["learn"], "randomize": 2}
    with pytest.raises(UserError, match=r"learn\.randomize = 2 \(with_values\)"):
        scenario_from_state(state)


def test_toml_round_trip_writes_true_false_and_reads_back(cli, tmp_path: Path) -> None:
    run = cli("config", "show", "--set", "learn.randomize=0", "--set", "learn.critic_state=false")
    assert run.code == 0, run.stderr
    lines = run.stdout.splitlines()
    (line,) = [ln for ln in lines if ln.startswith("randomize =")]
    assert line.split("#")[0].rstrip() == "randomize = false"
    assert line.endswith("# true or false")
    data = tomllib.loads(run.stdout)["learn"]
    assert (data["randomize"], data["critic_state"], data["fold_disarmed_tail"]) == (
        False,
        False,
        True,
    )
    path = tmp_path / "back.toml"
    path.write_text(run.stdout)
    back = load_scenario(config=path)
    assert back == load_scenario(sets=["learn.randomize=false", "learn.critic_state=false"])
    assert all(type(getattr(back.learn, n)) is bool for n in FLAGS)
    # the same text again through the CLI, byte for byte
    again = cli("config", "show", "--config", str(path))
    assert again.stdout == run.stdout.replace("then --set", "then --config")


def test_json_shows_bools(cli) -> None:
    d = cli("config", "show", "--json", "--set", "learn.fold_disarmed_tail=0").json()
    assert d["learn"]["fold_disarmed_tail"] is False and d["learn"]["randomize"] is True
