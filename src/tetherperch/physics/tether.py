"""Tether design: Eq. 1 contact energy and speed, Eq. 2 tether length, capstan holding.

Paper §III-A. All functions are pure and broadcast over numpy arrays. The geometry behind
Eq. 1 (what L1, L2 and theta are) is derived in ``docs/geometry.md``; in short, in the
vertical y-z plane with the branch axis at the origin and the drone coming from -y:

- at first contact the tether is straight and tangent to the branch at the contact point
  C = (d/2)(-sin theta, -cos theta), theta measured from the bottom of the branch towards
  the drone; the drone is up-stream on the tether, the weight down-stream;
- L1 is the free tether from C to the weight at first contact, so the weight is
  L1 sin theta + (d/2) cos theta below the branch axis;
- L2 is the free tether when the weight passes over the top of the branch, where it is
  sqrt(L2^2 + (d/2)^2) above the axis; L1 - L2 is the rope wrapped in between (no slip);
- Eq. 1 is then the energy balance of the weight rising from the first to the second
  position, v^2 / (2 g) = height gained, with zero speed left at the top.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike

from tetherperch.constants import STANDARD_GRAVITY_MPS2
from tetherperch.physics import wrapping
from tetherperch.physics.wrapping import checked_array

__all__ = [
    "MAX_WRAPS_TO_HOLD",
    "ContactGeometry",
    "ContactObjective",
    "ContactOptimum",
    "ReachableRegion",
    "capstan_ratio",
    "contact_energy_j_kg",
    "contact_geometry",
    "contact_height",
    "contact_speed",
    "exact_wraps_to_hold",
    "holding_margin",
    "min_tether_length",
    "optimal_contact_angle",
    "reachable_region",
    "wraps_to_hold",
]

#: Share of the tether on the drone's side of the first contact point. Eq. 2 (L = 2 n pi d,
#: twice the rope n wraps take) and §III-B / §V-B (the drone flips from L/2 beside the
#: branch) both put first contact at the middle of the tether.
DEFAULT_CONTACT_FRACTION = 0.5


def min_tether_length(diameter_m: ArrayLike, wraps: ArrayLike) -> np.ndarray:
    """Eq. 2: the shortest tether that makes ``wraps`` turns, L = 2 n d pi.

    Args:
        diameter_m: branch diameter d [m].
        wraps: number of wraps n.

    Returns:
        L [m], broadcast over the inputs.
    """
    return 2.0 * np.asarray(wraps, dtype=float) * np.asarray(diameter_m, dtype=float) * np.pi


# ---------------------------------------------------------------------------- Eq. 1


def contact_height(
    l1_m: ArrayLike, l2_m: ArrayLike, diameter_m: ArrayLike, theta_rad: ArrayLike
) -> np.ndarray:
    """Eq. 1, right side as printed: sqrt(L2^2 + (d/2)^2) + L1 sin(theta) + (d/2) cos(theta).

    The height the weight must gain between first contact and passing over the top of the
    branch (§III-A): v^2 / (2 g) equals it.

    Args:
        l1_m: free tether from the contact point to the weight at first contact, L1 [m].
        l2_m: free tether when the weight passes over the top, L2 [m].
        diameter_m: branch diameter d [m].
        theta_rad: contact angle theta [rad].

    Returns:
        Height [m], broadcast over the inputs.
    """
    l1 = checked_array("l1_m", l1_m)
    l2 = checked_array("l2_m", l2_m)
    half = 0.5 * checked_array("diameter_m", diameter_m, strict=True)
    theta = checked_array("theta_rad", theta_rad, low=-np.inf)
    return np.sqrt(l2**2 + half**2) + l1 * np.sin(theta) + half * np.cos(theta)


def contact_speed(
    l1_m: ArrayLike,
    l2_m: ArrayLike,
    diameter_m: ArrayLike,
    theta_rad: ArrayLike,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Eq. 1 solved for v: the weight's speed at first contact, sqrt(2 g h).

    Args:
        l1_m, l2_m, diameter_m, theta_rad: as in :func:`contact_height`.
        gravity_mps2: g [m/s^2].

    Returns:
        v [m/s], broadcast over the inputs.
    """
    g = checked_array("gravity_mps2", gravity_mps2, strict=True)
    return np.sqrt(2.0 * g * contact_height(l1_m, l2_m, diameter_m, theta_rad))


# ---------------------------------------------------------------------------- Fig. 3 geometry


