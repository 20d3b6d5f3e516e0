"""numba-compiled kernels and their on-disk cache: the flip's env step (``flip.kernel``), the
wind-up search's swings (``approach.windup_swing``) and SAC's update (``learn.sac_kernel``).

Every kernel is compiled with no fast-math and numpy's error model, so its IEEE operations
are the ones its Python source names, in that order. numba's on-disk cache of compiled code
is a pickle (docs/security.md): it is kept only in a folder this user made, owns and alone
may write, named by a digest of the kernel's sources and the numba and numpy versions.
Importing this module does not import numba.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import signal
import sys
import tempfile
import threading
import types
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

__all__ = [
    "CACHE_COMPILED",
    "cache_dir",
    "cache_enabled",
    "cores",
    "is_private_folder",
    "llvm_inlining",
    "njit_entries",
    "on_cores",
    "one_numba_thread",
    "signals_held",
]

# a first-call compile costs seconds of CPU per process, a cached load a fraction of that
CACHE_COMPILED = True

#: numba's options for every kernel: the source's IEEE operations, x / 0 as numpy gives it
OPTIONS: dict[str, Any] = {"fastmath": False, "error_model": "numpy", "nogil": True}


def cache_dir(sources: Iterable[str]) -> Path:
    """Where a kernel compiled from ``sources`` (file paths) is cached:
    ``$NUMBA_CACHE_DIR/tetherperch-<digest>`` if set, else ``$XDG_CACHE_HOME`` (default
    ``~/.cache``) ``/tetherperch/numba-<digest>``; the digest covers the sources and the
    numba and numpy versions, so an edit of any source (not only of the file numba checks)
    starts afresh."""
    import numba

    h = hashlib.sha256(f"{numba.__version__} {np.__version__}".encode())
    for f in sorted(set(sources)):
        h.update(Path(f).read_bytes())
    digest = h.hexdigest()[:16]
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / f"tetherperch-{digest}"
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "tetherperch" / f"numba-{digest}"


def is_private_folder(path: Path) -> bool:
    """Whether ``path`` is a folder this user made, owns and alone may write (made 0700 if
    missing): numba's cache is a pickle, read only from where no one else could have put it
    (docs/security.md)."""
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = path.stat()
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    mine = not hasattr(os, "getuid") or st.st_uid == os.getuid()
    return mine and not st.st_mode & 0o022


def cache_enabled() -> bool:
    """Whether compiled code is cached on disk: ``CACHE_COMPILED``, unless numba runs as
    Python (``NUMBA_DISABLE_JIT``) or ``TETHERPERCH_JIT_CACHE=0`` turns it off (each process
    then compiles afresh)."""
    import numba

    config: Any = numba.config  # its settings are set at run time (mypy cannot see them)
    off = os.environ.get("TETHERPERCH_JIT_CACHE", "1") == "0"
    return CACHE_COMPILED and not config.DISABLE_JIT and not off


#: the signals a user stops a run with (SIGTERM is Ctrl-C to ``tetherperch``: cli._interrupt)
HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_held(what: str = "numba's compile") -> Iterator[None]:
    """Ctrl-C and SIGTERM held until the block ends, then delivered to their own handlers;
    the first one held says so on stderr, in a line naming ``what`` (a cold compile of SAC's
    update takes about 16 s).

    numba compiles and loads its cache partly inside LLVM's ctypes callbacks: a
    KeyboardInterrupt raised there is ignored and leaves LLVM's buffer unset, and the process
    dies of a segfault instead of saving its checkpoint (seen: ``kill`` at a training's first
    SAC update, exit -11). Held, the stop lands once the kernel is whole. Only the main
    thread may set handlers; elsewhere the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def hold(signum: int, _frame: object) -> None:
        if not caught:
            sys.stderr.write(f"tetherperch: stopping once {what} in progress ends\n")
        caught.append(signum)

    saved = {s: signal.signal(s, hold) for s in HELD_SIGNALS}
    try:
        yield
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)
        for signum in dict.fromkeys(caught):  # each once, in arrival order
            signal.raise_signal(signum)


