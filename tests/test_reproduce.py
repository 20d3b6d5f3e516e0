"""`tetherperch reproduce`: the paper's claims against ours, the figures, bad input (issue 6)."""

from __future__ import annotations

import json
import re
import sys

import pytest

from conftest import REPORT_CLAIMS
from conftest import run_cli_in_process as run_cli
from tetherperch.kit.design import design_summary
from tetherperch.report.paper_report import TRAINING_JSON, check_report_inputs, training_figures
from tetherperch.report.reproduce import (
    AGREES,
    DIFFERS,
    NOT_COMPARABLE,
    NOT_RUN,
    contact_angle_claim,
    perched_claim,
    skipped_missions,
    twin_missions,
)

EPISODES = "20"
CLAIMS = REPORT_CLAIMS


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """One run on the paper preset (20 flip episodes), reused. Without twin missions: a
    mission is most of a minute, and the suite flies two already (tests/test_twin_mission.py,
    tests/test_twin_replay.py); the report's mission rows are tested on stand-in rows below."""
    out = tmp_path_factory.mktemp("reproduce") / "out"
    run = run_cli("reproduce", "--out", str(out), "--episodes", EPISODES, "--missions", "0")
    return run, out


@pytest.fixture(scope="module")
def claims(reproduced):
    _, out = reproduced
    report = json.loads((out / "report.json").read_text())
    return {c["key"]: c for c in report["claims"]}


def test_writes_the_report_with_every_claim_and_figure(reproduced, claims) -> None:
    run, out = reproduced
    assert run.code == 0, run.stderr
    assert str((out / "report.md").resolve()) in run.stdout.splitlines()[-1]
    md = (out / "report.md").read_text()
    assert set(claims) == set(CLAIMS)
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    for c in claims.values():
        row = next(r for r in rows if r.startswith(f"| {c['claim']} |"))
        assert c["paper"] in row and c["ours"] in row and c["status"] in row
        assert f"`{c['command']}` → " in row
        if c["status"] != "agrees":
            assert c["why"] and c["why"] in row  # ours differs: one line why
    for paper in ("π/2", "about 1.6 s", "1.18x", "16/21", "roughly 12%", "at least 12%"):
        assert paper in md
    linked = re.findall(r"\]\(([^)]+\.png)\)", md)
    for png in (
        "fig3_geometry.png",
        "fig4_reward_weights.png",
        "design_wrap_time_fig5.png",
        "fig6_reward_vs_baseline.png",  # from policies/flip_sac_training.json
        "flip_fig7_baseline_vs_policy.png",
        "energy_operating_time.png",
    ):
        assert png in linked
    for png in linked:
        assert (out / png).stat().st_size > 10_000, png
    assert "Fig. 6: not made" not in md and f"from policies/{TRAINING_JSON}" in md


def test_numbers_equal_design_and_energy_json(reproduced, claims) -> None:
    _, out = reproduced
    md = (out / "report.md").read_text()
    d = run_cli("design", "--json").json()
    # the paper's claims are checked at its 8 % (energy.added_mass_fraction), not the kit
    e = run_cli("energy", "--json", "--added-mass-fraction", "0.08").json()
    for key in ("contact_angle_rad", "contact_speed_mps", "paper_contact_speed_mps"):
        assert claims["contact_angle"]["values"][key] == d[key]
    for key in ("wrap_time_s", "paper_wrap_time_gravity_free_s", "contact_speed_used_mps"):
        assert claims["wrap_time"]["values"][key] == d[key]
    for key in ("added_mass_fraction", "flight_time_loss", "flight_time_free_s"):
        assert claims["flight_time_loss"]["values"][key] == e[key]
    assert claims["break_even"]["values"]["break_even_perch_share"] == e["break_even_perch_share"]
    assert f"{d['contact_angle_rad']:.3f} rad" in md
    assert f"{d['wrap_time_s']:.2f} s" in md
    assert f"gravity-free at π/2: {d['paper_wrap_time_gravity_free_s']:.2f} s" in md
    assert f"{e['flight_time_loss']:.1%}" in md and f"{e['break_even_perch_share']:.1%}" in md
    assert claims["contact_angle"]["status"] == "agrees"  # the weight's energy: pi/2


def test_statuses_of_the_claims_the_twin_does_not_need(claims) -> None:
    """Issue 17: the contact angle, the learned flip's reward, the flight-time loss and the
    break-even agree; the wrap time differs and its row carries the twin's measurement
    (with missions run) or the margin it is computed at; the 16/21 row, with no missions,
    is "not run" (on stand-in missions: test_perched_row_compares_a_rate_only_from_21_runs)."""
    status = {k: c["status"] for k, c in claims.items()}
    assert status == {
        "contact_angle": "agrees",
        "wrap_time": "differs",
        "reward_ratio": "agrees",
        "perched": "not run",
        "flight_time_loss": "agrees",
        "break_even": "agrees",
    }
    assert "least taut-wrap speed" in claims["wrap_time"]["why"]


def test_reward_ratio_equals_flip_json(reproduced, claims) -> None:
    c = claims["reward_ratio"]
    flip = run_cli(*c["command"].split()[1:]).json()  # the command the table names
    assert c["values"]["mean_return_ratio"] == pytest.approx(
        flip["ratios"]["mean_return"], rel=1e-12
    )
    assert c["values"]["episodes"] == int(EPISODES)
    # the shipped policy: 1.27x on 500 episodes (model card), at least issue 4's 1.18x
    assert c["values"]["mean_return_ratio"] >= 1.18 and c["status"] == "agrees"


