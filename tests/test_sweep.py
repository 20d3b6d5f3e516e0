"""tetherperch sweep: the sweep file, trials, the local backend, resume, figures, bad input."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from tetherperch.errors import UserError
from tetherperch.sweep import load_spec, run_sweep
from tetherperch.sweep import trials as trials_mod
from tetherperch.sweep.figures import (
    MAX_CELLS,
    axis_cells,
    cell_means,
    most_varied,
    pareto_mask,
    plot_all,
)
from tetherperch.sweep.results import read_table
from tetherperch.sweep.runner import make_trials
from tetherperch.sweep.spec import expand_points, parse_spec
from tetherperch.sweep.trials import headline, run_trial, trial_scenario

EXAMPLE = ROOT / "examples" / "paper_question.toml"

# Small and fast: 2 kits that wrap and 2 that Eq. 2 rules out, 2 seeds, 2 short flips each.
SMALL = """
[sweep]
name = "small"
seeds = [0, 1]
[base.set]
flip.t_max_s = 2.0
[grid]
branch.diameter_m = [0.04, 0.15]
tether.length_m = [1.2, 1.6]
[stages.design]
[stages.energy]
[stages.flip]
episodes = 2
"""


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def spec_of(tmp_path: Path, text: str = SMALL):
    return load_spec(write(tmp_path, text))


# ---------------------------------------------------------------------------- the file


def test_a_sweep_file_saved_with_a_byte_order_mark_reads_as_without(tmp_path) -> None:
    marked = tmp_path / "marked.toml"
    marked.write_bytes(b"\xef\xbb\xbf" + SMALL.encode())
    plain = spec_of(tmp_path)
    assert dataclasses.replace(load_spec(marked), path=plain.path) == plain


def test_a_misspelt_sweep_key_names_the_closest_one(tmp_path) -> None:
    bad = write(
        tmp_path, "[sweep]\nseeds = [0]\n[grid]\ntether.lenght_m = [1.4]\n[stages.desing]\n"
    )
    with pytest.raises(
        UserError, match=r"grid\.tether\.lenght_m: unknown key \(did you mean length_m\?\)"
    ):
        load_spec(bad)
    bad.write_text("[sweep]\nseeds = [0]\n[stages.desing]\n")
    with pytest.raises(UserError, match=r"stages\.desing: unknown key \(did you mean design\?\)"):
        load_spec(bad)


def test_example_is_the_papers_question() -> None:
    spec = load_spec(EXAMPLE)
    assert spec.keys == ("branch.diameter_m", "tether.length_m", "tether.weight_mass_kg")
    grid = dict(spec.grid)
    assert grid["branch.diameter_m"] == (0.04, 0.095, 0.15)  # 12 digits: no 0.0950000001
    assert grid["tether.length_m"] == (1.0, 1.5, 2.0)
    assert grid["tether.weight_mass_kg"] == (0.1, 0.2)
    assert spec.n_points == 18 and spec.seeds == (0, 1) and spec.n_trials == 36
    assert spec.stages.names() == ("design", "energy", "flip")
    assert spec.stages.flip.controllers == ("baseline", "policy")


def test_twin_example_runs_the_twin_stage() -> None:
    """examples/twin_check.toml: two tether lengths, one figure-of-eight mission each
    (docs/sweep.md has its measured table on local and Ray)."""
    spec = load_spec(ROOT / "examples" / "twin_check.toml")
    assert dict(spec.grid) == {"tether.length_m": (1.5, 1.6)} and spec.n_trials == 2
    assert spec.stages.names() == ("design", "energy", "flip", "twin")
    assert (spec.stages.twin.runs, spec.stages.twin.swing, spec.stages.twin.jobs) == (
        1,
        "figure8",
        1,
    )


def test_training_example_trains_a_policy_per_kit(paper) -> None:
    """examples/train_per_kit.toml (issue 19): a SAC run per tether length at the [learn]
    defaults, its kept policy flown against the baseline; seed 6 at 1.6 m is the paper
    preset itself, the shipped policy's run (docs/sweep.md has its measured table)."""
    spec = load_spec(ROOT / "examples" / "train_per_kit.toml")
    assert dict(spec.grid) == {"tether.length_m": (1.4, 1.6)} and spec.seeds == (6,)
    assert spec.stages.names() == ("design", "energy", "train", "flip")
    assert spec.stages.train.timesteps == 0  # 0: learn.timesteps
    assert spec.controller == "policy" and "policy" in spec.stages.flip.controllers
    paper_point = trial_scenario(spec.base, (("tether.length_m", 1.6),))
    assert paper_point == paper


