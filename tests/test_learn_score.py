"""The best-model choice of a training run (learn.callbacks.score): targets first, then how
close the missed ones are, then the return."""

from __future__ import annotations

from dataclasses import replace

from tetherperch.config import load_scenario
from tetherperch.learn.callbacks import Evaluation, meets_all, score, shortfalls

# the numbers score() does not read are 0
_ZERO = Evaluation(*[0] * 11)
REF = replace(_ZERO, mean_return=6330.0, success_rate=1.0, energy_j=86.9)


def ev(ret=1.0, success=1.0, rand=1.0, energy=0.85, strikes=0):
    return replace(
        _ZERO,
        mean_return=ret * REF.mean_return,
        success_rate=success,
        rand_success_rate=rand,
        energy_j=energy * REF.energy_j,
        propeller_strikes=strikes,
        rand_propeller_strikes=0,
    )


def test_all_targets_met_scores_the_return_ratio() -> None:
    e = ev(ret=1.25)
    assert all(g == 0 for g in shortfalls(e, REF).values())
    assert score(e, REF) == 1.25


def test_a_score_of_zero_or_more_means_all_five_are_met() -> None:
    # benchmarks/train_flip.py reads "targets met" from a record's score >= 0
    cases = [
        ev(ret=1.18),
        ev(ret=5.0),
        ev(ret=1.17),
        ev(rand=0.989),
        ev(energy=0.91),
        ev(success=0.99),
        ev(strikes=1),
        ev(ret=9.0, rand=0.0, energy=9.0),
    ]
    assert [meets_all(e, REF) for e in cases] == [True, True] + [False] * 6
    assert all(meets_all(e, REF) == (score(e, REF) >= 0) for e in cases)


def test_meeting_more_targets_always_wins() -> None:
    four = ev(ret=-3.0)  # misses the return only, by far
    three = ev(ret=1.5, rand=0.98, energy=0.91)  # misses two, each by a hair
    assert score(four, REF) > score(three, REF)


def test_a_strike_loses_to_every_model_that_does_not_strike() -> None:
    """Issue 19: a model that strikes is never kept, however high its return."""
    striker = ev(ret=5.0, strikes=1)  # misses the no-strike target only
    worst = ev(ret=-5.0, success=0.0, rand=0.0, energy=9.0)  # misses four, by all it can
    assert score(striker, REF) < score(worst, REF)
    assert score(ev(ret=5.0, strikes=1), REF) < score(ev(ret=1.0, strikes=0), REF) < 0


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


class _FakeModel:
    """What EvalCallback reads of a SAC model: an actor, a logger; save() counts the keeps."""

    def __init__(self) -> None:
        from stable_baselines3.common.logger import Logger

        self.policy = type("P", (), {"actor": None})()
        self.logger = Logger(folder=None, output_formats=[])
        self.saved = 0

    def save(self, path, exclude=None) -> None:
        self.saved += 1


def _callback(
    monkeypatch, small, large, confirm_episodes=500, strike_check_episodes=0, screen=None
):
    """An EvalCallback whose evaluations return ``small`` (64 episodes) or ``large``."""
    from tetherperch.learn import callbacks

    calls = []

    def fake_pair(sc, controller, episodes, seed=callbacks.EVAL_SEED):
        calls.append((episodes, seed, controller))
        if controller == "baseline":
            return replace(REF, rand_success_rate=0.87)
        return small if episodes == 64 else large

    monkeypatch.setattr(callbacks, "evaluate_pair", fake_pair)
    monkeypatch.setattr(
        "tetherperch.flip.baseline.BaselineController.from_scenario", lambda sc: "baseline"
    )
    monkeypatch.setattr(
        "tetherperch.learn.policy.PolicyController.from_model", lambda model: "policy"
    )
    model = _FakeModel()
    cb = callbacks.EvalCallback(
        None,
        REF,
        5000,
        64,
        lambda: model.save(None),
        confirm_episodes=confirm_episodes,
        strike_check_episodes=strike_check_episodes,
        strike_screen_episodes=screen,
    )
    cb.model = model
    return cb, calls


def _full(e):
    extra = ("return_r1", "return_r2", "return_std", "rand_return", "time_to_disarm_s")
    return replace(e, **dict.fromkeys(extra, 0.0))


