"""``--format png|pdf|svg`` on every command that writes figures (cli.py's FIGURE_COMMANDS):
the figures carry the chosen suffix and parse as that format, no PNG is left beside them,
and a bad format is one line, exit code 2, nothing written."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from test_learn_train import TINY
from tetherperch.cli import COMMANDS, FIGURE_COMMANDS
from tetherperch.io import FIGURE_FORMATS, save_figure

PX4_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "px4" / "sample_log_small.ulg"
SWEEP = """
[sweep]
name = "format"
[grid]
branch.diameter_m = [0.06, 0.08]
tether.length_m = [1.4, 1.6]
[stages.design]
"""
# the tiny training of test_learn_train, no confirmation or strike check: seconds
TINY_TRAINING = [
    *TINY,
    "learn.confirm_episodes=0",
    "learn.strike_check_episodes=0",
]
FIGURE_SUFFIXES = {f".{f}" for f in FIGURE_FORMATS}


def _figures(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.suffix in FIGURE_SUFFIXES)


def assert_figures_are(folder: Path, fmt: str, at_least: int) -> list[Path]:
    """Every figure under ``folder`` is a well-formed ``fmt`` file; none of another format."""
    figs = _figures(folder)
    assert {p.suffix for p in figs} == {f".{fmt}"}, figs
    assert len(figs) >= at_least, figs
    for p in figs:
        if fmt == "svg":
            root = ET.parse(p).getroot()  # well-formed XML
            assert root.tag == "{http://www.w3.org/2000/svg}svg", (p, root.tag)
        elif fmt == "pdf":
            data = p.read_bytes()
            assert data.startswith(b"%PDF-") and b"%%EOF" in data[-1024:], p
        else:
            assert p.read_bytes().startswith(b"\x89PNG\r\n\x1a\n"), p
    assert not list(folder.rglob(".*.tmp*")), "a temporary file was left behind"
    return figs


def _sweep_file(tmp_path: Path) -> Path:
    p = tmp_path / "format.toml"
    p.write_text(SWEEP)
    return p


#: command -> (arguments before --out, figures it writes at least)
FAST = {
    "design": ([], 2),
    "energy": ([], 1),
    "flip": (["--episodes", "4"], 1),
    "plan": ([], 1),
    "compare-log": ([str(PX4_LOG)], 2),
}


@pytest.mark.parametrize(
    ("command", "fmt"),
    [(c, "svg") for c in sorted(FAST)] + [("energy", "pdf"), ("compare-log", "pdf")],
)
def test_fast_commands_write_the_chosen_format(cli, tmp_path, command, fmt) -> None:
    args, n = FAST[command]
    out = tmp_path / "o"
    run = cli(command, *args, "--out", str(out), "--format", fmt)
    assert run.code == 0, run.stderr
    figs = assert_figures_are(out, fmt, n)
    assert ".png" not in run.stdout  # the paths it prints are the files it wrote
    for p in figs if command in ("design", "energy", "compare-log") else []:
        assert str(p) in run.stdout


def test_sweep_writes_the_chosen_format(cli, tmp_path) -> None:
    out = tmp_path / "o"
    sweep = str(_sweep_file(tmp_path))
    run = cli("sweep", sweep, "--out", str(out), "--format", "svg", "--jobs", "1", "--json")
    assert run.code == 0, run.stderr
    figs = assert_figures_are(out, "svg", 1)
    assert [Path(p) for p in run.json()["figures"]] == figs  # the JSON names what is there


def test_plan_json_names_the_figure_it_wrote(cli, tmp_path) -> None:
    run = cli("plan", "--out", str(tmp_path / "p"), "--format", "pdf", "--json")
    assert run.code == 0, run.stderr
    assert run.json()["paths"]["figure"] == str(tmp_path / "p" / "plan.pdf")
    assert_figures_are(tmp_path / "p", "pdf", 1)


def _mission_run():
    """A made-up twin mission of three recorded frames, enough to draw Fig. 8, 9 and the GIF."""
    import mujoco

    from tetherperch.config import load_scenario
    from tetherperch.twin.model import build_model

    tm = build_model(load_scenario(), drone_pos_m=(0.0, -1.0, 0.5))
    data = mujoco.MjData(tm.model)
    mujoco.mj_forward(tm.model, data)
    rope = np.vstack([data.xpos[tm.segment_bodies], data.xpos[[tm.weight_body]]])
    t = np.linspace(0.0, 1.0, 11)
    pos = np.tile([0.0, -1.0, 0.5], (t.size, 1))
    series = SimpleNamespace(
        t_s=t,
        phase=np.minimum((t * 5).astype(int), 4),
        pos_m=pos,
        setpoint_m=pos,
        weight_pos_m=pos - [0.0, 0.0, 0.8],
        roll_rad=np.zeros_like(t),
        pitch_rad=np.zeros_like(t),
        thrust_n=np.full_like(t, 8.0),
        frame_t_s=np.array([0.0, 0.5, 1.0]),
        frame_qpos=np.stack([tm.model.qpos0] * 3),
        rope_m=np.stack([rope] * 3),
    )
    return SimpleNamespace(
        series=series,
        swing="figure8",
        seed=0,
        outcome="perched",
        wraps=3.0,
        wound_turns=3.0,
        contact_time_s=0.5,
    )


def test_simulate_writes_its_figures_in_the_chosen_format(tmp_path) -> None:
    """simulate's writer (a whole mission takes a minute: the writer gets a made-up one);
    the animation stays a GIF."""
    pytest.importorskip("mujoco")
    from tetherperch.commands.simulate import write_mission_outputs
    from tetherperch.config import load_scenario

    paths = write_mission_outputs(tmp_path, load_scenario(), [{"seed": 0}], _mission_run(), "svg")
    figs = assert_figures_are(tmp_path, "svg", 2)
    assert {paths["fig8"], paths["fig9"]} == {str(p) for p in figs}
    assert Path(paths["animation"]).read_bytes().startswith(b"GIF89a")


@pytest.mark.slow
def test_train_writes_its_figures_in_the_chosen_format(cli, tmp_path) -> None:
    out = tmp_path / "run"
    sets = [x for kv in TINY_TRAINING for x in ("--set", kv)]
    steps = ["--timesteps", "800", "--no-progress"]
    run = cli("train", "--out", str(out), *steps, "--format", "svg", *sets)
    assert run.code == 0, run.stderr
    figs = assert_figures_are(out, "svg", 2)
    assert [p.name for p in figs] == ["fig4_reward_weights.svg", "fig6_reward_vs_baseline.svg"]


@pytest.mark.slow
@pytest.mark.parametrize(("command", "fmt"), [("reproduce", "pdf"), ("demo", "svg")])
def test_report_commands_write_and_link_the_chosen_format(cli, tmp_path, command, fmt) -> None:
    out = tmp_path / "o"
    run = cli(command, "--missions", "0", "--episodes", "4", "--out", str(out), "--format", fmt)
    assert run.code == 0, run.stderr
    figs = assert_figures_are(out, fmt, 9)
    report = json.loads((out / "report.json").read_text())
    linked = {f["file"] for f in report["figures"] if f["file"]}
    assert linked and all(name.endswith(f".{fmt}") for name in linked)
    assert linked <= {p.name for p in figs}  # report.md shows figures that are there
    assert f".{fmt})" in (out / "report.md").read_text()


#: The arguments a command needs besides --out and --format to get past its parser.
NEEDS = {"compare-log": [str(PX4_LOG)], "sweep": ["SWEEP.toml"]}


@pytest.mark.parametrize("command", sorted(FIGURE_COMMANDS))
@pytest.mark.parametrize("bad", ["jpg", "PNG", ""])
def test_a_bad_format_is_one_line_and_writes_nothing(cli, tmp_path, command, bad) -> None:
    out = tmp_path / "o"
    run = cli(command, *NEEDS.get(command, []), "--out", str(out), "--format", bad)
    assert run.code == 2
    assert run.stdout == "" and len(run.stderr.splitlines()) == 1, run.stderr
    assert "--format" in run.stderr and f"'{bad}'" in run.stderr
    assert "png" in run.stderr and "pdf" in run.stderr and "svg" in run.stderr
    assert "Traceback" not in run.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_every_figure_command_takes_format_and_the_others_do_not() -> None:
    from tetherperch.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in COMMANDS:
        options = {s for a in sub.choices[name]._actions for s in a.option_strings}
        assert ("--format" in options) == (name in FIGURE_COMMANDS), name
    assert set(COMMANDS) >= FIGURE_COMMANDS


def test_save_figure_refuses_a_format_it_does_not_write(tmp_path) -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().plot([0, 1])
    with pytest.raises(ValueError, match="'jpg'"):
        save_figure(fig, tmp_path / "f.jpg")
    assert list(tmp_path.iterdir()) == []
    # the same figure twice gives the same bytes (no creation date in the file)
    for fmt in FIGURE_FORMATS:
        a, b = save_figure(fig, tmp_path / f"a.{fmt}"), save_figure(fig, tmp_path / f"b.{fmt}")
        assert a.read_bytes() == b.read_bytes(), fmt