def test_grid_then_seeded_random_points(tmp_path) -> None:
    text = """
[sweep]
seeds = 2
[grid]
tether.wraps = [2, 3]
[random]
count = 3
seed = 7
tether.length_m = [1.4, 2.0]
"tether.weight_mass_kg" = [0.1, 0.2]
[stages.design]
"""
    spec = spec_of(tmp_path, text)
    points = expand_points(spec)
    assert spec.n_points == len(points) == 6 and spec.n_trials == 12
    assert [dict(p)["tether.wraps"] for p in points] == [2, 2, 2, 3, 3, 3]
    assert all(isinstance(dict(p)["tether.wraps"], int) for p in points)
    lengths = [dict(p)["tether.length_m"] for p in points]
    assert all(1.4 <= v <= 2.0 for v in lengths)
    assert lengths[:3] == lengths[3:]  # the same draws for each grid point
    assert len(set(lengths[:3])) == 3
    assert expand_points(spec_of(tmp_path, text)) == points  # seeded: same draws
    other = spec_of(tmp_path, text.replace("seed = 7", "seed = 8"))
    assert expand_points(other) != points
    trials = make_trials(spec, tmp_path)
    assert [t.seed for t in trials[:4]] == [0, 1, 0, 1] and [t.index for t in trials] == list(
        range(12)
    )


def test_diameter_alias_sets_the_radius(paper) -> None:
    sc = trial_scenario(paper, (("branch.diameter_m", 0.1), ("tether.length_m", 2.0)))
    assert sc.branch.radius_m == pytest.approx(0.05) and sc.tether.length_m == 2.0


def test_command_line_set_applies_after_the_files_base(tmp_path) -> None:
    p = write(tmp_path, SMALL)
    spec = load_spec(p, sets=["flip.t_max_s=4.0"])
    assert spec.base.flip.t_max_s == 4.0
    assert load_spec(p).base.flip.t_max_s == 2.0


BAD_FILES = [
    ("[sweep]\nseeds = [0]\n[stages.design]\n[colour]\nx = 1\n", "colour: unknown key"),
    ("[grid]\ntether.colour = [1]\n[stages.design]\n", "grid.tether.colour: unknown key"),
    ("[grid]\nrotor.mass_kg = [1]\n[stages.design]\n", "grid.rotor.mass_kg: unknown Scenario"),
    ("[grid]\ntether.length_m = ['a']\n[stages.design]\n", "grid.tether.length_m = 'a'"),
    ("[grid]\ntether.length_m = []\n[stages.design]\n", "grid.tether.length_m = []"),
    ("[grid]\ntether.wraps = [2.5]\n[stages.design]\n", "grid.tether.wraps = 2.5"),
    ("[grid]\ntether.length_m = 1.5\n[stages.design]\n", "grid.tether.length_m = 1.5"),
    ("[random]\ntether.length_m = [1.0, 2.0]\n[stages.design]\n", "random.count = <missing>"),
    ("[random]\ncount = 2\ntether.length_m = [2.0, 1.0]\n[stages.design]\n", "low <= high"),
    (
        "[grid]\nbranch.diameter_m = [0.1]\nbranch.radius_m = [0.05]\n[stages.design]\n",
        "varied twice",
    ),
    ("[sweep]\nseeds = [-1]\n[stages.design]\n", "sweep.seeds = -1"),
    ("[sweep]\nseeds = [0]\n", "stages: no stage"),
    ("[stages.flip]\ncontrollers = ['pid']\n", "stages.flip.controllers = 'pid'"),
    ("[stages.flip]\nepisodes = 0\n", "stages.flip.episodes = 0"),
    ("[stages.energy]\nadded_mass = 'half'\n", "stages.energy.added_mass = 'half'"),
    ("[stages.twin]\nruns = 0\n", "stages.twin.runs = 0"),
    (
        "[sweep]\ncontroller = 'policy'\n[stages.flip]\ncontrollers = ['baseline']\n",
        "sweep.controller = 'policy'",
    ),
    ("[base]\npreset = 'nope'\n[stages.design]\n", "--preset 'nope'"),
    ("[base.set]\ndrone.mass_kg = -1\n[stages.design]\n", "drone.mass_kg = -1.0"),
    ("[base.set]\ndrone.colour = 1\n[stages.design]\n", "drone.colour: unknown key"),
    ("[stages.design]\nx = 1\n", "stages.design.x: unknown key"),
    ("this is = not toml\n", "malformed TOML"),
    # issue 18: numbers too large for a float, seeds outside numpy's range
    (f"[grid]\ntether.length_m = [{'9' * 400}]\n[stages.design]\n", "400-digit integer"),
    (f"[base.set]\ndrone.mass_kg = {'9' * 400}\n[stages.design]\n", "400-digit integer"),
    (
        f"[grid]\ntether.length_m = {{min = 1, max = {'9' * 400}, num = 2}}\n[stages.design]\n",
        "400-digit integer",
    ),
    # a range table with a key too many, or a table for a number: the key named, not min
    (
        "[grid]\ntether.length_m = {min = 1, max = 2, num = 3, step = 0.1}\n[stages.design]\n",
        "grid.tether.length_m = {'min': 1, 'max': 2, 'num': 3, 'step': 0.1}: expected a list",
    ),
    ("[grid]\ntether.length_m = {min = 1}\n[stages.design]\n", "table {min, max, num}"),
    ("[base.set]\ndrone.mass_kg = {a = 1}\n[stages.design]\n", "base.set.drone.mass_kg = {"),
    (f"[sweep]\nseeds = [{2**64}]\n[stages.design]\n", f"sweep.seeds = {2**64}"),
    (f"[sweep]\nseeds = [{2**32}]\n[stages.design]\n", "an integer in [0, 4294967295]"),
    (
        f"[random]\ncount = 2\nseed = {2**63}\ntether.length_m = [1.4, 1.6]\n[stages.design]\n",
        "random.seed",
    ),
]


