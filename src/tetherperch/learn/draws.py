"""``np.random.randint(0, high, size)`` of numpy's global generator, drawn inside compiled
code (issue 19): the replay buffer's row and env draws (``learn.buffer``) without a Python
call each.

stable-baselines3 seeds numpy's global generator, a legacy ``RandomState`` on MT19937
(Matsumoto & Nishimura 1998), and the buffer draws its batches from it. ``randint`` there
is the masked rejection of numpy's ``random_bounded_uint64_fill``: a 32-bit draw ANDed
with the smallest all-ones mask covering ``high - 1``, redrawn while above it; a range of
one value draws nothing. The functions below are that arithmetic on the generator's own
state (624 words and the position, the memory numpy keeps them in), so a compiled draw
moves numpy's generator exactly as ``randint`` would: the same numbers, the same state
after. :func:`global_state` hands out that memory only after checking, on a generator of
its own, that these functions and numpy's ``randint`` agree.
"""

from __future__ import annotations

import ctypes
import functools
import types

import numpy as np

from tetherperch import jit

__all__ = ["MAX_HIGH", "STATE_WORDS", "compiled", "global_lock", "global_state", "randint_into"]

_N, _M = 624, 397  # MT19937's state words and its shift
_MATRIX_A, _UPPER, _LOWER = 0x9908B0DF, 0x80000000, 0x7FFFFFFF
_WORD = 0xFFFFFFFF
#: the state's uint32 words as numpy keeps them: MT19937's 624, then the position
STATE_WORDS = _N + 1
#: the largest ``high`` drawn here: above it numpy draws 64-bit words (another algorithm)
MAX_HIGH = 1 << 32


def _mix(key, i, j, k):
    """Word ``i`` of the next state from words ``i``, ``j`` (= i + 1) and ``k`` (= i + M)."""
    y = (int(key[i]) & _UPPER) | (int(key[j]) & _LOWER)
    key[i] = np.uint32(int(key[k]) ^ (y >> 1) ^ ((y & 1) * _MATRIX_A))


def _twist(key):
    """MT19937's next 624 words, in place (numpy's ``mt19937_gen``: its three runs)."""
    for i in range(_N - _M):
        _mix(key, i, i + 1, i + _M)
    for i in range(_N - _M, _N - 1):
        _mix(key, i, i + 1, i + _M - _N)
    _mix(key, _N - 1, 0, _M - 1)


def _temper(y):
    """MT19937's tempering of a state word into its output."""
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    return (y ^ (y >> 18)) & _WORD


def randint_into(state, high, out):
    """``out[:] = randint(0, high, size=len(out))`` from ``state``, the 624 words and then
    the position (1 <= high <= 2**32); the position is kept in a local between words."""
    rng = high - 1
    if rng == 0:  # numpy draws nothing for a single value
        for i in range(out.shape[0]):
            out[i] = 0
        return
    mask = rng
    for shift in (1, 2, 4, 8, 16):
        mask |= mask >> shift
    pos = int(state[_N])
    for i in range(out.shape[0]):
        v = rng + 1
        while v > rng:
            if pos >= _N:
                _twist(state)
                pos = 0
            v = _temper(int(state[pos])) & mask
            pos += 1
        out[i] = v
    state[_N] = pos


def _words(bit_generator: np.random.BitGenerator) -> np.ndarray:
    """An MT19937's state memory as 625 uint32: the words, then the position (an int). The
    array keeps the generator alive (its memory is the generator's)."""
    words = (ctypes.c_uint32 * STATE_WORDS).from_address(bit_generator.ctypes.state_address)
    # the numpy array's base is this ctypes array: through it the generator stays alive
    words.owner = bit_generator  # type: ignore[attr-defined]
    return np.ctypeslib.as_array(words)


_global_words = functools.lru_cache(maxsize=1)(_words)  # the global generator's, kept


@functools.lru_cache(maxsize=1)
def compiled() -> types.SimpleNamespace:
    """The compiled entry ``randint`` (:func:`randint_into`); registers the draws so that
    other kernels call them (``learn.sac_kernel``)."""
    from numba.extending import register_jitable

    for fn in (_mix, _twist, _temper, randint_into):
        register_jitable(error_model="numpy")(fn)
    return jit.njit_entries([__file__], {"randint": (randint_into, False)})


@functools.lru_cache(maxsize=1)
def _agrees() -> bool:
    """Whether :func:`randint_into`, compiled, gives numpy's ``randint`` on a generator of
    its own: its numbers and its state after, over the ranges the buffer draws."""
    draw = compiled().randint
    ref = np.random.RandomState(20261224)
    state = _words(np.random.RandomState(20261224)._bit_generator)
    for high in (1, 2, 16, 1000, 2_000_000, 10_000_001, MAX_HIGH):
        out = np.empty(1500, dtype=np.int64)
        draw(state, high, out)
        if not np.array_equal(out, ref.randint(0, high, size=out.size, dtype=np.int64)):
            return False
    left = ref.get_state(legacy=False)["state"]  # type: ignore[call-overload]
    return bool(np.array_equal(state[:_N], left["key"]) and int(state[_N]) == left["pos"])


def global_state() -> np.ndarray | None:
    """numpy's global generator's state memory for compiled draws, or None where it is not
    MT19937's or the compiled draws do not agree with its ``randint`` (then draw in Python).
    Keep the global generator alive while it is used: ``np.random.seed`` reseeds the same
    memory."""
    rs = np.random.mtrand._rand
    bit_generator = getattr(rs, "_bit_generator", None)
    if not isinstance(bit_generator, np.random.MT19937) or not _agrees():
        return None
    return _global_words(bit_generator)


def global_lock():
    """The lock numpy's global generator draws under (hold it around a compiled draw)."""
    return np.random.mtrand._rand._bit_generator.lock  # type: ignore[attr-defined]
