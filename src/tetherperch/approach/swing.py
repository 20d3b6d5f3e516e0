"""The swing that wraps the tether: a pendulum under a moving drone (paper §III-A, §V-C).

Until the tether first touches the branch it is a pendulum hung from the drone's tether
point. This module integrates that pendulum (a rigid rope, the weight and the rope's mass
lumped into a compound pendulum, scipy) under the drone's planned path and finds the first
contact: where along the tether it touches (Eq. 2's split of the tether), at what contact
angle theta (Eq. 1) and with what speed of the weight perpendicular to the tether. The
design calculator's speed is a statement about the weight; the drone can only give it that
speed by carrying it there, so the approach is planned backwards from this contact.

Two facts shape the approach (docs/control_approach.md):

- A run-up that ends with the weight swinging arrives with an unknown phase. The run-up is
  therefore shaped (zero-vibration input shaping: two equal speed steps half a pendulum
  period apart), which leaves the pendulum hanging still at cruise speed.
- The weight's speed at contact comes from the cruise; braking makes the weight swing
  forward (the contact angle drops from pi/2) and the drone slow at contact, so the tether
  does not yank the fresh wrap off the branch.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from tetherperch.config import Scenario
from tetherperch.physics.wrapping import taut_wrap_speed

__all__ = ["SwingContact", "first_contact", "pendulum_frequency_rad_s"]


def pendulum_frequency_rad_s(sc: Scenario) -> float:
    """Small-swing frequency of the weight and rope hung from the tether point [rad/s].

    Compound pendulum: weight m_w at L, a uniform rope m_r along it:
    omega^2 = g (m_w L + m_r L / 2) / (m_w L^2 + m_r L^2 / 3).
    """
    t, g = sc.tether, sc.world.gravity_mps2
    mw, mr, length = t.weight_mass_kg, t.mass_kg, t.length_m
    return math.sqrt(g * (mw * length + 0.5 * mr * length) / (mw + mr / 3.0) / length**2)


@dataclass(frozen=True)
class SwingContact:
    """The tether's first contact with the branch under a planned drone path (planar y-z)."""

    found: bool  # False: the tether never touched the branch within the horizon
    time_s: float  # plan time of first contact
    drone_side_m: float  # tether from the tether point to the contact point
    weight_side_m: float  # L1 of Eq. 1: from the contact point to the weight
    contact_angle_rad: float  # theta of Eq. 1 (0: tether along the branch bottom)
    weight_speed_mps: float  # weight's speed perpendicular to the tether at contact
    taut_speed_mps: float  # the least speed that keeps the tether taut over tether.wraps
    drone_speed_mps: float  # the drone's own speed at contact

    @property
    def margin(self) -> float:
        """Weight speed over the least taut-wrap speed (> 1: the weight wraps in the ODE)."""
        return self.weight_speed_mps / self.taut_speed_mps if self.found else 0.0


def _pendulum_rhs(omega2_over_g: float, g: float, acc: Callable[[float], np.ndarray]):
    # phi: tether angle from straight down, positive towards +y; weight at p + l (sin, -cos).
    # phi'' = -(w^2 / g) ((g + a_z) sin phi + a_y cos phi): the pivot's acceleration acts as
    # extra gravity; omega2_over_g = 1 / L for a point mass, the compound value otherwise.
    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        a = acc(t)
        return np.array(
            [y[1], -omega2_over_g * ((g + a[1]) * math.sin(y[0]) + a[0] * math.cos(y[0]))]
        )

    return rhs


def first_contact(
    sc: Scenario,
    pivot: Callable[[np.ndarray, int], np.ndarray],
    t_start_s: float,
    t_end_s: float,
    *,
    sample_s: float = 5e-4,
) -> SwingContact:
    """Swing the tether under the tether point's path and find its first branch contact.

    The pendulum hangs still at ``t_start_s``. Contact: the straight tether from the tether
    point to the weight comes within r + rope radius of the branch axis, at a point strictly
    between its ends.

    Args:
        sc: the Scenario (tether, branch, world, approach.contact_fraction not used here).
        pivot: ``pivot(t (T,), order) -> (T, 2)``: the tether point's (y, z) position
            (order 0), velocity (1) or acceleration (2) at plan times t.
        t_start_s, t_end_s: the horizon [s].
        sample_s: how finely the contact is searched [s].

    Returns:
        The :class:`SwingContact` (``found`` False when the tether misses the branch).
    """
    t, g = sc.tether, sc.world.gravity_mps2
    length = t.length_m
    rc = sc.branch.radius_m + t.radius_m
    w2g = pendulum_frequency_rad_s(sc) ** 2 / g
    rhs = _pendulum_rhs(w2g, g, lambda s: pivot(np.array([s]), 2)[0])
    times = np.arange(t_start_s, t_end_s, sample_s)
    sol = solve_ivp(rhs, (t_start_s, t_end_s), [0.0, 0.0], t_eval=times, rtol=1e-8, atol=1e-10)
    phi, dphi = sol.y
    times = sol.t
    p = pivot(times, 0)
    u = np.stack([np.sin(phi), -np.cos(phi)], axis=1)  # along the tether, pivot -> weight
    # foot of the branch axis on the tether line, and the line's distance from the axis
    s = -np.einsum("ij,ij->i", p, u)
    dist = np.abs(p[:, 0] * u[:, 1] - p[:, 1] * u[:, 0])
    hit = (dist <= rc) & (s > 0.0) & (s < length)
    none = SwingContact(False, math.nan, math.nan, math.nan, math.nan, 0.0, math.inf, math.nan)
    if not np.any(hit):
        return none
    k = int(np.argmax(hit))
    l1 = length - s[k]
    # theta: the tether is inclined pi/2 - theta from the vertical (docs/geometry.md)
    theta = float(np.clip(0.5 * math.pi - abs(phi[k]), 0.0, 0.5 * math.pi))
    v_pivot = pivot(times[k : k + 1], 1)[0]
    normal = np.array([math.cos(phi[k]), math.sin(phi[k])])  # direction of increasing phi
    v_weight = float(v_pivot @ normal + length * dphi[k])
    taut = float(taut_wrap_speed(rc, l1, t.wraps, theta, g)) if l1 > 0 else math.inf
    return SwingContact(
        found=True,
        time_s=float(times[k]),
        drone_side_m=float(s[k]),
        weight_side_m=float(l1),
        contact_angle_rad=theta,
        weight_speed_mps=v_weight,
        taut_speed_mps=taut,
        drone_speed_mps=float(np.linalg.norm(v_pivot)),
    )