@pytest.mark.parametrize(("text", "needle"), BAD_FILES)
def test_bad_sweep_file_names_the_field(tmp_path, text, needle) -> None:
    p = write(tmp_path, text)
    with pytest.raises(UserError) as err:
        load_spec(p)
    msg = str(err.value)
    assert needle in msg and "\n" not in msg
    assert str(p) in msg or "--preset" in msg


def test_flags_in_base_set_and_grid(tmp_path) -> None:
    """Issue 21: a flag is true/false in [base.set] (0/1 too), and a grid of it is 0 and 1."""
    text = "[base.set]\nlearn.critic_state = false\n[grid]\nlearn.randomize = [0, 1]\n"
    spec = load_spec(write(tmp_path, text + "[stages.design]\n"))
    assert spec.base.learn.critic_state is False
    assert spec.grid == (("learn.randomize", (0, 1)),)
    got = [trial_scenario(spec.base, p).learn.randomize for p in expand_points(spec)]
    assert got == [False, True] and all(type(v) is bool for v in got)
    bad = write(tmp_path, "[base.set]\nlearn.randomize = 2\n[stages.design]\n", "bad.toml")
    with pytest.raises(UserError) as err:
        load_spec(bad)
    assert str(err.value) == (
        f"{bad}: base: learn.randomize = 2 ([base.set] or --set): expected true or false"
    )


def test_missing_sweep_file(tmp_path) -> None:
    with pytest.raises(UserError, match="cannot read"):
        load_spec(tmp_path / "nope.toml")


def _main_error(capsys, args: list[str], needle: str) -> None:
    """In-process CLI (no interpreter start): exit 2, one line on stderr, no stdout."""
    from tetherperch.cli import main

    assert main(args) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tetherperch sweep: error:"), cap.err
    assert needle in lines[0] and cap.out == ""


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--backend", "dask"], "--backend 'dask': expected one of local, ray"),
        (["--address", "127.0.0.1:6379"], "--address '127.0.0.1:6379': only with --backend ray"),
        (["--jobs", "0"], "--jobs 0: expected"),
        (["--resume"], "--resume:"),
    ],
)
def test_cli_bad_options_write_nothing(capsys, tmp_path, extra, needle) -> None:
    out = tmp_path / "out"
    args = ["sweep", str(write(tmp_path, SMALL)), "--out", str(out), "--no-progress", *extra]
    _main_error(capsys, args, needle)
    assert not out.exists()