def test_a_model_meeting_all_five_is_kept_only_if_a_larger_batch_confirms(monkeypatch) -> None:
    from tetherperch.learn.callbacks import CONFIRM_SEED, EVAL_SEED

    lucky = _full(ev(ret=1.3, rand=1.0))  # 64 of 64 randomised flips
    fails = _full(ev(ret=1.3, rand=0.986))  # 493 of 500: misses 99 %
    cb, calls = _callback(monkeypatch, lucky, fails)
    rec = cb.evaluate()
    # the policy and, once, the baseline on the confirming seeds, apart from the training
    # evaluations' and the final 500's (0..499)
    assert calls == [
        (64, EVAL_SEED, "policy"),
        (500, CONFIRM_SEED, "baseline"),
        (500, CONFIRM_SEED, "policy"),
    ]
    lc = load_scenario("paper").learn  # the confirming episodes reuse no other batch's seeds
    confirm = set(range(CONFIRM_SEED, CONFIRM_SEED + lc.confirm_episodes))
    assert not confirm & set(range(EVAL_SEED, EVAL_SEED + lc.eval_episodes))
    assert not confirm & set(range(500))  # the card's final evaluation, seeds 0..499
    assert rec.episodes == 500 and rec.rand_success_rate == 0.986
    assert rec.score == score(fails, REF) < 0  # the confirmed numbers decide: one missed
    assert cb.model.saved == 1  # still the best so far (the first evaluation)
    cb.evaluate()  # the same again: the baseline is not re-evaluated, nothing new kept
    assert [c for _, _, c in calls].count("baseline") == 1 and cb.model.saved == 1


def test_confirmed_model_is_kept_and_small_misses_are_not_confirmed(monkeypatch) -> None:
    good = _full(ev(ret=1.3))
    cb, calls = _callback(monkeypatch, good, good)
    rec = cb.evaluate()
    assert rec.episodes == 500 and rec.score == 1.3 and cb.model.saved == 1 and len(calls) == 3
    miss = _full(ev(ret=1.1))  # misses the return on the small batch: no confirmation
    cb2, calls2 = _callback(monkeypatch, miss, good)
    rec2 = cb2.evaluate()
    assert rec2.episodes == 64 and len(calls2) == 1 and rec2.score == score(miss, REF)
    cb3, calls3 = _callback(monkeypatch, good, miss, confirm_episodes=0)  # off
    assert cb3.evaluate().episodes == 64 and len(calls3) == 1


def test_a_confirmed_model_that_strikes_once_in_the_check_is_not_kept(monkeypatch) -> None:
    """Issue 19: a strike is a crash; one in the strike check's 10 000 misses the target."""
    from tetherperch.flip import strikes as flip_strikes
    from tetherperch.learn.callbacks import CONFIRM_SEED, STRIKE_SEED

    good = _full(ev(ret=1.3))
    for strikes, kept in ((1, 0), (0, 1)):
        checked = []

        def fake_count(
            sc,
            controller,
            n,
            seed,
            randomize=False,
            stop_at_strike=False,
            spread=False,
            _s=strikes,
            _c=checked,
        ):
            _c.append((n, seed, randomize, stop_at_strike))
            return flip_strikes.StrikeCount(episodes=n, strikes=_s, control_steps=1)

        monkeypatch.setattr(flip_strikes, "count_propeller_strikes", fake_count)
        cb, _ = _callback(monkeypatch, good, good, strike_check_episodes=10_000)
        # the best so far never disarms; still the striking model is not kept over it
        cb.best = score(_full(ev(ret=1.0, success=0.0, rand=0.0, energy=2.0)), REF)
        rec = cb.evaluate()
        assert checked == [(10_000, STRIKE_SEED, True, True)]  # one strike ends the check
        assert rec.strike_check_episodes == 10_000 and rec.strike_check_strikes == strikes
        assert (rec.score >= 0) == bool(kept) and cb.model.saved == kept
        confirm_end = CONFIRM_SEED + load_scenario("paper").learn.confirm_episodes
        assert confirm_end <= STRIKE_SEED  # no confirming episode is checked again
    miss = _full(ev(ret=1.1))  # misses the return: no confirmation, still checked if kept
    for strikes, kept in ((1, 0), (0, 1)):
        checked = []
        monkeypatch.setattr(
            flip_strikes,
            "count_propeller_strikes",
            lambda sc, c, n, seed, _s=strikes, _c=checked, **_: (
                _c.append(n) or flip_strikes.StrikeCount(episodes=n, strikes=_s, control_steps=1)
            ),
        )
        cb, calls = _callback(monkeypatch, miss, good, strike_check_episodes=10_000)
        rec = cb.evaluate()
        assert len(calls) == 1 and rec.episodes == 64  # not confirmed: it misses a target
        assert checked == [10_000] and cb.model.saved == kept  # checked before it is kept
        cb.best = rec.score + 1.0 if kept else cb.best  # a model that would not be the best
        checked.clear()
        if kept:
            assert cb.evaluate().strike_check_episodes == 0 and checked == []  # not checked


