"""The design summary of one Scenario and the design figures."""

from __future__ import annotations

import json
import math
from dataclasses import fields

import numpy as np
import pytest

from tetherperch.config import ConfigError
from tetherperch.kit.design import DesignSummary, design_summary
from tetherperch.physics import wrapping
from tetherperch.physics.tether import reachable_region
from tetherperch.report.design_figures import (
    plot_fig3_geometry,
    plot_reachable_region,
    plot_wrap_time,
)

REQUIRED = {
    "min_tether_length_m",
    "wraps_to_hold",
    "holding_margin",
    "contact_speed_mps",
    "contact_angle_rad",
    "wrap_time_s",
    "paper_contact_angle_rad",
    "paper_wrap_time_s",
    "free_length_after_wraps_m",
    "l1_m",
    "l2_m",
}


def test_paper_design_numbers(paper):
    s = design_summary(paper)
    assert {f.name for f in fields(DesignSummary)} >= REQUIRED
    assert s.min_tether_length_m == pytest.approx(2 * 3 * 0.072 * math.pi)
    assert s.length_ok and s.holds
    assert s.wraps_to_hold == 2
    assert s.holding_margin == pytest.approx(0.15 * math.exp(0.3 * 2 * math.pi * 3) / 1.2)
    assert s.paper_contact_angle_rad == math.pi / 2 and s.paper_wrap_time_s == 1.6
    # the weight's energy at contact is least at the paper's pi/2; the speed alone at 0
    assert s.contact_angle_rad == pytest.approx(math.pi / 2, abs=1e-9)
    assert s.min_speed_contact_angle_rad == pytest.approx(0.0, abs=1e-9)
    assert s.contact_energy_j_kg < s.min_speed_contact_energy_j_kg
    assert s.min_speed_contact_speed_mps < s.contact_speed_mps == s.paper_contact_speed_mps
    assert s.l1_m == pytest.approx(0.8) and s.l1_m + s.drone_side_length_m == pytest.approx(1.6)
    assert s.free_length_after_wraps_m == pytest.approx(0.8 - 6 * math.pi * 0.036)
    assert s.l2_m < s.l1_m


def test_paper_wrap_times(paper):
    s = design_summary(paper)
    # Eq. 1 leaves no speed over the top: with gravity the tether goes slack.
    assert s.wrap_time_eq1_speed_s == math.inf
    assert s.taut_contact_speed_mps > s.contact_speed_mps
    # At the least taut speed, 3 wraps take about 2 s (paper: about 1.6 s measured).
    assert 1.6 < s.wrap_time_taut_s < 2.5
    assert s.wrap_time_taut_s == pytest.approx(
        wrapping.wrap_time(
            0.036,
            0.8,
            s.taut_contact_speed_mps * (1 + 1e-7),
            3,
            contact_angle_rad=s.contact_angle_rad,
        ),
        rel=1e-6,
    )
    # The design's wrap time is at approach.wrap_margin x the least taut-wrap speed (ODE
    # check), faster than at the least taut speed itself.
    m = paper.approach.wrap_margin
    assert s.contact_speed_used_mps == pytest.approx(m * s.taut_contact_speed_mps)
    assert s.wrap_time_s == pytest.approx(
        wrapping.wrap_time(
            0.036, 0.8, s.contact_speed_used_mps, 3, contact_angle_rad=s.contact_angle_rad
        ),
        rel=1e-6,
    )
    assert s.wrap_time_s < s.wrap_time_taut_s
    # A faster swing wraps sooner.
    fast = design_summary(paper.with_values(approach={"wrap_margin": m + 0.2}))
    assert fast.wrap_time_s < s.wrap_time_s
    # Gravity-free at the Eq. 1 speed of the paper's angle: 1.61 s.
    assert s.paper_wrap_time_gravity_free_s == pytest.approx(1.6, abs=0.05)


def test_to_dict_is_json(paper):
    d = design_summary(paper).to_dict()
    assert set(d) == {f.name for f in fields(DesignSummary)}
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text)["wrap_time_eq1_speed_s"] is None
    assert isinstance(d["wraps_to_hold"], int) and isinstance(d["holds"], bool)


def test_summary_follows_the_scenario(paper):
    heavy = design_summary(paper.with_values(drone={"mass_kg": 20.0}))
    assert heavy.wraps_to_hold > design_summary(paper).wraps_to_hold
    # Barely any friction: ln 8 / (2 pi 1e-7) = 3.3e6 wraps, past MAX_WRAPS_TO_HOLD (1e6).
    assert design_summary(paper.with_values(tether={"friction_coefficient": 1e-6})).wraps_to_hold
    assert design_summary(
        paper.with_values(tether={"friction_coefficient": 1e-6})
    ).wraps_to_hold == math.ceil(math.log(8.0) / (2.0 * math.pi * 1e-6))
    long = design_summary(paper.with_values(tether={"length_m": 2.4}))
    assert long.l1_m == pytest.approx(1.2) and long.free_length_after_wraps_m > 0.5


# ---------------------------------------------------------------------------- figures


def _png(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_figures_write_pngs(tmp_path):
    d = np.linspace(0.02, 0.12, 8)
    n = np.array([1, 2, 3])
    t = wrapping.wrap_time_grid(d / 2, n, 0.8, 6.0)
    _png(plot_wrap_time(d, n, t, tmp_path / "fig5.png", reference=(0.072, 1.6, "§V-A")))
    region = reachable_region(d, np.linspace(0.8, 2.4, 6), n, 1.2, 0.15, 0.3, speed_factor=1.3)
    _png(plot_reachable_region(region, tmp_path / "region.png"))
    _png(plot_fig3_geometry(tmp_path / "sub" / "fig3.png"))
    with pytest.raises(ValueError, match="times"):
        plot_wrap_time(d, n, t.T, tmp_path / "bad.png")


@pytest.mark.parametrize("fmt", ["svg", "pdf"])
def test_the_reachable_regions_cells_are_one_image_in_a_vector_figure(tmp_path, fmt):
    """A 40 x 40 grid of cells per panel drawn as paths made a 7 MB SVG that took seconds
    to write; the mesh is rasterized, the axes, contours and text stay vector."""
    d, n = np.linspace(0.02, 0.12, 40), np.array([1, 2])
    region = reachable_region(d, np.linspace(0.8, 2.4, 40), n, 1.2, 0.15, 0.3, speed_factor=1.3)
    path = plot_reachable_region(region, tmp_path / f"region.{fmt}")
    data = path.read_bytes()
    assert len(data) < 400_000
    if fmt == "svg":
        text = data.decode()
        assert text.count("<image") >= 2  # one per panel
        assert text.count("<text") + text.count("<use") > 20  # labels are still glyphs
    else:
        assert data.count(b"/Subtype /Image") == 3  # one per panel and the colour bar


@pytest.mark.parametrize("mu", [0.0, 1e-300, 1e-7])
def test_no_number_of_wraps_holds_is_an_error_not_a_number(paper, mu):
    # mu = 0 reported -1 and mu = 1e-300 int64's minimum (issue 18): no integer is the answer.
    sc = paper.with_values(tether={"friction_coefficient": mu})
    with pytest.raises(ConfigError, match=r"tether\.friction_coefficient = .*no number of wraps"):
        design_summary(sc)


def test_no_friction_is_fine_when_the_weight_outweighs_the_drone(paper):
    sc = paper.with_values(tether={"friction_coefficient": 0.0}, drone={"mass_kg": 0.12})
    assert design_summary(sc).wraps_to_hold == 1