def test_cli_bad_file_and_missing_file(cli, capsys, tmp_path) -> None:
    out = tmp_path / "out"
    bad = write(tmp_path, "[grid]\ntether.length_m = ['x']\n[stages.design]\n")
    _main_error(capsys, ["sweep", str(tmp_path / "no.toml"), "--out", str(out)], "cannot read")
    run = cli("sweep", str(bad), "--out", str(out))  # the console entry point, as a user runs it
    assert run.code == 2 and "Traceback" not in run.stderr and run.stdout == ""
    assert run.stderr.strip().splitlines() == [
        f"tetherperch sweep: error: {bad}: grid.tether.length_m = 'x': expected a number"
    ]
    assert not out.exists()


# ---------------------------------------------------------------------------- one trial


def test_invalid_point_is_a_row_with_its_reason(tmp_path) -> None:
    spec = spec_of(tmp_path)
    trial = make_trials(spec, tmp_path)[4]  # d = 0.15 m, L = 1.2 m: Eq. 2 asks 2.83 m
    assert dict(trial.values) == {"branch.diameter_m": 0.15, "tether.length_m": 1.2}
    row = run_trial(trial)
    assert row["status"] == "invalid"
    assert "tether.length_m = 1.2" in row["reason"] and "Eq. 2" in row["reason"]
    assert "design_wraps" not in row and row["branch.diameter_m"] == 0.15


def test_ok_trial_has_every_stage_and_the_headline(tmp_path) -> None:
    spec = spec_of(tmp_path)
    row = run_trial(make_trials(spec, tmp_path)[2])  # d = 0.04 m, L = 1.6 m, seed 0
    assert row["status"] == "ok" and row["reason"] == ""
    assert row["design_feasible"] is True and row["design_wraps"] == 3
    assert row["energy_hover_power_kit_w"] > row["energy_hover_power_w"] > 0
    assert row["energy_approach_j"] > 0 and row["energy_approach_s"] > 0
    p = row["flip_baseline_success_rate"]
    assert row["success_rate"] == p and row["success_source"] == "design+flip"
    e = row["energy_approach_j"] + row["flip_baseline_mean_energy_j"]
    assert row["attempt_energy_j"] == pytest.approx(e)
    if p > 0:
        assert row["energy_per_perch_j"] == pytest.approx(e / p)


def test_headline_definitions() -> None:
    got = {"design_feasible": True, "flip_baseline_success_rate": 0.5}
    got |= {"energy_approach_j": 900.0, "flip_baseline_mean_energy_j": 100.0}
    h = headline(got, "baseline")
    assert (h["success_rate"], h["attempt_energy_j"], h["energy_per_perch_j"]) == (0.5, 1e3, 2e3)
    h = headline({**got, "design_feasible": False}, "baseline")
    assert h["success_rate"] == 0.0 and math.isinf(h["energy_per_perch_j"])
    h = headline({**got, "twin_success_rate": 0.25}, "baseline")  # the twin wins
    assert h["success_source"] == "twin" and h["energy_per_perch_j"] == 4e3
    h = headline({"design_feasible": False}, "baseline")  # flip skipped
    assert h["success_rate"] == 0.0 and h["success_source"] == "design"
    assert math.isnan(h["energy_per_perch_j"])


def test_stage_that_raises_keeps_the_earlier_stages(tmp_path, monkeypatch) -> None:
    def broken(sc, trial, got):
        raise RuntimeError("battery model\nexploded")

    monkeypatch.setitem(trials_mod.STAGES, "energy", broken)
    row = run_trial(make_trials(spec_of(tmp_path), tmp_path)[0])
    assert row["status"] == "error"
    assert row["reason"] == "energy: RuntimeError: battery model exploded"
    assert "design_wraps" in row and "flip_baseline_success_rate" not in row


def test_a_train_stage_that_kept_no_model_flies_no_policy(tmp_path, monkeypatch) -> None:
    """Issue 19: a trained run in which every model struck keeps none, and the trial's
    policy columns are empty, never the shipped policy's numbers in their place."""
    from tetherperch.learn import train as train_mod
    from tetherperch.learn.callbacks import EvalRecord

    struck = EvalRecord.of(5000, 1.0, _struck_evaluation(), -1000.0, 64).to_dict()

    def no_model(sc, out, **kw):
        return train_mod.TrainResult(
            out, 5000, 5000, 0, 1.0, 0.1, 0.5, 0.2, False, None, [struck], [], {"return": 1.0}
        )

    monkeypatch.setattr(train_mod, "train", no_model)
    text = SMALL.replace("episodes = 2", 'episodes = 2\ncontrollers = ["baseline", "policy"]')
    row = run_trial(make_trials(spec_of(tmp_path, text + "[stages.train]\n"), tmp_path)[2])
    assert row["status"] == "ok" and row["train_kept_policy"] is False
    assert math.isnan(row["train_best_return_ratio"])
    assert math.isnan(row["flip_policy_success_rate"])
    assert math.isnan(row["flip_policy_failures_propeller_tether"])
    assert row["flip_baseline_success_rate"] >= 0.0  # the baseline still flew