def test_a_model_meeting_all_five_flies_the_whole_check_one_that_misses_the_screen(
    monkeypatch,
) -> None:
    """The defaults: 30 000 flips for a would-be best meeting all five (a rate of 1 in 10 000
    seen with 95 % probability), the first 10 000 of them for one that misses a target."""
    from tetherperch.flip import strikes as flip_strikes
    from tetherperch.learn.callbacks import STRIKE_SEED

    lc = load_scenario("paper").learn
    assert (lc.strike_check_episodes, lc.strike_screen_episodes) == (30_000, 10_000)
    assert 1 - (1 - 1e-4) ** lc.strike_check_episodes > 0.95 > 1 - (1 - 1e-4) ** 10_000
    for model, flown in ((_full(ev(ret=1.3)), 30_000), (_full(ev(ret=1.1)), 10_000)):
        checked = []
        monkeypatch.setattr(
            flip_strikes,
            "count_propeller_strikes",
            lambda sc, c, n, seed, _c=checked, **_: (
                _c.append((n, seed)) or flip_strikes.StrikeCount(n, 0, 1)
            ),
        )
        cb, _ = _callback(
            monkeypatch, model, model, strike_check_episodes=lc.strike_check_episodes,
            screen=lc.strike_screen_episodes,
        )  # fmt: skip
        rec = cb.evaluate()
        assert checked == [(flown, STRIKE_SEED)] and rec.strike_check_episodes == flown
    cb, _ = _callback(monkeypatch, model, model, strike_check_episodes=5_000, screen=10_000)
    assert cb.strike_screen_episodes == 5_000  # never more than the check itself


def test_a_model_that_struck_is_never_kept_even_with_nothing_else(monkeypatch) -> None:
    """Issue 19: a strike is a crash, so a run in which every model strikes keeps none."""
    from tetherperch.learn.callbacks import kept_record

    struck = _full(ev(ret=1.3, strikes=1))  # the best return of all, one nominal strike
    cb, _ = _callback(monkeypatch, struck, struck, confirm_episodes=0)
    first = cb.evaluate()
    assert first.strikes == 1 and cb.model.saved == 0 and cb.best == -float("inf")
    assert kept_record([first.to_dict()]) is None
    slow = _full(ev(ret=1.0, success=0.5))  # misses two targets but never struck
    cb2, _ = _callback(monkeypatch, slow, slow, confirm_episodes=0)
    cb2.history = [first]
    rec = cb2.evaluate()
    assert cb2.model.saved == 1 and rec.mean_return < first.mean_return  # kept: no strike
    history = [first.to_dict(), rec.to_dict(), first.to_dict()]
    assert kept_record(history) == rec.to_dict()


def test_a_resumed_run_measures_its_best_against_strike_free_models_only(monkeypatch) -> None:
    from tetherperch.learn import callbacks

    struck = callbacks.EvalRecord.of(5000, 1.0, _full(ev(ret=1.3, strikes=2)), 1.3, 64)
    clean = callbacks.EvalRecord.of(10_000, 2.0, _full(ev(ret=1.0, success=0.5)), -200.0, 64)
    cb = callbacks.EvalCallback(None, REF, 5000, 64, lambda: None, [struck, clean])
    assert cb.best == -200.0
