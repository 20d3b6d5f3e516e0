"""What the property tests of issue 18 share (tests/test_hostile_inputs.py and
tests/test_hostile_long.py): the fields and values they draw, the cost filter, and the check
of one command's run (exit 0 with finite JSON, or exit 2 in one line with nothing written)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import tempfile
from pathlib import Path

from hypothesis import HealthCheck
from hypothesis import strategies as st

from conftest import run_cli_in_process
from tetherperch.config import SECTIONS

BIG = "1" * 400  # a 400-digit integer: too large for a float


def refused(run, needle: str = "") -> str:
    """Assert exit 2 with one line on stderr naming ``needle``, no traceback, no stdout."""
    lines = run.stderr.strip().splitlines()
    assert run.code == 2, run.stderr[-2000:]
    assert len(lines) == 1, run.stderr[-2000:]
    assert "Traceback" not in run.stderr and run.stdout == ""
    assert needle in lines[0], lines[0]
    assert "unrecognized arguments" not in lines[0], lines[0]  # the harness's mistake
    return lines[0]


FIELDS = [
    (s, f) for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)
]  # every field of every section, names (choices) included

EXTREMES = [
    "0", "-0.0", "-1", "1e308", "-1e308", "1e-308", "5e-324", "inf", "-inf", "nan",
    str(2**63), str(2**64), f"-{2**63}", BIG, "1e400", '"text"', "chain", "true", "[1, 2]",
]  # fmt: skip


def in_range(f: dataclasses.Field) -> st.SearchStrategy[str]:
    """Values inside the field's bounds (where the physics, not the validation, decides)."""
    md = f.metadata
    if "choices" in md:
        return st.sampled_from(md["choices"])
    if md.get("bool"):  # a flag: every form --set accepts
        return st.sampled_from(["true", "false", "0", "1", '"true"', '"false"', '"0"', '"1"'])
    lo = next((md[k] for k in ("gt", "ge") if md.get(k) is not None), -1e3)
    hi = next((md[k] for k in ("lt", "le") if md.get(k) is not None), 1e3)
    if md.get("int"):
        return st.integers(int(lo), int(hi)).map(str)
    return st.floats(lo, hi, allow_nan=False).map(repr)


def _allowed_nulls(command: str) -> set[str]:
    """JSON keys where null (inf or nan in Python) is an answer: "never", "none disarmed"."""
    from tetherperch.report import design_outputs, flip_outputs

    if command == "design":
        return set(design_outputs.NEVER_FIELDS)
    if command == "flip":
        return set(flip_outputs.UNDEFINED_FIELDS)
    if command == "energy":  # "never pays": a perch costs more than it saves
        return {"break_even_perch_share"}
    if command == "plan":  # "never": no disarm in a failed flip, no tension in the flip
        return {"disarm_time_s", "tension_margin"}
    if command == "train":  # the kept evaluation's mean disarm time: none disarmed; no
        # model kept (every one struck a propeller: issue 19): no best policy, no best record
        return {"time_to_disarm_s", "best_policy", "best"}
    if command == "simulate":  # "never": no contact, not one turn, no flip, no disarm
        from tetherperch.twin.mission import UNDEFINED_UNLESS_REACHED

        return set(UNDEFINED_UNLESS_REACHED)
    if command in ("reproduce", "demo"):  # --missions 0: the twin's rows and figures not run
        # demo's stages answer as their commands do (a baseline that never disarms in the
        # flip stage: no disarm time); the report's flip rows as flip's, its break-even claim
        # as energy's (a perched power past the hover's: a perch never pays, "none")
        stages = ("design", "energy", "flip", "plan") if command == "demo" else ("energy", "flip")
        never = {n for stage in stages for n in _allowed_nulls(stage)}
        return {"success_rate", "mean_wrap_time_s", "file", *never}
    return set()


def _nulls(value, key: str = "") -> list[str]:
    """Keys whose value is null (a non-finite float in the result), anywhere in the JSON."""
    if value is None:
        return [key]
    if isinstance(value, dict):
        return [n for k, v in value.items() for n in _nulls(v, k)]
    if isinstance(value, list):
        return [n for v in value for n in _nulls(v, key)]
    assert not isinstance(value, float) or math.isfinite(value), key
    return []


# Work-heavy values that are within bounds but slow for a unit test: a 60 s episode at 1 kHz
# with 100 sub-steps is 2400 x the paper's; the bounds themselves are tested in
# tests/test_hostile_inputs.py.
_WORK = {"flip.t_max_s": 10.0, "flip.control_rate_hz": 50.0, "flip.physics_substeps": 10}


def cheap(sets: list[str]) -> bool:
    """Whether the ``--set`` items ask at most 4 x the work of :data:`_WORK`'s values."""
    factor = 1.0
    for item in sets:
        key, _, value = item.partition("=")
        if key in _WORK:
            with contextlib.suppress(ValueError):  # not a number: refused, and cheap
                factor *= max(1.0, float(value) / _WORK[key])
    return factor <= 4.0


#: Commands with no --json: their JSON is this file of their --out folder.
_JSON_FILE = {"demo": "summary.json"}


def check_run(command: list[str], sets: list[str], with_out: bool = True) -> int:
    """Run ``command`` with ``sets``; exit 0 with finite JSON, or exit 2 in one line with
    nothing written. Returns the exit code."""
    json_file = _JSON_FILE.get(command[0])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        flag = [] if json_file else ["--json"]
        args = [*command, *flag, *(x for s in sets for x in ("--set", s))]
        run = run_cli_in_process(*args, *(["--out", str(out)] if with_out else []))
        assert run.code in (0, 2), run.stderr[-3000:]
        if run.code == 2:
            refused(run)
            assert not out.exists(), sorted(out.iterdir())
            return 2
        text = (out / json_file).read_text() if json_file else run.stdout
        nulls = set(_nulls(json.loads(text)))
        assert nulls <= _allowed_nulls(command[0]), (nulls, sets)
        return 0


#: Hypothesis settings of every property test here: no deadline (a run takes seconds).
SETTINGS = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}