@contextlib.contextmanager
def llvm_inlining(threshold: int | None) -> Iterator[None]:
    """LLVM's inliner at ``threshold`` (its cost units) for the compiles inside the block,
    cold call sites too, then back at LLVM's defaults for numba's optimisation level (250
    at -O3, 225 below; cold call sites 45); None leaves it as it is.

    The thresholds are process-wide LLVM options, read when a compile builds its passes, so
    the block holds numba's compiler lock: no other compile runs under them. Once given,
    LLVM's threshold no longer falls back on the cold one, so both are given, inside the
    block and after it. Inlining changes no IEEE operation (no fast-math, no contraction),
    only what the optimiser sees at once: a kernel whose callees take arrays passes each
    array as a struct of 7 words per call otherwise."""
    if threshold is None:
        yield
        return
    import llvmlite.binding as llvm
    import numba
    from numba.core.compiler_lock import global_compiler_lock

    config: Any = numba.config  # as cache_enabled reads it
    default = 250 if int(config.OPT) >= 3 else 225  # llvm::InlineConstants, -O3 and -O2

    def inline_at(value: int, cold: int) -> None:
        llvm.set_option("tetherperch", f"-inline-threshold={value}")
        llvm.set_option("tetherperch", f"-inlinecold-threshold={cold}")

    with global_compiler_lock:
        inline_at(int(threshold), int(threshold))
        try:
            yield
        finally:
            inline_at(default, 45)  # LLVM's -inlinecold-threshold default


def _held_compile(dispatcher: Any, inline_threshold: int | None = None) -> None:
    """Every compile (or cache load) of ``dispatcher`` under :func:`signals_held` (and
    :func:`llvm_inlining` at ``inline_threshold``): numba's dispatcher compiles through
    ``self.compile`` on a call with new argument types; under ``NUMBA_DISABLE_JIT`` it is
    the Python function, left as it is."""
    compile_sig = getattr(dispatcher, "compile", None)
    if compile_sig is None:
        return

    @functools.wraps(compile_sig)
    def compile_held(sig: Any) -> Any:
        with signals_held(), llvm_inlining(inline_threshold):
            return compile_sig(sig)

    dispatcher.compile = compile_held


def njit_entries(
    sources: Iterable[str],
    entries: dict[str, tuple[Callable[..., Any], bool]],
    inline_threshold: int | None = None,
) -> types.SimpleNamespace:
    """``entries`` (name -> (function, parallel)) compiled by numba with :data:`OPTIONS`,
    cached in :func:`cache_dir` of ``sources`` when :func:`cache_enabled` and that folder
    is private (never numba's fallback, ``__pycache__`` keyed by one file alone). Each
    compiles on its first call, or loads from the cache; with ``inline_threshold``, under
    :func:`llvm_inlining` at that threshold.

    A function is compiled as a clone whose global ``prange`` is ``numba.prange`` for a
    parallel entry and ``range`` otherwise, so one source gives both builds. Each compile
    or cache load runs with Ctrl-C and SIGTERM held (:func:`signals_held`)."""
    import numba

    config: Any = numba.config  # its settings are set at run time (mypy cannot see them)
    sources = list(sources)
    where = cache_dir(sources) if cache_enabled() else None
    cache = where is not None and is_private_folder(where)

    def build(fn: Callable[..., Any], parallel: bool) -> Callable[..., Any]:
        glb = dict(fn.__globals__, prange=numba.prange if parallel else range)
        clone = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__)
        clone.__qualname__ = fn.__qualname__ + ("_parallel" if parallel else "")  # cache name
        dispatcher = numba.njit(parallel=parallel, cache=cache, **OPTIONS)(clone)
        _held_compile(dispatcher, inline_threshold)
        return dispatcher

    saved = config.CACHE_DIR
    config.CACHE_DIR = str(where) if cache else saved  # read when njit sets up its cache
    try:
        return types.SimpleNamespace(
            **{name: build(fn, parallel) for name, (fn, parallel) in entries.items()}
        )
    finally:
        config.CACHE_DIR = saved


def cores() -> int:
    """How many threads :func:`on_cores` spreads work over: numba's thread count
    (``NUMBA_NUM_THREADS``, the machine's cores unless set), 1 under ``NUMBA_DISABLE_JIT``."""
    import numba

    config: Any = numba.config  # as cache_enabled reads it
    return 1 if config.DISABLE_JIT else max(1, int(config.NUMBA_NUM_THREADS))


def one_numba_thread() -> None:
    """This thread's numba kernels on one thread (``numba.set_num_threads`` is per thread):
    a worker thread's initializer, leaving the other cores to the others."""
    import numba

    numba.set_num_threads(1)


@functools.cache
def _pool(threads: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(threads, "tetherperch-core", initializer=one_numba_thread)


def on_cores(jobs: Sequence[Callable[[], T]]) -> list[T]:
    """Run ``jobs`` at once on :func:`cores` threads, each flying numba's parallel kernels on
    one thread; their results in order (one job, or one core: in this thread).

    For batches whose rows do not depend on each other (a flip's episodes, a population's
    members): numba's kernels and numpy's and torch's products leave the GIL, so each thread
    flies its part on a core, and each row's numbers are the same however the rows are
    split. A polish generation in two halves took 0.67-0.73 s against 1.26-1.46 s whole
    (BENCHMARKS.md), the controller's products being most of a control step."""
    n = min(cores(), len(jobs))
    if n <= 1:
        return [job() for job in jobs]
    return list(_pool(n).map(lambda job: job(), jobs))