@dataclass(frozen=True)
class ContactGeometry:
    """Fig. 3 read as in the module docstring; arrays broadcast from the inputs [m, rad]."""

    theta_rad: np.ndarray  # contact angle, from the bottom towards the drone
    l1_m: np.ndarray  # contact point -> weight at first contact
    l2_m: np.ndarray  # free tether when the weight passes over the top; nan if it cannot
    drone_side_m: np.ndarray  # drone -> contact point (not wrapped)
    wrap_to_top_rad: np.ndarray  # angle wrapped between first contact and over-the-top
    contact_y_m: np.ndarray  # contact point C (y, z)
    contact_z_m: np.ndarray
    drone_y_m: np.ndarray  # tether attachment of the drone at first contact
    drone_z_m: np.ndarray
    weight_y_m: np.ndarray  # weight at first contact
    weight_z_m: np.ndarray
    top_z_m: np.ndarray  # height of the weight over the top, sqrt(L2^2 + (d/2)^2)


def _l2_over_top(l1, r, theta):
    """Solve L2 + r atan(r / L2) = L1 - r (pi/2 + theta) for L2 (no slip from C to the top).

    From C the tangency point travels pi/2 + theta to the far side, then atan(r/L2) more
    until the weight is straight above the axis. The left side grows from r pi/2 (L2 -> 0),
    so there is no solution (nan) when L1 <= r (pi + theta): the rope runs out first.
    """
    c = l1 - r * (0.5 * np.pi + theta)
    ok = c > 0.5 * np.pi * r
    c = np.where(ok, c, np.pi * r)
    x = 0.5 * (c + np.sqrt(np.maximum(c**2 - 4.0 * r**2, 0.0))) + 1e-3 * r  # x + r^2/x = c
    x, r, c = (a.copy() for a in np.broadcast_arrays(x, r, c))
    live = np.arange(x.size)
    xf, rf, cf = x.reshape(-1), r.reshape(-1), c.reshape(-1)
    for _ in range(30):  # Newton: g(x) = x + r atan(r/x) is increasing and convex
        xi, ri, ci = xf[live], rf[live], cf[live]
        step = np.maximum(xi - (xi + ri * np.arctan(ri / xi) - ci) / (xi**2 / (xi**2 + ri**2)),
                          1e-12 * ri)  # fmt: skip
        xf[live] = step
        # an element at its fixed point stays there: only the others step again (same bits)
        live = live[step != xi]
        if not live.size:
            break
    return np.where(ok, x, np.nan)


def contact_geometry(
    theta_rad: ArrayLike,
    tether_length_m: ArrayLike,
    diameter_m: ArrayLike,
    contact_fraction: ArrayLike = DEFAULT_CONTACT_FRACTION,
) -> ContactGeometry:
    """L1, L2 and the positions of drone, contact point and weight at first contact (Fig. 3).

    Args:
        theta_rad: contact angle theta [rad] in [0, pi/2] (§III-A bounds).
        tether_length_m: tether length L [m].
        diameter_m: branch diameter d [m].
        contact_fraction: share of L on the drone's side of the contact point, in (0, 1).

    Returns:
        The :class:`ContactGeometry`; ``l2_m`` is nan where the weight's side is too short
        to reach over the top.
    """
    theta = checked_array("theta_rad", theta_rad, high=0.5 * np.pi)
    length = checked_array("tether_length_m", tether_length_m, strict=True)
    r = 0.5 * checked_array("diameter_m", diameter_m, strict=True)
    frac = checked_array("contact_fraction", contact_fraction, strict=True, high=1.0)
    theta, length, r, frac = np.broadcast_arrays(theta, length, r, frac)
    drone_side = frac * length
    l1 = length - drone_side
    l2 = _l2_over_top(l1, r, theta)
    sin, cos = np.sin(theta), np.cos(theta)
    cy, cz = -r * sin, -r * cos
    return ContactGeometry(
        theta_rad=theta,
        l1_m=l1,
        l2_m=l2,
        drone_side_m=drone_side,
        wrap_to_top_rad=0.5 * np.pi + theta + np.arctan(r / l2),
        contact_y_m=cy,
        contact_z_m=cz,
        drone_y_m=cy - drone_side * cos,
        drone_z_m=cz + drone_side * sin,
        weight_y_m=cy + l1 * cos,
        weight_z_m=cz - l1 * sin,
        top_z_m=np.sqrt(l2**2 + r**2),
    )


