"""Shared output helpers of the commands: JSON on stdout, rich tables, output folders,
progress bars. Figure names, JSON-safe values and the seed bound live in tetherperch.io (the
library writes files too); they are re-exported here for the commands."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tetherperch.io import MAX_SEED as MAX_SEED
from tetherperch.io import check_seed as check_seed
from tetherperch.io import figure_file as figure_file
from tetherperch.io import json_safe, make_folder
from tetherperch.progress import rich_bar


def print_json(obj: dict[str, Any]) -> None:
    """One JSON object on stdout."""
    sys.stdout.write(json.dumps(json_safe(obj), indent=2, sort_keys=False) + "\n")


def literal(text: Any) -> str:
    """``text`` as rich prints it literally: markup escaped (``[/oops]`` stays as typed) and
    control characters shown as Python escapes (``\\x1b``, ``\\n``), so a name from a file
    cannot restyle, move or clear the terminal."""
    from rich.markup import escape

    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))
    return escape(shown)


def print_table(title: str, rows: list[tuple[str, str]]) -> None:
    """A two-column table for people (quantity, value with unit), every text literal."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=literal(title), show_header=True, header_style="bold")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for k, v in rows:
        table.add_row(literal(k), literal(v))
    Console().print(table)


def out_dir(path: str | None) -> Path | None:
    """Create the output folder of ``--out`` (None when not asked; io.make_folder)."""
    return None if path is None else make_folder(path, "--out")


@contextmanager
def vanish_on_error(progress: Any) -> Iterator[None]:
    """Inside ``with Progress(...) as progress``: if the body fails, the bar leaves nothing
    on stderr (rich prints a bar's last state where stderr is no terminal), so the error
    stays the only line."""
    try:
        yield
    except BaseException:
        progress.live.transient = True
        raise


@contextmanager
def stage_progress() -> Iterator[Any]:
    """A rich progress bar on stderr for a command of stages (demo, reproduce): label, bar,
    done/total, elapsed; it leaves nothing if the body fails (:func:`vanish_on_error`)."""
    with rich_bar() as progress, vanish_on_error(progress):
        yield progress


def add_common_output(parser: Any, json_help: str = "print one JSON object on stdout") -> None:
    """--json and --out DIR, the same on every command."""
    parser.add_argument("--json", action="store_true", help=json_help)
    parser.add_argument("--out", metavar="DIR", help="write figures and tables to DIR")