def _struck_evaluation():
    from tetherperch.learn.callbacks import Evaluation

    return Evaluation(2.0, 1.0, 1.0, 0.1, 1.0, 80.0, 1.1, 1, 2.0, 1.0, 0)


def test_infeasible_design_skips_the_flip(tmp_path) -> None:
    # One wrap at mu = 0.05: e^(0.05 2 pi) = 1.37, so the 0.15 kg weight holds 0.2 kg, not 1.2.
    text = SMALL.replace("flip.t_max_s = 2.0", "flip.t_max_s = 2.0\ntether.wraps = 1")
    text = text.replace("[grid]", "[grid]\ntether.friction_coefficient = [0.05, 0.3]")
    trials = make_trials(spec_of(tmp_path, text), tmp_path)
    row = run_trial(trials[4])  # mu 0.05, d 0.04, L 1.6
    assert row["status"] == "ok" and row["design_holds"] is False
    assert "flip skipped" in row["reason"] and "flip_baseline_success_rate" not in row
    assert row["success_rate"] == 0.0 and row["success_source"] == "design"


# ---------------------------------------------------------------------------- local backend


def flaky_trial(trial):
    """Trial 1 raises, trial 2 kills its worker process; the others run as usual."""
    if trial.index == 1:
        raise ValueError("bad luck in trial 1")
    if trial.index == 2:
        os._exit(3)
    return run_trial(trial)


def _rows(path: Path) -> dict[int, dict]:
    return {r["trial"]: r for r in read_table(path)[1]}


def test_invalid_point_raising_and_crashing_trials_are_recorded(tmp_path) -> None:
    spec = spec_of(tmp_path)
    res = run_sweep(spec, tmp_path / "out", jobs=2, figures=False, fn=flaky_trial)
    rows = _rows(res.table)
    assert sorted(rows) == list(range(8)) and res.ran == 8
    assert rows[1]["status"] == "error" and rows[1]["reason"] == "ValueError: bad luck in trial 1"
    assert rows[2]["status"] == "error" and "exit code 3" in rows[2]["reason"]
    assert rows[2]["tether.length_m"] == 1.6  # the varied values stay in the row
    assert [rows[i]["status"] for i in (4, 5, 6, 7)] == ["invalid"] * 4
    assert rows[0]["status"] == rows[3]["status"] == "ok"
    assert res.status == {"ok": 2, "error": 2, "invalid": 4}
    header = read_table(res.table)[0]
    assert header[:7] == ["trial", "point", "seed", "status", "reason", *spec.keys]
    assert header[-3:] == ["wall_s", "host", "extra"]
    assert rows[0]["host"] and rows[0]["wall_s"] > 0


def test_out_with_a_table_needs_resume(tmp_path) -> None:
    spec = spec_of(tmp_path, SMALL.replace("seeds = [0, 1]", "seeds = [0]"))
    out = tmp_path / "out"
    run_sweep(spec, out, jobs=1, figures=False, fn=flaky_trial)
    before = (out / "results.csv").read_bytes()
    with pytest.raises(UserError, match="--resume"):
        run_sweep(spec, out, jobs=1, figures=False)
    other = spec_of(tmp_path, SMALL)  # another sweep (two seeds): refused on resume
    with pytest.raises(UserError, match="expected the same sweep file"):
        run_sweep(other, out, jobs=1, figures=False, resume=True)
    assert (out / "results.csv").read_bytes() == before


RESUME = """
[sweep]
name = "resume"
seeds = [0, 1]
[base.set]
flip.t_max_s = 2.0
[grid]
branch.diameter_m = [0.04, 0.05]
tether.length_m = [1.2, 1.6]
[stages.design]
[stages.energy]
[stages.flip]
episodes = 2
"""


def _data_lines(path: Path) -> int:
    if not path.exists():
        return 0
    return max(0, path.read_text().count("\n") - 1)