class ContactObjective(StrEnum):
    """What the contact angle minimises (§III-A)."""

    #: the weight's energy at first contact, kinetic plus potential about the branch axis,
    #: at the Eq. 1 speed: "the energy of the tether with the sensor weight" (the paper's)
    ENERGY = "energy"
    #: the Eq. 1 contact speed itself
    SPEED = "speed"


@dataclass(frozen=True)
class ContactOptimum:
    """The contact angle that minimises an objective of Eq. 1, and what it gives."""

    objective: ContactObjective
    contact_angle_rad: np.ndarray  # theta* in [0, pi/2]; nan if no angle gets over the top
    contact_speed_mps: np.ndarray  # Eq. 1 speed at theta*
    contact_energy_j_kg: np.ndarray  # the weight's energy per kg at theta*, Eq. 1 speed
    l1_m: np.ndarray  # L1 at theta*
    l2_m: np.ndarray  # L2 at theta*


def _eq1_speed(theta, length, d, frac, g):
    return _geometry_speed(contact_geometry(theta, length, d, frac), d, theta, g)


def _geometry_speed(geo, d, theta, g):
    """The Eq. 1 speed of a computed :class:`ContactGeometry`; nan where L2 is."""
    return np.sqrt(
        2.0 * g * contact_height(geo.l1_m, np.nan_to_num(geo.l2_m), d, theta)
    ) + np.where(np.isnan(geo.l2_m), np.nan, 0.0)


def contact_energy_j_kg(theta, length, d, frac, g, speed_mps=None) -> np.ndarray:
    """The weight's energy per kg at first contact: v^2 / 2 + g z_w, z about the branch axis
    (Fig. 3: z_w = -(d/2 cos theta + L1 sin theta)); v the Eq. 1 speed unless given. At the
    Eq. 1 speed it equals g sqrt(L2^2 + (d/2)^2), the height over the top (Eq. 1 is this
    energy balance, docs/geometry.md)."""
    geo = contact_geometry(theta, length, d, frac)
    v = _geometry_speed(geo, d, theta, g) if speed_mps is None else np.asarray(speed_mps)
    return 0.5 * v**2 + g * geo.weight_z_m


def _objective(kind, theta, length, d, frac, g):
    if kind is ContactObjective.SPEED:
        return _eq1_speed(theta, length, d, frac, g)
    return contact_energy_j_kg(theta, length, d, frac, g)


def optimal_contact_angle(
    tether_length_m: ArrayLike,
    diameter_m: ArrayLike,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
    *,
    contact_fraction: ArrayLike = DEFAULT_CONTACT_FRACTION,
    objective: ContactObjective | str = ContactObjective.ENERGY,
    n_grid: int = 257,
) -> ContactOptimum:
    """The theta on [0, pi/2] that minimises ``objective`` of Eq. 1 (§III-A).

    A dense grid of ``n_grid`` angles, then golden-section refinement in the bracket of the
    best grid point, vectorised over the broadcast inputs.

    - ``energy`` (default, the paper's objective): the weight's energy at contact is
      g sqrt(L2^2 + r^2), and L2 shrinks as theta grows (no slip from the contact to the
      top), so the optimum is pi/2, as the paper states, for every design that wraps.
    - ``speed``: the Eq. 1 speed alone is lowest at 0 (the right side at fixed L1, L2 is
      concave in theta and theta = pi/2 costs L1 - d/2 more height, docs/geometry.md).

    Args:
        tether_length_m: tether length L [m].
        diameter_m: branch diameter d [m].
        gravity_mps2: g [m/s^2].
        contact_fraction: share of L on the drone's side of the contact point.
        objective: a :class:`ContactObjective` or its value.
        n_grid: grid size, >= 3.

    Returns:
        The :class:`ContactOptimum`, arrays of the broadcast input shape.
    """
    if n_grid < 3:
        raise ValueError(f"n_grid = {n_grid!r}: expected >= 3")
    try:
        kind = ContactObjective(objective)
    except ValueError:
        raise ValueError(
            f"objective = {objective!r}: expected one of {', '.join(ContactObjective)}"
        ) from None
    length = checked_array("tether_length_m", tether_length_m, strict=True)
    d = checked_array("diameter_m", diameter_m, strict=True)
    frac = checked_array("contact_fraction", contact_fraction, strict=True, high=1.0)
    g = float(checked_array("gravity_mps2", gravity_mps2, strict=True))
    length, d, frac = (a[..., None] for a in np.broadcast_arrays(length, d, frac))

    def f(theta):
        return np.nan_to_num(_objective(kind, theta, length, d, frac, g), nan=np.inf)

    grid = np.linspace(0.0, 0.5 * np.pi, n_grid)
    i = np.argmin(f(grid), axis=-1)[..., None]
    step = grid[1] - grid[0]
    lo = np.maximum(grid[i] - step, 0.0)
    hi = np.minimum(grid[i] + step, 0.5 * np.pi)
    ratio = 0.5 * (np.sqrt(5.0) - 1.0)
    for _ in range(40):  # golden section on [lo, hi]
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        fa, fb = f(a), f(b)
        hi, lo = np.where(fa < fb, b, hi), np.where(fa < fb, lo, a)
    cands = np.concatenate([0.5 * (lo + hi), grid[i]], axis=-1)
    value = f(cands)
    j = np.argmin(value, axis=-1)[..., None]
    theta = np.take_along_axis(cands, j, axis=-1)
    best = np.take_along_axis(value, j, axis=-1)
    theta = np.where(np.isfinite(best), theta, np.nan)[..., 0]
    nan = np.isnan(theta)
    th = np.nan_to_num(theta)
    l0, d0, f0 = length[..., 0], d[..., 0], frac[..., 0]
    geo = contact_geometry(th, l0, d0, f0)
    return ContactOptimum(
        objective=kind,
        contact_angle_rad=theta,
        contact_speed_mps=np.where(nan, np.nan, _eq1_speed(th, l0, d0, f0, g)),
        contact_energy_j_kg=np.where(nan, np.nan, contact_energy_j_kg(th, l0, d0, f0, g)),
        l1_m=np.where(nan, np.nan, geo.l1_m),
        l2_m=np.where(nan, np.nan, geo.l2_m),
    )


