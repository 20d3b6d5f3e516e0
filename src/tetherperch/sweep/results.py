"""The results table of a sweep: one CSV row per trial, written as each trial finishes.

``OUT/results.csv`` gets its header when the sweep starts (every column the sweep file can
produce: ids, varied keys, stage metrics, headline, wall time, host) and one line per
finished trial, flushed and synced, so an interrupted sweep loses only the trials in flight.
A metric a stage returns that the header does not list goes, as JSON, into ``extra``. When
the sweep ends the table is rewritten in trial order (atomically). ``OUT/sweep.json``
records the sweep's digest; ``--resume`` accepts only a table of the same sweep and skips the
trials it already holds.

Cells: floats in full precision (``repr``: ``inf``, ``nan`` too), booleans ``true``/``false``,
empty for a metric the trial did not produce.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any

from tetherperch.errors import UserError
from tetherperch.io import read_small_text, write_text_atomic
from tetherperch.sweep.spec import SweepSpec, expand_points, spec_hash
from tetherperch.sweep.trials import HEADLINE, ID_COLUMNS, TAIL_COLUMNS, metric_columns

__all__ = [
    "MANIFEST",
    "TABLE",
    "TableWriter",
    "check_resume",
    "finalize",
    "format_cell",
    "parse_cell",
    "read_table",
    "table_columns",
    "write_manifest",
]

TABLE = "results.csv"
MANIFEST = "sweep.json"
MAX_MANIFEST_BYTES = 1 << 20  # a digest, a count and a header: a few kB
MAX_ROW_BYTES = 1 << 16  # a table row of this sweep: its cells are numbers and short names
_TEXT = frozenset({"status", "reason", "success_source", "host", "extra"})


def table_columns(spec: SweepSpec) -> list[str]:
    """The header: ids, varied keys, stage metrics, headline, ``wall_s``, ``host``, ``extra``."""
    return [*ID_COLUMNS, *spec.keys, *metric_columns(spec.stages), *HEADLINE, *TAIL_COLUMNS]


def format_cell(value: Any) -> str:
    """One cell's text (floats round-trip exactly)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
        value = value.item()  # numpy scalar
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return " ".join(value.split())  # one line per row
    return str(value)


def parse_cell(column: str, text: str) -> Any:
    """Back from :func:`format_cell`: None, bool, int, float or (text columns) str."""
    if column in _TEXT:
        return text
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


