"""Shared fixtures: the paper Scenario and runners for the CLI (in process, or as a subprocess)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tetherperch.config import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


#: The holds, the wrap hover, the way round to the flip start and the hang of a twin mission
#: cut short (``--set`` arguments): a whole mission in about 45 s of one core instead of
#: 60-140 s (docs/twin.md has the runs at the defaults).
SHORT_MISSION = (
    "twin.hang_s=1.0",
    "approach.hold_s=0.3",
    "approach.wrap_wait_factor=1.0",
    "approach.to_flip_s=1.5",
)
SHORT_MISSION_ARGS: tuple[str, ...] = tuple(x for kv in SHORT_MISSION for x in ("--set", kv))


@pytest.fixture(scope="session")
def paper() -> Scenario:
    """The paper preset."""
    return load_scenario("paper")


@dataclass(frozen=True)
class Run:
    """A finished CLI run."""

    code: int
    stdout: str
    stderr: str

    def json(self) -> dict:
        return json.loads(self.stdout)


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 300) -> Run:
    """Run ``python -m tetherperch.cli ARGS`` in a subprocess (the installed console script's
    entry point), with a non-interactive matplotlib backend. For the few tests that need a
    process of their own (the console entry, signals, imports); the rest use :func:`cli`."""
    env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "120"}
    proc = subprocess.run(
        [sys.executable, "-m", "tetherperch.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=timeout,
    )
    return Run(proc.returncode, proc.stdout, proc.stderr)


def run_cli_in_process(*args: str, cwd: Path | None = None, timeout: float = 300) -> Run:
    """Run ``tetherperch.cli.main(ARGS)`` in this interpreter with stdout and stderr captured,
    as the console script would: the exit code of ``main`` or of its ``SystemExit``, and an
    exception that escapes ``main`` as Python's own exit code 1 with its traceback on stderr
    (so "no traceback" assertions still see one). It saves the interpreter start and the
    imports of numpy, torch and MuJoCo per call (about 1.3 s of the suite's ~150 CLI runs).
    ``timeout`` is accepted for the subprocess runner's signature and not enforced."""
    import contextlib
    import io
    import traceback

    from tetherperch.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = Path.cwd()
    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "120"  # rich's table width, as the subprocess runner sets it
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(args))
            except SystemExit as stop:
                code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
            except Exception:
                traceback.print_exc()
                code = 1
    finally:
        os.chdir(here)
        if columns is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = columns
    return Run(int(code), out.getvalue(), err.getvalue())


@pytest.fixture()
def cli():
    """The CLI runner: ``main`` in this interpreter (:func:`run_cli_in_process`)."""
    return run_cli_in_process