def test_killed_sweep_resumes_without_rerunning(tmp_path) -> None:
    sweep, out = write(tmp_path, RESUME), tmp_path / "out"
    table = out / "results.csv"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "tetherperch.cli", "sweep", str(sweep), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--jobs", "1", "--no-progress", "--json"],
        env=env,
        start_new_session=True,  # its own process group: the forkserver and workers die too
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while _data_lines(table) < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    _, before = read_table(table)
    assert 3 <= len(before) < 8, "the sweep must be killed part-way"
    run = subprocess.run(
        [*cmd, "--resume", "--no-progress", "--json", "--jobs", "2"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["skipped"] == len(before) and summary["ran"] == 8 - len(before)
    rows = _rows(table)
    assert sorted(rows) == list(range(8))  # each trial once, in trial order
    assert [r["trial"] for r in read_table(table)[1]] == list(range(8))
    for r in before:  # finished trials kept as they were (a rerun has another wall time)
        # nan (a mean over no disarmed episode) is not equal to itself: compare as written
        assert json.dumps(rows[r["trial"]], sort_keys=True) == json.dumps(r, sort_keys=True)
    assert all(r["status"] == "ok" for r in rows.values())
    assert {Path(p).name for p in summary["figures"]} == {
        "sweep_heatmaps.png",
        "sweep_pareto.png",
    }
    assert all(Path(p).stat().st_size > 10_000 for p in summary["figures"])


def _descendants(pid: int) -> set[int]:
    """The live processes below ``pid`` (Linux /proc): the fork server and its workers."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited


SLOW = """
[sweep]
name = "slow"
[grid]
tether.length_m = [1.5, 1.6]
[stages.design]
[stages.flip]
episodes = 20000
"""


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_sigterm_stops_the_sweeps_workers_too(tmp_path) -> None:
    """`kill` of the driver (SIGTERM) is handled as Ctrl-C: its trial workers stop with it,
    and no orphan goes on writing into the sweep's folder."""
    sweep, out = write(tmp_path, SLOW), tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tetherperch.cli", "sweep", str(sweep), "--out", str(out),
         "--jobs", "2", "--no-progress"],
        env={**os.environ, "MPLBACKEND": "Agg"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        deadline, below = time.monotonic() + 120, set()
        while len(below) < 3 and proc.poll() is None and time.monotonic() < deadline:
            below = _descendants(proc.pid)  # the fork server and two trial workers
            time.sleep(0.1)
        assert len(below) >= 3, "the sweep must be running its trials"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "interrupted" in err.decode(), err.decode()[-2000:]
    deadline = time.monotonic() + 30
    while any(_alive(p) for p in below) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in below if _alive(p)], "a worker outlived the sweep"


def test_core_commands_do_not_import_ray(tmp_path) -> None:
    sweep = write(tmp_path, "[grid]\ntether.length_m = [1.5]\n[stages.design]\n")
    code = (
        "import sys, contextlib, io\n"
        "from tetherperch.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['design', '--json']) == 0\n"
        "    assert main(['energy', '--json']) == 0\n"
        f"    assert main(['sweep', {str(sweep)!r}, '--out', {str(tmp_path / 'o')!r},"
        " '--no-progress', '--no-figures', '--json']) == 0\n"
        "assert 'tetherperch.commands.sweep' in sys.modules\n"
        "print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"
    _, rows = read_table(tmp_path / "o" / "results.csv")
    assert rows[0]["status"] == "ok" and rows[0]["design_wraps"] == 3


# ---------------------------------------------------------------------------- figures


def test_pareto_mask() -> None:
    s = np.array([1.0, 0.9, 0.5, 1.0, 0.5])
    e = np.array([1200.0, 1000.0, 3000.0, 1500.0, 900.0])
    assert pareto_mask(s, e).tolist() == [True, True, False, False, True]


def test_axis_cells_bins_past_max_cells() -> None:
    labels, idx = axis_cells(np.array([0.3, 0.1, 0.2, 0.1]))
    assert labels.tolist() == [0.1, 0.2, 0.3] and idx.tolist() == [2, 0, 1, 0]
    values = np.linspace(0.0, 1.0, 50)
    labels, idx = axis_cells(values)
    assert labels.size == MAX_CELLS and idx.min() == 0 and idx.max() == MAX_CELLS - 1
    assert np.all(np.diff(idx) >= 0)


def _table() -> list[dict]:
    rows = []
    for i, (d, length, s, e) in enumerate(
        [(0.04, 1.0, 1.0, 1000.0), (0.04, 2.0, 0.5, 3000.0), (0.1, 1.0, None, None)]
    ):
        for seed in (0, 1):
            rows.append(
                {
                    "trial": 2 * i + seed,
                    "point": i,
                    "seed": seed,
                    "status": "ok" if s is not None else "invalid",
                    "branch.diameter_m": d,
                    "tether.length_m": length,
                    "tether.wraps": 3,
                    "success_rate": s,
                    "energy_per_perch_j": e if seed == 0 else (math.inf if s == 0.5 else e),
                }
            )
    return rows


def test_cell_means_and_most_varied() -> None:
    rows = _table()
    keys = ("tether.wraps", "branch.diameter_m", "tether.length_m")
    assert most_varied(rows, keys) == ["branch.diameter_m", "tether.length_m"]
    xs, ys, mean, ok = cell_means(rows, "branch.diameter_m", "tether.length_m", "success_rate")
    assert xs.tolist() == [0.04, 0.1] and ys.tolist() == [1.0, 2.0]
    assert mean[0, 0] == 1.0 and mean[1, 0] == 0.5 and math.isnan(mean[0, 1])
    assert ok.tolist() == [[2, 0], [2, 0]]  # the invalid point has no ok trial
    _, _, energy, _ = cell_means(rows, "branch.diameter_m", "tether.length_m", "energy_per_perch_j")
    assert energy[1, 0] == 3000.0  # finite values averaged, the seed without a perch left out


def test_plot_all_writes_the_figures(tmp_path) -> None:
    spec = parse_spec(
        {"grid": {"branch": {"diameter_m": [0.04, 0.1]}}, "stages": {"design": {}}}, "x.toml"
    )
    rows = _table()
    for r in rows:
        r["train_wall_s"] = 60.0 * (1 + r["point"]) if r["status"] == "ok" else None
    paths = plot_all(rows, spec, tmp_path)
    assert [p.name for p in paths] == [
        "sweep_heatmaps.png",
        "sweep_train_time.png",
        "sweep_pareto.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_table_cells_round_trip(tmp_path) -> None:
    from tetherperch.sweep.results import TableWriter

    path = tmp_path / "t.csv"
    cols = ["trial", "status", "reason", "a", "b", "c", "d", "extra"]
    w = TableWriter(path, cols, new=True)
    w.write({"trial": 0, "status": "ok", "reason": "x,\ny", "a": 0.1 + 0.2, "b": math.inf})
    w.write({"trial": 1, "status": "ok", "c": True, "d": np.float64(2.5), "new_metric": 7})
    w.close()
    with open(path, newline="") as fh:
        assert len(list(csv.reader(fh))) == 3
    _, rows = read_table(path)
    assert rows[0]["a"] == 0.30000000000000004 and math.isinf(rows[0]["b"])
    assert rows[0]["reason"] == "x, y" and rows[0]["c"] is None
    assert rows[1]["c"] is True and rows[1]["d"] == 2.5
    assert json.loads(rows[1]["extra"]) == {"new_metric": 7}


# ---------------------------------------------------------------------------- issue 18


def test_cli_refuses_a_sweep_above_max_trials(capsys, tmp_path) -> None:
    # 1000 x 1000 grid points: 10^6 trials, refused before any work with the count named
    grid = "[grid]\ntether.length_m = {min = 1.4, max = 2.0, num = 1000}\n"
    grid += "branch.radius_m = {min = 0.02, max = 0.03, num = 1000}\n[stages.design]\n"
    out = tmp_path / "out"
    args = ["sweep", str(write(tmp_path, grid)), "--out", str(out), "--no-progress"]
    _main_error(capsys, args, "1000000 trials (points x seeds): expected at most --max-trials")
    _main_error(capsys, [*args, "--max-trials", "0"], "--max-trials = 0")
    assert not out.exists()


DESIGN_ONLY = """
[sweep]
name = "rows"
seeds = [0, 1]
[grid]
tether.length_m = [1.5, 1.6]
[stages.design]
"""


@pytest.fixture
def finished(tmp_path):
    """A finished design-only sweep (4 trials, under a second) and its table's lines."""
    spec = spec_of(tmp_path, DESIGN_ONLY)
    out = tmp_path / "out"
    run_sweep(spec, out, jobs=1, figures=False)
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    return spec, out, lines


def _edit_cell(line: str, header: str, column: str, value: str) -> str:
    cells = next(csv.reader([line]))
    cells[next(csv.reader([header])).index(column)] = value
    return ",".join(cells) + "\n"


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda h, rows: [_edit_cell(rows[0], h, "trial", "abc"), *rows[1:]], "trial = 'abc'"),
        (lambda h, rows: [*rows, rows[1]], "trial 1 again (first on line 3)"),
        (lambda h, rows: [*rows, _edit_cell(rows[0], h, "trial", "99")], "trial = 99"),
        (lambda h, rows: [_edit_cell(rows[0], h, "seed", "7"), *rows[1:]], "seed = 7"),
        (
            lambda h, rows: [_edit_cell(rows[0], h, "tether.length_m", "2.5"), *rows[1:]],
            "tether.length_m = 2.5",
        ),
        (lambda h, rows: [_edit_cell(rows[0], h, "wall_s", "fast"), *rows[1:]], "wall_s = 'fast'"),
        (lambda h, rows: [_edit_cell(rows[0], h, "status", "meh"), *rows[1:]], "status = 'meh'"),
    ],
    ids=[
        "unparseable-trial",
        "duplicate",
        "unknown-id",
        "foreign-seed",
        "foreign-value",
        "unparseable-cell",
        "unknown-status",
    ],
)
def test_resume_refuses_a_table_it_cannot_trust(finished, edit, needle) -> None:
    spec, out, lines = finished
    table = out / "results.csv"
    table.write_text("".join([lines[0], *edit(lines[0], lines[1:])]))
    before = table.read_bytes()
    with pytest.raises(UserError) as err:
        run_sweep(spec, out, jobs=1, figures=False, resume=True)
    msg = str(err.value)
    assert msg.startswith("--resume: ") and needle in msg and "\n" not in msg
    assert table.read_bytes() == before  # nothing rewritten


