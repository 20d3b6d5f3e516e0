"""``tetherperch flip`` as a subprocess: exit codes, JSON keys, files, bad input."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

KEYS = (
    "success_rate",
    "mean_return",
    "mean_time_to_disarm_s",
    "mean_energy_j",
    "max_peak_tension_n",
    "failures",
)
SCRIPT = Path(sys.executable).parent / "tetherperch"


def test_console_script_json(tmp_path) -> None:
    assert SCRIPT.exists(), "the tetherperch console script is installed by make test"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [
            str(SCRIPT),
            "flip",
            "--controller",
            "baseline",
            "--episodes",
            "30",
            "--seed",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    import json

    d = json.loads(proc.stdout)
    for key in KEYS:
        assert key in d
    assert d["success_rate"] >= 0.95 and d["episodes"] == 30
    assert set(d["failures"]) == {
        "capstan_slip",
        "branch_collision",
        "propeller_tether",
        "body_tether",
    }
    assert all(isinstance(v, int) for v in d["failures"].values())
    assert 0 < d["mean_time_to_disarm_s"] < 10 and d["mean_energy_j"] > 0


def test_out_writes_figure_and_csv(cli, tmp_path) -> None:
    run = cli("flip", "--episodes", "5", "--out", str(tmp_path / "o"))
    assert run.code == 0, run.stderr
    assert "success rate" in run.stdout
    png, table = tmp_path / "o" / "flip_trajectory.png", tmp_path / "o" / "flip_trajectory.csv"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.reader(table.open()))
    assert rows[0][:3] == ["time_s", "y_m", "z_m"] and len(rows) == 502


def test_set_changes_the_outcome(cli) -> None:
    d = cli(
        "flip",
        "--episodes",
        "8",
        "--json",
        "--set",
        "tether.wraps=1",
        "--set",
        "tether.friction_coefficient=0.05",
    ).json()
    assert d["success_rate"] == 0.0 and d["failures"]["capstan_slip"] == 8


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--episodes", "0"], "--episodes = 0"),
        (["--episodes", "-5"], "--episodes = -5"),
        (["--controller", "nope"], "--controller 'nope'"),
        (["--seed", "-1"], "--seed = -1"),
        (["--twin", "-1"], "--twin = -1"),
        (["--twin", "1", "--jobs", "0"], "--jobs = 0"),
        (["--set", "flip.start_distance_fraction=0.95"], "flip.start_distance_fraction"),
    ],
)
def test_bad_input_is_one_line_exit_2(cli, tmp_path, args, needle) -> None:
    out = tmp_path / "o"
    run = cli("flip", *args, "--json", "--out", str(out))
    assert run.code == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in run.stderr
    assert run.stdout == "" and not out.exists()


def test_episodes_not_a_number_is_a_usage_error(cli) -> None:
    run = cli("flip", "--episodes", "many")
    assert run.code == 2 and "Traceback" not in run.stderr


def test_twin_runs_are_reported_per_controller(cli) -> None:
    """--twin: the flip, disarm and hang in MuJoCo (twin/perch.py), counted by outcome.
    N = 20 keeps it fast: its coarse chain winds too little and slips (docs/twin.md); the
    paper preset's perch is tested in test_twin_perch.py."""
    pytest.importorskip("mujoco")
    args = ("flip", "--episodes", "4", "--twin", "2", "--jobs", "2", "--json")
    d = cli(*args, "--set", "twin.segments=20").json()
    twin = d["twin"]
    assert twin["runs"] == 2 and sum(twin["outcomes"].values()) == 2
    assert twin["outcomes"]["slip"] == 2 and twin["success_rate"] == 0.0
    assert twin["mean_disarm_time_s"] is None  # none disarmed: null in JSON, not a number
    assert twin["real_time_factor"] > 0.0
