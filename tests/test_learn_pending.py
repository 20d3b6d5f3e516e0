"""Deferred strike screens (learn.callbacks.EvalCallback.fly_pending_screens, issue 19): a
would-be best that misses a target waits for its screen, and the run keeps the model that
screening every would-be best at once keeps."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from test_learn_score import REF, _full, ev
from tetherperch.flip import strikes as flip_strikes
from tetherperch.learn import callbacks
from tetherperch.learn.callbacks import STRIKE_SEED, Candidate, EvalCallback, kept_record

SCREEN, CHECK = 100, 300


@dataclass(eq=False)
class Model:
    """A stand-in actor: its evaluations (64 and 500 episodes) and its strikes per flight."""

    small: callbacks.Evaluation
    large: callbacks.Evaluation
    strikes: int = 0
    flights: list[int] = field(default_factory=list)  # strike-check flights asked of it


@pytest.fixture
def fakes(monkeypatch):
    """evaluate_pair and count_propeller_strikes answered by the Model being flown."""
    saved: list[Model] = []

    def pair(sc, controller, episodes, seed=callbacks.EVAL_SEED):
        if controller == "baseline":
            return REF
        return controller.small if episodes == 64 else controller.large

    def count(sc, controller, n, seed, randomize=False, stop_at_strike=False, spread=False):
        assert (seed, randomize) == (STRIKE_SEED, True)
        controller.flights.append(n)
        return flip_strikes.StrikeCount(episodes=n, strikes=controller.strikes, control_steps=1)

    monkeypatch.setattr(callbacks, "evaluate_pair", pair)
    monkeypatch.setattr(flip_strikes, "count_propeller_strikes", count)
    monkeypatch.setattr(
        "tetherperch.flip.baseline.BaselineController.from_scenario", lambda sc: "baseline"
    )
    return saved


def _candidate(model: Model, saved: list[Model]) -> Candidate:
    return Candidate({}, model, lambda: saved.append(model))  # type: ignore[arg-type]


def _callback(saved: list[Model], deferred: bool) -> EvalCallback:
    from stable_baselines3.common.logger import Logger

    cb = EvalCallback(
        None,  # type: ignore[arg-type]
        REF,
        5000,
        64,
        lambda: None,
        confirm_episodes=500,
        strike_check_episodes=CHECK,
        strike_screen_episodes=SCREEN,
        freeze=(lambda tensors: pytest.fail("SAC's live actor is not frozen here"))
        if deferred
        else None,
    )
    cb.model = type("M", (), {"logger": Logger(folder=None, output_formats=[])})()
    return cb


def _miss(ret: float, strikes: int = 0) -> Model:
    e = _full(ev(ret=ret, rand=0.9))  # misses the randomised success: no confirmation
    return Model(e, e, strikes)


def _meets(ret: float, strikes: int = 0) -> Model:
    e = _full(ev(ret=ret))
    return Model(e, e, strikes)


def test_a_would_be_best_that_misses_a_target_waits_for_its_screen(fakes) -> None:
    cb = _callback(fakes, deferred=True)
    m = _miss(1.1)
    rec = cb.evaluate(_candidate(m, fakes), 5000)
    assert rec.screen_pending and rec.to_dict()["screen_pending"] is True
    assert m.flights == [] and fakes == [] and cb.best == -np.inf  # not flown, not kept
    assert kept_record([rec.to_dict()]) is None  # a pending record is never the kept one
    cb.fly_pending_screens()
    screened = cb.history[0]
    assert m.flights == [SCREEN] and fakes == [m] and cb.pending == []
    assert not screened.screen_pending and "screen_pending" not in screened.to_dict()
    assert (screened.strike_check_episodes, screened.strike_check_strikes) == (SCREEN, 0)
    assert screened.score == rec.score == cb.best  # no strike: the same score, now kept
    assert kept_record([r.to_dict() for r in cb.history]) == screened.to_dict()


def test_the_screens_fly_best_first_and_stop_at_the_first_clean_one(fakes) -> None:
    cb = _callback(fakes, deferred=True)
    models = [_miss(1.05), _miss(1.15, strikes=2), _miss(1.10), _miss(1.12, strikes=1)]
    for i, m in enumerate(models):
        cb.evaluate(_candidate(m, fakes), 5000 * (i + 1))
    assert [r.screen_pending for r in cb.history] == [True] * 4  # each beat the kept (none)
    cb.fly_pending_screens()
    assert [m.flights for m in models] == [[], [SCREEN], [SCREEN], [SCREEN]]
    assert fakes == [models[2]]  # 1.15 and 1.12 struck; 1.10 is clean; 1.05 never flies
    struck = cb.history[1]
    assert struck.strike_check_strikes == 2 and struck.score < -1000  # as evaluate scores it
    assert not any(r.screen_pending for r in cb.history) and cb.pending == []
    assert kept_record([r.to_dict() for r in cb.history]) == cb.history[2].to_dict()


def test_a_model_meeting_all_five_is_checked_at_once_and_ends_the_pending_ones(fakes) -> None:
    cb = _callback(fakes, deferred=True)
    low, good = _miss(1.1), _meets(1.25)
    cb.evaluate(_candidate(low, fakes), 5000)
    rec = cb.evaluate(_candidate(good, fakes), 10_000)
    assert good.flights == [CHECK] and rec.score == 1.25 and fakes == [good]
    assert cb.pending == [] and not cb.history[0].screen_pending  # beaten: never flies
    cb.fly_pending_screens()
    assert low.flights == [] and fakes == [good]


def _run(fakes, models, deferred: bool):
    fakes.clear()
    for m in models:
        m.flights.clear()
    cb = _callback(fakes, deferred)
    for i, m in enumerate(models):
        cb.evaluate(_candidate(m, fakes), 5000 * (i + 1))
    cb.fly_pending_screens()
    kept = kept_record([r.to_dict() for r in cb.history])
    return (fakes[-1] if fakes else None), kept, sum(len(m.flights) for m in models)


@pytest.mark.parametrize("seed", range(40))
def test_deferred_screens_keep_what_screening_every_would_be_best_at_once_keeps(
    fakes, seed
) -> None:
    """Random runs of misses, struck models and models meeting all five: the same kept
    model and record either way, and never more flights deferred."""
    rng = np.random.default_rng(seed)
    models = []
    for _ in range(rng.integers(1, 12)):
        ret = round(float(rng.uniform(0.9, 1.3)), 2 if rng.random() < 0.3 else 6)  # some ties
        strikes = int(rng.random() < 0.4) * int(rng.integers(1, 4))
        models.append((_meets if rng.random() < 0.2 else _miss)(ret, strikes))
    at_once = _run(fakes, models, deferred=False)
    deferred = _run(fakes, models, deferred=True)
    assert deferred[0] is at_once[0]  # the same model kept (or none)
    kept_at_once, kept_deferred = at_once[1], deferred[1]
    assert (kept_at_once is None) == (kept_deferred is None)
    if kept_at_once is not None:  # the same record, screen included (wall times apart)
        assert {**kept_deferred, "wall_s": 0} == {**kept_at_once, "wall_s": 0}
    assert deferred[2] <= at_once[2]


def test_pending_screens_go_into_a_checkpoint_and_come_back(fakes) -> None:
    cb = _callback(fakes, deferred=True)
    m = _miss(1.1)
    cand = Candidate({"mu.weight": "w"}, m, lambda: fakes.append(m))  # type: ignore[arg-type]
    cb.evaluate(cand, 5000)
    entries, tensors = cb.pending_state(len(cb.history))
    assert entries == [{"index": 0, "confirmed": False}] and tensors == {"0/mu.weight": "w"}
    assert cb.pending_state(0) == ([], {})  # a checkpoint without the record: none
    thawed = []
    back = _callback(fakes, deferred=True)
    back.freeze = lambda t: thawed.append(t) or cand
    back.history = list(cb.history)
    back.restore_pending(entries, tensors)
    assert thawed == [{"mu.weight": "w"}] and [p.index for p in back.pending] == [0]
    back.fly_pending_screens()
    assert m.flights == [SCREEN] and fakes == [m]


def test_a_checkpoint_whose_pending_screens_disagree_with_its_history_is_refused(
    fakes,
) -> None:
    cb = _callback(fakes, deferred=True)
    cb.evaluate(_candidate(_miss(1.1), fakes), 5000)
    cb.evaluate(_candidate(_meets(1.25, strikes=1), fakes), 10_000)  # struck: not pending
    cb.freeze = lambda t: _candidate(_miss(1.1), fakes)
    with pytest.raises(ValueError, match="names no pending record"):
        cb.restore_pending([{"index": 1, "confirmed": False}], {})
    with pytest.raises(ValueError, match="differ"):
        cb.restore_pending([], {})  # record 0 is pending, yet no screen of it
    with pytest.raises(ValueError, match="differ"):
        cb.restore_pending([{"index": 0, "confirmed": False}] * 2, {})  # one record, twice
    with pytest.raises(ValueError, match="weights of no pending screen"):
        cb.restore_pending([{"index": 0, "confirmed": False}], {"1/mu.weight": 0})
    cleared = replace(cb.history[0], screen_pending=False)
    cb.history[0] = cleared
    with pytest.raises(ValueError, match="names no pending record"):
        cb.restore_pending([{"index": 0, "confirmed": False}], {})


def test_the_screens_show_a_bar_of_those_flown(fakes, capsys) -> None:
    from tetherperch.learn.progress import fly_screens

    cb = _callback(fakes, deferred=True)
    models = [_miss(1.05), _miss(1.15, strikes=2), _miss(1.10)]
    for i, m in enumerate(models):
        cb.evaluate(_candidate(m, fakes), 5000 * (i + 1))
    fly_screens(cb, progress=True)
    assert fakes == [models[2]] and "strike screens" in capsys.readouterr().err
    calls = []
    cb.evaluate(_candidate(_miss(1.2), fakes), 20_000)
    cb.evaluate(_candidate(_miss(1.3, strikes=1), fakes), 25_000)
    cb.fly_pending_screens(lambda: calls.append(1))  # 1.3 strikes, 1.2 is kept
    assert calls == [1, 1] and fakes[-1].small.mean_return == 1.2 * REF.mean_return
    fly_screens(cb, progress=True)  # nothing waits: no bar
    assert capsys.readouterr().err == ""


def test_the_train_table_says_when_screens_wait() -> None:
    from types import SimpleNamespace

    from tetherperch.commands.train import _kept_words

    waiting = SimpleNamespace(best_path=None, history=[{"screen_pending": True}, {}])
    assert _kept_words(waiting) == "none yet: 1 strike screens wait (--resume flies them)"
    struck = SimpleNamespace(best_path=None, history=[{}])
    assert _kept_words(struck).startswith("none kept: every model evaluated struck")
