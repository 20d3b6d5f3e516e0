"""Work flown beside a training run, on a second core, its results taken in order (issue 19).

A training's evaluations read nothing the training writes after they start (each flies a
frozen copy of the actor, ``learn.callbacks.Candidate``), and the training reads nothing from
them: on a machine of two cores they need not wait for each other. :class:`Beside` runs such
jobs on one worker thread, one at a time in the order they came (so each sees what the ones
before it decided), and hands their results back to the caller's thread in that order; the
numba kernels release the GIL, so the worker's flights and the caller's SAC updates run at
the same time. The worker spreads numba's parallel kernels over one thread (its own setting:
numba's thread count is per thread), leaving the other core to the training.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import Any

from tetherperch import jit

__all__ = ["SWITCH_INTERVAL_S", "Beside", "quick_turns"]

# the GIL's turn while a worker flies beside (Python's own: 5 ms): each of an evaluation's
# control steps needs the GIL between numba calls, and waited up to a turn for it
SWITCH_INTERVAL_S = 0.0005


@contextmanager
def quick_turns() -> Iterator[None]:
    """Python's thread switch interval at :data:`SWITCH_INTERVAL_S` for the block."""
    saved = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        yield
    finally:
        sys.setswitchinterval(saved)


class Beside:
    """One worker thread for jobs whose results are taken in the order they were given.

    ``submit`` queues a job; :meth:`landed` returns the results of the jobs that have ended
    (the first ones, in order, stopping at the first still flying); :meth:`drain` waits for
    every job; :meth:`stop` drops the jobs not started and waits for the one flying. A job's
    exception is raised where its result is taken.

    Attributes:
        wait_s: time the caller's thread waited on the jobs (:meth:`drain`, :meth:`stop`).
        busy_s: time the worker spent on jobs.
    """

    def __init__(self, name: str = "tetherperch-beside") -> None:
        self.name = name
        self._pool: ThreadPoolExecutor | None = None
        self._flying: deque[Future[Any]] = deque()
        self.wait_s = 0.0
        self.busy_s = 0.0

    def __len__(self) -> int:
        return len(self._flying)

    def submit(self, job: Callable[..., Any], *args: Any) -> None:
        """Queue ``job(*args)`` after the jobs given before it."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, self.name, initializer=jit.one_numba_thread)
        self._flying.append(self._pool.submit(self._timed, job, *args))

    def _timed(self, job: Callable[..., Any], *args: Any) -> Any:
        t = time.perf_counter()
        try:
            return job(*args)
        finally:
            self.busy_s += time.perf_counter() - t

    def landed(self) -> list[Any]:
        """The results of the jobs ended so far, in order (none waits)."""
        out = []
        while self._flying and self._flying[0].done():
            out.append(self._flying.popleft().result())
        return out

    def drain(self) -> list[Any]:
        """Wait for every job; their results, in order."""
        t = time.perf_counter()
        try:
            out = []
            while self._flying:
                f = self._flying[0]
                f.exception()  # waits; a Ctrl-C here leaves the job queued
                out.append(self._flying.popleft().result())
            return out
        finally:
            self.wait_s += time.perf_counter() - t

    def cancel_queued(self) -> int:
        """Drop the jobs not started; how many are left (the one flying, or none)."""
        for f in self._flying:
            f.cancel()
        self._flying = deque(f for f in self._flying if not f.cancelled())
        return len(self._flying)

    def stop(self) -> list[Any]:
        """Drop the jobs not started, wait for the one flying; the results of those ended."""
        self.cancel_queued()
        return self.drain()

    def close(self) -> None:
        """Stop (:meth:`stop`) and end the worker thread."""
        try:
            self.stop()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None
