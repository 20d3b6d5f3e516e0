"""The reproduce report as a library function, without the CLI (issue 21)."""

from __future__ import annotations

import json

from conftest import REPORT_CLAIMS
from tetherperch.report.paper_report import (
    REPORT_JSON,
    REPORT_MD,
    check_report_inputs,
    stage_results,
    write_report,
    write_stage_outputs,
)
from tetherperch.report.reproduce import NOT_RUN, Report

EPISODES = 5
# What write_report draws with no twin missions (Fig. 8 and 9 need one), and the flip's CSVs.
FILES = {
    "design_reachable_region.png",
    "design_wrap_time_fig5.png",
    "energy_operating_time.png",
    "fig3_geometry.png",
    "fig4_reward_weights.png",
    "fig6_reward_vs_baseline.png",
    "flip_fig7_baseline_vs_policy.png",
    "flip_trajectory_baseline.csv",
    "flip_trajectory_baseline.png",
    "flip_trajectory_policy.csv",
    "flip_trajectory_policy.png",
    REPORT_JSON,
    REPORT_MD,
}


def test_write_report_computes_every_stage_and_writes_the_report(paper, tmp_path) -> None:
    steps: list[str] = []
    report = write_report(paper, tmp_path, episodes=EPISODES, missions=0, step=steps.append)
    assert isinstance(report, Report)
    assert {p.name for p in tmp_path.iterdir()} == FILES
    assert report.command == f"tetherperch reproduce --episodes {EPISODES} --seed 0 --missions 0"
    assert report.missions.skipped == "--missions 0" and report.missions.seeds == ()
    assert tuple(c.key for c in report.claims) == REPORT_CLAIMS
    assert {c.key: c.status for c in report.claims}["perched"] == NOT_RUN
    figures = {f.figure: f.file for f in report.figures}
    assert figures["Fig. 8"] is None and figures["Fig. 9"] is None
    assert figures["Fig. 7"] == "flip_fig7_baseline_vs_policy.png"
    written = json.loads((tmp_path / REPORT_JSON).read_text())
    assert written["claims"][0]["key"] == "contact_angle" and written["command"] == report.command
    assert (tmp_path / REPORT_MD).read_text() == report.markdown()
    assert steps[0].startswith("design") and steps[-1].startswith("Fig. 8 and 9")


def test_write_report_takes_the_stages_the_caller_has(paper, tmp_path) -> None:
    """As the command runs it: check, compute before writing, write the stages' outputs, and
    the report reuses them (same numbers, same files)."""
    skip = check_report_inputs(paper, EPISODES, 3, 0)
    stages = stage_results(paper, EPISODES, 3)
    assert not any(tmp_path.iterdir())  # computed, nothing written
    stages = write_stage_outputs(paper, tmp_path, stages, 3)
    report = write_report(
        paper,
        tmp_path,
        episodes=EPISODES,
        seed=3,
        missions=0,
        skip_twin=skip,
        made_by="a caller",
        design=stages.design,
        energy=stages.energy,
        flip=stages.flip,
    )
    assert {p.name for p in tmp_path.iterdir()} == FILES
    assert report.command == "a caller"
    angle = next(c for c in report.claims if c.key == "contact_angle")
    assert angle.values["contact_angle_rad"] == stages.design.contact_angle_rad
    ratio = next(c for c in report.claims if c.key == "reward_ratio")
    assert f"--episodes {EPISODES} --seed 3" in ratio.command
