"""Where trials run: ``local`` (processes on this machine) or ``ray`` (Ray tasks).

A backend only schedules: it calls the same trial function (``trials.run_trial``) on each
:class:`~tetherperch.sweep.trials.Trial`, at most ``jobs`` at a time, and hands each row to
``on_row`` in the driver as soon as it arrives. A trial whose function raises, or whose
worker dies (a segfault, ``os._exit``, the OOM killer), becomes an ``error`` row naming what
happened; the other trials go on.

- ``local``: one fresh process per trial from a ``forkserver`` that has the numerical
  modules imported, so a crash takes down only its own trial and memory is returned after
  each one; one BLAS/OpenMP and one numba thread per trial, as Ray gives its tasks.
- ``ray``: one Ray task per trial (``num_cpus=1``, no retries; one numba thread, set by
  the task itself). ``address`` joins a running cluster (``ray start --head`` prints
  it); without it Ray starts a new local instance with ``jobs`` CPUs, bound to 127.0.0.1.
  An already initialised Ray (``ray.init`` by the caller) is used as it is and left
  running. Ray is imported here only, inside :func:`connect_ray`.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import socket
import sys
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, cast

from tetherperch.errors import UserError
from tetherperch.sweep.trials import Trial, failed_row, run_trial

__all__ = ["BACKENDS", "RayConnection", "cluster_cpus", "connect_ray", "run_local", "run_ray"]

BACKENDS: tuple[str, ...] = ("local", "ray")
TrialFn = Callable[[Trial], dict[str, Any]]
OnRow = Callable[[dict[str, Any]], None]
# One thread per trial, as Ray gives a num_cpus=1 task: trials are the parallelism, and
# BLAS, torch or numba threads (the flip kernel's large batches) on top oversubscribe the cores.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
_PRELOAD = [
    "numpy",
    "scipy.integrate",
    "tetherperch.sweep.trials",
    "tetherperch.kit.design",
    "tetherperch.flip.evaluate",
    "tetherperch.approach",
]


def _child(fn: TrialFn, trial: Trial, conn: Connection) -> None:
    """Worker process: run one trial, send its row (a raising fn becomes an error row)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver decides what Ctrl-C stops
    try:
        row = fn(trial)
    except BaseException as exc:  # recorded in the table, like a stage's error
        row = failed_row(trial, f"{type(exc).__name__}: {exc}")
    conn.send(row)
    conn.close()


def _one_thread(fn: TrialFn, trial: Trial) -> dict[str, Any]:
    """A Ray task: ``fn(trial)`` on one numba thread. Ray gives a ``num_cpus=1`` task one
    OpenMP thread but leaves numba's at the node's cores (the local backend's workers get
    ``NUMBA_NUM_THREADS=1`` from :data:`_THREAD_VARS`)."""
    os.environ["NUMBA_NUM_THREADS"] = "1"  # read when numba is first imported here
    if "numba" in sys.modules:  # an earlier task in this worker imported it
        sys.modules["numba"].set_num_threads(1)
    return fn(trial)


def _preload(trials: list[Trial]) -> list[str]:
    """Modules the fork server imports once: torch and SB3 too when a trial needs a policy
    (importing them in every trial's process costs seconds; SAC.load pulls in torch._dynamo)."""
    st = trials[0].stages if trials else None
    learn = st is not None and (st.train or (st.flip and "policy" in st.flip.controllers))
    extra = ["torch", "torch._dynamo", "stable_baselines3", "tetherperch.learn.policy"]
    return [*_PRELOAD, *extra] if learn else _PRELOAD


