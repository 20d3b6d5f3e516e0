"""Angles on the axes of the plan, mission and flown-log figures: degrees, the unit in every
label (report/style.py's ANGLE_UNIT)."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.mission import plan_flight
from tetherperch.report import log_figures, mission_figures, plan_figures
from tetherperch.report.style import ANGLE_UNIT

PX4_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "px4" / "sample_log_small.ulg"
#: Words that make an axis show an angle.
ANGLE_WORDS = re.compile(r"roll|pitch|yaw|angle|tilt|attitude|θ|theta", re.IGNORECASE)
UNIT = re.compile(r"\[([^\]]+)\]")


@pytest.fixture()
def caught(monkeypatch) -> list:
    """Every Figure the three figure modules save, in order."""
    figs: list = []
    for mod in (plan_figures, mission_figures, log_figures):
        real = mod.save_figure

        def keep(fig, path, _real=real, **kw):
            figs.append(fig)
            return _real(fig, path, **kw)

        monkeypatch.setattr(mod, "save_figure", keep)
    return figs


def mission_run() -> SimpleNamespace:
    """A short made-up twin mission: every phase, a half turn of roll in the flip."""
    t = np.linspace(0.0, 5.0, 251)
    phase = np.minimum((t // 1.0).astype(int), 4)
    roll = np.where(phase == 3, np.pi * (t - 3.0), np.where(phase == 4, np.pi, 0.0))
    pos = np.stack([np.zeros_like(t), -1.0 + 0.2 * t, 1.0 - 0.4 * t], axis=1)
    series = SimpleNamespace(
        t_s=t,
        phase=phase,
        roll_rad=roll,
        pitch_rad=0.05 * np.sin(t),
        thrust_n=np.full_like(t, 8.0),
        pos_m=pos,
        setpoint_m=pos + 0.01,
        weight_pos_m=pos - [0.0, 0.0, 0.8],
    )
    return SimpleNamespace(
        series=series,
        swing="figure8",
        seed=0,
        outcome="perched",
        wraps=3.0,
        wound_turns=3.0,
        contact_time_s=1.2,
    )


@pytest.fixture(scope="module")
def plan():
    """The paper preset's flight plan, baseline flip."""
    return plan_flight(load_scenario(), "baseline")


def _axis_labels(fig) -> list[str]:
    return [lbl for ax in fig.axes for lbl in (ax.get_xlabel(), ax.get_ylabel()) if lbl]


def test_every_angle_axis_says_degrees(caught, plan, tmp_path) -> None:
    from tetherperch.report.ulog import read_ulog

    sc = load_scenario()
    plan_figures.plot_plan(plan, tmp_path / "plan.png")
    run = mission_run()
    mission_figures.plot_mission_path(run, tmp_path / "fig8.png", sc.branch.radius_m)
    mission_figures.plot_mission_attitude(run, tmp_path / "fig9.png", sc.drone.max_thrust_n)
    log_figures.plot_attitude_thrust(read_ulog(PX4_LOG), tmp_path / "log9.png")
    assert len(caught) == 4
    angle_labels = [
        lbl for fig in caught for lbl in _axis_labels(fig) if ANGLE_WORDS.search(lbl.split("[")[0])
    ]
    assert len(angle_labels) == 3  # plan, mission Fig. 9, flown Fig. 9
    for lbl in angle_labels:
        assert UNIT.findall(lbl) == [ANGLE_UNIT] == ["deg"], lbl
    every = [lbl for fig in caught for lbl in _axis_labels(fig)]
    assert not any("rad" in u for lbl in every for u in UNIT.findall(lbl)), every


def test_the_plotted_angles_are_degrees(caught, plan, tmp_path) -> None:
    sc = load_scenario()
    plan_figures.plot_plan(plan, tmp_path / "plan.png")
    run = mission_run()
    mission_figures.plot_mission_attitude(run, tmp_path / "fig9.png", sc.drone.max_thrust_n)
    plan_fig, mission_fig = caught
    lines = {ln.get_label(): ln for ln in plan_fig.axes[1].get_lines()}
    for k, name in enumerate(("roll", "pitch", "yaw")):
        np.testing.assert_allclose(lines[name].get_ydata(), np.degrees(plan.euler_rad[:, k]))
    assert max(lines["roll"].get_ydata()) > 150.0  # upside down: about 180, not 3.14
    roll = next(ln for ln in mission_fig.axes[0].get_lines() if ln.get_label() == "roll")
    np.testing.assert_allclose(roll.get_ydata(), np.degrees(run.series.roll_rad))
