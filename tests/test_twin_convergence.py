"""The twin's rope against the closed forms: capstan slip onset and the wrap times (docs/twin.md).

Small cases at the Scenario's twin settings (72 capsules: 1.54 cm over the weight's 0.88 m,
4.8 cm on the drone's side; sub-chains of 6, the wrap at the 1 ms contact step). The targets:
each of the three wraps of the paper preset's own 1.6 m rope within 3 % of the Fig. 5 ODE;
the capstan's slip onset within 10 % of exp(mu phi), at the contact step and at the coarse
step the hang flies at; no capsule centre inside the branch.
"""

from __future__ import annotations

import math

import mujoco  # noqa: F401  (the twin extra is part of dev: a missing install fails)
import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.twin.studies import capstan_study, wrap_study


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


@pytest.mark.parametrize("step", ["timestep_s", "coarse_timestep_s"])
def test_capstan_slip_onset_within_10_percent(sc, step):
    """Euler-Eytelwein (§III-A, [28]): the rope over the top (phi = pi) slips at exp(mu pi)."""
    dt = getattr(sc.twin, step)
    at = sc.with_values(twin={"timestep_s": dt, "contact_timeconst_s": 2.0 * dt})
    study = capstan_study(at)
    assert study.capstan_ratio == pytest.approx(math.exp(sc.tether.friction_coefficient * math.pi))
    assert math.isfinite(study.slip_ratio)
    assert abs(study.relative_error) <= 0.10, study.relative_error
    assert study.max_penetration_m < 0.0


def test_three_wraps_within_3_percent_on_the_paper_rope(sc):
    """The Fig. 5 case on the paper preset's 1.6 m rope: every wrap reached and timed within
    3 % of the ODE, no capsule centre inside the branch, the junctions within 2 mm."""
    study = wrap_study(sc)
    assert study.finite and study.ode_times_s.size == sc.tether.wraps == 3
    assert study.ode_times_s[0] == pytest.approx(0.81, abs=0.02)  # the shared case's ODE value
    assert np.all(np.isfinite(study.twin_times_s)), study.twin_times_s
    assert np.all(np.abs(study.relative_error) <= 0.03), study.relative_error
    assert study.max_penetration_m < 0.0
    assert study.max_junction_gap_m < 0.002


def test_the_design_swing_speed_wraps_too(sc):
    """At the design's own contact speed (``approach.wrap_margin`` x the least taut-wrap
    speed) the rope's losses on the branch do not stall the wrap."""
    from tetherperch.kit.design import design_summary

    des = design_summary(sc)
    factor = des.contact_speed_used_mps / des.taut_contact_speed_mps
    assert factor == pytest.approx(sc.approach.wrap_margin)
    study = wrap_study(sc, speed_factor=factor)
    assert study.finite and np.all(np.abs(study.relative_error) <= 0.03), study.relative_error


def test_three_wraps_within_3_percent_on_a_two_metre_rope(sc):
    """The sweep's longest tether (2.0 m, N = 60 keeps the capsules' lengths): as accurate."""
    long = sc.with_values(tether={"length_m": 2.0}, twin={"segments": 60})
    study = wrap_study(long)
    assert study.finite and np.all(np.abs(study.relative_error) <= 0.03), study.relative_error
    assert study.max_penetration_m < 0.0


def test_the_serial_chain_is_still_selectable_and_wraps(sc):
    """``twin.rope_model = chain`` (the old model, for comparison) flies the same case."""
    chain = sc.with_values(twin={"rope_model": "chain"})
    study = wrap_study(chain, wraps=2)
    assert study.finite and np.all(np.abs(study.relative_error) <= 0.03), study.relative_error
    assert study.max_junction_gap_m == 0.0
