"""Evaluations beside the training (learn.beside, issue 19): one worker, results in order, and
the same decisions as evaluations flown in turn."""

from __future__ import annotations

import threading

import numba
import pytest

from test_learn_pending import CHECK, SCREEN, Model, _meets, _miss, fakes  # noqa: F401
from test_learn_score import REF
from tetherperch.learn.beside import Beside
from tetherperch.learn.callbacks import Candidate, EvalCallback, kept_record


def test_results_come_back_in_the_order_given_and_none_waits_in_landed() -> None:
    gate = threading.Event()
    b = Beside()
    b.submit(gate.wait, 5.0)
    b.submit(lambda x: x * 2, 21)
    assert b.landed() == [] and len(b) == 2  # the first still flies: nothing behind it lands
    gate.set()
    assert b.drain() == [True, 42] and len(b) == 0
    assert b.wait_s > 0 and b.busy_s > 0
    b.close()


def test_a_jobs_error_is_raised_where_its_result_is_taken() -> None:
    def fails() -> None:
        raise ValueError("job 1")

    b = Beside()
    b.submit(fails)
    b.submit(lambda: "after")
    with pytest.raises(ValueError, match="job 1"):
        b.drain()
    assert b.drain() == ["after"]  # the failed one is taken; the next is whole
    b.close()


def test_stop_drops_the_jobs_not_started_and_waits_for_the_one_flying() -> None:
    started, ran = threading.Event(), []
    gate = threading.Event()

    def first() -> str:
        started.set()
        gate.wait(5.0)
        ran.append(1)
        return "first"

    b = Beside()
    b.submit(first)
    for i in (2, 3):
        b.submit(ran.append, i)
    assert started.wait(5.0)
    threading.Timer(0.2, gate.set).start()
    assert b.stop() == ["first"]
    b.close()
    assert ran == [1]


def test_the_worker_flies_numba_on_one_thread_and_leaves_the_callers_count() -> None:
    mine = numba.get_num_threads()
    b = Beside()
    b.submit(numba.get_num_threads)
    assert b.drain() == [1]
    b.close()
    assert numba.get_num_threads() == mine


class _Model:
    """SB3's model as EvalCallback reads it: steps, the run's total, a logger."""

    def __init__(self, total: int) -> None:
        from stable_baselines3.common.logger import Logger

        self.num_timesteps, self._total_timesteps = 0, total
        self.logger = Logger(folder=None, output_formats=[])


def _drive(models: list[Model], saved: list[Model], beside: bool) -> EvalCallback:
    """SAC's steps as SB3 calls the callback, the live actor frozen at each evaluation."""
    queue = iter(models)
    reported: list[int] = []

    def freeze(tensors=None) -> Candidate:
        m = next(queue)
        return Candidate({}, m, lambda: saved.append(m))  # type: ignore[arg-type]

    cb = EvalCallback(
        None,  # type: ignore[arg-type]
        REF,
        5000,
        64,
        lambda: pytest.fail("the live model is never saved: its frozen copy is"),
        on_eval=lambda rec: reported.append(rec.timesteps),
        confirm_episodes=500,
        strike_check_episodes=CHECK,
        strike_screen_episodes=SCREEN,
        freeze=freeze,
        beside=beside,
    )
    total = 5000 * len(models)
    model = _Model(total)
    cb.init_callback(model)  # type: ignore[arg-type]
    for step in range(1000, total + 1, 1000):
        model.num_timesteps = cb.num_timesteps = step
        cb._on_step()
    cb.drain()
    cb.fly_pending_screens()
    cb.close()
    assert reported == [5000 * (i + 1) for i in range(len(models))]  # each once, in order
    return cb


