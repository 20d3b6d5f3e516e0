"""Approach set-points from quintic segments (paper §III-A, §V-C, §V-E).

The drone starts ``approach.start_distance_m`` from the branch on the -y side (§V-C) at the
tether's height, moves slowly (over two swing periods, so that the weight still hangs
straight when it arrives) to the start of the wind-up, at the height of the tether's drone
side above the branch; swings the weight onto the branch with the wind-up and throw of
:mod:`tetherperch.approach.windup` (back, forward, brake: three constant-acceleration
segments); holds where the wind-up ends while the weight wraps (the Fig. 5 wrap time
and a margin); moves round the branch on the tether's drone side to the flip start
(the tether point L_free beside the branch, level with its bottom, §III-B) and holds. The
figure-of-eight variant (§V-E) adds a sideways (x)
excursion to the wind-up, one lobe each way and at rest at both ends, so the drone's path
seen from above is a figure of eight and the weight reaches the branch moving sideways,
off the plane of its own tether's drone side.

Every segment is a quintic in each axis with position, velocity and acceleration given at
both ends. The wind-up's segments are quadratics in y (constant acceleration: the
acceleration, and so the tilt, steps at their joints; the attitude loop follows a step in
about 0.15 s); every other joint is C2. Durations of the moves outside the wind-up are the
shortest within speed, acceleration and tilt, or longer where the swing asks for it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tetherperch.approach.swing import pendulum_frequency_rad_s
from tetherperch.approach.windup import WindupPlan, plan_windup
from tetherperch.config import ConfigError, Scenario
from tetherperch.flip.dynamics import start_free_length_m
from tetherperch.kit.design import design_summary

__all__ = [
    "SWINGS",
    "ApproachPlan",
    "Quintic",
    "plan_approach",
    "round_the_branch",
    "sample_segments",
]

#: The approach's swings: the paper's in-plane one and the figure-of-eight of §V-E.
SWINGS: tuple[str, ...] = ("inplane", "figure8")

_LIMITS = ("speed", "acceleration", "tilt")


@dataclass(frozen=True)
class Quintic:
    """One segment: x(t) = sum_k c_k (t - t0)^k, k = 0..5, per axis."""

    t0_s: float
    duration_s: float
    coeffs: np.ndarray  # (6, 3)
    name: str

    def eval(self, t_s: np.ndarray, order: int = 0) -> np.ndarray:
        """Derivative ``order`` (0 position, 1 velocity, 2 acceleration) at times (T,) -> (T, 3)."""
        tau = np.clip(np.asarray(t_s, dtype=float) - self.t0_s, 0.0, self.duration_s)
        out = np.zeros((tau.size, 3))
        for k in range(order, 6):
            fac = math.factorial(k) / math.factorial(k - order)
            out += fac * np.outer(tau ** (k - order), self.coeffs[k])
        return out


def _quintic(t0: float, T: float, start: np.ndarray, end: np.ndarray, name: str) -> Quintic:
    """The quintic from (p, v, a) ``start`` (3, 3) to ``end`` (3, 3) over T seconds."""
    m = np.array(
        [
            [1, 0, 0, 0, 0, 0],
            [0, 1, 0, 0, 0, 0],
            [0, 0, 2, 0, 0, 0],
            [1, T, T**2, T**3, T**4, T**5],
            [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
            [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3],
        ]
    )
    return Quintic(t0, T, np.linalg.solve(m, np.vstack([start, end])), name)


def _ratios(seg: Quintic, sc: Scenario) -> np.ndarray:
    """Peak speed, acceleration and tilt over their limits, (3,)."""
    t = seg.t0_s + np.linspace(0.0, seg.duration_s, 1001)
    v, a = seg.eval(t, 1), seg.eval(t, 2)
    g, ap = sc.world.gravity_mps2, sc.approach
    tilt = np.arctan2(np.linalg.norm(a[:, :2], axis=1), g + a[:, 2])
    return np.array(
        [
            np.linalg.norm(v, axis=1).max() / ap.max_speed_mps,
            np.linalg.norm(a, axis=1).max() / ap.max_accel_mps2,
            tilt.max() / sc.drone.max_tilt_rad,
        ]
    )


def _shortest(make: Callable[[float], Quintic], sc: Scenario) -> tuple[Quintic, str]:
    """The shortest segment ``make(T)`` within all limits (bisection), and the binding one."""
    lo, hi = 1e-3, 0.5
    while _ratios(make(hi), sc).max() > 1.0:
        lo, hi = hi, 2.0 * hi
        if hi > 1e3:
            raise ConfigError("approach: no segment duration below 1000 s meets the limits")
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _ratios(make(mid), sc).max() > 1.0 else (lo, mid)
    seg = make(hi * 1.001)  # 0.1 % slack: the sampled peak can sit between samples
    return seg, _LIMITS[int(np.argmax(_ratios(seg, sc)))]


@dataclass(frozen=True)
class ApproachPlan:
    """Time-stamped set-points of one approach; SI units, batch (time) first."""

    t_s: np.ndarray  # (T,)
    pos_m: np.ndarray  # (T, 3) drone CoM set-point, world frame (branch along x)
    vel_mps: np.ndarray  # (T, 3)
    acc_mps2: np.ndarray  # (T, 3)
    yaw_rad: np.ndarray  # (T,)
    segments: tuple[Quintic, ...]  # hold, descend, run-up, brake, to-flip-start, hold
    swing: str  # "inplane" or "figure8"
    contact_time_s: float  # end of the run-up: the drone at the design's contact point
    contact_speed_mps: float  # the design's contact speed (horizontal, +y)
    binding_limit: str  # "speed", "acceleration" or "tilt": fixes the run-up's duration
    peak_speed_mps: float
    peak_accel_mps2: float
    peak_tilt_rad: float
    brake_clears_branch: bool  # the rotors keep clear of the branch along the whole path
    windup: WindupPlan  # the wind-up's phases and its predicted contact


def _state(p, v=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array([p, v, (0.0, 0.0, 0.0)], dtype=float)


def sample_segments(
    segs: list[Quintic] | tuple[Quintic, ...], t_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration (T, 3) each of consecutive segments at ``t_s``
    (T,): each time in the segment that started last before it (the first before its
    start, the last after its end)."""
    idx = np.clip(np.searchsorted([s.t0_s for s in segs], t_s, side="right") - 1, 0, None)
    out = (np.zeros((t_s.size, 3)), np.zeros((t_s.size, 3)), np.zeros((t_s.size, 3)))
    for k, seg in enumerate(segs):
        sel = idx == k
        for order in range(3):
            out[order][sel] = seg.eval(t_s[sel], order)
    return out


