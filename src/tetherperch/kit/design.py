"""The summary of one perching-kit design: what `tetherperch design` prints (§III-A, §V-A).

Reads one :class:`~tetherperch.config.Scenario` and passes its numbers to
:mod:`tetherperch.physics.tether` (Eq. 1, Eq. 2, capstan), :mod:`tetherperch.physics.wrapping`
(wrap dynamics, Fig. 5) and :mod:`tetherperch.physics.design` (taut wrap, free length). Fast
(a few ms): no ODE solve, the wrap times come from the quadrature of
:func:`~tetherperch.physics.wrapping.wrap_time_batch`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tetherperch.config import ConfigError, Scenario
from tetherperch.physics import tether, wrapping
from tetherperch.physics.design import (
    PAPER_CONTACT_ANGLE_RAD,
    PAPER_WRAP_TIME_S,
    free_length_after_wraps_m,
    taut_wrap,
)

__all__ = ["DesignSummary", "design_summary"]


@dataclass(frozen=True)
class DesignSummary:
    """One design, SI units; wrap times are inf where the wraps do not complete."""

    min_tether_length_m: float  # Eq. 2, L = 2 n d pi for the scenario's wraps
    length_ok: bool  # tether.length_m >= min_tether_length_m
    wraps: int  # the scenario's wraps n
    wraps_to_hold: int  # fewest wraps whose capstan ratio holds the drone on the weight
    holding_margin: float  # weight g exp(mu 2 pi n) / (drone g) at n wraps; > 1 holds
    holds: bool  # holding_margin >= 1
    contact_angle_rad: float  # theta minimising the weight's energy at contact (pi/2)
    contact_speed_mps: float  # Eq. 1 speed at contact_angle_rad
    contact_energy_j_kg: float  # the weight's energy per kg there (v^2/2 + g z, Eq. 1 speed)
    min_speed_contact_angle_rad: float  # theta minimising the Eq. 1 speed instead (0)
    min_speed_contact_speed_mps: float  # Eq. 1 speed there
    min_speed_contact_energy_j_kg: float  # the weight's energy per kg there
    paper_contact_angle_rad: float  # pi/2, §III-A
    paper_contact_speed_mps: float  # Eq. 1 speed at pi/2
    taut_contact_speed_mps: float  # least speed keeping the tether taut over n wraps
    contact_speed_used_mps: float  # approach.wrap_margin x taut_contact_speed_mps
    wrap_time_s: float  # gravity, at contact_speed_used_mps, contact_angle_rad; inf: no wrap
    wrap_time_taut_s: float  # gravity, at taut_contact_speed_mps, contact_angle_rad
    wrap_time_eq1_speed_s: float  # gravity, at contact_speed_mps: inf (slack before the top)
    wrap_time_gravity_free_s: float  # closed form at contact_speed_mps
    paper_wrap_time_gravity_free_s: float  # closed form at paper_contact_speed_mps
    paper_taut_contact_speed_mps: float  # least taut-wrap speed at pi/2
    paper_angle_wrap_time_s: float  # gravity, at paper_taut_contact_speed_mps, pi/2
    paper_wrap_time_s: float  # 1.6 s, §V-A
    l1_m: float  # contact point -> weight at first contact
    l2_m: float  # free tether when the weight passes over the top
    drone_side_length_m: float  # drone -> contact point (the free length after wrapping)
    free_length_after_wraps_m: float  # weight's side left free after n wraps
    drone_y_m: float  # drone (tether attachment) at first contact, relative to the branch
    drone_z_m: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of Python scalars; non-finite floats become None (JSON-safe)."""
        out: dict[str, Any] = {}
        for key, value in asdict(self).items():
            if isinstance(value, float) and not math.isfinite(value):
                value = None
            out[key] = value
        return out