@pytest.mark.parametrize("name", ["results.csv", "sweep.json"])
def test_resume_never_reads_a_file_larger_than_the_sweep_writes(finished, name) -> None:
    """A sparse 20 GB table or manifest in the --out folder is refused by its size, unread."""
    spec, out, _ = finished
    with open(out / name, "r+b") as fh:
        fh.truncate(20 << 30)
    with pytest.raises(UserError) as err:
        run_sweep(spec, out, jobs=1, figures=False, resume=True)
    msg = str(err.value)
    assert msg.startswith("--resume") and name in msg and "bytes" in msg and "\n" not in msg


def test_resume_names_a_manifest_that_is_a_folder(finished) -> None:
    spec, out, _ = finished
    (out / "sweep.json").unlink()
    (out / "sweep.json").mkdir()
    with pytest.raises(UserError, match="holds no sweep"):
        run_sweep(spec, out, jobs=1, figures=False, resume=True)


def test_resume_of_a_sound_table_runs_only_the_missing_trials(finished) -> None:
    spec, out, lines = finished
    (out / "results.csv").write_text("".join(lines[:3]))  # trials 0 and 1 kept
    res = run_sweep(spec, out, jobs=1, figures=False, resume=True)
    assert (res.skipped, res.ran, res.trials) == (2, 2, 4)
    _, rows = read_table(out / "results.csv")
    assert [r["trial"] for r in rows] == [0, 1, 2, 3]


