"""Shared fixtures: the paper Scenario and runners for the CLI (in process, or as a subprocess)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tetherperch.config import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


#: The reproduce report's claims, in the report's order (report/reproduce.py builds them).
REPORT_CLAIMS = (
    "contact_angle",
    "wrap_time",
    "reward_ratio",
    "perched",
    "flight_time_loss",
    "break_even",
)


#: Test modules of pure functions and single in-process objects (no twin mission, no
#: training, no CLI subprocess): ``pytest -m unit`` runs them alone in well under a minute.
#: Every other module is marked ``integration`` (pyproject.toml's markers).
UNIT_MODULES = frozenset(
    {
        "test_config",
        "test_config_flags",
        "test_design",
        "test_energy",
        "test_flip_baseline",
        "test_flip_controllers",
        "test_flip_dynamics",
        "test_flip_env",
        "test_flip_kernel",
        "test_windup_swing",
        "test_progress",
        "test_flip_rewards",
        "test_frames",
        "test_learn_buffer",
        "test_learn_evaluation",
        "test_learn_randomize",
        "test_learn_score",
        "test_learn_targets",
        "test_tether",
        "test_twin_rope",
        "test_wrapping",
    }
)


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        unit = item.path.stem in UNIT_MODULES
        item.add_marker(pytest.mark.unit if unit else pytest.mark.integration)


#: The holds, the wrap hover, the way round to the flip start and the hang of a twin mission
#: cut short (``--set`` arguments): a whole mission in about 45 s of one core instead of
#: 60-140 s (docs/twin.md has the runs at the defaults).
SHORT_MISSION = (
    "twin.hang_s=1.0",
    "approach.hold_s=0.3",
    "approach.wrap_wait_factor=1.0",
    "approach.to_flip_s=1.6",  # 1.5 s asks 0.621 rad of tilt, past drone.max_tilt_rad
)
SHORT_MISSION_ARGS: tuple[str, ...] = tuple(x for kv in SHORT_MISSION for x in ("--set", kv))


def baseline_action(sc: Scenario) -> float:
    """The baseline's constant roll rate as the action (a set-point step / the largest)."""
    f = sc.flip
    return f.baseline_roll_rate_rad_s / f.control_rate_hz / f.max_roll_step_rad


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


def run_cli_in_process(
    *args: str, cwd: Path | None = None, timeout: float = 300, columns: int = 120
) -> Run:
    """Run ``tetherperch.cli.main(ARGS)`` in this interpreter with stdout and stderr captured,
    as the console script would: the exit code of ``main`` or of its ``SystemExit``, and an
    exception that escapes ``main`` as Python's own exit code 1 with its traceback on stderr
    (so "no traceback" assertions still see one). It saves the interpreter start and the
    imports of numpy, torch and MuJoCo per call (about 1.3 s of the suite's ~150 CLI runs).
    ``timeout`` is accepted for the subprocess runner's signature and not enforced;
    ``columns``: the terminal width rich sees."""
    import contextlib
    import io
    import traceback

    from tetherperch.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = Path.cwd()
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(columns)  # rich's table width (the subprocess runner's: 120)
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
        if saved is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved
    return Run(int(code), out.getvalue(), err.getvalue())


@pytest.fixture
def ctrl_c():
    """Python's own SIGINT handler for the test, restored after: a shell's background job
    (``cmd &`` in a script, as CI may run) inherits SIGINT ignored."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


@pytest.fixture()
def cli():
    """The CLI runner: ``main`` in this interpreter (:func:`run_cli_in_process`)."""
    return run_cli_in_process


# ---------------------------------------------------------------------------- atomic writes

#: Files that are not written whole by design (docs/security.md): the advisory lock, the
#: sweep's fsynced append log, TensorBoard's event files.
APPEND_ONLY = (".tetherperch.lock", "results.csv", "events.out.tfevents")

_AUDIT: list[tuple[str, tuple]] | None = None


def _absolute(path):
    """A path as absolute at the moment of the event (a command may run in another cwd)."""
    return os.path.abspath(os.fsdecode(path)) if isinstance(path, str | bytes) else path


def _audit(event: str, args: tuple) -> None:
    if _AUDIT is not None and event == "open":  # (path, mode, flags)
        _AUDIT.append((event, (_absolute(args[0]), *args[1:])))
    elif _AUDIT is not None and event == "os.rename":  # (src, dst, src_dir_fd, dst_dir_fd)
        _AUDIT.append((event, (_absolute(args[0]), _absolute(args[1]), *args[2:])))


sys.addaudithook(_audit)  # inert unless a test records (there is no removing a hook)


def _writes(mode, flags) -> bool:
    if isinstance(mode, str):
        return any(c in mode for c in "wax+")
    return bool(flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND))


@dataclass
class WriteAudit:
    """What a test's in-process CLI runs opened for writing and renamed, from the audit
    hooks of ``open`` and ``os.replace`` (C writers - torch.onnx, safetensors - show only as
    the rename that puts their file in place)."""

    events: list

    def check(self, out: Path) -> list[Path]:
        """Assert that every file under ``out`` went to a temporary name first and was put in
        place by a rename (of itself or of a folder above it), that nothing opened a final
        name for writing, and that no temporary file is left. Returns the files checked."""
        out = Path(out).resolve()
        placed = {Path(os.fsdecode(a[1])).resolve() for e, a in self.events if e == "os.rename"}
        for e, a in self.events:
            if e != "open" or not isinstance(a[0], str):
                continue
            p = Path(a[0]).resolve()
            if out in p.parents and _writes(a[1], a[2]) and not p.name.startswith("."):
                assert any(x in p.name for x in APPEND_ONLY), f"{p} opened for writing in place"
        files = [p for p in out.rglob("*") if p.is_file()]
        for p in files:
            assert ".tmp" not in p.name, f"{p}: a temporary file left behind"
            if any(x in p.name for x in APPEND_ONLY):
                continue
            assert {p, *p.parents} & placed, f"{p} was not renamed into place"
        return files


@pytest.fixture()
def write_audit():
    """Record the file writes of this test's in-process CLI runs (:class:`WriteAudit`)."""
    global _AUDIT
    _AUDIT = []
    try:
        yield WriteAudit(_AUDIT)
    finally:
        _AUDIT = None
