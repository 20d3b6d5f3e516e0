"""The chain design -> approach -> flip -> hang told the same way by every link (issue 17):
where the twin's approach leaves the drone and its rope, the MDP's start and winding drawn
from that record, the way round's rope rule, the flip MDP against the twin's flip seed by
seed, and the design's contact angle against the twin's stored contact-angle study."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest

from tetherperch.flip.dynamics import FlipParams, initial_state, make_state, rest_position
from tetherperch.flip.env import FlipCore
from tetherperch.kit.design import design_summary
from tetherperch.twin.agreement import flip_agreement, mdp_class, twin_class
from tetherperch.twin.approach_record import approach_record, leave_and_slack

pytest.importorskip("mujoco")

RC = 0.0375


def _rope(points: list[tuple[float, float]]) -> np.ndarray:
    return np.array([[0.0, y, z] for y, z in points])


def test_a_taut_rope_from_the_bottom_has_no_slack_and_leaves_at_the_bottom() -> None:
    # the tether point 0.8 m beside the branch, level with the rope's centre line at the
    # bottom; the rope straight to the bottom, then round the branch counter-clockwise
    line = [(-0.8 + 0.05 * k, -RC) for k in range(17)]  # ends at (0, -rc)
    arc = [(RC * math.cos(a), RC * math.sin(a)) for a in np.linspace(-0.5 * math.pi, 0.0, 6)]
    leave, slack = leave_and_slack(_rope(line + arc[1:]), RC, winding=1)
    assert leave == pytest.approx(1.5 * math.pi, abs=1e-3)
    assert abs(slack) < 0.01  # a capsule's half and the touch tolerance at most


def test_a_sagging_rope_has_its_extra_length_as_slack() -> None:
    # the same ends, the straight part bowed down by 5 cm in the middle
    ys = np.linspace(-0.8, 0.0, 33)
    zs = -RC - 0.05 * np.sin(math.pi * (ys + 0.8) / 0.8)
    arc = [(RC * math.cos(a), RC * math.sin(a)) for a in np.linspace(-0.5 * math.pi, 0.0, 6)]
    taut_pts = [(-0.8 + 0.025 * k, -RC) for k in range(33)]
    _, taut = leave_and_slack(_rope(taut_pts + arc[1:]), RC, 1)
    _, sag = leave_and_slack(_rope(list(zip(ys, zs, strict=True)) + arc[1:]), RC, 1)
    extra = float(np.sum(np.hypot(np.diff(ys), np.diff(zs)))) - 0.8  # arc length gained
    assert sag - taut == pytest.approx(extra, abs=2e-3)


@pytest.fixture(scope="module")
def record(paper):
    return approach_record(paper, "figure8", seed=0)


def test_the_approach_leaves_the_rope_wound_counter_clockwise_leaving_the_bottom(paper, record):
    """Where the twin's approach leaves the drone: the rope leaves the branch at its bottom,
    wound on counter-clockwise from the drone's end, the tether point level with the bottom
    and the drone at rest; the MDP's start (flip.start_distance_fraction, start_slack_m) is
    that record's mean (docs/flip.md): this seed lies within 4 cm and 1 cm of it."""
    assert record.wrapped and record.start is not None
    s = record.start
    assert s.winding == 1
    assert s.leave_angle_rad == pytest.approx(1.5 * math.pi, abs=0.01)
    p = FlipParams.from_scenario(paper)
    mdp = initial_state(p, np.zeros((1, 4)))
    assert s.pos_m[0] == pytest.approx(mdp.pos_m[0, 0], abs=0.04)
    assert s.pos_m[1] == pytest.approx(mdp.pos_m[0, 1], abs=0.01)  # rope radius, loop lag
    assert np.hypot(*s.vel_mps) < 0.02 and abs(s.roll_rad) < 0.05
    assert 0.0 <= s.slack_m < paper.flip.start_slack_m + 0.02
    assert s.wound_turns >= design_summary(paper).wraps_to_hold