# ---------------------------------------------------------------------------- capstan


def capstan_ratio(friction_coefficient: ArrayLike, wraps: ArrayLike) -> np.ndarray:
    """Euler-Eytelwein (capstan) ratio exp(mu 2 pi n) of the wrapped tether (§III-A, [28]).

    Args:
        friction_coefficient: tether-on-branch friction coefficient mu (>= 0).
        wraps: number of wraps n (>= 0).

    Returns:
        T_load / T_hold that the wraps can sustain, broadcast over the inputs.
    """
    mu = checked_array("friction_coefficient", friction_coefficient)
    n = checked_array("wraps", wraps)
    return np.exp(mu * 2.0 * np.pi * n)


def polygon_friction_coefficient(
    friction_coefficient: ArrayLike,
    branch_radius_m: ArrayLike,
    rope_radius_m: ArrayLike,
    chord_m: ArrayLike,
) -> np.ndarray:
    """The friction coefficient a wrap of straight rigid chords holds with (the twin's rope).

    A rope of capsules lies on the branch as a polygon: its centre line at rho = r_b + the
    rope's radius, each capsule a chord of length l subtending theta = 2 asin(l / (2 rho)).
    Turning about the branch, a chord slides at the branch's surface by
    rho tan(theta/2) / (theta/2) per radian while the friction works at r_b, so the capstan
    (Euler-Eytelwein, §III-A) holds as if mu were mu r_b / (rho tan(theta/2) / (theta/2)):
    mu r_b / rho for a continuous cord of the same thickness. docs/flip.md.

    Args:
        friction_coefficient: mu of the rope on the branch (>= 0).
        branch_radius_m: r_b [m] (> 0).
        rope_radius_m: the rope's radius [m] (>= 0).
        chord_m: capsule length l [m] (> 0, at most 2 rho).

    Returns:
        The effective mu, broadcast over the inputs.
    """
    mu = checked_array("friction_coefficient", friction_coefficient)
    rb = checked_array("branch_radius_m", branch_radius_m, strict=True)
    rho = rb + checked_array("rope_radius_m", rope_radius_m)
    chord = checked_array("chord_m", chord_m, strict=True)
    if np.any(chord > 2.0 * rho):
        raise ValueError(f"chord_m = {np.max(chord):g}: expected at most 2 (r_b + rope radius)")
    half = np.arcsin(0.5 * chord / rho)
    return mu * rb / (rho * np.tan(half) / half)