def run_local(trials: Iterable[Trial], jobs: int, on_row: OnRow, fn: TrialFn = run_trial) -> None:
    """Run ``trials`` in up to ``jobs`` processes at once; ``on_row`` gets each row.

    A worker that dies without a row gives an error row with its exit code.
    """
    pending = deque(trials)
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(_preload(list(pending)))
    running: dict[Connection, tuple[Any, Trial]] = {}
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:  # read by the fork server when the first trial starts it
        os.environ.setdefault(k, "1")
    try:
        while pending or running:
            while pending and len(running) < jobs:
                trial = pending.popleft()
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_child, args=(fn, trial, send), daemon=True)
                proc.start()
                send.close()
                running[recv] = (proc, trial)
            for conn in cast("list[Connection]", wait(list(running))):
                proc, trial = running.pop(conn)
                try:
                    row = conn.recv()
                except EOFError:  # died before sending its row
                    proc.join()
                    row = failed_row(
                        trial, f"worker process died (exit code {proc.exitcode}) in the trial"
                    )
                conn.close()
                proc.join()
                on_row(row)
    finally:
        for proc, _ in running.values():  # interrupted: stop what is still running
            proc.terminate()
        for proc, _ in running.values():
            proc.join()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _ray_message(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None)
    if cause is not None:
        return f"{type(cause).__name__}: {cause}"
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def _probe(address: str) -> None:
    """Fail fast on a host:port where nothing listens (Ray itself retries for minutes)."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or "://" in address:
        return  # "auto", ray://...: Ray's own resolution
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=5).close()
    except OSError as exc:
        raise UserError(
            f"--address {address!r}: cannot reach it ({type(exc).__name__}); expected the "
            f"address that `ray start --head` prints, e.g. 127.0.0.1:6379"
        ) from None


@dataclass(frozen=True)
class RayConnection:
    """A driver's hold on Ray: the module, and whether this driver started it."""

    ray: Any
    started: bool

    def close(self) -> None:
        """Shut Ray down if this driver started it; a caller's Ray stays up."""
        if self.started:
            self.ray.shutdown()


def connect_ray(address: str | None, jobs: int | None) -> RayConnection:
    """Join ``address``, or start a local Ray with ``jobs`` CPUs; reuse an initialised one.

    Raises:
        UserError: Ray is not installed, or ``address`` cannot be reached or joined.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if address is None:
        # A local instance stays on 127.0.0.1: Ray's single-node mode, which it otherwise
        # reserves for macOS/Windows, binds loopback instead of the host's outward address.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
    except ImportError:
        raise UserError(
            "--backend ray: Ray is not installed; expected pip install 'tetherperch[cluster]'"
        ) from None
    if ray.is_initialized():
        return RayConnection(ray, started=False)
    kw: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": logging.WARNING,
    }
    if address is None:  # "local": a new instance, even where `ray start` runs
        ray.init(address="local", num_cpus=jobs or os.cpu_count() or 1, **kw)
        return RayConnection(ray, started=True)
    _probe(address)
    try:
        ray.init(address=address, **kw)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        text = " ".join(str(exc).split())[:200]
        raise UserError(
            f"--address {address!r}: cannot join a Ray cluster ({type(exc).__name__}: {text}); "
            f"expected the address that `ray start --head` prints, e.g. 127.0.0.1:6379"
        ) from None
    return RayConnection(ray, started=True)


def cluster_cpus(ray) -> int:
    """CPUs of the Ray cluster this driver is connected to (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def run_ray(
    trials: Iterable[Trial],
    jobs: int | None,
    on_row: OnRow,
    conn: RayConnection,
    fn: TrialFn = run_trial,
) -> None:
    """Run ``trials`` as Ray tasks on ``conn``, at most ``jobs`` in flight (None: the
    cluster's CPUs)."""
    ray = conn.ray
    limit = jobs or cluster_cpus(ray)
    task = ray.remote(num_cpus=1, max_retries=0)(_one_thread)
    pending = deque(trials)
    running: dict[Any, Trial] = {}
    try:
        while pending or running:
            while pending and len(running) < limit:
                trial = pending.popleft()
                running[task.remote(fn, trial)] = trial
            done, _ = ray.wait(list(running), num_returns=1)
            trial = running.pop(done[0])
            try:
                row = ray.get(done[0])
            except ray.exceptions.RayError as exc:  # raised in the task or the worker died
                row = failed_row(trial, _ray_message(exc))
            on_row(row)
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
