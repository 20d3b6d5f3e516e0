"""The wind-up and throw that swing the weight onto the branch (paper §III-A, §V-C).

The wind-up is aimed at a first contact (:func:`contact_aim`): the tether meets the branch
at theta = ``approach.contact_angle_rad`` of Eq. 1 (pi/2: the tether "mostly straight
underneath the drone", the weight's least energy, and the only angle at which the twin's
approach wraps, docs/geometry.md) with the drone's side of it,
``approach.swing_height_fraction`` of the tether, straight from the contact point (Fig. 3;
the weight keeps the rest for its wraps, and the drone stays clear of its first turn). The
drone holds its tether point at that height and swings the weight like a sling in three
constant-acceleration phases along the swing line:

1. **back** (acceleration -A for T1): the drone backs away, the weight lags ahead of it;
2. **forward** (+A for T2): the drone drives at the branch, the weight swings back and
   then, as the drone slows, forward through the lowest point;
3. **brake** (-A for T3 = T2 - T1): the drone comes to rest just past the contact point.

The weight meets the branch moving faster than the drone: a pendulum pumped by the drone's
motion gives the weight more speed than a drone could carry it at, and the drone is slow
when the wrapped tether takes its pull (the yank of a fast fly-over made the twin's rigid
chain unstable, docs/twin.md).

T1 and T2 are chosen by a grid search on the swing's compound pendulum (the same model as
:mod:`tetherperch.approach.swing`, each plan integrated by RK4), each plan placed
so that it meets the branch at the aimed point: the most turns the weight's side can make,
then the least margin (weight speed over the least speed that keeps the tether taut over
them, Eq. 1 made sufficient, docs/geometry.md) at or above ``approach.wrap_margin``, such
that

- the tether stays taut before contact (tension >= ``approach.swing_min_tension_g`` m g): a
  weight thrown above the drone falls slack, and its tether snaps taut and loses energy;
- the drone is no faster than ``approach.swing_max_contact_speed_mps`` at contact;
- the wind-up starts within ``approach.swing_start_tolerance_m`` of
  ``approach.start_distance_m`` before the branch (§V-C: 2.5 m);
- the tether touches the branch nowhere before the aimed contact, and the drone brakes to
  rest with its rotors clear of the branch.

numpy, with each plan's swing compiled by numba (:mod:`tetherperch.approach.windup_swing`);
no MuJoCo.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from tetherperch.approach.swing import pendulum_frequency_rad_s
from tetherperch.approach.windup_swing import line_at, swing_params, swing_plans
from tetherperch.config import ConfigError, Scenario
from tetherperch.physics.wrapping import taut_wrap_speed

__all__ = [
    "ANGLE_TOLERANCE_RAD",
    "WindupPlan",
    "contact_aim",
    "max_wrap_margin",
    "plan_windup",
    "scaled_windup",
    "windup_line",
]

_DT_S = 4e-3  # RK4 step of the grid search: 1/160 of the swing's 2.5 s period
#: A wind-up hits the aimed contact angle when its first contact lies this close to it.
ANGLE_TOLERANCE_RAD = 0.05


@dataclass(frozen=True)
class WindupPlan:
    """The three phases of the wind-up along the swing line (y towards the branch)."""

    accel_mps2: float  # A
    durations_s: tuple[float, float, float]  # T1 (back), T2 (forward), T3 (brake)
    start_y_m: float  # tether point's y at the start (branch axis at y = 0)
    end_y_m: float  # at rest at the end (it brakes on past the contact point)
    height_m: float  # tether point above the branch axis, constant through the wind-up
    contact_time_s: float  # predicted first contact, since the wind-up's start
    weight_speed_mps: float  # the weight's speed across the tether at contact
    taut_speed_mps: float  # least speed that keeps the tether taut over ``turns``
    turns: int  # turns the margin is for: tether.wraps, or as many as the weight side holds
    contact_angle_rad: float  # theta of Eq. 1 at contact
    weight_side_m: float  # L1 of Eq. 1: tether from the contact to the weight
    drone_speed_mps: float  # the drone's speed at contact
    min_tension_g: float  # least tether tension before contact, over the weight's m g

    @property
    def margin(self) -> float:
        """Weight speed over the least taut-wrap speed at contact (> 1: wraps in the ODE)."""
        return self.weight_speed_mps / self.taut_speed_mps

    @property
    def duration_s(self) -> float:
        return float(sum(self.durations_s))

    @property
    def accels_mps2(self) -> tuple[float, float, float]:
        a = self.accel_mps2
        return (-a, a, -a)


def windup_line(plan: WindupPlan, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration of the tether point along the swing line at ``t_s``.

    Before the start it holds ``start_y_m``, after the end ``end_y_m``. Returns three (T,)
    arrays.
    """
    t = np.clip(np.asarray(t_s, dtype=float), 0.0, plan.duration_s)
    y, v = np.full(t.shape, plan.start_y_m), np.zeros(t.shape)
    acc = np.zeros(t.shape)
    t0, y0, v0 = 0.0, plan.start_y_m, 0.0
    for dur, a in zip(plan.durations_s, plan.accels_mps2, strict=True):
        inside = (t >= t0) & (t <= t0 + dur)
        tau = t[inside] - t0
        y[inside] = y0 + v0 * tau + 0.5 * a * tau**2
        v[inside] = v0 + a * tau
        acc[inside] = a
        y0, v0, t0 = y0 + v0 * dur + 0.5 * a * dur**2, v0 + a * dur, t0 + dur
    held = np.asarray(t_s, dtype=float) > plan.duration_s
    acc[held] = 0.0
    return y, v, acc