def wraps_to_hold(
    load_n: ArrayLike, hold_n: ArrayLike, friction_coefficient: ArrayLike
) -> np.ndarray:
    """Fewest whole wraps n >= 1 with hold exp(mu 2 pi n) >= load (Euler-Eytelwein).

    Args:
        load_n: force on the loaded end, the drone's weight m g [N].
        hold_n: force on the holding end, the sensor weight's weight [N].
        friction_coefficient: mu (>= 0).

    Returns:
        n (integer array), broadcast over the inputs.

    Raises:
        ValueError: a bad input, or no n up to :data:`MAX_WRAPS_TO_HOLD` holds (mu = 0 with
            load > hold, or mu so small that n would be astronomically large: mu = 1e-300
            needs 1e299 wraps, beyond any integer type).
    """
    exact = exact_wraps_to_hold(load_n, hold_n, friction_coefficient)
    if np.any(exact > MAX_WRAPS_TO_HOLD):
        worst = float(np.max(exact))
        raise ValueError(
            f"friction_coefficient = {friction_coefficient!r}: no number of wraps up to "
            f"{MAX_WRAPS_TO_HOLD:g} holds (exp(mu 2 pi n) >= load_n / hold_n needs n = "
            f"{worst:.3g})"
        )
    # 1e-9 absorbs rounding when the exact n is an integer.
    return np.maximum(np.ceil(exact - 1e-9), 1.0).astype(int)


#: The most wraps :func:`wraps_to_hold` counts: a million turns of a 20 mm branch are 63 km
#: of tether; past it (and at mu = 0) the answer is "none holds", not an integer
#: (docs/assumptions.md).
MAX_WRAPS_TO_HOLD = 1e6


def exact_wraps_to_hold(
    load_n: ArrayLike, hold_n: ArrayLike, friction_coefficient: ArrayLike
) -> np.ndarray:
    """The real n with hold exp(mu 2 pi n) = load, ln(load / hold) / (2 pi mu) (capstan);
    0 where the weight alone holds (load <= hold), inf where no n does (mu = 0)."""
    load = checked_array("load_n", load_n, strict=True)
    hold = checked_array("hold_n", hold_n, strict=True)
    mu = checked_array("friction_coefficient", friction_coefficient)
    load, hold, mu = np.broadcast_arrays(load, hold, mu)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        exact = np.log(load / hold) / (2.0 * np.pi * mu)
    return np.where(load > hold, np.where(mu > 0.0, exact, np.inf), 0.0)


def holding_margin(
    load_n: ArrayLike, hold_n: ArrayLike, friction_coefficient: ArrayLike, wraps: ArrayLike
) -> np.ndarray:
    """Holding margin hold exp(mu 2 pi n) / load; above 1 the wraps hold (Euler-Eytelwein).

    Args:
        load_n: the drone's weight [N].
        hold_n: the sensor weight's weight [N].
        friction_coefficient: mu (>= 0).
        wraps: number of wraps n.

    Returns:
        The margin (dimensionless), broadcast over the inputs.
    """
    load = checked_array("load_n", load_n, strict=True)
    hold = checked_array("hold_n", hold_n, strict=True)
    return hold * capstan_ratio(friction_coefficient, wraps) / load


# ---------------------------------------------------------------------------- reach region


@dataclass(frozen=True)
class ReachableRegion:
    """Which (diameter, tether length, wraps) designs wrap and hold; arrays (n_d, n_L, n_w)."""

    diameters_m: np.ndarray  # (n_d,)
    tether_lengths_m: np.ndarray  # (n_L,)
    wraps: np.ndarray  # (n_w,)
    length_ok: np.ndarray  # Eq. 2: L >= 2 n d pi
    holds: np.ndarray  # capstan: the weight's side holds the drone
    contact_angle_rad: np.ndarray  # optimal theta of Eq. 1
    contact_speed_mps: np.ndarray  # Eq. 1 speed at that angle [m/s]
    taut_speed_mps: np.ndarray  # least speed keeping the tether taut over n wraps [m/s]
    speed_used_mps: np.ndarray  # contact speed the wrap dynamics were run with [m/s]
    wraps_complete: np.ndarray  # the n wraps complete at speed_used with gravity
    wrap_time_s: np.ndarray  # first contact -> n wraps [s]; inf where they do not complete
    reachable: np.ndarray  # length_ok & holds & wraps_complete


