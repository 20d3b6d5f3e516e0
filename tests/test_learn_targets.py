"""The five targets as data (learn.targets): one definition behind the score, the model card,
Fig. 6 and the reproduce report."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from tetherperch.learn.callbacks import Evaluation, meets_all, shortfalls
from tetherperch.learn.targets import TARGETS


def _met(**over):
    args = dict(
        return_ratio=1.19,
        nominal_success_rate=1.0,
        baseline_nominal_success_rate=1.0,
        randomised_success_rate=0.995,
        energy_ratio=0.85,
        propeller_strikes=0,
    )
    return TARGETS.met(**{**args, **over})


def test_the_card_names_the_targets_as_the_shipped_card_does() -> None:
    from tetherperch.learn.policy import shipped_policy_path

    card = json.loads(shipped_policy_path().with_name("flip_sac.json").read_text())
    assert set(_met()) <= set(card["targets_met"])
    assert all(_met().values())


@pytest.mark.parametrize(
    ("over", "missed"),
    [
        ({"return_ratio": 1.179}, "return >= 1.18x baseline"),
        ({"nominal_success_rate": 0.99}, "success >= baseline (nominal)"),
        ({"randomised_success_rate": 0.989}, "success >= 99 % (randomised)"),
        ({"energy_ratio": 0.901}, "energy <= 0.9x baseline"),
        ({"propeller_strikes": 1}, "no propeller strike"),
    ],
)
def test_each_target_at_its_edge(over, missed) -> None:
    got = _met(**over)
    assert [k for k, ok in got.items() if not ok] == [missed]


def test_the_score_reads_the_same_targets() -> None:
    zero = Evaluation(*[0] * 11)  # the numbers the score does not read
    ref = replace(zero, mean_return=10000.0, success_rate=1.0, energy_j=100.0)
    ev = replace(
        zero,
        mean_return=TARGETS.return_ratio * 10000.0,
        success_rate=1.0,
        rand_success_rate=TARGETS.randomised_success_rate,
        energy_j=TARGETS.energy_ratio * 100.0,
        propeller_strikes=0,
        rand_propeller_strikes=0,
    )
    assert meets_all(ev, ref)  # exactly on every edge: met
    assert shortfalls(replace(ev, energy_j=90.5), ref)["energy"] > 0
    assert shortfalls(replace(ev, mean_return=11790.0), ref)["return"] > 0