def _search(
    sc: Scenario, t1: np.ndarray, t2: np.ndarray, accel: float, aim: tuple[float, float]
) -> dict[str, np.ndarray]:
    """Swing the pendulum under every (T1, T2) at once (RK4) and place each plan along the
    swing line so that its tether meets the branch at the aimed angle.

    The pendulum's swing depends on the drone's acceleration alone, not on where the drone
    is, so each plan is first swung from y = 0; the moment its tether is inclined
    pi/2 - theta forward (the weight ahead of the drone and swinging forward) the drone must
    be at the aimed contact point ``aim``, which fixes the plan's start. A plan whose tether
    would touch the branch before that moment (at another angle) never contacts as aimed.
    """
    g, teth = sc.world.gravity_mps2, sc.tether
    length = teth.length_m
    rc = sc.branch.radius_m + teth.radius_m
    w2g = pendulum_frequency_rad_s(sc) ** 2 / g  # phi'' = -w2g ((g + a_z) sin + a_y cos)
    aim_y, height = aim
    side = sc.approach.swing_height_fraction * length
    phi_aim = 0.5 * math.pi - sc.approach.contact_angle_rad
    params = swing_params(
        accel_mps2=accel, gravity_mps2=g, w2g=w2g, phi_aim_rad=phi_aim, length_m=length,
        height_m=height, contact_radius_m=rc, dt_s=_DT_S,
    )  # fmt: skip
    first, tmin, _ = swing_plans(params, t1, t2)
    n = t1.size
    out = {k: np.full(n, np.nan) for k in ("taut", "l1", "turns")}
    out.update(t=first[0], vw=first[1], vd=first[2], theta=first[3])
    y_at = first[4]
    crossed = np.isfinite(y_at)
    # place each plan: the drone at the aimed point when its tether reaches the angle
    offset = np.where(crossed, aim_y - y_at, np.nan)
    _, _, early = swing_plans(params, t1, t2, offset)
    found = crossed & ~early
    # the drone is at the aimed point: its side is straight from the contact point (Fig. 3)
    out["l1"] = np.where(crossed, length - side, np.nan)
    start = offset
    t3 = t2 - t1
    end_y = offset + line_at(t1 + t2 + t3, t1, t2, accel)[0]  # at rest there
    _taut_speeds(sc, out, found, tmin, start)
    out["start"] = start
    out["end"] = end_y
    out["tmin"] = tmin / g
    out["vpeak"] = accel * np.maximum(t1, t3)  # the drone's peak: end of back or of forward
    out["hit"] = crossed.astype(float)  # reached the aimed inclination at all
    out["early"] = (crossed & early).astype(float)
    out["found"] = found & np.isfinite(out["taut"])
    return out


