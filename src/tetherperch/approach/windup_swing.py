"""The wind-up search's swings compiled with numba: every (T1, T2) plan's compound pendulum
integrated by RK4 as one plan's scalar code (§III-A, §V-C; ``approach.windup._search``).

A plan backs away at -A for T1, drives forward at +A for T2 and brakes at -A for T2 - T1
(:func:`line_at`), and its tether's inclination phi from the vertical obeys
phi'' = -w2g ((g + a_z) sin phi + a_y cos phi) with a_z = 0 (the drone holds its height).
Each plan is swung from phi = phi' = 0 in steps of ``h`` until its tether reaches the aimed
inclination while swinging forward after the back-up, or one second after its end.

Two passes (``windup._search``): the first from y = 0 records each plan's crossing (time,
the weight's speed across the tether, the drone's speed, the contact angle, y there) and its
least tether tension; the second, with each plan placed so that the crossing is at the aimed
point, flags a tether that touches the branch before it (any angle).

Bits: no fast-math and numpy's error model (:mod:`tetherperch.jit`); the same IEEE
operations in the same order as the numpy arrays this replaced (``benchmarks/
windup_search.py --compare``), and each plan's numbers are its own, so neither the batch
nor the thread count changes any of them. Compiled on the first search of a process, never
at import; ``NUMBA_DISABLE_JIT=1`` runs the same code as Python, for a debugger: about 140 s
a search instead of 0.7 s.
"""

from __future__ import annotations

import functools
import math
import types

import numpy as np

__all__ = ["compiled", "line_at", "swing_params", "swing_plans"]

# the scalars of a search, packed in one float64 vector P
_ACCEL, _G, _W2G, _PHI_AIM, _LENGTH, _HEIGHT, _RC, _H = range(8)
_P_SIZE = _H + 1

prange = range  # numba.prange in a parallel build (tetherperch.jit.njit_entries)


def swing_params(
    *,
    accel_mps2: float,
    gravity_mps2: float,
    w2g: float,
    phi_aim_rad: float,
    length_m: float,
    height_m: float,
    contact_radius_m: float,
    dt_s: float,
) -> np.ndarray:
    """The search's scalars as the kernel reads them, one float64 vector: the swing's
    acceleration A, g, the pendulum's w^2 / g (phi'' = -w2g (g sin phi + a_y cos phi)), the
    aimed inclination from the vertical, the tether length L, the tether point's height above
    the branch axis, the branch's radius plus the tether's, and the RK4 step."""
    p = np.zeros(_P_SIZE)
    p[_ACCEL], p[_G], p[_W2G], p[_PHI_AIM] = accel_mps2, gravity_mps2, w2g, phi_aim_rad
    p[_LENGTH], p[_HEIGHT], p[_RC], p[_H] = length_m, height_m, contact_radius_m, dt_s
    return p


def line_at(t, t1, t2, accel):
    """Position and velocity along the swing line at ``t`` of the plan (T1, T2) from y = 0
    at rest: back (-A for T1), forward (+A for T2), brake (-A for T2 - T1), then at rest.

    Arithmetic and ufuncs only, so the same function runs on numpy arrays of plans and,
    compiled, on one plan's scalars (``tau`` is ``np.clip(t - t0, 0, dur)``)."""
    t3 = t2 - t1
    y = 0.0 * t1
    v = 0.0 * t1
    t0 = 0.0 * t1
    for dur, a in ((t1, -accel), (t2, accel), (t3, -accel)):
        tau = np.minimum(np.maximum(t - t0, 0.0), dur)
        y = y + v * tau + 0.5 * a * tau**2
        v = v + a * tau
        t0 = t0 + dur
    return y, v


def _accel_at(t, e0, e1, e2, accel):
    """The drone's acceleration along the line at ``t``; the phases end at e0, e1, e2."""
    if t < e0:
        return -accel
    if t < e1:
        return accel
    return -accel if t < e2 else 0.0


def _phi_acc(phi, a, g, w2g):
    """phi'' of the compound pendulum under the drone's acceleration ``a`` along the line."""
    return -w2g * (g * math.sin(phi) + a * math.cos(phi))