def test_a_flag_is_swept_as_true_false_or_0_1() -> None:
    """A grid over a flag takes true / false (the Scenario's form) or 0 / 1 alike."""
    from tetherperch.sweep.spec import parse_spec

    def grid(values):
        return parse_spec({"grid": {"learn.randomize": values}, "stages": {"design": {}}}, "x.toml")

    assert grid([False, True]).grid == grid([0, 1]).grid == (("learn.randomize", (0, 1)),)
    with pytest.raises(UserError, match=r"grid\.learn\.randomize"):
        grid(["yes"])  # not a flag's value at all (2 is a point the trial records as invalid)


def _thread_counts(trial):
    """A trial that reports its worker's thread settings (numba's as the kernel sees it)."""
    import numba

    return {"trial": trial.index, "numba_threads": numba.get_num_threads()}


def test_local_workers_run_one_thread_each(tmp_path) -> None:
    """Trials are the parallelism: no numba (or BLAS) threads on top of the --jobs processes,
    which would oversubscribe the cores (the flip kernel spreads 1024+ envs over numba's)."""
    from tetherperch.sweep.backends import run_local

    rows: list[dict] = []
    run_local(make_trials(spec_of(tmp_path), tmp_path)[:2], 2, rows.append, fn=_thread_counts)
    assert sorted(r["numba_threads"] for r in rows) == [1, 1]