def _taut_speeds(
    sc: Scenario, out: dict[str, np.ndarray], found: np.ndarray, tmin: np.ndarray, start
) -> None:
    """Fill ``out["turns"]`` and ``out["taut"]``: the least taut-wrap speed of each contact
    (one scalar ODE bound per contact), over tether.wraps turns or as many whole turns as
    the weight's side holds, if fewer; only for plans near the limits (the rest can neither
    win nor seed a finer grid)."""
    ap, teth, g = sc.approach, sc.tether, sc.world.gravity_mps2
    rc = sc.branch.radius_m + teth.radius_m
    near = (
        found
        & (out["l1"] > 0)
        & (tmin / g >= ap.swing_min_tension_g - 0.1)
        & (out["vd"] <= 1.25 * ap.swing_max_contact_speed_mps)
        & (np.abs(start + ap.start_distance_m) <= ap.swing_start_tolerance_m + 0.25)
    )
    idx = np.flatnonzero(near)
    turns = np.minimum(teth.wraps, np.floor(out["l1"][idx] / (2.0 * math.pi * rc)))
    out["turns"][idx] = turns
    some = idx[turns >= 1]
    if some.size:  # one batch: each contact's bound is its own (elementwise)
        out["taut"][some] = taut_wrap_speed(
            rc, out["l1"][some], out["turns"][some], out["theta"][some], g
        )


def _feasible(sc: Scenario, r: dict[str, np.ndarray]) -> np.ndarray:
    ap = sc.approach
    return (
        r["found"]
        & (r["tmin"] >= ap.swing_min_tension_g)
        & (r["vd"] <= ap.swing_max_contact_speed_mps)
        & (r["vpeak"] <= ap.max_speed_mps)
        & (np.abs(r["start"] + ap.start_distance_m) <= ap.swing_start_tolerance_m)
        & (np.abs(r["theta"] - ap.contact_angle_rad) <= ANGLE_TOLERANCE_RAD)
        & _clear(sc, r)
    )


def _clear(sc: Scenario, r: dict[str, np.ndarray]) -> np.ndarray:
    """The drone comes to rest with its rotors clear of the branch (it brakes on after the
    contact, towards the branch when the contact is low)."""
    d = sc.drone
    reach = 0.5 * d.diagonal_m + d.rotor_radius_m + sc.branch.radius_m
    height = contact_aim(sc)[1] + d.attach_offset_m  # the CoM
    return np.hypot(r["end"], height) > reach


def _soft_score(sc: Scenario, r: dict[str, np.ndarray]) -> np.ndarray:
    """Turns less the miss of the aimed margin less 10x each limit's overshoot (-inf without
    contact): ranks near misses."""
    ap = sc.approach
    over = (
        np.maximum(ap.swing_min_tension_g - r["tmin"], 0.0)
        + np.maximum(r["vd"] - ap.swing_max_contact_speed_mps, 0.0) / ap.swing_max_contact_speed_mps
        + np.maximum(r["vpeak"] - ap.max_speed_mps, 0.0) / ap.max_speed_mps
        + np.maximum(np.abs(r["start"] + ap.start_distance_m) - ap.swing_start_tolerance_m, 0.0)
        + np.maximum(np.abs(r["theta"] - ap.contact_angle_rad) - ANGLE_TOLERANCE_RAD, 0.0)
    )
    miss = np.abs(r["vw"] / r["taut"] - ap.wrap_margin)
    score = r["turns"] - miss - 10.0 * over  # a turn outweighs any margin
    return np.where(r["found"], score, -np.inf)


