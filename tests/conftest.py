"""Shared fixtures: the paper Scenario and a runner for the CLI as a subprocess."""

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
    entry point), with a non-interactive matplotlib backend."""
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


@pytest.fixture()
def cli():
    """The CLI runner."""
    return run_cli
