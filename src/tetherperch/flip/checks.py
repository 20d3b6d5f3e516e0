"""Safety checks of the flip, every control step (paper §III-B, DESIGN "The flip MDP").

The drone's outline in the roll plane is its silhouette along the branch axis: the hub disc
around the CoM, the arms from rotor centre to rotor centre through the CoM (body z = 0) and
the rotor discs seen edge-on (body z = rotor height, y = +-arm span +- rotor radius). The
silhouette is conservative: the rope may drift along the branch and the drone may yaw, so
anything that overlaps the rope in projection can touch it. The tether is the straight line
from the attachment point to its tangent point on the branch. The perch slips when the rope
tension exceeds what the wraps hold (Euler-Eytelwein, §III-A).
"""

from __future__ import annotations

import numpy as np

from tetherperch.flip.dynamics import FlipParams, FlipState, attachment, body_axes, rope
from tetherperch.flip.kernel_shared import select, shared

__all__ = [
    "FAILURE_CAUSES",
    "check_failures",
    "failure_code",
    "failure_of",
    "outline",
    "rope_at_body",
]

# Failure codes of check_failures(); index 0 = no failure. The order is the priority when
# several happen in the same control step.
FAILURE_CAUSES: tuple[str, ...] = (
    "",
    "capstan_slip",  # tension above what the wraps hold (Euler-Eytelwein, §III-A)
    "branch_collision",  # hub, arm or rotor disc touches the branch
    "propeller_tether",  # the tether line crosses a rotor disc
    "body_tether",  # the tether line crosses the arms / centre plate
)


def outline(p: FlipParams) -> tuple[float, ...]:
    """The numbers of :func:`failure_code` after the state: (offset, r, (r + hub)^2, r^2,
    arm span, rotor band lo, hi, rotor height, rotor radius, capstan limit)."""
    lo, hi = p.arm_span_m - p.rotor_radius_m, p.arm_span_m + p.rotor_radius_m
    return (
        p.attach_offset_m,
        p.branch_radius_m,
        (p.branch_radius_m + p.hub_radius_m) ** 2,
        p.branch_radius_m**2,
        p.arm_span_m,
        lo,
        hi,
        p.rotor_height_m,
        p.rotor_radius_m,
        p.capstan_limit_n,
    )


@shared
def _segment_distance2(oy, oz, y0, y1, h):
    """Squared distance from body-frame points (oy, oz) to the segment z = h, y in [y0, y1]."""
    dy = np.minimum(np.maximum(oy, y0), y1) - oy
    dz = oz - h
    return dy * dy + dz * dz


@shared
def _crossing(rise, by, bz):
    """Whether the tether (body coordinates (by, bz) from the tether point) rises by
    ``rise`` along body z, and |y_b| where it does."""
    frac = select(bz > 0.0, rise / bz, np.inf)
    return frac <= 1.0, np.abs(frac * by)


@shared
def rope_at_body(py, pz, roll, hint, off, r):
    """(cos roll, sin roll, straight length l, unit gradient (gy, gz), tangent angle psi) of
    the rope from the tether point of CoMs at (py, pz) with ``roll`` (``hint``: within pi of
    psi, :func:`flip.dynamics.rope_geometry`)."""
    c, s = body_axes(roll)
    _, psi, line, gy, gz = rope(*attachment(py, pz, c, s, off), hint, r)
    return c, s, line, gy, gz, psi


@shared
def failure_of(
    py, pz, c, s, line, gy, gz, tension, off, hub2, rb2, arm, lo, hi, rotor_h, rotor_r, capstan
):
    """:func:`failure_code` from the rope's geometry (:func:`rope_at_body`)."""
    # Tether from A towards the branch, in body coordinates (y_b, z_b), starting at (0, -off).
    ty, tz = -line * gy, -line * gz
    by = ty * c + tz * s
    bz = -ty * s + tz * c
    hit_arm, y_arm = _crossing(0.0 + off, by, bz)
    body = hit_arm & (y_arm <= arm)
    hit_rot, y_rot = _crossing(rotor_h + off, by, bz)
    prop = hit_rot & (np.abs(y_rot - arm) <= rotor_r)
    # The branch axis (origin) in body coordinates.
    oy = -(py * c + pz * s)
    oz = -(-py * s + pz * c)
    branch = (
        (oy * oy + oz * oz < hub2)
        | (_segment_distance2(oy, oz, -arm, arm, 0.0) < rb2)
        | (_segment_distance2(oy, oz, lo, hi, rotor_h) < rb2)
        | (_segment_distance2(oy, oz, -hi, -lo, rotor_h) < rb2)
    )
    slip = tension > capstan
    # priority: slip, branch, propeller, body
    return select(slip, 1, select(branch, 2, select(prop, 3, select(body, 4, 0))))


@shared
def failure_code(
    py, pz, roll, hint, tension, off, r, hub2, rb2, arm, lo, hi, rotor_h, rotor_r, capstan
):
    """Failure code (an index into FAILURE_CAUSES, 0 = none) of CoMs at (py, pz) with
    ``roll``, the tangent angle's ``hint`` (:func:`rope_at_body`) and the step's mean
    ``tension``; the other arguments are :func:`outline`'s. Arrays or one env's scalars;
    int64."""
    c, s, line, gy, gz, _ = rope_at_body(py, pz, roll, hint, off, r)
    return failure_of(
        py, pz, c, s, line, gy, gz, tension, off, hub2, rb2, arm, lo, hi, rotor_h, rotor_r,
        capstan,
    )  # fmt: skip


def check_failures(params: FlipParams, state: FlipState) -> np.ndarray:
    """Failure code per env (N,) int8: an index into FAILURE_CAUSES, 0 = none.

    Where the tether line crosses both the rotor band and the arms it counts as
    ``propeller_tether``, the dangerous contact.
    """
    pos = state.pos_m
    with np.errstate(divide="ignore", invalid="ignore"):  # bz <= 0: discarded by select
        code = failure_code(
            pos[:, 0],
            pos[:, 1],
            state.roll_rad,
            state.tangent_angle_rad,
            state.tension_n,
            *outline(params),
        )
    return np.asarray(code, dtype=np.int8).reshape(state.n)
