"""learn.draws: numpy's legacy ``randint`` drawn in compiled code is numpy's, number for
number, and leaves numpy's generator where numpy would."""

from __future__ import annotations

import numpy as np
import pytest

from tetherperch.learn import draws

# one value (no draw), no rejection, the most rejection (2^k + 1), the buffer's sizes, 2^32
HIGHS = (1, 2, 3, 16, 17, 1000, 65_537, 200_000, 10_000_000, 2**31 + 1, 2**32)


def _state(rs: np.random.RandomState) -> tuple[np.ndarray, int]:
    st = rs.get_state(legacy=False)["state"]  # type: ignore[call-overload]
    return np.array(st["key"], dtype=np.uint32), int(st["pos"])


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_draws_are_numpys_randint_and_leave_its_state(compiled) -> None:
    draw = draws.compiled().randint if compiled else draws.randint_into
    size = 700 if compiled else 90  # the compiled draws cross a twist (624 words) each
    for seed, high in enumerate(HIGHS):
        ref, mine = np.random.RandomState(seed), np.random.RandomState(seed)
        ref.randint(0, 5, size=seed)  # start mid-way through the words
        mine.randint(0, 5, size=seed)
        out = np.full(size, -1, dtype=np.int64)
        draw(draws._words(mine._bit_generator), high, out)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(out, ref.randint(0, high, size=size), err_msg=str(high))
        key, pos = _state(mine)
        want_key, want_pos = _state(ref)
        assert pos == want_pos and np.array_equal(key, want_key), high
        assert mine.randint(0, 2**31) == ref.randint(0, 2**31)  # and numpy goes on alike


def test_a_single_value_draws_nothing() -> None:
    rs = np.random.RandomState(4)
    before = _state(rs)
    out = np.full(5, 7, dtype=np.int64)
    draws.compiled().randint(draws._words(rs._bit_generator), 1, out)
    assert out.tolist() == [0] * 5
    assert _state(rs)[1] == before[1] and np.array_equal(_state(rs)[0], before[0])


def test_the_global_state_is_numpys_global_generator() -> None:
    np.random.seed(11)
    want = np.random.randint(0, 300, size=2000)
    after = np.random.randint(0, 10**6)
    np.random.seed(11)
    state = draws.global_state()
    assert state is not None
    out = np.empty(2000, dtype=np.int64)
    with draws.global_lock():
        draws.compiled().randint(state, 300, out)
    np.testing.assert_array_equal(out, want)
    assert np.random.randint(0, 10**6) == after
    np.random.seed(11)  # a reseed writes the same memory
    draws.compiled().randint(state, 300, out)
    np.testing.assert_array_equal(out, want)


def test_no_global_state_where_it_is_not_mt19937_or_does_not_agree(monkeypatch) -> None:
    monkeypatch.setattr(np.random.mtrand, "_rand", np.random.RandomState(np.random.PCG64(1)))
    assert draws.global_state() is None
    monkeypatch.undo()
    assert draws.global_state() is not None
    monkeypatch.setattr(draws, "_agrees", lambda: False)
    assert draws.global_state() is None


def test_the_words_keep_their_generator_alive() -> None:
    """The words are the generator's own memory: they must outlive every other reference
    to it (a freed generator's memory is reused, and a draw there crashed the process)."""
    import gc

    words = draws._words(np.random.RandomState(8)._bit_generator)  # no other reference
    gc.collect()
    _ = [np.random.RandomState(k) for k in range(50)]  # allocations that would reuse it
    out = np.empty(900, dtype=np.int64)
    draws.compiled().randint(words, 77, out)
    np.testing.assert_array_equal(out, np.random.RandomState(8).randint(0, 77, size=900))
