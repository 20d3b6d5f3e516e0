"""The whole mission in the twin (twin/mission.py, ``simulate``): its measures, its summary,
its place in the sweep, one mission end to end, and the command's bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import SHORT_MISSION_ARGS
from tetherperch.sweep import trials as trials_mod
from tetherperch.twin import mission
from tetherperch.twin.model import build_model
from tetherperch.twin.outcome import MISSION_OUTCOMES, Outcome
from tetherperch.twin.rope import wrapped_rope_nodes

pytest.importorskip("mujoco")


def test_wound_turns_and_drone_side_of_the_laid_helix(paper) -> None:
    """On the perch phase's wrapped start the running twin reads back what was laid."""
    from tetherperch.twin.sim import TwinSim

    sim = TwinSim(paper, build_model(paper))
    nodes, phi = wrapped_rope_nodes(paper)
    sim.place(nodes[0] + [0.0, 0.0, paper.drone.attach_offset_m], nodes)
    np.testing.assert_allclose(sim.rope_ends(), nodes, atol=1e-9)
    # the laid helix spans phi = 1.5 pi + 2 pi k; the chord ends of the run add < one capsule
    lengths = sim.tm.segment_lengths_m
    seg_angle = lengths.max() / (paper.branch.radius_m + paper.tether.radius_m)
    turns = sim.wound_turns()
    assert phi / (2 * math.pi) - 0.05 <= turns <= (phi + seg_angle) / (2 * math.pi)
    free = paper.flip.start_distance_fraction * paper.tether.length_m
    assert sim.drone_side_m() == pytest.approx(free, abs=lengths.max())
    assert sim.penetration_m() < 0.0 and sim.rope_reach_m() < 0.005


def test_summary_counts_every_outcome_and_the_flat_form_feeds_the_sweep(paper, monkeypatch):
    rows = [
        {
            "outcome": o,
            "wraps": w,
            "wound_turns": w + 0.2,
            "wrap_time_s": t,
            "sim_s": 20.0,
            "wall_s": 40.0,
        }
        for o, w, t in [("perched", 3.0, 1.5), ("self_strike", 0.9, math.nan), ("slip", 2.5, 1.7)]
    ]
    s = mission.summarize_missions(rows)
    assert s["runs"] == 3 and s["success_rate"] == pytest.approx(1 / 3)
    assert set(s["outcomes"]) == set(MISSION_OUTCOMES) and sum(s["outcomes"].values()) == 3
    assert s["mean_wraps"] == pytest.approx(6.4 / 3)
    assert s["mean_wrap_time_s"] == pytest.approx(1.6)  # over the runs with a full turn
    assert s["real_time_factor"] == pytest.approx(0.5)

    monkeypatch.setattr(mission, "mission_batch", lambda *a, **k: (rows, None))
    flat = mission.monte_carlo(paper, 3, seed=0)
    # the sweep's twin columns hold everything monte_carlo returns
    cols = {c.removeprefix("twin_") for c in trials_mod.metric_columns(_twin_stages())}
    twin_cols = {c for c in cols if not c.startswith(("design_", "energy_", "flip_", "train_"))}
    assert set(flat) <= twin_cols | {"outcome_" + o for o in MISSION_OUTCOMES}
    assert flat["outcome_perched"] == 1 and flat["outcome_self_strike"] == 1


def _twin_stages():
    from tetherperch.sweep.spec import Stages, TwinStage

    return Stages(twin=TwinStage(runs=2))


def test_sweep_twin_stage_passes_its_settings_and_sets_the_headline(paper, tmp_path, monkeypatch):
    from tetherperch.sweep import load_spec
    from tetherperch.sweep.runner import make_trials
    from tetherperch.sweep.trials import run_trial

    calls = []

    def fake(sc, runs, *, seed, controller, jobs, swing):
        calls.append((runs, seed, controller, jobs, swing))
        return {"success_rate": 0.25, "runs": runs} | {
            f"outcome_{o}": int(o == "perched") for o in MISSION_OUTCOMES
        }

    monkeypatch.setattr(mission, "monte_carlo", fake)
    p = tmp_path / "s.toml"
    p.write_text(
        '[sweep]\nname = "t"\nseeds = [3]\n[grid]\ntether.length_m = [1.6]\n'
        '[stages.design]\n[stages.twin]\nruns = 2\nswing = "inplane"\n'
    )
    row = run_trial(make_trials(load_spec(p), tmp_path)[0])
    assert row["status"] == "ok", row["reason"]
    assert calls == [(2, 3, "baseline", 1, "inplane")]
    assert row["twin_success_rate"] == 0.25 and row["success_source"] == "twin"
    assert row["twin_outcome_perched"] == 1


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--swing", "loop"], "--swing 'loop'"),
        (["--runs", "0"], "--runs = 0"),
        (["--jobs", "0"], "--jobs = 0"),
        (["--controller", "pilot"], "--controller 'pilot'"),
        (["--controller", "policy:/no/such.zip"], "no/such.zip"),
    ],
)
def test_simulate_bad_options_exit_2_in_one_line(cli, tmp_path, extra, needle) -> None:
    out = tmp_path / "o"
    r = cli("simulate", "--out", str(out), *extra)
    assert r.code == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr
    assert not out.exists() or not any(out.iterdir())


