"""Formulas of one perching-kit design, as functions of numbers (§III-A, §V-A).

What a design adds to :mod:`tetherperch.physics.tether` (Eq. 1, Eq. 2, capstan) and
:mod:`tetherperch.physics.wrapping` (wrap dynamics, Fig. 5): the free length after the wraps,
the least contact speed that keeps the tether taut and the wrap time at it, and the paper's
reference values. The Scenario-level summary that `tetherperch design` prints is
:mod:`tetherperch.kit.design`.
"""

from __future__ import annotations

import math

import numpy as np

from tetherperch.physics import wrapping

__all__ = [
    "PAPER_CONTACT_ANGLE_RAD",
    "PAPER_WRAP_TIME_S",
    "free_length_after_wraps_m",
    "taut_wrap",
]

#: §III-A: "the ideal contact angle for energy minimisation can be determined to be pi/2".
PAPER_CONTACT_ANGLE_RAD = 0.5 * math.pi
#: §V-A: "approximately 1.6 s on average for the drone to make three wraps" (r = 0.036 m).
PAPER_WRAP_TIME_S = 1.6


def free_length_after_wraps_m(l1_m: float, wraps: int, radius_m: float) -> float:
    """The weight's side of the tether left free after ``wraps`` wraps, l1 - 2 pi n r [m].

    Eq. 2's wound length 2 pi n r (= n d pi) taken off the contact-to-weight length l1
    (Fig. 3); zero or less: the wraps do not complete.
    """
    return l1_m - 2.0 * math.pi * wraps * radius_m


def taut_wrap(
    radius_m: float, l1_m: float, wraps: int, contact_angle_rad: float, gravity_mps2: float
) -> tuple[float, float]:
    """Least taut-wrap contact speed [m/s] and the wrap time at it [s] (§V-A, Fig. 5).

    :func:`~tetherperch.physics.wrapping.taut_wrap_speed` and the gravity wrap time of
    :func:`~tetherperch.physics.wrapping.wrap_time_batch` just above it; ``(inf, inf)`` when
    the contact angle is not finite or the wraps do not complete
    (:func:`free_length_after_wraps_m` <= 0).
    """
    if (
        not math.isfinite(contact_angle_rad)
        or free_length_after_wraps_m(l1_m, wraps, radius_m) <= 0.0
    ):
        return math.inf, math.inf
    speed = float(wrapping.taut_wrap_speed(radius_m, l1_m, wraps, contact_angle_rad, gravity_mps2))
    # 1e-9 above the limit: at the limit itself the tension touches zero.
    time_s = wrapping.wrap_time_batch(
        radius_m,
        l1_m,
        speed * (1 + 1e-9),
        wraps,
        contact_angle_rad=contact_angle_rad,
        gravity_mps2=gravity_mps2,
    )
    return speed, float(np.asarray(time_s))
