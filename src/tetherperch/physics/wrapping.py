"""Wrap dynamics: the sensor weight on a taut tether winding around the branch (Fig. 5).

Paper §V-A / Fig. 5: the waiting time from the first contact of the tether with the branch
to the end of the n-th loop. The model (derivation and figure in ``docs/geometry.md``):

- The branch is a fixed cylinder of radius r along the world x axis; the problem lives in
  the vertical y-z plane, gravity along -z. The drone approaches from -y.
- The tether is inextensible, massless and does not slip on the branch once it touches it.
  The free (unwrapped) part is straight and tangent to the branch at the tangency point of
  polar angle psi = atan2(z, y). The weight winds counter-clockwise (y towards z), so psi
  grows: psi = psi0 + phi, with phi the wrapped angle, and the free length is
  l = l0 - r phi.
- First contact is at the contact angle theta of Eq. 1, measured on the drone's side from
  the bottom of the branch: psi0 = 3 pi / 2 - theta (theta = 0: tangency at the bottom,
  free tether horizontal; theta = pi/2: tangency at the side facing the drone, the weight
  straight below it).
- At first contact the weight moves with speed v perpendicular to the free tether.

Weight position p = r e_r(psi) + l e_t(psi), e_r = (cos psi, sin psi), e_t = (-sin psi,
cos psi); its velocity is -l phi' e_r, so its speed is l phi'. The Lagrangian
1/2 m l^2 phi'^2 - m g (r sin psi + l cos psi) gives

    phi'' = (r phi'^2 + g sin psi) / l,      T / m = l phi'^2 - g cos psi,

with T the tether tension. The model holds while T >= 0; when T would drop below zero
the tether goes slack and the weight leaves the branch in free flight: the wrap is reported
as failed (conservative). Energy conservation makes the motion separable:
v(phi)^2 = v0^2 - 2 g (z(phi) - z0), so the wrap time is the quadrature
int_0^{2 pi n} l / v dphi; :func:`wrap_time_batch` uses it (with an exact tension check)
for grids, :func:`wrap_time` and :func:`wrap_trajectory` integrate the ODE with
``scipy.integrate.solve_ivp``. Without gravity both reduce to
(l0^2 - lf^2) / (2 r v), lf = l0 - 2 pi n r.

All functions are pure; the batch functions broadcast over numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from tetherperch.constants import STANDARD_GRAVITY_MPS2
from tetherperch.errors import DegenerateInputError

__all__ = [
    "WrapTrajectory",
    "checked_array",
    "taut_wrap_speed",
    "wrap_energy_per_mass",
    "wrap_rhs",
    "wrap_start_angle",
    "wrap_tension_per_mass",
    "wrap_time",
    "wrap_time_batch",
    "wrap_time_gravity_free",
    "wrap_time_grid",
    "wrap_trajectory",
]

_TWO_PI = 2.0 * np.pi
#: Gauss-Legendre nodes per panel and panels per wrap of the quadrature in wrap_time_batch.
_GL_NODES = 8
_PANELS_PER_WRAP = 8

# ---------------------------------------------------------------------------- input checks


def checked_array(
    name: str,
    value: ArrayLike,
    *,
    low: float = 0.0,
    strict: bool = False,
    high: float | None = None,
    unit: str = "",
) -> np.ndarray:
    """``value`` as a float array, or DegenerateInputError (a ValueError) naming ``name`` and the
    bound it breaks."""
    arr = np.asarray(value, dtype=float)
    bad = ~np.isfinite(arr)
    want = "finite numbers"
    if not np.any(bad):
        bad = arr <= low if strict else arr < low
        want = f"{'>' if strict else '>='} {low:g}{unit}"
    if not np.any(bad) and high is not None:
        bad, want = arr > high, f"<= {high:g}{unit}"
    if np.any(bad):
        got = f"= {float(arr):g}" if arr.ndim == 0 else f"contains {float(arr[bad].flat[0]):g}"
        raise DegenerateInputError(f"{name} {got}: expected {want}")
    return arr


def _positive(name: str, value: ArrayLike) -> np.ndarray:
    return checked_array(name, value, strict=True)


def _nonnegative(name: str, value: ArrayLike) -> np.ndarray:
    return checked_array(name, value)


def _angle(name: str, value: ArrayLike) -> np.ndarray:
    return checked_array(name, value, high=0.5 * np.pi, unit=" rad (§III-A: theta in [0, pi/2])")


# ---------------------------------------------------------------------------- the model


def wrap_start_angle(contact_angle_rad: ArrayLike) -> np.ndarray:
    """Polar angle psi0 of the first tangency point for the Eq. 1 contact angle theta.

    Args:
        contact_angle_rad: theta of Eq. 1 [rad], in [0, pi/2], measured from the bottom of
            the branch towards the drone (§III-A).

    Returns:
        psi0 = 3 pi / 2 - theta [rad], the angle of the tangency point from +y towards +z.
    """
    return 1.5 * np.pi - _angle("contact_angle_rad", contact_angle_rad)


def _free_length(radius_m: ArrayLike, free_length_m: ArrayLike, phi: np.ndarray) -> np.ndarray:
    """l = l0 - r phi: the unwrapped tether after winding phi onto the branch (no slip)."""
    return np.asarray(free_length_m, dtype=float) - np.asarray(radius_m, dtype=float) * phi


def _height(radius_m, l0_m, psi0, phi):
    """Height z of the weight above the branch axis after wrapping phi [m]."""
    psi = psi0 + phi
    return radius_m * np.sin(psi) + (l0_m - radius_m * phi) * np.cos(psi)


def wrap_rhs(
    phi_rad: ArrayLike,
    rate_rad_s: ArrayLike,
    radius_m: ArrayLike,
    free_length_m: ArrayLike,
    psi0_rad: ArrayLike,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Angular acceleration phi'' = (r phi'^2 + g sin psi) / l of the wrapping weight.

    Args:
        phi_rad: wrapped angle phi since first contact [rad].
        rate_rad_s: phi' [rad/s].
        radius_m: branch radius r [m].
        free_length_m: free length l0 at first contact [m].
        psi0_rad: polar angle of the first tangency point (:func:`wrap_start_angle`).
        gravity_mps2: g [m/s^2]; 0 switches gravity off.

    Returns:
        phi'' [rad/s^2], broadcast over the inputs.
    """
    phi = np.asarray(phi_rad, dtype=float)
    rate = np.asarray(rate_rad_s, dtype=float)
    length = _free_length(radius_m, free_length_m, phi)
    r = np.asarray(radius_m, dtype=float)
    return (r * rate**2 + gravity_mps2 * np.sin(np.asarray(psi0_rad, dtype=float) + phi)) / length