def test_simulate_refuses_a_design_the_swing_cannot_wrap(cli) -> None:
    r = cli("simulate", "--set", "approach.swing_min_tension_g=0.95")
    assert r.code == 2 and "no wind-up" in r.stderr and "Traceback" not in r.stderr


def test_one_mission_end_to_end(cli, tmp_path, write_audit) -> None:
    """Approach, wrap, the way round, the flip with the baseline, disarm, hang: perched.

    Seed 1 of the paper preset with the figure-of-eight swing (the default), the holds, the
    wrap hover, the way round and the hang cut short to keep the test at about 45 s of one
    core (docs/twin.md has the runs at the defaults)."""
    r = cli(
        "simulate", "--runs", "1", "--seed", "1", "--json", "--out", str(tmp_path),
        *SHORT_MISSION_ARGS, timeout=900,
    )  # fmt: skip
    assert r.code == 0, r.stderr
    write_audit.check(tmp_path)  # missions.csv, figures, animation: renamed when all are whole
    d = r.json()
    assert d["runs"] == 1 and set(d["outcomes"]) == set(MISSION_OUTCOMES)
    run = d["runs_detail"][0]
    assert run["outcome"] == "perched", run
    assert d["success_rate"] == 1.0
    # the wrap: at least the turns the capstan needs to hold the drone (design: 2)
    assert run["wound_turns"] >= 2.0 and d["mean_wraps"] >= 2.0
    assert 0.5 < d["mean_wrap_time_s"] < 3.0  # Fig. 5 (design: 1.97 s; paper: ~1.6 s)
    assert run["max_penetration_m"] < 0.0  # no capsule centre inside the branch
    assert run["disarm_time_s"] > run["contact_time_s"] > 0
    for key in ("runs_csv", "fig8", "fig9", "animation"):
        assert (tmp_path / d["paths"][key].rsplit("/", 1)[1]).stat().st_size > 0
    assert d["paths"]["animation_renderer"] in ("mujoco", "matplotlib")
    rows = (tmp_path / "missions.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[0].startswith("seed,swing,outcome")
    assert json.loads(json.dumps(d))  # JSON-clean (no NaN)
    assert np.isfinite(d["real_time_factor"])


def test_outcomes_are_one_enum_of_the_strings_tables_carry() -> None:
    assert tuple(o.value for o in Outcome) == MISSION_OUTCOMES
    assert MISSION_OUTCOMES[0] == "perched" and len(set(MISSION_OUTCOMES)) == len(Outcome)
    assert Outcome("slip") is Outcome.SLIP and f"{Outcome.SLIP}" == "slip"
    assert json.dumps({"o": Outcome.PERCHED}) == '{"o": "perched"}'
    with pytest.raises(ValueError):
        Outcome("crashed")


def test_monte_carlo_json_counts_every_run(cli) -> None:
    """``simulate --runs 2 --jobs 2 --json`` (one run a worker): the summary is the runs'
    own, in seed order, every outcome one of the enum's, JSON-clean."""
    r = cli("simulate", "--runs", "2", "--jobs", "2", "--seed", "3", "--json", *SHORT_MISSION_ARGS)
    assert r.code == 0, r.stderr
    d = r.json()
    runs = d["runs_detail"]
    assert [x["seed"] for x in runs] == [3, 4] and d["runs"] == 2
    assert sum(d["outcomes"].values()) == 2 and set(d["outcomes"]) == set(MISSION_OUTCOMES)
    assert all(x["outcome"] in MISSION_OUTCOMES for x in runs)
    perched = sum(x["outcome"] == "perched" for x in runs)
    assert d["outcomes"]["perched"] == perched and d["success_rate"] == pytest.approx(perched / 2)
    assert d["max_penetration_m"] == pytest.approx(max(x["max_penetration_m"] for x in runs))
    rtf = sum(x["sim_s"] for x in runs) / sum(x["wall_s"] for x in runs)
    assert d["real_time_factor"] == pytest.approx(rtf)
    assert json.loads(json.dumps(d))


def test_means_over_the_runs_that_reached_a_quantity() -> None:
    """One rule for the twin's wrap-time means (missions, the angle study, the report):
    runs without a full turn (nan) are left out; none reached: nan."""
    import math

    from tetherperch.twin.outcome import mean_of_reached

    assert mean_of_reached([1.0, math.nan, 3.0]) == 2.0
    assert math.isnan(mean_of_reached([math.nan, math.nan]))
    assert math.isnan(mean_of_reached([]))
    assert mean_of_reached(iter([0.5])) == 0.5
