"""``tetherperch sweep SWEEP.toml``: design points x seeds through the stages, row by row.

Reads the sweep file (docs/sweep.md), runs every trial on ``--backend local`` (processes on
this machine) or ``ray`` (Ray tasks; ``--address`` joins a cluster), writes
``OUT/results.csv`` as trials finish and the figures at the end; ``--resume`` finishes an
interrupted sweep without rerunning its finished trials. The command's Scenario options are
the base when the sweep file's ``[base]`` names no preset or config; ``--set`` applies after
the file's ``[base.set]``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tetherperch.commands._output import print_json, print_table
from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.progress import rich_bar
from tetherperch.sweep.spec import MAX_TRIALS

if TYPE_CHECKING:
    from rich.progress import TaskID

DEFAULT_OUT = "tetherperch-out/sweep"
#: Trials a sweep runs without --max-trials: 10^4 trials of the design and energy stages
#: take minutes, of the flip stage hours on a few cores; a typo'd grid of 10^6 is refused.
DEFAULT_MAX_TRIALS = 10_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``sweep``."""
    p.add_argument("sweep_file", metavar="SWEEP.toml", help="the sweep file (docs/sweep.md)")
    p.add_argument(
        "--backend", default="local", help="local (processes, default) or ray (Ray tasks)"
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="with --backend ray: join this cluster (host:port from `ray start --head`); "
        "without it Ray starts a local instance",
    )
    p.add_argument(
        "--jobs",
        type=int,
        metavar="J",
        help="trials at once (default: this machine's CPUs; a joined cluster's CPUs)",
    )
    p.add_argument(
        "--out", metavar="DIR", help=f"output folder (default: {DEFAULT_OUT}/<file name>)"
    )
    p.add_argument(
        "--resume", action="store_true", help="skip the trials already in DIR's results table"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="write the table only")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    p.add_argument(
        "--max-trials",
        type=int,
        default=DEFAULT_MAX_TRIALS,
        metavar="N",
        help=f"refuse a sweep of more trials than N (default: {DEFAULT_MAX_TRIALS}; "
        f"at most {MAX_TRIALS})",
    )


class _Bar:
    """A rich progress bar over trials, on stderr."""

    def __init__(self, name: str) -> None:
        self.name, self.failed = name, 0
        self.bar = rich_bar()
        self.task: TaskID | None = None

    def start(self, total: int, skipped: int) -> None:
        resumed = f" ({skipped} done before)" if skipped else ""
        self.task = self.bar.add_task(f"sweep {self.name}{resumed}", total=total)
        self.bar.start()

    def row(self, row: dict[str, Any]) -> None:
        self.failed += row.get("status") == "error"
        text = f"sweep {self.name}" + (f" [red]{self.failed} failed" if self.failed else "")
        if self.task is not None:
            self.bar.update(self.task, advance=1, description=text)

    def stop(self) -> None:
        self.bar.stop()


def _best(rows: list[dict[str, Any]], keys: tuple[str, ...], n: int = 3) -> list[str]:
    """The ``n`` design points with the least energy per perch (means over their seeds)."""
    from tetherperch.sweep.figures import point_means

    energy = point_means(rows, "energy_per_perch_j")
    success = point_means(rows, "success_rate")
    first: dict[Any, dict[str, Any]] = {}
    for r in rows:
        first.setdefault(r["point"], r)
    best = sorted((e, p) for p, e in energy.items() if math.isfinite(e))[:n]
    return [
        ", ".join(f"{k}={first[p][k]:.3g}" for k in keys) + f": {e:.0f} J, success {success[p]:.0%}"
        for e, p in best
    ]


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Run the sweep; print a summary (table, or --json)."""
    from tetherperch.sweep import load_spec, run_sweep
    from tetherperch.sweep.results import read_table

    if not 1 <= args.max_trials <= MAX_TRIALS:
        raise UserError(
            f"--max-trials = {args.max_trials}: expected an integer in [1, {MAX_TRIALS}]"
        )
    spec = load_spec(args.sweep_file, args.preset, args.config, args.sets)
    if spec.n_trials > args.max_trials:
        raise UserError(
            f"{args.sweep_file}: {spec.n_trials} trials (points x seeds): expected at most "
            f"--max-trials = {args.max_trials} (raise it to run a sweep this large)"
        )
    out = Path(args.out or Path(DEFAULT_OUT) / Path(args.sweep_file).stem)
    bar = None if args.no_progress else _Bar(spec.name)
    try:
        res = run_sweep(
            spec,
            out,
            backend=args.backend,
            jobs=args.jobs,
            address=args.address,
            resume=args.resume,
            figures=not args.no_figures,
            progress=bar,
            figure_format=args.format,
        )
    finally:
        if bar is not None and bar.task is not None:
            bar.stop()
    if args.json:
        print_json(res.to_dict())
        return 0
    _, rows = read_table(res.table)
    counts = ", ".join(f"{n} {s}" for s, n in sorted(res.status.items()))
    table = [
        ("trials", f"{res.trials} ({res.ran} run now, {res.skipped} from before)"),
        ("status", counts),
        ("wall time", f"{res.wall_s:.1f} s on {res.backend}"),
        ("table", str(res.table)),
        *[(f"least energy per perch #{i + 1}", b) for i, b in enumerate(_best(rows, spec.keys))],
    ]
    print_table(f"Sweep {spec.name}", table)
    for p in res.figures:
        print(f"figure: {p}")
    return 0
