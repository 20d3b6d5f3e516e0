"""The twin's rope against the closed forms: capstan slip onset and the wrap times (docs/twin.md).

Small cases at the Scenario's twin settings (N = 40, 0.5 ms; 4 cm capsules). Each of the
three wraps within 5 % of the ODE is met on the shared case with the rope 2.0 m long at the
same capsule length; on the 1.6 m rope the third wrap is not reached (docs/twin.md).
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


@pytest.fixture(scope="module")
def capstan(sc):
    return capstan_study(sc)


def test_capstan_slip_onset_within_15_percent(sc, capstan):
    """Euler-Eytelwein (§III-A, [28]): the rope over the top (phi = pi) slips at exp(mu pi)."""
    assert capstan.capstan_ratio == pytest.approx(
        math.exp(sc.tether.friction_coefficient * math.pi)
    )
    assert math.isfinite(capstan.slip_ratio)
    assert abs(capstan.relative_error) <= 0.15


def test_capstan_rope_never_inside_the_branch(capstan):
    assert capstan.max_penetration_m <= 0.0


def test_first_wrap_time_within_5_percent_of_the_ode(sc):
    """Fig. 5 model: the weight's first wrap from the design's first contact, vs the ODE."""
    study = wrap_study(sc, wraps=1)
    assert study.finite
    assert study.ode_times_s[0] == pytest.approx(0.81, abs=0.02)  # the shared case's ODE value
    assert abs(study.relative_error[0]) <= 0.05


def test_three_wraps_within_5_percent_at_the_default_capsule_length(sc):
    """Issue 5's wrap target: each of the three wraps within 5 % of the ODE (Fig. 5's model)
    on the shared case with the paper's rope 2.0 m long; N = 50 keeps the default's 4 cm
    capsules. On the 1.6 m rope the third wrap ends with 9 cm of free rope, two capsules,
    and the chain does not reach it (docs/twin.md has both)."""
    long = sc.with_values(tether={"length_m": 2.0}, twin={"segments": 50})
    seg = long.tether.length_m / long.twin.segments
    assert seg == pytest.approx(sc.tether.length_m / sc.twin.segments)
    study = wrap_study(long)
    assert study.finite and study.ode_times_s.size == long.tether.wraps == 3
    assert np.all(np.abs(study.relative_error) <= 0.05), study.relative_error
    assert study.max_penetration_m <= 0.0  # no capsule centre inside the branch