def test_beside_the_training_the_records_and_the_kept_model_are_those_flown_in_turn(
    fakes,  # noqa: F811
) -> None:
    def models() -> list[Model]:  # each decision leans on the ones before (the best so far)
        return [
            _miss(1.05),
            _miss(1.15, strikes=2),
            _meets(1.20, strikes=1),
            _miss(1.10),
            _meets(1.22),
            _meets(1.21),
            _miss(1.30),
        ]

    runs = {}
    for beside in (False, True):
        fakes.clear()
        ms = models()
        cb = _drive(ms, fakes, beside)
        records = [{**r.to_dict(), "wall_s": 0} for r in cb.history]
        runs[beside] = (records, [ms.index(m) for m in fakes], [m.flights for m in ms])
        assert (cb.beside is not None) is beside
    assert runs[True] == runs[False]
    records, kept, flights = runs[True]
    assert kept == [4]  # the one meeting all five clean; the 1.30 after it misses one
    assert flights[2] == [CHECK] and flights[4] == [CHECK]  # 1.20 struck in its check
    assert kept_record(records) == records[4]


def _restoring(freeze=None) -> EvalCallback:
    """A callback resumed on a history of one record (step 5000), freezing with ``freeze``
    (default: a model that misses a target, holding the given weights)."""
    first = EvalCallback(None, REF, 5000, 64, lambda: None)  # type: ignore[arg-type]
    first.model = _Model(20_000)  # type: ignore[assignment]
    first.evaluate(Candidate({}, _miss(1.0), lambda: None), 5000)  # type: ignore[arg-type]
    if freeze is None:
        freeze = lambda tensors=None: Candidate(dict(tensors or {}), _miss(1.0), lambda: None)  # noqa: E731
    return EvalCallback(
        None,  # type: ignore[arg-type]
        REF,
        5000,
        64,
        lambda: None,
        history=first.history,
        freeze=freeze,
    )


def test_a_resumed_run_flies_the_evaluation_its_checkpoint_came_before(fakes) -> None:  # noqa: F811
    """The checkpoint of a step precedes that step's evaluation (learn.train.fit): a run
    resumed from it evaluates the checkpoint's weights before its first step."""
    m = _meets(1.25)
    cb = _restoring(lambda tensors=None: Candidate({}, m, lambda: fakes.append(m)))  # type: ignore[arg-type]
    model = _Model(20_000)
    model.num_timesteps = 10_000  # the checkpoint's step: its evaluation never flew
    cb.init_callback(model)  # type: ignore[arg-type]
    cb.on_training_start({}, {})
    assert [r.timesteps for r in cb.history] == [5000, 10_000] and fakes == [m]
    model.num_timesteps = cb.num_timesteps = 10_016
    cb._on_step()  # the next evaluation is the next interval's
    assert len(cb.history) == 2


@pytest.mark.parametrize(
    ("entries", "tensors", "needle"),
    [
        ([{"timesteps": 5000}], {"due/0/w": 1}, "expected after 5000"),
        ([{"timesteps": 15_000}, {"timesteps": 10_000}], {}, "expected after 15000"),
        ([{"timesteps": 10_000}], {"due/1/w": 1}, "weights of no due evaluation"),
        ([{"timesteps": 10_000}], {"0/w": 1}, "weights of no due evaluation"),
    ],
)
def test_due_evaluations_that_do_not_fit_the_history_are_refused(
    fakes,  # noqa: F811
    entries,
    tensors,
    needle,
) -> None:
    with pytest.raises(ValueError, match=needle):
        _restoring().restore_due(entries, tensors)


def test_due_evaluations_restored_fly_in_order_and_set_the_next_step(fakes) -> None:  # noqa: F811
    cb = _restoring()
    cb.restore_due([{"timesteps": 10_000}, {"timesteps": 15_000}], {"due/1/w": 7})
    assert [d.timesteps for d in cb.due] == [10_000, 15_000] and cb._next == 20_000
    assert cb.due[1].candidate.tensors == {"w": 7} and cb.due[0].candidate.tensors == {}
    entries, held = cb.due_state()
    assert entries == [{"timesteps": 10_000}, {"timesteps": 15_000}] and held == {"due/1/w": 7}
    cb.fly_due()
    assert [r.timesteps for r in cb.history] == [5000, 10_000, 15_000] and cb.due == []