def wrap_tension_per_mass(
    phi_rad: ArrayLike,
    rate_rad_s: ArrayLike,
    radius_m: ArrayLike,
    free_length_m: ArrayLike,
    psi0_rad: ArrayLike,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Tether tension over the weight's mass, T/m = l phi'^2 - g cos psi [N/kg].

    Args:
        phi_rad, rate_rad_s, radius_m, free_length_m, psi0_rad, gravity_mps2: as in
            :func:`wrap_rhs`.

    Returns:
        T/m [N/kg = m/s^2]; negative means the tether would go slack.
    """
    phi = np.asarray(phi_rad, dtype=float)
    length = _free_length(radius_m, free_length_m, phi)
    return length * np.asarray(rate_rad_s, dtype=float) ** 2 - gravity_mps2 * np.cos(psi0_rad + phi)


def wrap_energy_per_mass(
    phi_rad: ArrayLike,
    rate_rad_s: ArrayLike,
    radius_m: ArrayLike,
    free_length_m: ArrayLike,
    psi0_rad: ArrayLike,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Kinetic plus potential energy over mass, 1/2 l^2 phi'^2 + g z [J/kg].

    Args:
        phi_rad, rate_rad_s, radius_m, free_length_m, psi0_rad, gravity_mps2: as in
            :func:`wrap_rhs`.

    Returns:
        E/m [J/kg], conserved by the dynamics.
    """
    phi = np.asarray(phi_rad, dtype=float)
    length = _free_length(radius_m, free_length_m, phi)
    kinetic = 0.5 * (length * np.asarray(rate_rad_s, dtype=float)) ** 2
    return kinetic + gravity_mps2 * _height(radius_m, free_length_m, psi0_rad, phi)


def wrap_time_gravity_free(
    radius_m: ArrayLike, free_length_m: ArrayLike, speed_mps: ArrayLike, wraps: ArrayLike
) -> np.ndarray:
    """Closed-form wrap time without gravity, (l0^2 - lf^2) / (2 r v), lf = l0 - 2 pi n r.

    Without gravity the weight's speed l phi' is constant, so dt = l dphi / v.

    Args:
        radius_m: branch radius r [m].
        free_length_m: free length l0 at first contact [m].
        speed_mps: weight speed v at first contact [m/s].
        wraps: number of wraps n (need not be an integer).

    Returns:
        Time [s]; inf where the tether is too short for n wraps (lf <= 0).
    """
    r = _positive("radius_m", radius_m)
    l0 = _positive("free_length_m", free_length_m)
    v = _positive("speed_mps", speed_mps)
    n = _positive("wraps", wraps)
    lf = l0 - _TWO_PI * n * r
    return np.where(lf > 0.0, (l0**2 - lf**2) / (2.0 * r * v), np.inf)


# ---------------------------------------------------------------------------- batch (quadrature)


def _taut_head(r, l0, psi0, n, g):
    """max over the wrap of 2 g (z - z0) + g l max(cos psi, 0): the v0^2 a taut wrap needs.

    h(psi) = 2 g z + g l cos psi has its maxima where 3 l sin psi + r cos psi = 0 just before
    each top psi = 2 pi k; those are found by Newton's method, clipped into the wrap's range.
    The max of z alone (no stall where cos psi < 0) is at psi = 2 pi k or the range's end.
    """
    psi_end = psi0 + _TWO_PI * n
    z0 = _height(r, l0, psi0, 0.0)
    if np.size(psi_end) == 0:
        return np.zeros(np.shape(psi_end))
    k_max = int(np.ceil(np.max(psi_end) / _TWO_PI))
    need = np.zeros(np.broadcast(r, l0, psi0, n).shape)
    for k in range(1, k_max + 1):
        top = _TWO_PI * k
        psi = np.full(need.shape, top)
        for _ in range(6):  # Newton on F = 3 l sin psi + r cos psi, F' = 3 l cos psi - 4 r sin psi
            length = l0 - r * (psi - psi0)
            f = 3.0 * length * np.sin(psi) + r * np.cos(psi)
            fp = 3.0 * length * np.cos(psi) - 4.0 * r * np.sin(psi)
            psi = psi - f / fp
        for cand in (np.clip(psi, psi0, psi_end), np.clip(top, psi0, psi_end)):
            phi = cand - psi0
            length = l0 - r * phi
            z = _height(r, l0, psi0, phi)
            need = np.maximum(need, 2.0 * g * (z - z0) + g * length * np.maximum(np.cos(cand), 0))
    phi_end = psi_end - psi0
    z_end = _height(r, l0, psi0, phi_end)
    end = 2.0 * g * (z_end - z0) + g * (l0 - r * phi_end) * np.maximum(np.cos(psi_end), 0.0)
    return np.maximum(need, end)


def taut_wrap_speed(
    radius_m: ArrayLike,
    free_length_m: ArrayLike,
    wraps: ArrayLike,
    contact_angle_rad: ArrayLike = np.pi / 2,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Least contact speed for which the tether stays taut through n wraps.

    With energy conservation v(phi)^2 = v0^2 - 2 g (z(phi) - z0), the condition T >= 0,
    i.e. v^2 >= g l cos psi, over the whole wrap gives v0^2 >= max_phi [2 g (z - z0) +
    g l cos psi]. It always exceeds the Eq. 1 speed, which only lifts the weight over the
    top with zero speed left (§III-A; see ``docs/geometry.md``).

    Args:
        radius_m: branch radius r [m].
        free_length_m: free length l0 at first contact [m].
        wraps: number of wraps n.
        contact_angle_rad: theta of Eq. 1 at first contact [rad].
        gravity_mps2: g [m/s^2].

    Returns:
        v0 [m/s]; inf where the tether is too short for n wraps.
    """
    r = _positive("radius_m", radius_m)
    l0 = _positive("free_length_m", free_length_m)
    n = _positive("wraps", wraps)
    psi0 = wrap_start_angle(contact_angle_rad)
    g = float(_nonnegative("gravity_mps2", gravity_mps2))
    short = l0 - _TWO_PI * n * r <= 0.0
    safe_l0 = np.where(short, _TWO_PI * n * r * 2.0, l0)  # keeps Newton finite; masked below
    speed = np.sqrt(np.maximum(_taut_head(r, safe_l0, psi0, n, g), 0.0))
    return np.where(short, np.inf, speed)


def wrap_time_batch(
    radius_m: ArrayLike,
    free_length_m: ArrayLike,
    speed_mps: ArrayLike,
    wraps: ArrayLike,
    *,
    contact_angle_rad: ArrayLike = np.pi / 2,
    gravity: bool = True,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Wrap time from first contact to n wraps for many designs at once (Fig. 5).

    The time is the quadrature int_0^{2 pi n} l(phi) / v(phi) dphi, composite
    Gauss-Legendre with 8 panels of 8 nodes per wrap, over all points as one array; it
    agrees with the ODE of :func:`wrap_time` to about 1e-9 relative.

    Args:
        radius_m: branch radius r [m].
        free_length_m: free length l0 at first contact [m].
        speed_mps: weight speed v0 at first contact, perpendicular to the tether [m/s].
        wraps: number of wraps n (need not be an integer).
        contact_angle_rad: theta of Eq. 1 at first contact [rad], in [0, pi/2].
        gravity: False switches gravity off (then the closed form holds).
        gravity_mps2: g [m/s^2].

    Returns:
        Time [s], broadcast over the inputs; inf where the wraps do not complete: the tether
        is too short (lf <= 0), goes slack (T < 0) or the weight stalls and falls back.
    """
    r = _positive("radius_m", radius_m)
    l0 = _positive("free_length_m", free_length_m)
    v0 = _positive("speed_mps", speed_mps)
    n = _positive("wraps", wraps)
    psi0 = wrap_start_angle(contact_angle_rad)
    g = float(_nonnegative("gravity_mps2", gravity_mps2)) if gravity else 0.0
    shape = np.broadcast_shapes(r.shape, l0.shape, v0.shape, n.shape, psi0.shape)
    r, l0, v0, n, psi0 = (np.broadcast_to(a, shape).ravel() for a in (r, l0, v0, n, psi0))
    out = np.full(r.shape, np.inf)
    ok = l0 - _TWO_PI * n * r > 0.0
    if g > 0.0:
        ok[ok] = v0[ok] ** 2 >= _taut_head(r[ok], l0[ok], psi0[ok], n[ok], g)
    if not np.any(ok):
        return out.reshape(shape)
    r, l0, v0, n, psi0 = (a[ok][:, None] for a in (r, l0, v0, n, psi0))
    x, w = np.polynomial.legendre.leggauss(_GL_NODES)
    panels = _PANELS_PER_WRAP * max(1, math.ceil(float(np.max(n))))
    half = 0.5 / panels
    s = ((2.0 * np.arange(panels)[:, None] + 1.0) * half + half * x[None, :]).ravel()
    ws = np.tile(half * w, panels)
    span = _TWO_PI * n  # (m, 1)
    phi = span * s[None, :]
    length = l0 - r * phi
    v2 = v0**2 - 2.0 * g * (_height(r, l0, psi0, phi) - _height(r, l0, psi0, 0.0))
    integrand = length / np.sqrt(np.maximum(v2, 1e-300))
    out[ok] = span[:, 0] * (integrand @ ws)
    return out.reshape(shape)


def wrap_time_grid(
    radius_m: ArrayLike,
    wraps: ArrayLike,
    free_length_m: ArrayLike,
    speed_mps: ArrayLike,
    *,
    contact_angle_rad: ArrayLike = np.pi / 2,
    gravity: bool = True,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Wrap time on the outer grid radius x wraps (Fig. 5), one vectorised evaluation.

    Args:
        radius_m: branch radii, shape (n_r,) [m].
        wraps: wrap counts, shape (n_w,).
        free_length_m: l0 [m], scalar or broadcastable to (n_r, n_w).
        speed_mps: v0 [m/s], scalar or broadcastable to (n_r, n_w).
        contact_angle_rad: theta [rad], scalar or broadcastable to (n_r, n_w).
        gravity: False switches gravity off.
        gravity_mps2: g [m/s^2].

    Returns:
        Time [s], shape (n_r, n_w); inf where the wraps do not complete.
    """
    r = np.asarray(radius_m, dtype=float).reshape(-1, 1)
    n = np.asarray(wraps, dtype=float).reshape(1, -1)
    return wrap_time_batch(
        r,
        free_length_m,
        speed_mps,
        n,
        contact_angle_rad=contact_angle_rad,
        gravity=gravity,
        gravity_mps2=gravity_mps2,
    )


# ---------------------------------------------------------------------------- one wrap (ODE)


@dataclass(frozen=True)
class WrapTrajectory:
    """One integrated wrap from first contact; arrays of shape (n_t,)."""

    t_s: np.ndarray  # (n_t,) time since first contact
    phi_rad: np.ndarray  # (n_t,) wrapped angle
    rate_rad_s: np.ndarray  # (n_t,) phi'
    free_length_m: np.ndarray  # (n_t,) l = l0 - r phi
    weight_y_m: np.ndarray  # (n_t,) weight position, world y
    weight_z_m: np.ndarray  # (n_t,) weight position, world z (up)
    speed_mps: np.ndarray  # (n_t,) l phi'
    tension_per_mass_n_kg: np.ndarray  # (n_t,) T/m; times the weight's mass gives T [N]
    energy_per_mass_j_kg: np.ndarray  # (n_t,) kinetic + potential over mass
    status: str  # "complete", "slack", "stall", "short" or "timeout"
    wrap_time_s: float  # time to n wraps; inf unless status == "complete"


def _event(fun, direction: float):
    fun.terminal = True
    fun.direction = direction
    return fun


def wrap_trajectory(
    radius_m: float,
    free_length_m: float,
    speed_mps: float,
    wraps: float,
    *,
    contact_angle_rad: float = np.pi / 2,
    gravity: bool = True,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
    max_time_s: float = 600.0,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    n_points: int | None = 400,
) -> WrapTrajectory:
    """Integrate one wrap with ``solve_ivp`` (DOP853) from first contact to n wraps.

    Stops at the n-th wrap ("complete"), when the tension reaches zero ("slack": the tether
    would go slack, the weight leaves the branch), when phi' reaches zero ("stall": the
    weight falls back) or at ``max_time_s`` ("timeout"). A tether too short for n wraps
    (lf <= 0) is "short" and is not integrated.

    Args:
        radius_m: branch radius r [m].
        free_length_m: free length l0 at first contact [m].
        speed_mps: weight speed v0 at first contact, perpendicular to the tether [m/s].
        wraps: number of wraps n.
        contact_angle_rad: theta of Eq. 1 at first contact [rad], in [0, pi/2].
        gravity: False switches gravity off.
        gravity_mps2: g [m/s^2].
        max_time_s: integration limit [s].
        rtol, atol: solver tolerances.
        n_points: samples on a uniform time grid (dense output); None keeps solver steps.

    Returns:
        The :class:`WrapTrajectory`.
    """
    r = float(_positive("radius_m", radius_m))
    l0 = float(_positive("free_length_m", free_length_m))
    v0 = float(_positive("speed_mps", speed_mps))
    n = float(_positive("wraps", wraps))
    psi0 = float(wrap_start_angle(contact_angle_rad))
    g = float(_nonnegative("gravity_mps2", gravity_mps2)) if gravity else 0.0
    float(_positive("max_time_s", max_time_s))
    phi_end = _TWO_PI * n
    if l0 - r * phi_end <= 0.0:
        y0 = np.array([0.0, v0 / l0])
        return _trajectory(np.zeros(1), y0[:, None], r, l0, psi0, g, "short", math.inf)

    def rhs(_t, y):
        return np.array([y[1], wrap_rhs(y[0], y[1], r, l0, psi0, g)])

    events = [
        _event(lambda _t, y: y[0] - phi_end, 1.0),
        _event(lambda _t, y: wrap_tension_per_mass(y[0], y[1], r, l0, psi0, g), -1.0),
        _event(lambda _t, y: y[1], -1.0),
        # dT/dt = phi' (r phi'^2 + 3 g sin psi): its - to + crossings are the tension minima,
        # recorded so that a dip below zero inside one solver step is not missed.
        _event(lambda _t, y: y[1] * (r * y[1] ** 2 + 3.0 * g * np.sin(psi0 + y[0])), 1.0),
    ]
    events[3].terminal = False
    from scipy.integrate import solve_ivp  # deferred: keeps `import tetherperch` light

    sol = solve_ivp(
        rhs,
        (0.0, max_time_s),
        [0.0, v0 / l0],
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=events,
        dense_output=True,
    )
    status, t_end = "timeout", float(sol.t[-1])
    for name, times in zip(("complete", "slack", "stall"), sol.t_events[:3], strict=True):
        if len(times):
            status, t_end = name, float(times[0])
            break
    t_slack = _first_hidden_slack(sol, r, l0, psi0, g)
    if t_slack is not None and t_slack < t_end:
        status, t_end = "slack", t_slack
    if n_points is None:
        keep = sol.t < t_end
        t = np.append(sol.t[keep], t_end)
    else:
        t = np.linspace(0.0, t_end, n_points)
    return _trajectory(
        t, sol.sol(t), r, l0, psi0, g, status, t_end if status == "complete" else math.inf
    )


def _first_hidden_slack(sol, r, l0, psi0, g) -> float | None:
    """Time the tension first crosses zero inside a step, from the recorded tension minima."""
    from scipy.optimize import brentq

    def tension(t):
        phi, rate = sol.sol(t)
        return float(wrap_tension_per_mass(phi, rate, r, l0, psi0, g))

    t_prev = 0.0
    for t_min in sol.t_events[3]:
        if tension(t_min) < 0.0:
            return brentq(tension, t_prev, t_min, xtol=1e-13) if tension(t_prev) > 0 else t_prev
        t_prev = float(t_min)
    return None


def _trajectory(t, y, r, l0, psi0, g, status, time_s) -> WrapTrajectory:
    phi, rate = y
    length = l0 - r * phi
    psi = psi0 + phi
    return WrapTrajectory(
        t_s=t,
        phi_rad=phi,
        rate_rad_s=rate,
        free_length_m=length,
        weight_y_m=r * np.cos(psi) - length * np.sin(psi),
        weight_z_m=r * np.sin(psi) + length * np.cos(psi),
        speed_mps=length * rate,
        tension_per_mass_n_kg=wrap_tension_per_mass(phi, rate, r, l0, psi0, g),
        energy_per_mass_j_kg=wrap_energy_per_mass(phi, rate, r, l0, psi0, g),
        status=status,
        wrap_time_s=time_s,
    )


def wrap_time(
    radius_m: float,
    free_length_m: float,
    speed_mps: float,
    wraps: float,
    gravity: bool = True,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
    *,
    contact_angle_rad: float = np.pi / 2,
    max_time_s: float = 600.0,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> float:
    """Time from first contact to n wraps, by integrating the ODE (Fig. 5, §V-A).

    Args:
        radius_m: branch radius r [m].
        free_length_m: free length l0 at first contact [m].
        speed_mps: weight speed v0 at first contact, perpendicular to the tether [m/s].
        wraps: number of wraps n.
        gravity: False switches gravity off.
        gravity_mps2: g [m/s^2].
        contact_angle_rad: theta of Eq. 1 at first contact [rad].
        max_time_s: integration limit [s].
        rtol, atol: solver tolerances.

    Returns:
        Time [s]; ``math.inf`` when the n wraps do not complete: the tether is too short, it
        goes slack (tension would become negative), the weight stalls and falls back, or
        ``max_time_s`` passes. :func:`wrap_trajectory` tells which.
    """
    return wrap_trajectory(
        radius_m,
        free_length_m,
        speed_mps,
        wraps,
        contact_angle_rad=contact_angle_rad,
        gravity=gravity,
        gravity_mps2=gravity_mps2,
        max_time_s=max_time_s,
        rtol=rtol,
        atol=atol,
        n_points=None,
    ).wrap_time_s
