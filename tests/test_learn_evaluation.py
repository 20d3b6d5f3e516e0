"""Evaluation summaries as frozen dataclasses (issue 21): learn.callbacks.Evaluation and
EvalRecord store exactly the keys training.json has always had, in the same order."""

from __future__ import annotations

import json
from dataclasses import FrozenInstanceError, replace
from types import SimpleNamespace

import numpy as np
import pytest

from tetherperch.learn.callbacks import EvalRecord, Evaluation, score, summarise

# training.json's "reference" (the baseline's Evaluation), in its stored order
REFERENCE_KEYS = [
    "return",
    "return_r1",
    "return_r2",
    "return_std",
    "success_rate",
    "energy_j",
    "time_to_disarm_s",
    "propeller_strikes",
    "rand_return",
    "rand_success_rate",
    "rand_propeller_strikes",
]
# training.json's "history" entries (EvalRecord), in their stored order
HISTORY_KEYS = [
    "timesteps",
    "wall_s",
    "mean_return",
    "return_r1",
    "return_r2",
    "return_std",
    "success_rate",
    "energy_j",
    "time_to_disarm_s",
    "propeller_strikes",
    "rand_return",
    "rand_success_rate",
    "rand_propeller_strikes",
    "score",
    "episodes",
    "strike_check_episodes",
    "strike_check_strikes",
]

EV = Evaluation(
    mean_return=11776.894586249968,
    return_r1=3609.59217838765,
    return_r2=13818.720188215546,
    return_std=218.2490951927808,
    success_rate=1.0,
    energy_j=93.87995177429379,
    time_to_disarm_s=1.3400000000000007,
    propeller_strikes=0,
    rand_return=11914.36767921613,
    rand_success_rate=0.71875,
    rand_propeller_strikes=2,
)


def _shipped() -> dict:
    from tetherperch.learn.policy import shipped_policy_path

    path = shipped_policy_path().with_name("flip_sac_training.json")
    return json.loads(path.read_text())


def test_the_stored_keys_are_exactly_todays() -> None:
    assert list(EV.to_dict()) == REFERENCE_KEYS
    assert EV.to_dict()["return"] == EV.mean_return  # "return" is a keyword: another name
    checked = replace(EV, strike_check_episodes=100, strike_check_strikes=1)
    assert list(checked.to_dict()) == [
        *REFERENCE_KEYS,
        "strike_check_episodes",
        "strike_check_strikes",
    ]
    rec = EvalRecord.of(400, 1.5, checked, score(checked, EV), 64)
    assert list(rec.to_dict()) == HISTORY_KEYS


@pytest.mark.parametrize(
    "ev", [EV, replace(EV, strike_check_episodes=10_000, strike_check_strikes=3)]
)
def test_evaluation_round_trips(ev: Evaluation) -> None:
    assert Evaluation.from_dict(ev.to_dict()) == ev


def test_eval_record_round_trips() -> None:
    rec = EvalRecord.of(1200, 3.25, replace(EV, time_to_disarm_s=float("nan")), -1407.9, 500)
    back = EvalRecord.from_dict(rec.to_dict())
    assert back.to_dict().keys() == rec.to_dict().keys()
    assert json.dumps(back.to_dict()) == json.dumps(rec.to_dict())  # nan != nan, its text is
    assert EvalRecord.from_dict(rec.to_dict() | {"time_to_disarm_s": 1.0}) == replace(
        rec, time_to_disarm_s=1.0
    )


def test_the_shipped_training_json_reads_back_byte_identical() -> None:
    t = _shipped()
    ref = Evaluation.from_dict(t["reference"])
    assert json.dumps(ref.to_dict(), indent=1) == json.dumps(t["reference"], indent=1)
    history = [EvalRecord.from_dict(h).to_dict() for h in t["history"]]
    assert json.dumps(history, indent=1) == json.dumps(t["history"], indent=1)


def test_summarise_gives_the_numbers_it_always_gave() -> None:
    evn = SimpleNamespace(
        mean_return=10.0,
        mean_return_r1=3.0,
        mean_return_r2=12.0,
        batch=SimpleNamespace(episode_return=np.array([9.0, 11.0])),
        success_rate=0.5,
        mean_energy_j=80.0,
        mean_time_to_disarm_s=1.2,
        failures={"propeller_tether": 1},
    )
    evr = SimpleNamespace(mean_return=8.0, success_rate=0.25, failures={"propeller_tether": 2})
    assert summarise(evn, evr).to_dict() == {
        "return": 10.0,
        "return_r1": 3.0,
        "return_r2": 12.0,
        "return_std": 1.0,
        "success_rate": 0.5,
        "energy_j": 80.0,
        "time_to_disarm_s": 1.2,
        "propeller_strikes": 1,
        "rand_return": 8.0,
        "rand_success_rate": 0.25,
        "rand_propeller_strikes": 2,
    }


def test_bad_stored_numbers_are_refused() -> None:
    d = EV.to_dict()
    with pytest.raises(KeyError):
        Evaluation.from_dict({k: v for k, v in d.items() if k != "energy_j"})
    with pytest.raises(TypeError):
        Evaluation.from_dict(d | {"return": "12"})
    with pytest.raises(TypeError):
        EvalRecord.from_dict({"timesteps": 1, "evil": 2})
    with pytest.raises(FrozenInstanceError):
        EV.mean_return = 0.0  # type: ignore[misc]


def test_ratios_and_strikes() -> None:
    half = replace(EV, mean_return=EV.mean_return / 2, strike_check_strikes=4)
    assert half.return_ratio(EV) == 0.5
    assert half.strikes == 0 + 2 + 4
