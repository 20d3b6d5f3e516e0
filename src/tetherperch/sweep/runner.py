"""Run a sweep: expand it into trials, skip finished ones, schedule, write rows, figures.

:func:`run_sweep` is what ``tetherperch sweep`` calls; it can be called from Python too.
Everything a user can get wrong is checked before ``out`` is touched.
"""

from __future__ import annotations

import importlib.util
import os
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from tetherperch.errors import UserError
from tetherperch.io import make_folder
from tetherperch.sweep.backends import BACKENDS, connect_ray, run_local, run_ray
from tetherperch.sweep.results import (
    TABLE,
    TableWriter,
    check_resume,
    finalize,
    read_table,
    table_columns,
    write_manifest,
)
from tetherperch.sweep.spec import SweepSpec, expand_points
from tetherperch.sweep.trials import Trial, run_trial

__all__ = ["Progress", "SweepResult", "check_run", "make_trials", "run_sweep"]


class Progress(Protocol):
    """What the driver tells a progress display."""

    def start(self, total: int, skipped: int) -> None:
        """Called once: trials to run now, trials already in the table."""

    def row(self, row: dict[str, Any]) -> None:
        """Called with each finished trial's row."""


@dataclass(frozen=True)
class SweepResult:
    """What one run of a sweep did."""

    out: Path
    table: Path
    trials: int  # in the sweep
    ran: int  # this run
    skipped: int  # already in the table (--resume)
    status: dict[str, int]  # over the whole table: ok / invalid / error -> count
    wall_s: float
    backend: str
    figures: list[Path] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``--json`` output)."""
        return {
            "out": str(self.out),
            "table": str(self.table),
            "trials": self.trials,
            "ran": self.ran,
            "skipped": self.skipped,
            "status": dict(self.status),
            "wall_s": self.wall_s,
            "backend": self.backend,
            "figures": [str(p) for p in self.figures],
        }


def make_trials(spec: SweepSpec, out: Path) -> list[Trial]:
    """Every trial of the sweep, in table order (points x seeds, the seed varying fastest)."""
    trials: list[Trial] = []
    for p, values in enumerate(expand_points(spec)):
        for seed in spec.seeds:
            i = len(trials)
            folder = str((out / "trials" / f"{i:05d}").resolve()) if spec.stages.train else ""
            trials.append(
                Trial(
                    index=i,
                    point=p,
                    seed=seed,
                    values=values,
                    base=spec.base,
                    stages=spec.stages,
                    controller=spec.controller,
                    skip_infeasible=spec.skip_infeasible,
                    folder=folder,
                )
            )
    return trials


def check_run(
    spec: SweepSpec, out: Path, backend: str, jobs: int | None, address: str | None, resume: bool
) -> None:
    """The command-line checks, before anything is written.

    Raises:
        UserError: a bad backend, address, jobs or output folder; the twin stage without mujoco.
    """
    if backend not in BACKENDS:
        raise UserError(f"--backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise UserError(f"--address {address!r}: only with --backend ray; expected no --address")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise UserError(
            "--backend ray: Ray is not installed; expected pip install 'tetherperch[cluster]'"
        )
    if jobs is not None and not 1 <= jobs <= 4096:
        raise UserError(f"--jobs {jobs}: expected an integer in [1, 4096]")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {str(out)!r}: is a file; expected a folder")
    if not resume and (out / TABLE).exists():
        raise UserError(
            f"--out {str(out)!r}: holds a sweep's {TABLE} already; expected --resume to "
            f"finish it, or another folder"
        )
    if spec.stages.twin and importlib.util.find_spec("mujoco") is None:
        raise UserError(
            f"{spec.path}: [stages.twin]: needs mujoco; expected the twin extra "
            f"(pip install 'tetherperch[twin]'), or no [stages.twin]"
        )


def _open_table(out: Path, spec: SweepSpec, columns: list[str], resume: bool) -> TableWriter:
    """Create ``out`` and, for a new sweep, its manifest; the table opened for rows."""
    make_folder(out, "--out")
    if not resume:
        write_manifest(out, spec, columns)
    return TableWriter(out / TABLE, columns, new=not resume)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    backend: str = "local",
    jobs: int | None = None,
    address: str | None = None,
    resume: bool = False,
    figures: bool = True,
    progress: Progress | None = None,
    fn: Callable[[Trial], dict[str, Any]] = run_trial,
    figure_format: str = "png",
) -> SweepResult:
    """Run the sweep into ``out`` (``results.csv``, ``sweep.json``, figures, ``trials/``).

    Args:
        spec: the parsed sweep file.
        out: output folder; must not hold a table unless ``resume``.
        backend: ``local`` or ``ray``.
        jobs: trials at once (default: this machine's CPUs; on a joined cluster, its CPUs).
        address: a Ray cluster to join (``ray`` only).
        resume: skip the trials already in ``out``'s table (same sweep only).
        figures: write the figures at the end.
        progress: told the number of trials, then each finished row (in the driver).
        fn: the trial function (tests replace it to make trials fail).
        figure_format: the figures' file format: png, pdf or svg.

    Raises:
        UserError: see :func:`check_run` and ``results.check_resume``.
    """
    out = Path(out)
    check_run(spec, out, backend, jobs, address, resume)
    columns = table_columns(spec)
    done = check_resume(out, spec, columns) if resume else set()
    conn = connect_ray(address, jobs) if backend == "ray" else None  # before writing
    try:
        t0 = time.perf_counter()
        todo = [t for t in make_trials(spec, out) if t.index not in done]
        writer = _open_table(out, spec, columns, resume)

        def on_row(row: dict[str, Any]) -> None:
            writer.write(row)
            if progress is not None:
                progress.row(row)

        if progress is not None:
            progress.start(len(todo), len(done))
        try:
            if conn is None:
                run_local(todo, jobs or os.cpu_count() or 1, on_row, fn)
            else:
                run_ray(todo, jobs, on_row, conn, fn)
        finally:
            writer.close()
    finally:
        if conn is not None:
            conn.close()
    finalize(out / TABLE, columns)
    _, rows = read_table(out / TABLE)
    paths: list[Path] = []
    if figures:
        from tetherperch.sweep.figures import plot_all

        paths = plot_all(rows, spec, out, figure_format)
    return SweepResult(
        out=out,
        table=out / TABLE,
        trials=spec.n_trials,
        ran=len(todo),
        skipped=len(done),
        status=dict(Counter(str(r["status"]) for r in rows)),
        wall_s=time.perf_counter() - t0,
        backend=backend,
        figures=paths,
    )
