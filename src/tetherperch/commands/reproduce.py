"""``tetherperch reproduce``: every paper figure the project can draw and ``report.md``.

The report is :func:`tetherperch.report.paper_report.write_report` (design, energy, the flip,
the shipped run's training figures, whole twin missions in background processes, the claims
and ``report.md`` / ``report.json``); ``demo`` calls it too. Here: the options, the checks
before anything is written, the progress bar and the summary table.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from tetherperch.commands._output import literal, out_dir, print_json, stage_progress
from tetherperch.config import Scenario
from tetherperch.report.paper_report import (
    DEFAULT_MISSIONS,
    REPORT_MD,
    check_report_inputs,
    stage_results,
    start_missions,
    write_report,
    write_stage_outputs,
)
from tetherperch.report.reproduce import Report

DEFAULT_OUT = "tetherperch-out/reproduce"


def add_report_arguments(p: argparse.ArgumentParser, missions: int = DEFAULT_MISSIONS) -> None:
    """The options the report reads (``reproduce`` and ``demo`` share them; ``missions``: the
    default of ``--missions``)."""
    p.add_argument(
        "--episodes", type=int, default=200, help="flip episodes per controller (default: 200)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the first flip episode (0)")
    p.add_argument(
        "--missions",
        type=int,
        default=missions,
        metavar="K",
        help="whole twin missions (in-plane, baseline flip), seeds 0..K-1, about 5 s "
        f"each, one per core; 0: none (default: {missions})",
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``reproduce``."""
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"(default: {DEFAULT_OUT})")
    p.add_argument("--json", action="store_true", help="print report.json on stdout too")
    add_report_arguments(p)


def scenario_options(args: argparse.Namespace) -> str:
    """The Scenario options of this run, as they would be typed (empty for the defaults)."""
    parts: list[str] = []
    if getattr(args, "preset", "paper") != "paper":
        parts += ["--preset", args.preset]
    if getattr(args, "config", None):
        parts += ["--config", args.config]
    for s in getattr(args, "sets", []) or []:
        parts += ["--set", s]
    return "".join(f" {shlex.quote(x)}" for x in parts)


def _progress_steps(missions: int, skip: str) -> int:
    return 5 + (0 if skip else missions)


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Regenerate the figures and write report.md; print its table's status and path."""
    skip = check_report_inputs(sc, args.episodes, args.seed, args.missions)
    with stage_progress() as progress:
        task = progress.add_task("reproduce", total=_progress_steps(args.missions, skip))
        started = [False]

        def step(label: str) -> None:
            if started[0]:
                progress.advance(task)
            started[0] = True
            progress.update(task, description=label)

        running = start_missions(sc, args.missions, skip)  # in the background from the start
        try:
            progress.update(task, description="design, energy, flip: before writing anything")
            stages = stage_results(sc, args.episodes, args.seed)  # a refusal leaves no file
            out = out_dir(args.out)
            assert out is not None
            stages = write_stage_outputs(sc, out, stages, args.seed, args.format)
        except BaseException:
            running.close()
            raise
        report = write_report(
            sc,
            out,
            episodes=args.episodes,
            seed=args.seed,
            missions=args.missions,
            options=scenario_options(args),
            skip_twin=skip,
            running=running,
            step=step,
            design=stages.design,
            energy=stages.energy,
            flip=stages.flip,
            fmt=args.format,
        )
        progress.advance(task)
    if args.json:
        print_json(report.to_dict())
        return 0
    _print_summary(report, out)
    return 0


def _print_summary(report: Report, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=literal(f"tetherperch reproduce: {report.scenario} ({report.wall_s:.1f} s)")
    )
    for col in ("claim", "paper", "ours", "status"):
        table.add_column(col)
    for c in report.claims:
        table.add_row(*(literal(x) for x in (c.claim, c.paper, c.ours, c.status)))
    Console().print(table)
    made = [f.file for f in report.figures if f.file]
    print(f"figures: {len(made)} in {out}")
    print(f"report: {(out / REPORT_MD).resolve()}")