@functools.lru_cache(maxsize=64)
def design_summary(sc: Scenario) -> DesignSummary:
    """Summarise the scenario's tether, branch and drone as one design (§III-A, §V-A).

    Args:
        sc: the Scenario; reads ``branch.diameter_m``, ``tether.length_m``, ``.wraps``,
            ``.weight_mass_kg``, ``.friction_coefficient``, ``drone.mass_kg`` and
            ``world.gravity_mps2``.

    Returns:
        The :class:`DesignSummary`.
    """
    g = sc.world.gravity_mps2
    d, r = sc.branch.diameter_m, sc.branch.radius_m
    length, n = sc.tether.length_m, sc.tether.wraps
    load, hold = sc.drone.mass_kg * g, sc.tether.weight_mass_kg * g
    mu = sc.tether.friction_coefficient
    frac = sc.approach.contact_fraction
    need = float(tether.min_tether_length(d, n))
    margin = float(tether.holding_margin(load, hold, mu, n))
    opt = tether.optimal_contact_angle(length, d, g, contact_fraction=frac)
    fast = tether.optimal_contact_angle(
        length, d, g, contact_fraction=frac, objective=tether.ContactObjective.SPEED
    )
    theta = float(opt.contact_angle_rad)
    geo = tether.contact_geometry(theta if math.isfinite(theta) else 0.0, length, d, frac)
    paper = tether.contact_geometry(PAPER_CONTACT_ANGLE_RAD, length, d, frac)
    l1 = float(geo.l1_m)
    paper_speed = _f(
        tether.contact_speed(paper.l1_m, paper.l2_m, d, PAPER_CONTACT_ANGLE_RAD, g)
        if np.isfinite(paper.l2_m)
        else math.nan
    )
    speed = float(opt.contact_speed_mps)
    lf = free_length_after_wraps_m(l1, n, r)
    taut, t_taut = taut_wrap(r, l1, n, theta, g)
    paper_taut, paper_t_taut = taut_wrap(r, l1, n, PAPER_CONTACT_ANGLE_RAD, g)
    used = taut * sc.approach.wrap_margin
    t_eq1 = t_used = t_free = t_free_paper = math.inf
    if lf > 0.0 and math.isfinite(speed):
        t_eq1, t_used = (
            _f(wrapping.wrap_time_batch(r, l1, v, n, contact_angle_rad=theta, gravity_mps2=g))
            for v in (speed, used)
        )
        t_free = _f(wrapping.wrap_time_gravity_free(r, l1, speed, n))
    if lf > 0.0 and math.isfinite(paper_speed):
        t_free_paper = _f(wrapping.wrap_time_gravity_free(r, l1, paper_speed, n))
    return DesignSummary(
        min_tether_length_m=need,
        length_ok=bool(length >= need),
        wraps=int(n),
        wraps_to_hold=_wraps_to_hold(sc),
        holding_margin=margin,
        holds=bool(margin >= 1.0),
        contact_angle_rad=theta,
        contact_speed_mps=speed,
        contact_energy_j_kg=_f(opt.contact_energy_j_kg),
        min_speed_contact_angle_rad=_f(fast.contact_angle_rad),
        min_speed_contact_speed_mps=_f(fast.contact_speed_mps),
        min_speed_contact_energy_j_kg=_f(fast.contact_energy_j_kg),
        paper_contact_angle_rad=PAPER_CONTACT_ANGLE_RAD,
        paper_contact_speed_mps=paper_speed,
        taut_contact_speed_mps=taut,
        contact_speed_used_mps=used,
        wrap_time_s=t_used,
        wrap_time_taut_s=t_taut,
        wrap_time_eq1_speed_s=t_eq1,
        wrap_time_gravity_free_s=t_free,
        paper_wrap_time_gravity_free_s=t_free_paper,
        paper_taut_contact_speed_mps=paper_taut,
        paper_angle_wrap_time_s=paper_t_taut,
        paper_wrap_time_s=PAPER_WRAP_TIME_S,
        l1_m=l1,
        l2_m=_f(geo.l2_m),
        drone_side_length_m=_f(geo.drone_side_m),
        free_length_after_wraps_m=lf,
        drone_y_m=_f(geo.drone_y_m),
        drone_z_m=_f(geo.drone_z_m),
    )


def _wraps_to_hold(sc: Scenario) -> int:
    """Fewest wraps whose capstan ratio holds the drone on the weight (§III-A, [28]).

    Raises:
        ConfigError: no number of wraps up to ``tether.MAX_WRAPS_TO_HOLD`` holds (mu = 0
            with a drone heavier than the weight, or mu so small that n is astronomical):
            "none holds" is the answer, not an integer (docs/assumptions.md).
    """
    g, t = sc.world.gravity_mps2, sc.tether
    load, hold, mu = sc.drone.mass_kg * g, t.weight_mass_kg * g, t.friction_coefficient
    exact = float(tether.exact_wraps_to_hold(load, hold, mu))
    if exact > tether.MAX_WRAPS_TO_HOLD:
        need = "has no solution at mu = 0" if mu == 0.0 else f"needs n = {exact:.3g}"
        raise ConfigError(
            f"tether.friction_coefficient = {mu:g}: no number of wraps up to "
            f"{tether.MAX_WRAPS_TO_HOLD:g} holds the {sc.drone.mass_kg:g} kg drone on the "
            f"{t.weight_mass_kg:g} kg weight (exp(2 pi mu n) >= {load / hold:.3g} {need}); "
            "expected mu >= "
            f"{math.log(load / hold) / (2.0 * math.pi * tether.MAX_WRAPS_TO_HOLD):.3g} "
            f"or a weight of at least {sc.drone.mass_kg:g} kg"
        )
    return int(tether.wraps_to_hold(load, hold, mu))


def _f(x) -> float:
    return float(np.asarray(x))