def contact_aim(sc: Scenario) -> tuple[float, float]:
    """Where the tether point is at first contact, (y, z) [m] from the branch axis: the
    drone's side of the tether (``approach.swing_height_fraction`` of it) straight from the
    contact point C = rc (-sin theta, -cos theta) at ``approach.contact_angle_rad``, along
    the tangent inclined pi/2 - theta from the vertical (docs/geometry.md, Fig. 3)."""
    ap = sc.approach
    rc = sc.branch.radius_m + sc.tether.radius_m
    theta, side = ap.contact_angle_rad, ap.swing_height_fraction * sc.tether.length_m
    return (
        -rc * math.sin(theta) - side * math.cos(theta),
        -rc * math.cos(theta) + side * math.sin(theta),
    )


def _plans(sc: Scenario) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Every wind-up searched: (T1, T2, their swings, the feasible ones with the most turns).

    A coarse grid over T1 (0.1-1.6 s) and T2 (T1 + 0.1 to 3 s), 25 ms apart, then finer
    grids round its eight best plans by a soft score.

    Raises:
        ConfigError: the acceleration exceeds the tilt limit, or no wind-up in the grid meets
            the limits (the message names the limit that rules most plans out).
    """
    ap, g = sc.approach, sc.world.gravity_mps2
    accel = ap.swing_accel_mps2
    tilt = math.atan2(accel, g)
    if accel > ap.max_accel_mps2:
        raise ConfigError(
            f"approach.swing_accel_mps2 = {accel}: above approach.max_accel_mps2 = "
            f"{ap.max_accel_mps2}; expected at most that"
        )
    if tilt > sc.drone.max_tilt_rad:
        raise ConfigError(
            f"approach.swing_accel_mps2 = {accel}: tilts the drone {tilt:.2f} rad; expected "
            f"at most drone.max_tilt_rad = {sc.drone.max_tilt_rad} (a = g tan(tilt))"
        )
    aim = contact_aim(sc)

    def grid(a1: np.ndarray, a2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x1, x2 = np.meshgrid(a1, a2, indexing="ij")
        keep = x2 - x1 >= 0.1
        return x1[keep], x2[keep]

    t1, t2 = grid(np.linspace(0.1, 1.6, 61), np.linspace(0.2, 3.0, 113))
    coarse = _search(sc, t1, t2, accel, aim)
    # The feasible set hugs the tension limit in a thin band that a 25 ms grid can miss:
    # refine round the best few coarse plans by a soft score (turns, the aimed margin's
    # miss, each limit's overshoot), 12.5 ms apart, then take the best plan that meets every limit.
    seeds = np.argsort(-_soft_score(sc, coarse))[:8]
    fine = [
        grid(t1[k] + np.linspace(-0.05, 0.05, 9), t2[k] + np.linspace(-0.05, 0.05, 9))
        for k in seeds
    ]
    f1 = np.concatenate([f[0] for f in fine])
    f2 = np.concatenate([f[1] for f in fine])
    # the eight fine grids swung together: each plan's swing is its own (elementwise)
    refined = _search(sc, f1, f2, accel, aim)
    t1, t2 = np.concatenate([t1, f1]), np.concatenate([t2, f2])
    r = {key: np.concatenate([coarse[key], refined[key]]) for key in coarse}
    ok = _feasible(sc, r)
    if not ok.any():
        reasons = {
            "no contact": r["hit"] == 0.0,
            f"tension below approach.swing_min_tension_g = {ap.swing_min_tension_g}": r["tmin"]
            < ap.swing_min_tension_g,
            f"drone faster than approach.swing_max_contact_speed_mps = "
            f"{ap.swing_max_contact_speed_mps} m/s at contact": r["vd"]
            > ap.swing_max_contact_speed_mps,
            f"drone faster than approach.max_speed_mps = {ap.max_speed_mps} m/s": r["vpeak"]
            > ap.max_speed_mps,
            f"start not within approach.swing_start_tolerance_m = "
            f"{ap.swing_start_tolerance_m} m of approach.start_distance_m": np.abs(
                r["start"] + ap.start_distance_m
            )
            > ap.swing_start_tolerance_m,
            "the tether touches the branch before it reaches approach.contact_angle_rad = "
            f"{ap.contact_angle_rad}": r["early"] > 0.0,
            "the drone brakes into the branch": ~_clear(sc, r),
        }
        worst = max(reasons, key=lambda k: int(np.sum(reasons[k])))
        raise ConfigError(
            f"approach: no wind-up with approach.swing_accel_mps2 = {accel} m/s^2 meets the "
            f"limits (most plans: {worst}); expected a design the swing can wrap"
        )
    # as many turns as the weight's side can make (tether.wraps where it can)
    most = np.nanmax(np.where(ok, r["turns"], np.nan))
    return t1, t2, r, ok & (r["turns"] == most)


def max_wrap_margin(sc: Scenario) -> float:
    """The largest margin (weight speed over the least taut-wrap speed) a wind-up within the
    limits reaches at ``approach.contact_angle_rad`` with the most turns.

    Raises:
        ConfigError: as :func:`plan_windup`.
    """
    high = replace(sc, approach=replace(sc.approach, wrap_margin=1e3))
    _, _, r, best = _plans(high)
    return float(np.max((r["vw"] / r["taut"])[best]))


@functools.lru_cache(maxsize=32)  # a search of ~4000 swings: once per Scenario
def plan_windup(sc: Scenario) -> WindupPlan:
    """The wind-up at ``approach.contact_angle_rad`` with the least wrap margin at or above
    ``approach.wrap_margin`` (the least speed that still wraps with it) and the most turns,
    within the limits (module docstring).

    A pure function of the Scenario (frozen, hashable), so it is cached: every twin
    mission of one Scenario plans the same wind-up, then scales it by its perturbation.

    Raises:
        ConfigError: the acceleration exceeds the tilt limit, no wind-up in the grid meets
            the limits (the message names the limit that rules most plans out), or none
            reaches the margin.
    """
    ap = sc.approach
    t1, t2, r, best = _plans(sc)
    margin = r["vw"] / r["taut"]
    if not np.any(best & (margin >= ap.wrap_margin)):
        raise ConfigError(
            f"approach.wrap_margin = {ap.wrap_margin}: the wind-up reaches at most "
            f"{np.max(margin[best]):.3f} x the least taut-wrap speed at approach."
            f"contact_angle_rad = {ap.contact_angle_rad}; expected a margin it can reach"
        )
    k = int(np.argmin(np.where(best & (margin >= ap.wrap_margin), margin, np.inf)))
    d1, d2 = float(t1[k]), float(t2[k])
    return WindupPlan(
        accel_mps2=float(ap.swing_accel_mps2),
        durations_s=(d1, d2, d2 - d1),
        start_y_m=float(r["start"][k]),
        end_y_m=float(r["end"][k]),
        height_m=float(contact_aim(sc)[1]),
        contact_time_s=float(r["t"][k]),
        weight_speed_mps=float(r["vw"][k]),
        taut_speed_mps=float(r["taut"][k]),
        turns=int(r["turns"][k]),
        contact_angle_rad=float(r["theta"][k]),
        weight_side_m=float(r["l1"][k]),
        drone_speed_mps=float(r["vd"][k]),
        min_tension_g=float(r["tmin"][k]),
    )


def scaled_windup(plan: WindupPlan, time_scale: float, accel_scale: float) -> WindupPlan:
    """The same wind-up flown faster or slower and harder or softer (a perturbed run of the
    twin's Monte Carlo): durations times ``time_scale``, acceleration times
    ``accel_scale``, still ending at rest where the plan ends (its start moves). The
    predicted contact fields stay those of ``plan``."""
    t1, t2, t3 = (d * time_scale for d in plan.durations_s)
    a = plan.accel_mps2 * accel_scale
    v1, v2 = -a * t1, -a * t1 + a * t2
    travel = -0.5 * a * t1**2 + v1 * t2 + 0.5 * a * t2**2 + v2 * t3 - 0.5 * a * t3**2
    return replace(plan, accel_mps2=a, durations_s=(t1, t2, t3), start_y_m=plan.end_y_m - travel)