class TableWriter:
    """Appends rows to the CSV table, one synced line each."""

    def __init__(self, path: Path, columns: list[str], new: bool) -> None:
        self.path, self.columns = path, columns
        self._known = set(columns)
        self._fh = open(path, "w" if new else "a", newline="", encoding="utf-8")  # noqa: SIM115
        if new:
            self._line(columns)

    def _line(self, cells: list[str]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        self._fh.write(buf.getvalue())
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def write(self, row: dict[str, Any]) -> None:
        """Write one trial's row; keys outside the header go into ``extra`` as JSON."""
        extra = {k: _json_safe(v) for k, v in row.items() if k not in self._known}
        full = {**row, "extra": json.dumps(extra, sort_keys=True) if extra else ""}
        self._line([format_cell(full.get(c)) for c in self.columns])

    def close(self) -> None:
        """Close the file."""
        self._fh.close()


def _json_safe(v: Any) -> Any:
    if hasattr(v, "item") and getattr(v, "ndim", 1) == 0:
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    return v if isinstance(v, bool | int | float | str) or v is None else str(v)


def _repair(path: Path) -> None:
    """Drop a last line cut short by a kill (no newline at the end)."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)


def read_table(path: str | Path) -> tuple[list[str], list[dict[str, Any]]]:
    """The header and the rows (typed by :func:`parse_cell`) of a results table.

    Raises:
        UserError: unreadable file or rows that do not match the header.
    """
    p = Path(path)
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            lines = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UserError(
            f"{p}: cannot read ({exc.__class__.__name__}); expected a sweep results table"
        ) from None
    if not lines:
        return [], []
    header, rows = lines[0], []
    for n, cells in enumerate(lines[1:], start=2):
        if len(cells) != len(header):
            raise UserError(
                f"{p}: line {n} has {len(cells)} cells: expected {len(header)} (the header's)"
            )
        rows.append({c: parse_cell(c, t) for c, t in zip(header, cells, strict=True)})
    return header, rows


def finalize(path: Path, columns: list[str]) -> None:
    """Rewrite the table in trial order, atomically (a kill leaves the old file whole)."""
    _, rows = read_table(path)
    rows.sort(key=lambda r: r["trial"])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([format_cell(r.get(c)) for c in columns])
    write_text_atomic(path, buf.getvalue())


def write_manifest(out: Path, spec: SweepSpec, columns: list[str]) -> None:
    """``sweep.json``: the digest, the trial count and the header of this sweep."""
    obj = {
        "name": spec.name,
        "sweep_file": str(spec.path),
        "hash": spec_hash(spec),
        "trials": spec.n_trials,
        "columns": columns,
    }
    write_text_atomic(out / MANIFEST, json.dumps(obj, indent=1))


def check_resume(out: Path, spec: SweepSpec, columns: list[str]) -> set[int]:
    """The trials a resumed sweep skips: those in ``out``'s table of the same sweep.

    Raises:
        UserError: no table there, or one another sweep file (or base Scenario) wrote.
    """
    table, manifest = out / TABLE, out / MANIFEST
    if not table.is_file() or not manifest.is_file():
        raise UserError(
            f"--resume: {str(out)!r} holds no sweep ({TABLE} and {MANIFEST}); "
            f"expected the --out folder of an interrupted sweep"
        )
    expected = f"the {MANIFEST} a sweep writes"
    text = read_small_text(manifest, "--resume:", MAX_MANIFEST_BYTES, expected, UserError)
    try:
        digest = json.loads(text)["hash"]
    except (ValueError, KeyError, TypeError) as exc:
        raise UserError(
            f"--resume: {manifest}: unreadable ({exc.__class__.__name__}); expected the "
            f"{MANIFEST} a sweep writes"
        ) from None
    if digest != spec_hash(spec):
        raise UserError(
            f"--resume: {str(out)!r} holds sweep {digest}, this file is {spec_hash(spec)}; "
            f"expected the same sweep file and base Scenario as the interrupted run"
        )
    size = table.stat().st_size
    if size > (spec.n_trials + 1) * MAX_ROW_BYTES:  # never read a file no sweep of this size writes
        raise UserError(
            f"--resume: {table}: {size} bytes; expected the table of this sweep's "
            f"{spec.n_trials} trials (at most {(spec.n_trials + 1) * MAX_ROW_BYTES} bytes)"
        )
    _repair(table)
    header, rows = read_table(table)
    if header != columns:
        raise UserError(
            f"--resume: {table}: its header differs from this sweep's columns; expected the "
            f"table this sweep wrote"
        )
    return _validated_trials(table, spec, rows)


_STATUSES = frozenset({"ok", "invalid", "error"})


def _validated_trials(table: Path, spec: SweepSpec, rows: list[dict[str, Any]]) -> set[int]:
    """The trial ids of ``rows``, each checked against this sweep's trial of that id.

    A table that two runs appended to, or that was edited or copied from another sweep, is
    refused (one line naming the line and the cell), not resumed: a kept foreign or doubled
    row would enter every mean of the sweep's figures.

    Raises:
        UserError: an unparseable cell, an unknown or repeated trial id, or a row whose
            point, seed or varied values are not this sweep's for its id.
    """
    points = expand_points(spec)
    n_seeds, n = len(spec.seeds), spec.n_trials
    seen: dict[int, int] = {}
    for line, row in enumerate(rows, start=2):
        where = f"--resume: {table}: line {line}"
        for col, value in row.items():
            if col not in _TEXT and isinstance(value, str):
                raise UserError(
                    f"{where}: {col} = {value!r}: expected a number, true/false or empty"
                )
        trial = row["trial"]
        if not isinstance(trial, int) or isinstance(trial, bool) or not 0 <= trial < n:
            raise UserError(
                f"{where}: trial = {trial!r}: unknown trial id; expected an integer in [0, {n})"
            )
        if trial in seen:
            raise UserError(
                f"{where}: trial {trial} again (first on line {seen[trial]}); expected one row "
                "per trial (two runs wrote to this table?)"
            )
        seen[trial] = line
        p = trial // n_seeds
        want = {"point": p, "seed": spec.seeds[trial % n_seeds], **dict(points[p])}
        for col, value in want.items():
            if row.get(col) != value:
                raise UserError(
                    f"{where}: trial {trial} has {col} = {row.get(col)!r}, this sweep's has "
                    f"{value!r}; expected rows of this sweep only"
                )
        if row["status"] not in _STATUSES:
            allowed = ", ".join(sorted(_STATUSES))
            raise UserError(f"{where}: status = {row['status']!r}: expected one of {allowed}")
    return set(seen)
