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
from tetherperch.sweep.spec import SweepSpec, spec_hash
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
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([format_cell(r.get(c)) for c in columns])
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_manifest(out: Path, spec: SweepSpec, columns: list[str]) -> None:
    """``sweep.json``: the digest, the trial count and the header of this sweep."""
    obj = {
        "name": spec.name,
        "sweep_file": str(spec.path),
        "hash": spec_hash(spec),
        "trials": spec.n_trials,
        "columns": columns,
    }
    tmp = out / (MANIFEST + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, out / MANIFEST)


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
    try:
        digest = json.loads(manifest.read_text())["hash"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(
            f"--resume: {manifest}: unreadable ({exc.__class__.__name__}); expected the "
            f"{MANIFEST} a sweep writes"
        ) from None
    if digest != spec_hash(spec):
        raise UserError(
            f"--resume: {str(out)!r} holds sweep {digest}, this file is {spec_hash(spec)}; "
            f"expected the same sweep file and base Scenario as the interrupted run"
        )
    _repair(table)
    header, rows = read_table(table)
    if header != columns:
        raise UserError(
            f"--resume: {table}: its header differs from this sweep's columns; expected the "
            f"table this sweep wrote"
        )
    return {int(r["trial"]) for r in rows}