def test_the_way_round_keeps_the_mdp_rope_budget(paper) -> None:
    """flip_leg's rule: the rope budget l - rc psi of the tether point at the end of the
    hover is kept, the flip start at psi = 3 pi / 2 (the tether point level with the
    bottom)."""
    from tetherperch.flip.dynamics import rope_geometry
    from tetherperch.twin.mission import flip_leg

    off = paper.drone.attach_offset_m
    rc = paper.branch.radius_m + paper.tether.radius_m
    at = np.array([0.0, 0.26, 0.79 + off])  # above and past the branch, as the hover leaves it
    leg = flip_leg(paper, at, np.zeros(3), 0.0)
    end = leg.pos_m[-1] - [0.0, 0.0, off]
    assert end[2] == pytest.approx(-rc, abs=1e-12)
    budget = lambda a: rope_geometry(  # noqa: E731
        np.array([a]), np.array([math.atan2(a[1], a[0]) % (2 * math.pi)]), rc
    )[0][0]
    assert budget(end[1:]) == pytest.approx(budget(at[1:] - [0.0, off]), abs=1e-9)


def test_place_starts_the_mdp_from_given_states(paper) -> None:
    core = FlipCore(paper, 2)
    core.reset(seeds=[0, 1])
    p = core.params
    st = make_state(p, [[-0.9, 0.01], [-0.85, 0.0]], slack_m=[0.0, 0.01])
    obs = core.place(st)
    np.testing.assert_allclose(obs[:, :2], st.pos_m, atol=0.05)  # with the position noise
    np.testing.assert_allclose(core.target, rest_position(p, st.rope_budget_m))
    with pytest.raises(ValueError, match="2 envs"):
        core.place(make_state(p, [[-0.9, 0.0]]))


def test_end_classes_of_both_models_map_to_one_set() -> None:
    assert mdp_class("", True) == twin_class("perched") == "perched"
    assert mdp_class("", False) == twin_class("no_disarm") == "no_disarm"
    assert mdp_class("capstan_slip", False) == twin_class("slip") == "slip"
    assert mdp_class("branch_collision", False) == twin_class("branch_strike")
    assert mdp_class("propeller_tether", False) == twin_class("propeller_strike")
    assert mdp_class("body_tether", False) == "tether_strike"


def test_the_mdp_and_the_twin_flip_alike_seed_by_seed(paper) -> None:
    """Issue 17 part 3 on two seeds, one a worker (docs/flip.md has >= 200; the baseline's
    in test_flip_cli.py): the shipped policy from the twin's recorded flip start ends the
    same way in both models, and disarms within 10 % of the same time on average."""
    a = flip_agreement(paper, range(2), controller="policy", jobs=2)
    assert a.flips == 2 and not a.no_flip
    assert a.agreement == 1.0, a.to_dict()
    assert a.disarm_ratio == pytest.approx(1.0, abs=0.1)
    d = a.to_dict()
    assert json.loads(json.dumps(d))["flips"] == 2


def test_the_design_angle_is_the_twin_studys_best(paper) -> None:
    """The design's default contact angle and the approach's aim follow the stored twin
    study (benchmarks/contact_angle_study.py): the angle whose approach wound the capstan's
    turns most often, and the least wrap margin at which no run fell short of speed and the
    runs wound the design's wraps on average (docs/geometry.md)."""
    text = (resources.files("tetherperch") / "evidence" / "contact_angle_study.json").read_text()
    study = json.loads(text)
    cases = study["cases"]
    assert len({c["contact_angle_rad"] for c in cases}) >= 5
    assert all(c["runs"] >= 30 for c in cases)
    angles = [c for c in cases if c["runs"] >= 50]
    best = max(angles, key=lambda c: c["wrapped"] / c["runs"])
    assert design_summary(paper).contact_angle_rad == pytest.approx(best["contact_angle_rad"])
    assert paper.approach.contact_angle_rad == pytest.approx(best["contact_angle_rad"])
    at = [c for c in cases if c["contact_angle_rad"] == best["contact_angle_rad"]]
    used = [c for c in at if c["wrap_margin"] == pytest.approx(paper.approach.wrap_margin)]
    assert used and used[0]["outcomes"].get("no_wrap", 0) <= 1  # short of speed at most once
    assert used[0]["mean_wound_turns"] >= paper.tether.wraps
    # every smaller margin measured fell short of speed or wound fewer turns than the design's
    smaller = [c for c in at if c["wrap_margin"] < paper.approach.wrap_margin - 1e-9]
    assert smaller and all(
        c["outcomes"].get("no_wrap", 0) > 0 or c["mean_wound_turns"] < paper.tether.wraps
        for c in smaller
    )
    lower = [c for c in at if c["wrap_margin"] < paper.approach.wrap_margin - 0.1]
    assert lower and all(c["outcomes"].get("no_wrap", 0) > 3 for c in lower)
