"""What the twin's approach leaves the flip: the wrap, its cost, and the flip's start (§III-A/B).

One perturbed run of the mission's first phases (twin/mission.py's plan, perturbation and
model): the approach with its wind-up, the hover while the weight wraps, and the way round
the branch to the flip start. It records what a design or an MDP takes on trust:

- the wrap: first contact, the weight's turns and their time, the rope wound;
- its cost: the drone's electrical energy from the start to the end of the wrap hover, and
  its peak speed;
- the flip's start (:class:`FlipStart`): where the drone is and how fast it moves when the
  flip would begin, the rope from its tether point to the branch, the polar angle of the
  point where that rope leaves the branch, and the sense in which the rope winds on it.

``contact_angle_study`` (twin/studies.py) and ``flip --twin`` read these records; the flip
MDP's start and its winding sense are checked against them (docs/flip.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario
from tetherperch.kit.design import design_summary
from tetherperch.kit.energy import electrical_power_w
from tetherperch.twin import rope
from tetherperch.twin.batch import map_seeds
from tetherperch.twin.outcome import Outcome, mean_of_reached
from tetherperch.twin.phases import Flight, fly_approach, fly_to_flip
from tetherperch.twin.recorder import Phase, roll_rad

__all__ = [
    "AngleCase",
    "ApproachRecord",
    "FlipStart",
    "angle_case",
    "approach_batch",
    "approach_record",
    "flip_start",
    "leave_and_slack",
]


@dataclass(frozen=True)
class FlipStart:
    """The drone and its rope when the flip begins (world y-z, branch axis at the origin)."""

    pos_m: tuple[float, float]  # CoM (y, z)
    vel_mps: tuple[float, float]
    roll_rad: float
    drone_side_m: float  # rope from the tether point to the first capsule on the branch
    leave_angle_rad: float  # polar angle (from +y towards +z) where that rope is tangent to it
    wound_turns: float
    winding: int  # +1: wound counter-clockwise seen from +x going from the drone's end, -1
    slack_m: float  # rope on the drone's side beyond a taut one (0: taut; nan: not on it)


@dataclass(frozen=True)
class ApproachRecord:
    """One perturbed approach, wrap and way round (module docstring)."""

    seed: int
    outcome: Outcome | None  # None: wrapped and at the flip start
    contact_angle_rad: float  # the wind-up's aimed (planned) theta of Eq. 1
    planned_speed_mps: float  # the weight's planned speed at contact
    contact_time_s: float  # mission time; nan: none
    wrap_time_s: float  # contact to the weight's last full turn; nan: not one turn
    wraps: float  # the weight's turns round the branch by the end of the hover
    wound_turns: float
    energy_j: float  # electrical energy, start to the end of the wrap hover
    peak_speed_mps: float  # the drone's, start to the end of the wrap hover
    start: FlipStart | None  # None when the run ended before the flip start

    @property
    def wrapped(self) -> bool:
        return self.outcome is None


def flip_start(f: Flight) -> FlipStart:
    """The :class:`FlipStart` of the twin as it is now."""
    sim = f.sim
    pos, vel, rot, _ = sim.drone()
    ends = sim.rope_ends()
    on = np.flatnonzero(rope.on_branch(ends, sim.rc_m))
    mid = rope.middles(ends)
    leave, winding, slack = math.nan, 0, math.nan
    if on.size >= 2:
        a = np.unwrap(np.arctan2(mid[on, 2], mid[on, 1]))
        winding = int(np.sign(a[-1] - a[0]))
        leave, slack = leave_and_slack(ends, sim.rc_m, winding)
    return FlipStart(
        pos_m=(float(pos[1]), float(pos[2])),
        vel_mps=(float(vel[1]), float(vel[2])),
        roll_rad=roll_rad(rot),
        drone_side_m=sim.drone_side_m(),
        leave_angle_rad=leave,
        wound_turns=sim.wound_turns(),
        winding=winding,
        slack_m=slack,
    )


def leave_and_slack(ends: np.ndarray, rc_m: float, winding: int) -> tuple[float, float]:
    """Where the straight rope from the tether point would be tangent to the branch, on the
    side the winding leaves it (theta_A + winding acos(rc / |A|), wrapped to [0, 2 pi)), and
    the rope the drone's side has beyond that straight line: its length along the capsules
    to the middle of the first capsule touching the branch, less the straight length, both
    reduced to the tangent point by the invariant l - winding rc psi of a rope on a circle.

    Args:
        ends: the capsules' end points (N + 1, 3), tether point first (``Sim.rope_ends``).
        rc_m: branch plus tether radius: where an axis lies on the branch [m].
        winding: +1 or -1, the sense the rope winds on the branch.

    Returns:
        (leave angle psi in [0, 2 pi) [rad], slack [m]); the slack is nan where no
        capsule touches the branch.
    """
    ay, az = ends[0, 1], ends[0, 2]
    reach = max(math.hypot(ay, az), rc_m)
    theta = math.atan2(az, ay)
    psi = theta + winding * math.acos(rc_m / reach)
    straight = math.sqrt(max(reach**2 - rc_m**2, 0.0))
    mid = rope.middles(ends)
    touch = np.flatnonzero(rope.on_branch(ends, rc_m, rope.TOUCH_M))
    if not touch.size:
        return psi % (2.0 * math.pi), math.nan
    k = int(touch[0])
    seg = np.linalg.norm(np.diff(ends, axis=0), axis=1)
    along = float(np.sum(seg[:k]) + 0.5 * seg[k])  # to the middle of the touching capsule
    at = math.atan2(mid[k, 2], mid[k, 1])
    at += 2.0 * math.pi * round((psi - at) / (2.0 * math.pi))  # the branch of psi
    # rope beyond the touch point back to the tangent point lies on the branch
    slack = (along - winding * rc_m * at) - (straight - winding * rc_m * psi)
    return psi % (2.0 * math.pi), slack


def approach_record(sc: Scenario, swing: str = "inplane", seed: int = 0) -> ApproachRecord:
    """Fly the approach, the wrap hover and the way round of mission ``seed`` (perturbed as
    :func:`~tetherperch.twin.mission.mission_run` perturbs it) and record them."""
    from tetherperch.twin.mission import flip_leg, prepare_mission

    ms = prepare_mission(sc, swing, seed)
    f, mt, plan, sim, rec = ms.flight, ms.track, ms.plan, ms.flight.sim, ms.flight.rec
    need = design_summary(sc).wraps_to_hold
    app = fly_approach(f, mt.track, mt.t_wrap_end_s, need)
    s = rec.series(sim.tm.model.nq, len(sim.tm.segment_bodies) + 1)
    flying = (s.phase == Phase.APPROACH) | (s.phase == Phase.WRAP)
    dt = 1.0 / sc.flip.control_rate_hz
    energy = float(np.sum(electrical_power_w(s.thrust_n[flying], sc)) * dt)
    speed = np.linalg.norm(np.diff(s.pos_m[flying], axis=0), axis=1) / dt
    outcome, start = app.outcome, None
    if outcome is None:
        leg = flip_leg(sc, np.asarray(sim.drone()[0]), mt.track.pos_m[-1], sim.time_s)
        outcome = fly_to_flip(f, leg)
        if outcome is None:
            start = flip_start(f)
    return ApproachRecord(
        seed=seed,
        outcome=outcome,
        contact_angle_rad=plan.windup.contact_angle_rad,
        planned_speed_mps=plan.windup.weight_speed_mps,
        contact_time_s=app.contact_time_s,
        wrap_time_s=app.wrap_time_s,
        wraps=app.wraps,
        wound_turns=app.wound_turns,
        energy_j=energy,
        peak_speed_mps=float(speed.max()) if speed.size else math.nan,
        start=start,
    )


def _one(sc: Scenario, swing: str, _keep: bool, seed: int) -> ApproachRecord:
    return approach_record(sc, swing, seed)


def approach_batch(
    sc: Scenario, seeds, *, swing: str = "inplane", jobs: int = 1, progress=None
) -> list[ApproachRecord]:
    """:func:`approach_record` for each seed, in ``jobs`` processes, in seed order."""
    return map_seeds(_one, list(seeds), args=(sc, swing), jobs=jobs, progress=progress)


@dataclass(frozen=True)
class AngleCase:
    """One contact angle and margin of the contact-angle study, over its perturbed runs."""

    contact_angle_rad: float  # aimed theta of Eq. 1
    wrap_margin: float  # aimed weight speed over the least taut-wrap speed
    swing: str
    planned_speed_mps: float  # the weight's planned speed at contact
    runs: int
    wrapped: int  # runs that wound the capstan's turns and reached the flip start
    outcomes: dict[str, int]  # failure outcome -> count
    mean_wrap_time_s: float  # over runs with a full turn
    mean_wound_turns: float
    mean_energy_j: float  # the drone's, start to the end of the wrap hover
    mean_peak_speed_mps: float

    @property
    def success_rate(self) -> float:
        return self.wrapped / self.runs if self.runs else math.nan


def angle_case(
    sc: Scenario,
    angle_rad: float,
    margin: float,
    seeds,
    *,
    swing: str = "figure8",
    jobs: int = 1,
    progress=None,
) -> AngleCase:
    """The approach aimed at ``angle_rad`` with ``margin``, over ``seeds`` (perturbed)."""
    from dataclasses import replace

    s = replace(sc, approach=replace(sc.approach, contact_angle_rad=angle_rad, wrap_margin=margin))
    recs = approach_batch(s, seeds, swing=swing, jobs=jobs, progress=progress)
    fails: dict[str, int] = {}
    for r in recs:
        if r.outcome is not None:
            fails[str(r.outcome)] = fails.get(str(r.outcome), 0) + 1
    return AngleCase(
        contact_angle_rad=float(angle_rad),
        wrap_margin=float(margin),
        swing=swing,
        planned_speed_mps=recs[0].planned_speed_mps if recs else math.nan,
        runs=len(recs),
        wrapped=sum(r.wrapped for r in recs),
        outcomes=fails,
        mean_wrap_time_s=mean_of_reached(r.wrap_time_s for r in recs),
        mean_wound_turns=float(np.mean([r.wound_turns for r in recs])) if recs else math.nan,
        mean_energy_j=float(np.mean([r.energy_j for r in recs])) if recs else math.nan,
        mean_peak_speed_mps=float(np.mean([r.peak_speed_mps for r in recs])) if recs else math.nan,
    )
