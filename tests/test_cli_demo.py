"""`tetherperch demo`: the whole story on the paper preset, as `make demo` runs it."""

from __future__ import annotations

import json

import pytest


def test_demo_writes_every_stage(cli, tmp_path, write_audit) -> None:
    """The twin mission is left out here (--missions 0, 40-140 s; the suite flies whole
    missions in tests/test_twin_mission.py and tests/test_twin_replay.py), and the summary's
    mission lines are checked on stand-in rows below. No --out: the default folder in the
    working directory, as `make demo` leaves it."""
    out = tmp_path / "tetherperch-out"
    run = cli("demo", "--episodes", "20", "--missions", "0", cwd=tmp_path)
    assert run.code == 0, run.stderr
    write_audit.check(out)  # every file to a temporary name, then renamed (docs/security.md)
    assert str(out.resolve()) in run.stdout  # the path of its outputs
    # ends with the report's path
    assert run.stdout.splitlines()[-1] == f"report: {(out / 'report.md').resolve()}"
    assert "break-even" in run.stdout and "flip success, baseline / policy" in run.stdout
    assert "paper claims that agree" in run.stdout
    assert (
        "twin mission (inplane, baseline flip)" in run.stdout
        and "not run: --missions 0" in run.stdout
    )
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"design", "energy", "flip", "plan", "report"}
    for key, stage in summary.items():
        assert json.loads((out / f"{key}.json").read_text()) == stage
    assert summary["design"]["wraps_to_hold"] == 2
    # the kit's own 13.3 % (docs/assumptions.md): 1 - 1.133^-1.5
    assert summary["energy"]["flight_time_loss"] == pytest.approx(1 - (1 + 0.1596 / 1.2) ** -1.5)
    for name in ("baseline", "policy"):
        assert summary["flip"][name]["episodes"] == 20
        assert summary["flip"][name]["reward_weights"] == [0.2, 0.8]  # scored alike
    assert summary["plan"]["rows"] > 100 and summary["plan"]["controller"] == "policy"
    assert (out / "plan_ned.csv").exists() and (out / "plan_enu.csv").exists()
    # the report reuses the stages' results: its numbers are theirs
    claims = {c["key"]: c for c in summary["report"]["claims"]}
    assert claims["wrap_time"]["values"]["wrap_time_s"] == summary["design"]["wrap_time_s"]
    # §III-C's claims are checked at the paper's own 8 % (docs/assumptions.md), the energy
    # stage flies the kit's 13.3 %: the report's break-even is energy's at 0.08
    from tetherperch.config import load_scenario
    from tetherperch.kit.energy import energy_budget

    paper = energy_budget(load_scenario(), 0.08)
    assert claims["break_even"]["values"]["break_even_perch_share"] == pytest.approx(
        paper.break_even_perch_share, rel=1e-12
    )
    assert summary["energy"]["break_even_perch_share"] > paper.break_even_perch_share
    ratio = summary["flip"]["policy"]["mean_return"] / summary["flip"]["baseline"]["mean_return"]
    assert claims["reward_ratio"]["values"]["mean_return_ratio"] == ratio
    md = (out / "report.md").read_text()
    assert "made by `tetherperch demo --episodes 20" in md
    assert "Not run: --missions 0." in md
    for png in (
        "design_reachable_region.png",
        "design_wrap_time_fig5.png",
        "energy_operating_time.png",
        "flip_fig7_baseline_vs_policy.png",
        "plan.png",
        "fig3_geometry.png",
        "fig4_reward_weights.png",
        "fig6_reward_vs_baseline.png",
    ):
        assert (out / png).stat().st_size > 10_000, png


def test_demo_bad_episodes(cli, tmp_path) -> None:
    run = cli("demo", "--episodes", "0", "--out", str(tmp_path / "x"))
    assert run.code == 2 and "--episodes" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "x").exists()


def test_demo_bad_missions(cli, tmp_path) -> None:
    run = cli("demo", "--missions", "-2", "--out", str(tmp_path / "x"))
    assert run.code == 2 and run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert "--missions = -2" in run.stderr and "expected" in run.stderr
    assert not (tmp_path / "x").exists()


def test_demo_flies_one_twin_mission_by_default_and_reproduce_two() -> None:
    import argparse

    from tetherperch.commands import demo, reproduce

    for module, k in ((demo, 1), (reproduce, 2)):
        p = argparse.ArgumentParser()
        module.add_arguments(p)
        assert p.parse_args([]).missions == k


def test_demo_mission_lines_from_the_reports_missions() -> None:
    """The summary's twin lines, from the report's ``missions`` object (stand-in rows)."""
    from dataclasses import asdict

    from tetherperch.commands.demo import mission_rows
    from tetherperch.report.reproduce import twin_missions

    def row(seed: int, outcome: str) -> dict:
        return {
            "seed": seed,
            "outcome": outcome,
            "wraps": 2.8,
            "wound_turns": 2.93,
            "wrap_time_s": 1.9,
            "disarm_time_s": 16.9,
            "flip_energy_j": 87.0,
        }

    one = twin_missions("baseline", "figure8", [row(0, "perched")])
    lines = dict(mission_rows({**asdict(one), "perched": one.perched}))
    assert lines["twin mission (figure8, baseline flip)"] == "perched (seed 0)"
    assert lines["twin mission: turns of the weight"] == (
        "2.80 (2.93 wound on the branch, wrap time 1.90 s)"
    )
    two = twin_missions("baseline", "figure8", [row(0, "perched"), row(1, "slip")])
    lines = dict(mission_rows({**asdict(two), "perched": two.perched}))
    assert lines["twin missions (figure8, baseline flip)"] == (
        "1/2 perched (perched 1, slip 1; paper: 16/21)"
    )
    assert lines["twin missions: mean turns of the weight"] == "2.80"
