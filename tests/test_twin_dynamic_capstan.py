"""The dynamic capstan case (twin/studies.py, issue 17 part 3) against its limits.

The rope wound 1.5 turns on the branch (phi = 3 pi, exp(0.3 phi) = 16.9), the weight on a
0.3 m free end: laid as asked, the tensions it reads are the loads at rest, a pull well
inside Euler-Eytelwein never slides, one far beyond it always does, and no rope holds more
than exp(mu phi) (§III-A, [28]). Each case is about a second of simulation.
"""

from __future__ import annotations

import math

import mujoco  # noqa: F401  (the twin extra is part of dev: a missing install fails)
import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.twin.model import segment_lengths_m
from tetherperch.twin.studies import dynamic_capstan_study, wound_nodes

PHI = 3.0 * math.pi


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


def _hanging_load_n(sc, free_end_m: float) -> float:
    t = sc.tether
    return (t.weight_mass_kg + t.linear_density_kg_m * free_end_m) * sc.world.gravity_mps2


def test_the_rope_is_laid_as_asked(sc):
    """Whole capsules of the Scenario's lengths; the wrap within one chord of 1.5 turns,
    entering on the +y side going up and leaving on the -y side going down; the free end
    within one capsule of 0.3 m; every helix capsule's middle outside the branch."""
    nodes, k_in, k_out, turned = wound_nodes(sc, PHI, 0.3)
    lengths = segment_lengths_m(sc)
    assert nodes.shape == (lengths.size + 1, 3)
    np.testing.assert_allclose(np.linalg.norm(np.diff(nodes, axis=0), axis=1), lengths)
    chord = 2.0 * math.atan(0.5 * lengths[k_in] / sc.branch.radius_m)
    assert abs(turned - PHI) <= chord
    free = float(lengths[k_out:].sum())
    assert abs(free - 0.3) <= lengths[-1]
    up = nodes[k_in] - nodes[k_in - 1]
    down = nodes[k_out + 1] - nodes[k_out]
    # the entry's tangent: vertical where the wrap is exactly 1.5 turns, off by what the
    # whole capsules leave over
    assert up[2] > math.cos(abs(turned - PHI)) * np.linalg.norm(up) - 1e-9
    assert nodes[k_in, 1] > 0.0
    assert down[2] == pytest.approx(-np.linalg.norm(down)) and nodes[k_out, 1] < 0.0
    rc = sc.branch.radius_m + sc.tether.radius_m
    mid = 0.5 * (nodes[k_in + 1 : k_out + 1] + nodes[k_in:k_out])
    assert np.hypot(mid[:, 1], mid[:, 2]).min() > rc


def test_a_light_pull_holds_and_reads_the_loads(sc):
    """The drone side's pull held at 4 x the hanging load (a quarter of exp(mu phi)), the
    weight at rest: the rope does not slide its onset length, and the tensions read at the
    wrap's two ends are the pull and the weight side's load."""
    load = _hanging_load_n(sc, 0.3)
    pull = 4.0 * load
    r = dynamic_capstan_study(
        sc, swing_mps=0.0, pull_start_n=pull, pull_end_n=pull, ramp_s=0.1, hold_s=0.4
    )
    assert r.finite and not r.slipped and math.isnan(r.implied_mu)
    assert r.max_penetration_m < 0.0
    late = r.t_s > 0.3
    assert np.nanmean(r.t_drone_n[late]) == pytest.approx(pull, rel=0.03)
    assert np.nanmean(r.t_weight_n[late]) == pytest.approx(
        _hanging_load_n(sc, r.free_end_m), rel=0.02
    )
    assert np.nanmean(r.phi_rad[late]) == pytest.approx(r.wound_rad, rel=0.03)
    assert r.max_ratio_held < r.capstan_ratio


@pytest.mark.parametrize("swing", [0.0, 1.0])
def test_a_pull_beyond_the_capstan_slides_and_no_more_is_held(sc, swing):
    """Pulled to 1.5 x exp(mu phi) x the hanging load, at rest or swinging, the rope slides,
    and never at a ratio above Euler-Eytelwein's: the ratio held before the onset and at it
    stay below exp(mu phi) (5 % for the tensions' ringing), so the implied mu is at most mu."""
    mu = sc.tether.friction_coefficient
    pull = 1.5 * math.exp(mu * PHI) * _hanging_load_n(sc, 0.3)
    r = dynamic_capstan_study(sc, swing_mps=swing, pull_end_n=pull)
    assert r.slipped, r.max_ratio_held
    assert 0.0 < r.onset_s <= 0.3 + 0.2
    assert r.onset_ratio <= 1.05 * r.capstan_ratio
    assert r.max_ratio_held <= 1.05 * math.exp(mu * r.phi_at_max_rad)
    assert 0.0 < r.implied_mu <= 1.02 * mu


def test_friction_free_rope_slides_at_once(sc):
    """mu = 0: exp(mu phi) = 1, so a pull of twice the hanging load slides the rope early
    in the ramp."""
    frictionless = sc.with_values(tether={"friction_coefficient": 0.0})
    r = dynamic_capstan_study(frictionless, swing_mps=0.0, pull_end_n=5.0, settle_s=0.05)
    assert r.slipped and r.onset_s < 0.15
    assert r.capstan_ratio == 1.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"wound_rad": 0.0},
        {"free_end_m": -0.1},
        {"pull_end_n": math.nan},
        {"ramp_s": 0.0},
        {"onset_m": math.inf},
    ],
)
def test_bad_arguments_are_one_line(sc, kwargs):
    name = next(iter(kwargs))
    with pytest.raises(ValueError, match=f"^{name} = .*expected a finite number > 0$"):
        dynamic_capstan_study(sc, **kwargs)


def test_a_rope_too_short_for_the_wrap_is_refused(sc):
    with pytest.raises(ValueError, match=r"^tether\.length_m = 1\.6: too short"):
        dynamic_capstan_study(sc, free_end_m=1.5)


def test_the_swinging_wrap_holds_the_friction_of_its_chords(sc):
    """The benchmark's moving case (1.5 turns, the weight swinging at 1 m/s on 0.3 m, pulled
    to 20 N): the implied mu is within 0.01 of the wound capsules' polygon
    (physics.tether.polygon_friction_coefficient, docs/flip.md). The previous rope of 48
    equal 3.3 cm capsules holds less, as its longer chords predict."""
    from tetherperch.physics.tether import polygon_friction_coefficient

    def implied(s):
        kw = {"wound_rad": PHI, "free_end_m": 0.3, "swing_mps": 1.0}
        r = dynamic_capstan_study(s, **kw)
        assert r.slipped and r.finite
        chord = float(segment_lengths_m(s)[-1])
        t = s.tether
        return r.implied_mu, float(
            polygon_friction_coefficient(
                t.friction_coefficient, s.branch.radius_m, t.radius_m, chord
            )
        )

    mu, closed = implied(sc)
    assert abs(mu - closed) <= 0.01, (mu, closed)
    coarse_mu, coarse_closed = implied(sc.with_values(twin={"segments": 48, "wound_share": 1.0}))
    assert coarse_closed < closed - 0.01 and coarse_mu < mu - 0.01
