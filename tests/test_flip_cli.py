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
    """--twin: whole missions in MuJoCo, their flips again in the MDP from the twin's flip
    starts (twin/agreement.py); the baseline perches in both and disarms alike."""
    pytest.importorskip("mujoco")
    # one mission: the policy's agreement seed by seed is test_twin_chain's
    args = ("flip", "--episodes", "4", "--twin", "1", "--json")
    d = cli(*args, timeout=600).json()
    twin = d["twin"]
    assert twin["runs"] == 1 and twin["flips"] == 1 and twin["outcomes"] == {"perched": 1}
    assert twin["success_rate"] == 1.0 and twin["mean_disarm_time_s"] > 0.5
    a = twin["agreement"]
    assert a["agreement"] == 1.0 and a["disagreeing_seeds"] == []
    assert a["disarm_ratio"] == pytest.approx(1.0, abs=0.1)
    assert a["classes"] == {"perched": {"perched": 1}}