def round_the_branch(
    t0: float, duration: float, p0: np.ndarray, p1: np.ndarray, pieces: int = 8
) -> list[Quintic]:
    """Round the branch axis (y, z) = (0, 0) from ``p0`` to ``p1`` (CoM positions, (3,)) at
    rest at both ends, starting at ``t0``: polar angle and radius move on a smoothstep;
    ``pieces`` quintics matched to it (C2), each named "to-flip"."""
    a0, a1 = math.atan2(p0[2], p0[1]), math.atan2(p1[2], p1[1])
    a1 += 2.0 * math.pi * round((a0 - a1) / (2.0 * math.pi))  # the short way round
    r0, r1 = math.hypot(p0[1], p0[2]), math.hypot(p1[1], p1[2])

    def state(tau: float) -> np.ndarray:
        u = tau / duration  # smoothstep 10u^3 - 15u^4 + 6u^5 and its derivatives
        s = u**3 * (10 - 15 * u + 6 * u**2)
        ds = 30 * u**2 * (1 - u) ** 2 / duration
        dds = 60 * u * (1 - u) * (1 - 2 * u) / duration**2
        a, r = a0 + (a1 - a0) * s, r0 + (r1 - r0) * s
        da, dr, dda, ddr = (a1 - a0) * ds, (r1 - r0) * ds, (a1 - a0) * dds, (r1 - r0) * dds
        e, n = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
        pos = r * e
        vel = dr * e + r * da * n
        acc = (ddr - r * da**2) * e + (2 * dr * da + r * dda) * n
        x = p0[0] + (p1[0] - p0[0]) * s
        return np.array(
            [
                [x, *pos],
                [(p1[0] - p0[0]) * ds, *vel],
                [(p1[0] - p0[0]) * dds, *acc],
            ]
        )

    edges = np.linspace(0.0, duration, pieces + 1)
    return [
        _quintic(t0 + lo, hi - lo, state(lo), state(hi), "to-flip")
        for lo, hi in itertools.pairwise(edges)
    ]


