"""Hostile and careless input (issue 18): one line on stderr, exit 2, nothing written, no hang.

Each class of bad input has its test here: numbers too large for a float, overflow inside
the model, seeds outside numpy's range, allocations beyond memory, markup and escape codes in
names, an unwritable ``--out``, configuration files that never end, counts and durations
with no bound, files written before an error, and two processes on one ``--out``. Last,
property-based tests draw values for every Scenario field: design, energy, flip and plan run
with them to the end; simulate, train, reproduce and demo (minutes each once accepted, run
whole in their own tests) refuse every Scenario the checks refuse before any work.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from conftest import ROOT
from helpers_hostile import (
    BIG,
    EXTREMES,
    FIELDS,
    SETTINGS,
    cheap,
    check_run,
    in_range,
    refused,
)
from tetherperch.config import MAX_CONFIG_BYTES, SECTIONS, ConfigError, load_scenario
from tetherperch.io import LOCK_NAME, out_lock

# ---------------------------------------------------------------------------- tracebacks


@pytest.mark.parametrize("value", [BIG, f"-{BIG}", "1" * 5000, f"{BIG}.0"])
def test_numbers_too_large_for_a_float_in_set(cli, tmp_path, value) -> None:
    for key in ("drone.mass_kg", "tether.wraps"):
        run = cli("design", "--set", f"{key}={value}", "--out", str(tmp_path / "o"))
        line = refused(run, key if len(value) < 4300 else "--set")
        assert len(line) < 300  # the value is shown cut short
    assert not (tmp_path / "o").exists()


def test_numbers_too_large_for_a_float_in_config(cli, tmp_path) -> None:
    f = tmp_path / "big.toml"
    f.write_text(f"[drone]\nmass_kg = {BIG}\n")
    refused(cli("energy", "--config", str(f)), "drone.mass_kg")
    f.write_text(f"[tether]\nwraps = {BIG}\n")
    refused(cli("energy", "--config", str(f)), "tether.wraps")
    f.write_text(f"[tether]\nwraps = {'9' * 5000}\n")  # beyond Python's int-to-str limit
    refused(cli("energy", "--config", str(f)), "malformed TOML")


def test_overflow_inside_the_model_is_refused_by_a_bound(cli) -> None:
    """drone.mass_kg = 1e300 divided by zero in the energy budget; now it is out of bounds."""
    for command in ("design", "energy", "flip"):
        refused(cli(command, "--set", "drone.mass_kg=1e300"), "drone.mass_kg = 1e+300")


def _numeric_fields():
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            if "choices" not in f.metadata and "bool" not in f.metadata:  # a flag: no bound
                yield section, f


@pytest.mark.parametrize(
    ("section", "f"), list(_numeric_fields()), ids=lambda x: getattr(x, "name", x)
)
def test_every_numeric_field_has_an_upper_bound(section, f) -> None:
    """Every count, rate, duration, size and physical value is bounded above: 1e300 (or a
    30-digit count) is refused naming the field, so no product of them overflows and no
    amount of work is unbounded."""
    value = 10**30 if f.metadata.get("int") else 1e300
    with pytest.raises(ConfigError, match=rf"{section}\.{f.name} = .*expected <"):
        load_scenario(sets=[f"{section}.{f.name}={value}"])


@pytest.mark.parametrize(
    ("section", "f"), list(_numeric_fields()), ids=lambda x: getattr(x, "name", x)
)
def test_every_numeric_field_has_a_closed_lower_bound(section, f) -> None:
    """Every float is bounded below by a floor it may take (``>=``), never by an open
    ``> 0``: 1e-300 kg, V or m printed flight times of 1e-298 s and holding margins of
    1e301 (docs/assumptions.md, "Lower bounds"). The floor is below the paper's value, and
    a positive value under it is refused naming the field and the floor."""
    md = f.metadata
    assert md.get("gt") is None and md.get("ge") is not None, md
    floor = md["ge"]
    assert floor <= f.default
    if floor > 0 and not md.get("int"):
        with pytest.raises(ConfigError, match=rf"{section}\.{f.name} = .*expected >= {floor:g}"):
            load_scenario(sets=[f"{section}.{f.name}={floor / 2!r}"])


@pytest.mark.parametrize("command", ["flip", "simulate", "reproduce", "demo", "train"])
@pytest.mark.parametrize("seed", ["-1", str(2**63), str(2**64 + 5)])
def test_seeds_outside_numpys_range(cli, tmp_path, command, seed) -> None:
    out = tmp_path / "o"
    run = cli(command, "--seed", seed, "--out", str(out))
    refused(run, f"--seed = {seed}")
    assert not out.exists()


def test_the_largest_seed_runs(cli) -> None:
    run = cli("flip", "--episodes", "2", "--seed", str(2**62), "--json")
    assert run.code == 0, run.stderr
    assert run.json()["seed"] == 2**62


def test_allocation_beyond_memory_is_refused(cli) -> None:
    """flip.control_rate_hz = 1e9 asked for 74.5 GiB of trajectory."""
    t0 = time.perf_counter()
    refused(cli("flip", "--set", "flip.control_rate_hz=1e9"), "flip.control_rate_hz")
    assert time.perf_counter() - t0 < 10


@pytest.mark.parametrize(
    "name", ["[/oops]", "[bold red]loud[/]", "\x1b[2J\x1b[31mcleared", "two\nlines\ttab"]
)
def test_markup_and_escape_codes_in_a_name_print_literally(cli, tmp_path, name) -> None:
    f = tmp_path / "named.toml"
    f.write_text(f"name = {json.dumps(name)}\n")
    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in name)
    for args in (["design"], ["energy"], ["flip", "--episodes", "2"]):
        run = cli(*args, "--config", str(f))
        assert run.code == 0, run.stderr
        assert "\x1b" not in run.stdout
        assert shown in run.stdout.replace("\n", "")  # rich may wrap the title


def test_a_name_that_is_not_a_short_string_is_refused(cli, tmp_path) -> None:
    f = tmp_path / "named.toml"
    f.write_text("name = 3\n")
    refused(cli("design", "--config", str(f)), "name = 3")
    f.write_text(f'name = "{"x" * 201}"\n')
    refused(cli("design", "--config", str(f)), "at most 200 characters")


def _unwritable(tmp_path: Path) -> list[str]:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    return ["/proc/self", "/proc/no/such", str(blocker / "sub"), str(blocker)]


@pytest.mark.parametrize(
    "args",
    [
        ["design"],
        ["energy"],
        ["flip", "--episodes", "2"],
        ["plan"],
        ["reproduce", "--episodes", "2", "--missions", "0"],
        ["demo", "--episodes", "2", "--missions", "0"],
        ["simulate"],
        ["train"],
    ],
    ids=lambda a: a[0],
)
def test_an_unwritable_out_is_one_line(cli, tmp_path, args) -> None:
    for out in _unwritable(tmp_path):
        refused(cli(*args, "--out", out), "--out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_config_files_that_never_end_or_are_not_files(cli, tmp_path) -> None:
    t0 = time.perf_counter()
    refused(cli("design", "--config", "/dev/zero"), "not a regular file")
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)  # opening it would block until a writer comes
    refused(cli("design", "--config", str(fifo)), "not a regular file")
    refused(cli("design", "--config", str(tmp_path)), "a folder")
    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as fh:  # sparse: 20 GB of nothing but the header
        fh.write(b"# a comment\n")
        fh.truncate(20 * 10**9)
    refused(cli("design", "--config", str(huge)), f"larger than {MAX_CONFIG_BYTES} bytes")
    assert time.perf_counter() - t0 < 10


# ---------------------------------------------------------------------------- hangs


@pytest.mark.parametrize(
    ("sets", "needle"),
    [
        (["tether.wraps=20", "tether.length_m=1e12"], "tether.length_m = 1000000000000.0"),
        (["tether.wraps=1000"], "tether.wraps = 1000"),
        (["flip.physics_substeps=1000000000"], "flip.physics_substeps"),
        (["flip.t_max_s=1e7"], "flip.t_max_s"),
        (["flip.control_rate_hz=1e-9"], "flip.control_rate_hz"),
        (["twin.timestep_s=1e-9"], "twin.timestep_s"),
        (["twin.segments=100000"], "twin.segments"),
        (["learn.n_envs=1000000"], "learn.n_envs"),
        (["learn.buffer_size=10000000000"], "learn.buffer_size"),
        (["learn.hidden_units=1000000"], "learn.hidden_units"),
        (["learn.timesteps=1000000000000"], "learn.timesteps"),
        (["learn.eval_episodes=100000000"], "learn.eval_episodes"),
    ],
)
def test_work_without_a_bound_is_refused(cli, sets, needle) -> None:
    t0 = time.perf_counter()
    args = [x for s in sets for x in ("--set", s)]
    refused(cli("design", *args), needle)
    assert time.perf_counter() - t0 < 10


@pytest.mark.parametrize(
    "args",
    [
        ["flip", "--episodes", "1000000000"],
        ["flip", "--episodes", "2", "--twin", "1000000000"],
        ["flip", "--episodes", "2", "--twin", "1", "--jobs", "100000"],
        ["simulate", "--runs", "1000000000"],
        ["simulate", "--jobs", "100000"],
        ["reproduce", "--missions", "1000000000"],
        ["reproduce", "--episodes", "1000000000"],
        ["demo", "--missions", "1000000000"],
        ["demo", "--episodes", "1000000000"],
        ["train", "--timesteps", "1000000000000"],
    ],
    ids=" ".join,
)
def test_options_that_set_the_work_are_bounded(cli, tmp_path, args) -> None:
    out = tmp_path / "o"
    refused(cli(*args, "--out", str(out)), args[-2])
    assert not out.exists()


# ---------------------------------------------------------------------------- nothing written


def test_demo_writes_nothing_when_a_later_stage_refuses(cli, tmp_path) -> None:
    """The plan stage refuses an approach limit no wind-up meets; design, energy and the
    flip used to have written their JSON and figures by then."""
    out = tmp_path / "demo"
    run = cli(
        "demo",
        *("--episodes", "2", "--missions", "0", "--out", str(out)),
        *("--set", "approach.max_speed_mps=1"),
    )
    refused(run, "approach.max_speed_mps = 1.0")
    assert not out.exists()


@pytest.mark.parametrize("command", ["demo", "reproduce"])
def test_the_reports_paper_mass_is_checked_before_anything_is_written(
    cli, tmp_path, command
) -> None:
    """The report's §III-C claims fly the paper's added mass (energy.added_mass_fraction),
    not the kit's: a share the thrust cannot lift was refused by the report stage, after
    design, energy, flip and plan had written theirs (found by make test-long)."""
    out = tmp_path / command
    run = cli(command, *("--episodes", "2", "--missions", "0", "--out", str(out)),
              *("--set", "energy.added_mass_fraction=6"))  # fmt: skip
    refused(run, "energy.added_mass_fraction = 6")
    assert not out.exists()


def test_reproduce_into_an_existing_folder_adds_nothing_on_error(cli, tmp_path) -> None:
    out = tmp_path / "kept"
    out.mkdir()
    (out / "mine.txt").write_text("keep\n")
    run = cli("reproduce", "--episodes", "2", "--missions", "0", "--out", str(out), "--set",
              "drone.max_thrust_per_rotor_n=0.5")  # fmt: skip
    assert run.code == 2, run.stderr
    assert sorted(p.name for p in out.iterdir() if p.name != LOCK_NAME) == ["mine.txt"]


# ---------------------------------------------------------------------------- one process


@pytest.mark.parametrize(
    "args",
    [
        ["simulate"],
        ["reproduce", "--episodes", "2", "--missions", "0"],
        ["demo", "--episodes", "2", "--missions", "0"],
        ["train"],
        ["sweep", str(ROOT / "examples" / "paper_question.toml")],
    ],
    ids=lambda a: a[0],
)
def test_a_second_process_on_one_out_refuses(cli, tmp_path, args) -> None:
    """The lock is held here (as another process would hold it); the command refuses in one
    line naming the folder, and writes nothing into it."""
    out = tmp_path / "busy"
    with out_lock(out):
        run = cli(*args, "--out", str(out))
        line = refused(run, "another tetherperch process is writing there")
        assert str(out) in line
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]


def test_train_resume_takes_the_lock_of_its_folder(cli, tmp_path) -> None:
    out = tmp_path / "run"
    with out_lock(out):
        refused(cli("train", "--resume", str(out)), "--resume")


_HOLDER = """
import sys, time
from tetherperch.io import out_lock
with out_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(60)
"""


def test_two_real_processes_on_one_out(cli, tmp_path) -> None:
    """A real second process holds the lock: refused; once it is killed (kill -9: the kernel
    drops its lock) the folder is free again."""
    out = tmp_path / "shared"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        refused(cli("simulate", "--out", str(out)), "another tetherperch process")
    finally:
        holder.kill()
        holder.wait()
    with out_lock(out) as folder:  # free again
        assert folder == out


def test_a_refused_lock_leaves_no_folder(tmp_path) -> None:
    out = tmp_path / "new" / "deeper"
    with pytest.raises(RuntimeError), out_lock(out):
        raise RuntimeError("the command failed before writing")
    assert not (tmp_path / "new").exists()


# ---------------------------------------------------------------------------- property-based
# The fields and values drawn, the cost filter and the run's check: tests/helpers_hostile.py
# (tests/test_hostile_long.py draws from them too).


@st.composite
def _assignments(draw) -> list[str]:
    """One or two ``--set section.key=value`` items of any field, values hostile or not."""
    items = []
    for _ in range(draw(st.integers(1, 2))):
        section, f = draw(st.sampled_from(FIELDS))
        value = draw(
            st.one_of(
                st.sampled_from(EXTREMES),
                st.floats(allow_nan=True, allow_infinity=True).map(repr),
                st.integers(-(2**70), 2**70).map(str),
                in_range(f),
            )
        )
        items.append(f"{section}.{f.name}={value}")
    return items


@settings(max_examples=150, **SETTINGS)
@given(_assignments())
def test_design_on_hostile_scenarios(sets) -> None:
    # design's figures take ~3 s: --out only where the run is refused (nothing written)
    if check_run(["design"], sets, with_out=False) == 2:
        assert check_run(["design"], sets) == 2


@settings(max_examples=60, **SETTINGS)
@given(_assignments())
def test_energy_on_hostile_scenarios(sets) -> None:
    check_run(["energy"], sets)


@settings(max_examples=20, **SETTINGS)
@given(_assignments())
def test_flip_on_hostile_scenarios(sets) -> None:
    assume(cheap(sets))
    check_run(["flip", "--controller", "baseline", "--episodes", "2"], sets)


@settings(max_examples=12, **SETTINGS)
@given(_assignments())
def test_plan_on_hostile_scenarios(sets) -> None:
    assume(cheap(sets))
    check_run(["plan", "--controller", "baseline"], sets)


def _refused_by_the_scenario(sets: list[str]) -> bool:
    try:
        load_scenario(sets=sets)
    except ConfigError:
        return True
    return False


_COSTLY = {
    "simulate": ["simulate"],
    "train": ["train"],
    "reproduce": ["reproduce", "--episodes", "2", "--missions", "0"],
    "demo": ["demo", "--episodes", "2", "--missions", "0"],
}


@settings(max_examples=40, **SETTINGS)
@given(st.sampled_from(sorted(_COSTLY)), _assignments())
def test_costly_commands_refuse_every_bad_scenario_before_any_work(command, sets) -> None:
    """simulate, train, reproduce and demo fly minutes of work once their Scenario is
    accepted (each is run whole in its own tests, and on the physically impossible kits of
    tests/test_guards.py); every Scenario the checks refuse ends here in one line, exit 2,
    with nothing written and no work begun."""
    assume(_refused_by_the_scenario(sets))
    t0 = time.perf_counter()
    assert check_run(_COSTLY[command], sets) == 2
    assert time.perf_counter() - t0 < 5


#: learn.* values within bounds that make a unit test's 300-step training long (the bounds
#: themselves are tested above): (largest, smallest) kept.
_TRAIN_WORK = {
    "learn.n_envs": (64, None),
    "learn.hidden_units": (256, None),
    "learn.batch_size": (2048, None),
    "learn.buffer_size": (2_000_000, None),
    "learn.gradient_steps": (16, None),
    "learn.eval_episodes": (256, None),
    "learn.confirm_episodes": (1000, None),
    "learn.strike_check_episodes": (20_000, None),
    "learn.strike_screen_episodes": (10_000, None),
    # the polish runs only from a kept model; where one is kept, at most 8 default generations
    "learn.polish_generations": (8, None),
    "learn.polish_pairs": (24, None),
    "learn.polish_nominal_episodes": (16, None),
    "learn.polish_randomised_episodes": (64, None),
    "learn.eval_interval": (None, 100),
    "learn.torch_threads": (2, None),
}


def _cheap_training(sets: list[str]) -> bool:
    for item in sets:
        key, _, value = item.partition("=")
        if key in _TRAIN_WORK:
            try:
                x = float(value)
            except ValueError:
                continue  # not a number: refused, and cheap
            hi, lo = _TRAIN_WORK[key]
            if (hi is not None and x > hi) or (lo is not None and x < lo):
                return False
    return cheap(sets)


@settings(max_examples=8, **SETTINGS)
@given(_assignments())
def test_train_on_hostile_scenarios(sets) -> None:
    """300 steps of training on a drawn Scenario: its evaluation and files, or one line."""
    assume(_cheap_training(sets))
    check_run(["train", "--timesteps", "300", "--no-progress"], sets)