def reachable_region(
    diameters_m: ArrayLike,
    tether_lengths_m: ArrayLike,
    wraps: ArrayLike,
    drone_mass_kg: float,
    weight_mass_kg: float,
    friction_coefficient: float,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
    *,
    contact_fraction: float = DEFAULT_CONTACT_FRACTION,
    speed_factor: float = 1.0,
    contact_speed_mps: float | None = None,
    taut_margin: float | None = None,
) -> ReachableRegion:
    """The reachable design region (§III-A, Fig. 5) on the grid diameters x lengths x wraps.

    Each design gets the Eq. 1 speed at its optimal contact angle; the wrap dynamics (with
    gravity) then run at ``speed_factor`` times that speed, at ``taut_margin`` times each
    design's least taut-wrap speed when it is given (the approach's ``wrap_margin``), or at
    ``contact_speed_mps`` when that is given (what the drone can deliver). At the Eq. 1
    speed itself (factor 1) no wrap completes: Eq. 1 leaves no speed at the top, and a taut
    tether over the top needs v^2 >= g l there (``taut_speed_mps``; see ``docs/geometry.md``).

    Args:
        diameters_m: branch diameters, shape (n_d,) [m].
        tether_lengths_m: tether lengths, shape (n_L,) [m].
        wraps: wrap counts, shape (n_w,).
        drone_mass_kg: the drone's mass hanging on the loaded end [kg].
        weight_mass_kg: the sensor weight on the holding end [kg].
        friction_coefficient: tether-on-branch mu.
        gravity_mps2: g [m/s^2].
        contact_fraction: share of L on the drone's side of the contact point.
        speed_factor: multiplies the Eq. 1 speed for the wrap dynamics.
        contact_speed_mps: a fixed contact speed instead [m/s].
        taut_margin: the contact speed over each design's least taut-wrap speed instead.

    Returns:
        The :class:`ReachableRegion`.
    """
    d = checked_array("diameters_m", diameters_m, strict=True).reshape(-1)
    length = checked_array("tether_lengths_m", tether_lengths_m, strict=True).reshape(-1)
    n = checked_array("wraps", wraps, strict=True).reshape(-1)
    g = float(checked_array("gravity_mps2", gravity_mps2, strict=True))
    factor = float(checked_array("speed_factor", speed_factor, strict=True))
    shape = (d.size, length.size, n.size)
    dd, ll, nn = d[:, None, None], length[None, :, None], n[None, None, :]
    length_ok = np.broadcast_to(ll >= min_tether_length(dd, nn), shape)
    load = checked_array("drone_mass_kg", drone_mass_kg, strict=True) * g
    hold = checked_array("weight_mass_kg", weight_mass_kg, strict=True) * g
    holds = np.broadcast_to(holding_margin(load, hold, friction_coefficient, nn) >= 1.0, shape)
    opt = optimal_contact_angle(ll[..., 0], dd[..., 0], g, contact_fraction=contact_fraction)
    theta = np.broadcast_to(opt.contact_angle_rad[..., None], shape)
    eq1 = np.broadcast_to(opt.contact_speed_mps[..., None], shape)
    l1 = np.broadcast_to(((1.0 - contact_fraction) * ll), shape)
    valid = np.isfinite(theta)
    th = np.where(valid, theta, 0.0)
    rr = np.broadcast_to(0.5 * dd, shape)
    taut = np.where(valid, wrapping.taut_wrap_speed(rr, l1, nn, th, g), np.inf)
    if taut_margin is not None:
        margin = float(checked_array("taut_margin", taut_margin, strict=True))
        used = np.where(valid & np.isfinite(taut), margin * taut, np.nan)
    elif contact_speed_mps is None:
        used = np.where(valid, factor * eq1, np.nan)
    else:
        used = np.full(
            shape, float(checked_array("contact_speed_mps", contact_speed_mps, strict=True))
        )
    time = np.full(shape, np.inf)
    n_full = np.broadcast_to(nn, shape)
    run = valid & np.isfinite(used)  # no taut-wrap speed: the rope runs out, no wrap time
    time[run] = wrapping.wrap_time_batch(
        rr[run],
        l1[run],
        used[run],
        n_full[run],
        contact_angle_rad=th[run],
        gravity_mps2=g,
    )
    complete = np.isfinite(time)
    return ReachableRegion(
        diameters_m=d,
        tether_lengths_m=length,
        wraps=n,
        length_ok=length_ok.copy(),
        holds=holds.copy(),
        contact_angle_rad=theta.copy(),
        contact_speed_mps=eq1.copy(),
        taut_speed_mps=taut,
        speed_used_mps=used,
        wraps_complete=complete,
        wrap_time_s=time,
        reachable=length_ok & holds & complete,
    )