def plan_approach(
    sc: Scenario,
    swing: str = "inplane",
    *,
    windup: WindupPlan | None = None,
    start_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> ApproachPlan:
    """Plan the approach for ``sc`` (§III-A, §V-C; figure-of-eight: §V-E).

    Args:
        sc: the Scenario; reads approach (start distance, wind-up, limits, figure-of-eight
            amplitude, holds), tether, branch, drone (tilt limit, tether point), flip (start
            distance fraction), control (set-point rate), world.
        swing: ``"inplane"`` (the paper's) or ``"figure8"``.
        windup: fly this wind-up instead of :func:`plan_windup`'s (a perturbed one,
            :func:`tetherperch.approach.windup.scaled_windup`).
        start_offset_m: where the drone starts, off the §V-C start point (a perturbation).

    Returns:
        The :class:`ApproachPlan`, sampled at ``control.rate_hz``.

    Raises:
        ConfigError: unknown swing, or a design the wind-up cannot swing onto the branch.
    """
    if swing not in SWINGS:
        raise ConfigError(f"--swing {swing!r}: expected one of {', '.join(SWINGS)}")
    ap = sc.approach
    wu = plan_windup(sc) if windup is None else windup
    off = sc.drone.attach_offset_m
    period = 2.0 * math.pi / pendulum_frequency_rad_s(sc)
    start = np.array([0.0, -ap.start_distance_m, sc.tether.length_m + off])
    start = start + np.asarray(start_offset_m, dtype=float)
    w0 = np.array([0.0, wu.start_y_m, wu.height_m + off])
    above = np.array([0.0, wu.end_y_m, wu.height_m + off])
    # the flip MDP's start: the tether point level with the branch's bottom, L_free beside
    # it (§III-B; flip/dynamics.py)
    flip = np.array([0.0, -start_free_length_m(sc), off - sc.branch.radius_m])
    amp = ap.figure8_amplitude_m if swing == "figure8" else 0.0

    def side(tau: float) -> np.ndarray:
        # figure-of-eight: x = amp c (sin 2 pi u - sin 4 pi u / 2), u = tau / T: one lobe
        # each way, at rest (position, velocity and acceleration 0) at both ends; c scales
        # its peak (at u = 1/3 and 2/3) to amp.
        u, w = tau / wu.duration_s, 2.0 * math.pi / wu.duration_s
        c = amp / (math.sin(2.0 * math.pi / 3.0) - 0.5 * math.sin(4.0 * math.pi / 3.0))
        a1, a2 = 2.0 * math.pi * u, 4.0 * math.pi * u
        return c * np.array(
            [
                math.sin(a1) - 0.5 * math.sin(a2),
                w * (math.cos(a1) - math.cos(a2)),
                w**2 * (-math.sin(a1) + 2.0 * math.sin(a2)),
            ]
        )

    descend, _ = _shortest(lambda T: _quintic(0.0, T, _state(start), _state(w0), "descend"), sc)
    # two swing periods at least: a slow move leaves the weight hanging still (docs)
    descend = _quintic(
        0.0, max(descend.duration_s, 2.0 * period), _state(start), _state(w0), "descend"
    )
    wind, y0, v0, tau = [], wu.start_y_m, 0.0, 0.0
    names = ("wind-up back", "wind-up forward", "brake")
    # each phase in pieces cut at sixths of the wind-up: a quintic matched at its ends
    # holds the figure-of-eight's sine (its peaks at 1/3 and 2/3) to a few per cent, and
    # the constant acceleration along y exactly
    cuts = np.linspace(0.0, wu.duration_s, 7)
    for dur, a, name in zip(wu.durations_s, wu.accels_mps2, names, strict=True):
        inner = cuts[(cuts > tau + 1e-9) & (cuts < tau + dur - 1e-9)]
        edges = [tau, *inner.tolist(), tau + dur]
        for t_a, t_b in itertools.pairwise(edges):
            h = t_b - t_a
            y1, v1 = y0 + v0 * h + 0.5 * a * h**2, v0 + a * h
            s0, s1 = side(t_a), side(t_b)
            st0 = np.array([[s0[0], y0, w0[2]], [s0[1], v0, 0.0], [s0[2], a, 0.0]])
            st1 = np.array([[s1[0], y1, w0[2]], [s1[1], v1, 0.0], [s1[2], a, 0.0]])
            wind.append(_quintic(0.0, h, st0, st1, name))
            y0, v0 = y1, v1
        tau += dur
    des = design_summary(sc)
    wait = ap.wrap_wait_factor * des.wrap_time_s if math.isfinite(des.wrap_time_s) else 2.0
    chain = [
        _quintic(0.0, max(ap.hold_s, 1e-3), _state(start), _state(start), "hold"),
        descend,
        *wind,
        _quintic(0.0, max(wait, 1e-3), _state(above), _state(above), "wrap"),
        *round_the_branch(0.0, ap.to_flip_s, above, flip),
        _quintic(0.0, max(ap.hold_s, 1e-3), _state(flip), _state(flip), "hold"),
    ]
    segs, t0 = [], 0.0
    for seg in chain:
        segs.append(Quintic(t0, seg.duration_s, seg.coeffs, seg.name))
        t0 += seg.duration_s
    t = np.arange(0.0, t0, 1.0 / sc.control.rate_hz)
    out = sample_segments(segs, t)
    g = sc.world.gravity_mps2
    tilt = np.arctan2(np.linalg.norm(out[2][:, :2], axis=1), g + out[2][:, 2])
    # The rotors must keep clear of the branch: half diagonal plus rotor radius from its axis,
    # the CoM's distance from the axis (y, z) everywhere on the path.
    reach = 0.5 * sc.drone.diagonal_m + sc.drone.rotor_radius_m + sc.branch.radius_m
    clear = float(np.linalg.norm(out[0][:, 1:], axis=1).min())
    _require_limits(sc, segs, t, out[1], out[2], tilt)
    return ApproachPlan(
        t_s=t,
        pos_m=out[0],
        vel_mps=out[1],
        acc_mps2=out[2],
        yaw_rad=np.zeros(t.size),
        segments=tuple(segs),
        swing=swing,
        contact_time_s=segs[2].t0_s + wu.contact_time_s,
        contact_speed_mps=wu.weight_speed_mps,
        binding_limit=_windup_binding(sc, wu),
        peak_speed_mps=float(np.linalg.norm(out[1], axis=1).max()),
        peak_accel_mps2=float(np.linalg.norm(out[2], axis=1).max()),
        peak_tilt_rad=float(tilt.max()),
        brake_clears_branch=bool(clear > reach),
        windup=wu,
    )


#: Sampled set-points may pass a limit by this share (the quintics are sized on 1001
#: samples with 0.1 % slack; the control rate samples them again).
LIMIT_TOLERANCE = 0.01


def _require_limits(sc: Scenario, segs, t, vel, acc, tilt) -> None:
    """Refuse a plan whose set-points pass approach.max_speed_mps, approach.max_accel_mps2
    or drone.max_tilt_rad anywhere (the wind-up, the wait and the way round to the flip
    have durations of their own): a limit is met or named, never printed past (issue 18).

    Raises:
        ConfigError: naming the limit, its value, the peak and the segment it is in.
    """
    ap = sc.approach
    checks = (
        ("approach.max_speed_mps", ap.max_speed_mps, np.linalg.norm(vel, axis=1), "m/s"),
        ("approach.max_accel_mps2", ap.max_accel_mps2, np.linalg.norm(acc, axis=1), "m/s^2"),
        ("drone.max_tilt_rad", sc.drone.max_tilt_rad, tilt, "rad"),
    )
    starts = np.array([s.t0_s for s in segs])
    for name, limit, value, unit in checks:
        k = int(np.argmax(value))
        if value[k] > limit * (1.0 + LIMIT_TOLERANCE):
            seg = segs[max(int(np.searchsorted(starts, t[k], side="right")) - 1, 0)].name
            raise ConfigError(
                f"{name} = {limit:g}: the approach's {seg} needs {value[k]:.3g} {unit}; "
                f"expected a limit of at least {value[k]:.3g} {unit} or a slower {seg}"
            )


def _windup_binding(sc: Scenario, wu) -> str:
    """The wind-up's limit nearest its bound: tension, contact speed or start distance."""
    ap = sc.approach
    use = {
        "tension": ap.swing_min_tension_g / max(wu.min_tension_g, 1e-9),
        "contact speed": wu.drone_speed_mps / ap.swing_max_contact_speed_mps,
        "start distance": abs(wu.start_y_m + ap.start_distance_m) / ap.swing_start_tolerance_m,
    }
    return max(use, key=use.__getitem__)
