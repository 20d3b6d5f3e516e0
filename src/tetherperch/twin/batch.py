"""One parallel map over seeds for every batch of twin runs (missions, perch runs, reports).

``fn(*args, keep, seed)`` runs once per seed, in worker processes started from a
``forkserver`` (MuJoCo and torch do not survive a plain fork well); ``keep`` is True for
the one seed whose whole run the caller wants back (its figures), False for the rest.
Results come back in seed order. With one job (or one seed) :func:`map_seeds` runs in this
process, so a seeded run gives the same numbers either way.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

__all__ = ["SeedMap", "map_seeds"]


class SeedMap:
    """``fn`` over ``seeds`` in up to ``jobs`` worker processes, started at once (so other
    work can go on meanwhile); read with :meth:`ordered`, stop with :meth:`close`."""

    def __init__(
        self,
        fn: Callable[..., Any],
        seeds: Sequence[int],
        *,
        args: tuple = (),
        keep: int | None = None,
        jobs: int = 1,
    ) -> None:
        self.seeds = [int(s) for s in seeds]
        self._pool: ProcessPoolExecutor | None = None
        self._futures: list[Future] = []
        if self.seeds:
            workers = max(1, min(jobs, len(self.seeds)))
            self._pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("forkserver"))
            self._futures = [self._pool.submit(fn, *args, s == keep, s) for s in self.seeds]

    def completed(self) -> Iterator[None]:
        """Yields once per run as it finishes, in the order they finish."""
        from concurrent.futures import as_completed

        for _ in as_completed(self._futures):
            yield None

    def ordered(self) -> Iterator[Any]:
        """The results in seed order, each as soon as it and those before it are done."""
        for fut in self._futures:
            yield fut.result()

    def close(self) -> None:
        """Stop the workers (cancels what has not started)."""
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def __enter__(self) -> SeedMap:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def map_seeds(
    fn: Callable[..., Any],
    seeds: Sequence[int],
    *,
    args: tuple = (),
    keep: int | None = None,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[Any]:
    """``[fn(*args, seed == keep, seed) for seed in seeds]``, in ``jobs`` processes;
    ``progress(done, total)`` after each run (in the order they finish)."""
    seeds = [int(s) for s in seeds]
    total = len(seeds)
    if jobs <= 1 or total <= 1:
        out = []
        for s in seeds:
            out.append(fn(*args, s == keep, s))
            if progress:
                progress(len(out), total)
        return out
    with SeedMap(fn, seeds, args=args, keep=keep, jobs=jobs) as sm:
        for done, _ in enumerate(sm.completed(), start=1):
            if progress:
                progress(done, total)
        return list(sm.ordered())