def _swing_one(P, t1, t2, offset, place, out, tmin, early, i):
    """Swing plan ``i``. ``place``: the second pass (plans placed at ``offset``), which
    only flags ``early``; otherwise record the crossing in ``out[:, i]`` (t, vw, vd, theta,
    y) and the least tension over m in ``tmin[i]``."""
    accel, g, w2g, phi_aim = P[_ACCEL], P[_G], P[_W2G], P[_PHI_AIM]
    length, height, rc, h = P[_LENGTH], P[_HEIGHT], P[_RC], P[_H]
    p1, p2 = t1[i], t2[i]
    t3 = p2 - p1
    e0, e1, e2 = p1, p1 + p2, p1 + p2 + t3
    shift = offset[i] if place else 0.0
    phi, om, t = 0.0, 0.0, 0.0
    while True:
        a0 = _accel_at(t, e0, e1, e2, accel)
        ah = _accel_at(t + 0.5 * h, e0, e1, e2, accel)
        a1 = _accel_at(t + h, e0, e1, e2, accel)
        k10, k11 = om, _phi_acc(phi, a0, g, w2g)
        k20 = om + 0.5 * h * k11
        k21 = _phi_acc(phi + 0.5 * h * k10, ah, g, w2g)
        k30 = om + 0.5 * h * k21
        k31 = _phi_acc(phi + 0.5 * h * k20, ah, g, w2g)
        k40 = om + h * k31
        k41 = _phi_acc(phi + h * k30, a1, g, w2g)
        phi_new = phi + h / 6.0 * (k10 + 2 * k20 + 2 * k30 + k40)
        om = om + h / 6.0 * (k11 + 2 * k21 + 2 * k31 + k41)
        t += h
        y, v = line_at(t, p1, p2, accel)
        y = y + shift if place else y
        # the forward swing after the back-up (the weight lags ahead while the drone backs)
        cross = phi < phi_aim and phi_new >= phi_aim and om > 0.0 and t > e0
        phi = phi_new
        if place:
            ux, uz = math.sin(phi), -math.cos(phi)
            foot = -(y * ux + height * uz)  # foot of the branch axis along the tether
            if not cross and abs(y * uz - height * ux) <= rc and 0.0 < foot < length:
                early[i] = True
        else:
            # tension over m (point-mass reading): g cos phi - a_y sin phi + l phi'^2
            tens = g * math.cos(phi) - a1 * math.sin(phi) + om**2 / w2g
            tmin[i] = min(tmin[i], tens)
            if cross:
                out[0, i] = t
                out[1, i] = v * math.cos(phi) + length * om
                out[2, i] = abs(v)
                out[3, i] = min(max(0.5 * math.pi - phi, 0.0), 0.5 * math.pi)
                out[4, i] = y
        if cross or not t < e2 + 1.0:
            return


def _swing_all(P, t1, t2, offset, place, out, tmin, early):
    """:func:`_swing_one` for every plan (with a finite offset when ``place``)."""
    for i in prange(t1.size):
        if not place or np.isfinite(offset[i]):
            _swing_one(P, t1, t2, offset, place, out, tmin, early, i)


@functools.lru_cache(maxsize=1)
def compiled() -> types.SimpleNamespace:
    """The compiled entry ``swing`` (imports numba; compiles on its first call, about 2 s,
    or loads from :func:`tetherperch.jit.cache_dir` of this file)."""
    from numba.extending import register_jitable

    from tetherperch import jit

    for fn in (line_at, _accel_at, _phi_acc, _swing_one):
        register_jitable(error_model="numpy")(fn)
    return jit.njit_entries([__file__], {"swing": (_swing_all, False)})


def swing_plans(
    params: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    offset: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Swing every plan (T1, T2) [s] with the search's scalars ``params``
    (:func:`swing_params`).

    Returns:
        ``out`` (5, n): crossing time, weight speed across the tether, |drone speed|, the
        contact angle and y at the crossing (nan where it never crosses; first pass);
        ``tmin`` (n,): least tension over m (first pass; inf in the second); ``early``
        (n,): touched the branch before the crossing (second pass, with ``offset``).
    """
    n = t1.size
    out = np.full((5, n), np.nan)
    tmin = np.full(n, np.inf)
    early = np.zeros(n, dtype=bool)
    place = offset is not None
    where = np.ascontiguousarray(offset if place else np.zeros(n), dtype=float)
    compiled().swing(
        np.ascontiguousarray(params, dtype=float),
        np.ascontiguousarray(t1, dtype=float),
        np.ascontiguousarray(t2, dtype=float),
        where,
        place,
        out,
        tmin,
        early,
    )
    return out, tmin, early