def test_without_missions_the_twin_rows_say_not_run(reproduced, claims) -> None:
    _, out = reproduced
    report = json.loads((out / "report.json").read_text())
    c, m = claims["perched"], report["missions"]
    assert c["paper"] == "16/21" and c["status"] == NOT_RUN
    assert "--missions 0" in m["skipped"] and "not run: --missions 0" in c["ours"]
    figs = {f["figure"]: f for f in report["figures"]}
    assert "Fig. 8" in figs and not (out / "fig8_mission_path.png").exists()


def _rows(outcomes: list[str]) -> list[dict]:
    return [
        {
            "seed": i,
            "outcome": o,
            "wraps": 2.5,
            "wound_turns": 2.2,
            "wrap_time_s": 1.5 if o == "perched" else float("nan"),
            "disarm_time_s": 20.0,
            "flip_energy_j": 300.0,
        }
        for i, o in enumerate(outcomes)
    ]


def test_perched_row_compares_a_rate_only_from_21_runs() -> None:
    cmd = "tetherperch simulate --runs 21 --swing figure8 --controller baseline --json"
    skipped = perched_claim(skipped_missions("baseline", "figure8", "--missions 0"), cmd)
    assert skipped.status == NOT_RUN and "not run: --missions 0" in skipped.ours
    few = twin_missions("baseline", "figure8", _rows(["perched"] * 20))
    assert perched_claim(few, cmd).status == NOT_COMPARABLE
    assert few.mean_wrap_time_s == 1.5
    close = twin_missions("baseline", "figure8", _rows(["perched"] * 14 + ["slip"] * 7))
    assert perched_claim(close, cmd).status == AGREES  # 67 % vs 76 %
    low = ["perched"] * 8 + ["self_strike"] * 10 + ["no_wrap"] * 3
    row = perched_claim(twin_missions("baseline", "figure8", _rows(low)), cmd)
    assert row.status == DIFFERS and "self_strike (10 of 13)" in row.why
    assert "self_strike 10" in row.ours and row.ours.startswith("8/21 whole missions")
    high = perched_claim(twin_missions("baseline", "figure8", _rows(["perched"] * 21)), cmd)
    assert high.status == DIFFERS and "more often" in high.why  # 100 % vs 76 %


def test_out_is_a_file(tmp_path) -> None:
    target = tmp_path / "taken"
    target.write_text("keep\n")
    run = run_cli("reproduce", "--out", str(target), "--episodes", "2", "--missions", "0")
    assert run.code == 2 and "Traceback" not in run.stderr
    assert run.stderr.count("\n") == 1 and "--out" in run.stderr
    assert "expected a folder" in run.stderr
    assert target.read_text() == "keep\n" and sorted(tmp_path.iterdir()) == [target]


@pytest.mark.parametrize(
    ("option", "value"),
    [("--missions", "-1"), ("--missions", "101"), ("--episodes", "0"), ("--seed", "-3")],
)
def test_bad_numbers_write_nothing(tmp_path, option, value) -> None:
    out = tmp_path / "x"
    run = run_cli("reproduce", "--out", str(out), option, value)
    assert run.code == 2 and run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert option in run.stderr and value in run.stderr and "expected" in run.stderr
    assert not out.exists()


def test_twin_skipped_when_mujoco_does_not_import(paper, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` raises ImportError
    assert "import mujoco" in check_report_inputs(paper, 1, 0, 2)
    assert check_report_inputs(paper, 1, 0, 0) == "--missions 0"


def test_contact_angle_row(paper) -> None:
    d = design_summary(paper)
    angle = contact_angle_claim(d, paper.branch.radius_m, "tetherperch design --json")
    assert angle.values["contact_angle_rad"] == d.contact_angle_rad
    assert angle.status == AGREES and angle.why == ""
    assert f"{d.contact_energy_j_kg:.2f} J/kg" in angle.ours
    assert f"{d.min_speed_contact_energy_j_kg:.2f} J/kg" in angle.ours


def test_training_history_beside_the_policy_draws_fig4_and_fig6(paper, tmp_path) -> None:
    """Without the shipped run's training history Fig. 6 is not made; with it both are drawn
    from it."""
    policies, out = tmp_path / "policies", tmp_path / "out"
    policies.mkdir()
    out.mkdir()
    (policies / "flip_sac.json").write_text(json.dumps({"timesteps": 1000}))
    fig4, note = training_figures(paper, out, policies)
    assert f"no {TRAINING_JSON}" in note and "1000 steps" in fig4.shows
    assert not (out / "fig6_reward_vs_baseline.png").exists()
    history = [
        {"timesteps": t, "return_r1": 10.0, "return_r2": 20.0, "return_std": 1.0, "mean_return": m}
        for t, m in ((500, 18.0), (1000, 19.0))
    ]
    (policies / TRAINING_JSON).write_text(
        json.dumps(
            {
                "timesteps": 1000,
                "total_timesteps": 1000,
                "history": history,
                "weights_log": [[0, 1.0, 0.0], [600, 0.2, 0.8]],
                "reference": {"return_r1": 10.0, "return_r2": 20.0, "return": 18.0},
            }
        )
    )
    fig4, note = training_figures(paper, out, policies)
    assert note == "" and fig4.file == "fig4_reward_weights.png"
    assert (out / "fig6_reward_vs_baseline.png").stat().st_size > 10_000
    assert (out / "fig4_reward_weights.png").stat().st_size > 10_000
