"""Functions written once for numpy arrays and for numba's compiled scalar code (issue 19).

A function marked :func:`shared` is plain Python over numpy ufuncs: called from Python it
works on arrays (the public numpy API of ``flip.dynamics``, ``checks``, ``rewards``,
``rules``, ``rng``); the compiled step (``flip.kernel``) calls the same function on one
env's scalars, compiled by numba on first use. Each ufunc used (``np.arctan2``, ``np.sqrt``,
``np.power``, ``np.log``, ...) gives the same IEEE double in both (the same libm calls, no
fast-math, no fused multiply-add), so the two paths agree bit for bit
(``tests/test_flip_kernel.py``).

Rules for a shared function: ufuncs and arithmetic only; :func:`select` for ``np.where``
(numba's ``np.where`` on scalars makes an array); ``np.logical_not`` rather than ``~`` on
truth values; ``np.power(x, 4.0)``, never ``x ** 4`` (numba multiplies out integer powers,
numpy calls ``pow``); uint64 constants as ``np.uint64``.

Importing this module does not import numba: :func:`register` does, once, when the kernel
is first built.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

__all__ = ["compiled_functions", "register", "scalar", "select", "shared"]

F = TypeVar("F", bound=Callable[..., Any])

_SHARED: list[Callable[..., Any]] = []


def shared(fn: F) -> F:
    """Mark ``fn`` as numpy-and-numba code (the module docstring's rules); returns it."""
    _SHARED.append(fn)
    return fn


def scalar(fn: F) -> F:
    """Mark ``fn`` as a callee of the compiled step written for one env's scalars only
    (branches on values; ``flip.kernel``); returns it. Compiled with the shared functions."""
    _SHARED.append(fn)
    return fn


def select(cond, a, b):
    """``np.where(cond, a, b)``; a branch-free ``a if cond else b`` in compiled code."""
    return np.where(cond, a, b)


def compiled_functions() -> tuple[Callable[..., Any], ...]:
    """The functions marked :func:`shared` or :func:`scalar` so far."""
    return tuple(_SHARED)


def register() -> None:
    """Make the shared functions and :func:`select` callable from numba-compiled code
    (imports numba; the kernel builder calls it once, before compiling anything)."""
    from numba.extending import overload, register_jitable

    @overload(select, jit_options={"error_model": "numpy"})
    def _select(cond, a, b):
        return lambda cond, a, b: a if cond else b

    for fn in _SHARED:
        # error_model numpy: x / 0 is inf or nan, as in numpy, not ZeroDivisionError
        register_jitable(error_model="numpy", _nrt=False)(fn)
