"""The best-model choice of a training run (learn.callbacks.score): targets first, then how
close the missed ones are, then the return."""

from __future__ import annotations

from tetherperch.learn.callbacks import score, shortfalls

REF = {"return": 6330.0, "success_rate": 1.0, "energy_j": 86.9}


def ev(ret=1.0, success=1.0, rand=1.0, energy=0.85, strikes=0):
    return {
        "return": ret * REF["return"],
        "success_rate": success,
        "rand_success_rate": rand,
        "energy_j": energy * REF["energy_j"],
        "propeller_strikes": strikes,
        "rand_propeller_strikes": 0,
    }


def test_all_targets_met_scores_the_return_ratio() -> None:
    e = ev(ret=1.25)
    assert all(g == 0 for g in shortfalls(e, REF).values())
    assert score(e, REF) == 1.25


def test_meeting_more_targets_always_wins() -> None:
    four = ev(ret=-3.0)  # misses the return only, by far
    three = ev(ret=1.5, rand=0.98, energy=0.91)  # misses two, each by a hair
    assert score(four, REF) > score(three, REF)


def test_hovering_never_beats_a_disarming_policy() -> None:
    # The return alone is no success measure: a policy that hovers beside the final point
    # (no disarm: 0 % success, thrust on for 10 s) can score more return than one that
    # disarms; both miss three targets here (hover: both successes and the energy; the
    # disarming one: randomised success, energy, return), and the closer one wins.
    hover = ev(ret=1.34, success=0.0, rand=0.0, energy=8.07)
    disarm = ev(ret=0.9, success=1.0, rand=0.89, energy=1.03)
    assert sum(g > 0 for g in shortfalls(hover, REF).values()) == 3
    assert sum(g > 0 for g in shortfalls(disarm, REF).values()) == 3
    assert score(disarm, REF) > score(hover, REF)


def test_nan_counts_as_missed() -> None:
    e = ev(ret=float("nan"))
    assert shortfalls(e, REF)["return"] == 1.0
    assert score(e, REF) < -100
