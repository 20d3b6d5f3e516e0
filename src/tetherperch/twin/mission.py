"""The whole perching mission in the twin (paper §IV-V): approach, wrap, flip, disarm, hang.

One run flies the phases of twin/phases.py in one MuJoCo model from the hanging start: the
approach plan of :func:`tetherperch.approach.plan_approach` (hold, descend, the wind-up and
throw, the hover while the weight wraps), the way round the branch to the flip start
(planned from where the wrap left the drone), then the flip controller under test (the
baseline or the SAC policy; the flip MDP's disarm test), the disarm and ``twin.hang_s``
hanging.

What the wrap phase measures (docs/twin.md):

- ``wraps``: turns of the weight round the branch axis from the first contact of the
  tether with the branch to the end of the wrap hover (its unwrapped polar angle / 2 pi);
- ``wound_turns``: rope lying on the branch at the end of the wrap hover, the polar angle
  spanned by the run of capsules on its surface / 2 pi;
- strikes: the weight touching the rope, or the rope's drone side touching its weight
  side (the paper's in-plane failure, §V-C: "a collision of the tether with itself").

Outcomes: :class:`~tetherperch.twin.outcome.Outcome`. Each run of :func:`monte_carlo` is
perturbed by its seed (ranges in ``[twin]``): the start position, the wind-up's timing and
acceleration (so the contact speed), a wind gust (a horizontal force pulse on the drone),
and motion-capture noise on the position the approach loop feeds back.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from tetherperch.approach import ApproachPlan, plan_approach
from tetherperch.approach.windup import plan_windup, scaled_windup
from tetherperch.config import Scenario
from tetherperch.kit.design import design_summary
from tetherperch.twin.approach_record import FlipStart, flip_start
from tetherperch.twin.batch import map_seeds
from tetherperch.twin.control import control_params
from tetherperch.twin.model import TwinModel, build_model
from tetherperch.twin.outcome import MISSION_OUTCOMES, Outcome, mean_of_reached
from tetherperch.twin.phases import (
    Flight,
    FlipSchedule,
    Perturbation,
    SlipProbe,
    Track,
    fly_approach,
    fly_flip,
    fly_to_flip,
    hang,
)
from tetherperch.twin.recorder import PHASES, Recorder, Series
from tetherperch.twin.rope import spare_wrap_m

__all__ = [
    "FRAME_RATE_HZ",
    "MISSION_OUTCOMES",
    "PHASES",
    "MissionRun",
    "MissionStart",
    "MissionTrack",
    "draw_perturbation",
    "mission_batch",
    "mission_row",
    "mission_run",
    "mission_seed",
    "monte_carlo",
    "plan_replay",
    "prepare_mission",
    "replay_plan",
    "summarize_missions",
]

#: Frames per second kept for the animation.
FRAME_RATE_HZ = 12.5


@dataclass(frozen=True)
class MissionRun:
    """One mission in the twin: its measures and its recorded series."""

    outcome: Outcome
    swing: str  # "inplane" or "figure8"
    seed: int
    contact_time_s: float  # first tether-branch contact, mission time; nan: none
    wraps: float  # turns of the weight round the branch, contact to end of the wrap hover
    wound_turns: float  # rope lying on the branch at the end of the wrap hover
    wrap_time_s: float  # contact to the weight's last full turn; nan: not one turn
    drone_side_m: float  # rope from the tether point to the branch at the flip start
    strikes: int  # samples with the weight on the rope or the two sides touching
    disarm_time_s: float  # mission time of the disarm; nan: never
    flip_energy_j: float  # electrical energy of the flip until the disarm
    max_penetration_m: float  # deepest capsule centre inside the branch
    sim_s: float  # simulated time
    wall_s: float  # wall time of the run
    series: Series  # samples at flip.control_rate_hz and the animation's frames
    start: FlipStart | None = None  # the drone and its rope at the flip start; None: none
    flip_disarm_s: float = math.nan  # the disarm, since the flip started

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.nan


@dataclass(frozen=True)
class MissionTrack:
    """What the approach loop is sent: set-points (``control.rate_hz`` rows from t = 0),
    the end of the wrap hover and the flip start [s]."""

    track: Track
    t_wrap_end_s: float
    t_flip_s: float

    @property
    def pos_m(self) -> np.ndarray:
        return self.track.pos_m

    @property
    def acc_mps2(self) -> np.ndarray:
        return self.track.acc_mps2


@functools.lru_cache(maxsize=4)
def _nominal_plan(sc: Scenario, swing: str) -> ApproachPlan:
    """The approach plan of ``sc`` (a pure function of its arguments: kept per process)."""
    return plan_approach(sc, swing)


@functools.lru_cache(maxsize=2)
def _model(sc: Scenario) -> TwinModel:
    """The compiled twin of ``sc``, kept per process: a run lays the rope and sets the steps
    itself (:class:`~tetherperch.twin.sim.TwinSim`), so missions of one Scenario share it."""
    return build_model(sc)


def draw_perturbation(sc: Scenario, seed: int, plan: ApproachPlan) -> Perturbation:
    """The run's perturbation, from its own stream of ``seed`` (the flip draws its own)."""
    tw = sc.twin
    rng = np.random.default_rng([seed, 0x6D15])
    u = rng.uniform(-1.0, 1.0, size=6)
    wu_start = plan.segments[2].t0_s
    direction = rng.uniform(0.0, 2.0 * math.pi)
    return Perturbation(
        start_m=tw.perturb_start_m * np.array([u[0], u[1], 0.0]),
        time_scale=1.0 + tw.perturb_timing_spread * u[2],
        accel_scale=1.0 + tw.perturb_speed_spread * u[3],
        gust_n=abs(u[4])
        * tw.perturb_gust_n
        * np.array([math.cos(direction), math.sin(direction), 0.0]),
        # somewhere in the descent or the wind-up
        gust_start_s=float(rng.uniform(sc.approach.hold_s, wu_start + plan.windup.duration_s)),
        gust_s=tw.perturb_gust_s,
        noise_m=tw.perturb_position_noise_m,
    )


def _perturbed_track(sc: Scenario, swing: str, p: Perturbation) -> MissionTrack:
    """The plan the drone is sent, under its perturbation: a start offset, a faster or slower
    and harder or softer wind-up (the same shape: its contact speed changes)."""
    if p.time_scale == 1.0 and p.accel_scale == 1.0 and not p.start_m.any():
        plan = _nominal_plan(sc, swing)
    else:
        wu = scaled_windup(plan_windup(sc), p.time_scale, p.accel_scale)
        plan = plan_approach(sc, swing, windup=wu, start_offset_m=tuple(p.start_m))
    names = [s.name for s in plan.segments]
    wrap, last = plan.segments[names.index("wrap")], plan.segments[-1]
    return MissionTrack(
        Track(plan.pos_m, plan.vel_mps, plan.acc_mps2, sc.control.rate_hz),
        wrap.t0_s + wrap.duration_s,
        last.t0_s + last.duration_s,
    )


def flip_leg(sc: Scenario, at_m: np.ndarray, planned_m: np.ndarray, t0_s: float) -> Track:
    """The way round the branch to the flip start, planned from where the drone is when the
    wrap hover ends (the whip of the wrap pulls the drone's side of the tether longer by a
    varying amount, which the fixed plan cannot know). Its rope is taken as taut there and
    leaving the branch clockwise (flip/dynamics.py): the flip MDP's rope budget
    l - rc psi of the tether point is kept, and the flip starts with the tether point level
    with the branch's bottom, where psi = 3 pi / 2, at the free length that budget leaves
    (§III-B's start, at the rope the drone has), so the flip starts on a taut tether as in
    the MDP; a flight computer can apply the same rule from the motion capture. Then it
    holds ``approach.hold_s``. Sampled at ``control.rate_hz``."""
    from tetherperch.approach.trajectory import Quintic, round_the_branch, sample_segments
    from tetherperch.flip.dynamics import rope_geometry

    off = np.array([0.0, 0.0, sc.drone.attach_offset_m])
    rc = sc.branch.radius_m + sc.tether.radius_m
    a = (np.asarray(at_m, dtype=float) - off)[1:]
    hint = np.array([math.atan2(a[1], a[0]) % (2.0 * math.pi)])
    budget = float(rope_geometry(a[None, :], hint, rc)[0][0])
    reach = budget + 1.5 * math.pi * rc  # the free length with the rope leaving the bottom
    flip = np.array([planned_m[0], -reach, -rc]) + off
    arc = round_the_branch(t0_s, sc.approach.to_flip_s, at_m, flip)
    end = arc[-1].t0_s + arc[-1].duration_s
    hold = np.zeros((6, 3))
    hold[0] = flip  # at rest there
    segs = [*arc, Quintic(end, sc.approach.hold_s, hold, "hold")]
    rate = sc.control.rate_hz
    t = t0_s + np.arange(round((end + sc.approach.hold_s - t0_s) * rate)) / rate
    return Track(*sample_segments(segs, t), rate, t0_s)


def plan_replay(sc: Scenario, fp) -> tuple[MissionTrack, FlipSchedule]:
    """A flight plan (``tetherperch.mission.FlightPlan``, either frame) as the twin's flight
    stack replays it, row by row as written: the approach rows as position, velocity and
    acceleration set-points, the flip rows as roll and collective set-points, disarm at its
    first ``disarm`` row. Each row holds from its time stamp to the next (a stack's
    zero-order hold).

    Raises:
        ValueError: the plan's rows are not at this Scenario's rates, or it has no wrap
            hover or no flip (not a plan of ``plan_flight``).
    """
    from tetherperch.mission import to_enu

    if fp.frame != "ENU/FLU":
        fp = to_enu(fp)
    phase = np.asarray(fp.phase).astype(str)
    app = np.flatnonzero((phase != "flip") & (phase != "disarm"))
    flip = np.flatnonzero(phase == "flip")
    wrap = np.flatnonzero(phase == "wrap")
    if not (app.size and flip.size and wrap.size) or app[-1] + 1 != flip[0]:
        raise ValueError("plan: expected approach rows with a 'wrap' hover, then 'flip' rows")
    t = fp.time_s
    for rows, rate, what in (
        (app, sc.control.rate_hz, "control.rate_hz"),
        (flip, sc.flip.control_rate_hz, "flip.control_rate_hz"),
    ):
        if rows.size > 1 and not np.allclose(np.diff(t[rows]), 1.0 / rate, rtol=1e-6):
            raise ValueError(f"plan: its rows are not at {what} = {rate:g} Hz of the Scenario")
    dt_app = 1.0 / sc.control.rate_hz
    track = MissionTrack(
        Track(fp.pos_m[app], fp.vel_mps[app], fp.acc_mps2[app], sc.control.rate_hz),
        float(t[wrap[-1]] + dt_app),
        float(t[flip[0]]),
    )
    schedule = FlipSchedule(
        roll_setpoint_rad=fp.euler_rad[flip, 0].copy(),
        thrust_n=fp.thrust[flip] * sc.drone.max_thrust_n,
        disarms=bool(np.any(phase[flip[-1] + 1 :] == "disarm")),
    )
    return track, schedule


@dataclass
class _Tally:
    """The measures a mission collects across its phases."""

    contact_time_s: float = math.nan
    wraps: float = 0.0
    wound_turns: float = 0.0
    wrap_time_s: float = math.nan
    strikes: int = 0
    drone_side_m: float = math.nan
    disarm_time_s: float = math.nan
    flip_energy_j: float = 0.0
    start: FlipStart | None = None
    flip_disarm_s: float = math.nan


def _fly(f: Flight, mt: MissionTrack, command, replay: bool, tally: _Tally) -> Outcome:
    """The phases one after the other, each from where the last left the drone."""
    sc, sim = f.sc, f.sim
    need = design_summary(sc).wraps_to_hold
    app = fly_approach(f, mt.track, mt.t_wrap_end_s, need if math.isfinite(need) else 1.0)
    tally.contact_time_s, tally.wraps, tally.wrap_time_s = (
        app.contact_time_s,
        app.wraps,
        app.wrap_time_s,
    )
    tally.wound_turns, tally.strikes = app.wound_turns, app.strikes
    if app.outcome is not None:
        return app.outcome
    if replay:  # the plan's own rows to its flip start, and its clock
        outcome, t_flip = fly_to_flip(f, mt.track, until_s=mt.t_flip_s), mt.t_flip_s
    else:
        leg = flip_leg(sc, np.asarray(sim.drone()[0]), mt.track.pos_m[-1], sim.time_s)
        outcome, t_flip = fly_to_flip(f, leg), leg.end_s
    if outcome is not None:
        return outcome
    # the disarm test: the MDP's rest point for the rope the drone has (phases.rest_target)
    tally.drone_side_m = sim.drone_side_m()
    tally.start = flip_start(f)
    probe = SlipProbe(sim)
    flip = fly_flip(f, command, probe, spare_wrap_m(sc, app.wound_turns))
    tally.flip_energy_j = flip.energy_j
    tally.flip_disarm_s = flip.disarm_time_s
    tally.disarm_time_s = t_flip + flip.disarm_time_s
    if flip.outcome is not None:
        return flip.outcome
    return hang(f, probe, flip.roll_setpoint_rad).outcome


def _flight(
    sc: Scenario, mt: MissionTrack, pert: Perturbation, seed: int, frame_rate_hz: float, tm=None
) -> Flight:
    """A fresh twin placed at the track's start, with the run's recorder and noise."""
    from tetherperch.twin.sim import TwinSim

    sim = TwinSim(sc, tm or _model(sc))
    sim.place(mt.pos_m[0])
    rec = Recorder(frame_rate_hz)
    return Flight(sim, sc, control_params(sc), rec, np.random.default_rng(seed), pert)


@dataclass(frozen=True)
class MissionStart:
    """A perturbed mission ready to fly: its twin, what the drone is sent, its plan."""

    flight: Flight
    track: MissionTrack
    plan: ApproachPlan


def prepare_mission(sc: Scenario, swing: str, seed: int) -> MissionStart:
    """Mission ``seed``'s twin, perturbed as :func:`mission_run` perturbs it, not flown yet
    (twin/approach_record.py flies its first phases)."""
    plan = _nominal_plan(sc, swing)
    pert = draw_perturbation(sc, seed, plan)
    mt = _perturbed_track(sc, swing, pert)
    return MissionStart(_flight(sc, mt, pert, seed, 0.0), mt, plan)


def mission_run(
    sc: Scenario,
    controller,
    *,
    swing: str = "inplane",
    seed: int = 0,
    perturb: bool = True,
    tm: TwinModel | None = None,
    replay=None,
    frames: bool = True,
) -> MissionRun:
    """Fly one mission in the twin and classify its outcome (module docstring).

    Args:
        sc: the Scenario (approach, twin, flip, control, drone, tether, branch).
        controller: a flip controller, ``obs (1, 5) -> action (1, 1)`` (``flip`` evaluates
            the same callables), e.g. ``BaselineController.from_scenario(sc)``.
        swing: ``"inplane"`` (the paper's) or ``"figure8"`` (§V-E).
        seed: draws the perturbation and the flip's observation noise.
        perturb: False flies the nominal plan without gust or noise (the flip's position
            noise stays, as in ``perch_run``).
        tm: a model built by ``build_model(sc)`` to reuse (the rope is laid at the start).
        replay: a ``FlightPlan`` to fly row by row as written (:func:`plan_replay`) instead
            of the approach plan: no re-planned way round, the flip rows open loop
            (``controller`` unused), no perturbation.
        frames: keep the animation's frames (``FRAME_RATE_HZ``).
    """
    t_wall = time.perf_counter()
    command = controller
    if replay is not None:
        mt, command = plan_replay(sc, replay)
        pert = Perturbation()
    else:
        pert = draw_perturbation(sc, seed, _nominal_plan(sc, swing)) if perturb else Perturbation()
        mt = _perturbed_track(sc, swing, pert)
    f = _flight(sc, mt, pert, seed, FRAME_RATE_HZ if frames else 0.0, tm)
    sim, rec, tm = f.sim, f.rec, f.sim.tm
    tally = _Tally()
    outcome = _fly(f, mt, command, replay is not None, tally)
    return MissionRun(
        outcome=Outcome(outcome),
        swing=swing,
        seed=seed,
        contact_time_s=tally.contact_time_s,
        wraps=tally.wraps,
        wound_turns=tally.wound_turns,
        wrap_time_s=tally.wrap_time_s,
        drone_side_m=tally.drone_side_m,
        strikes=tally.strikes,
        disarm_time_s=tally.disarm_time_s,
        flip_energy_j=tally.flip_energy_j,
        max_penetration_m=f.max_penetration_m,
        sim_s=sim.time_s,
        wall_s=time.perf_counter() - t_wall,
        series=rec.series(tm.model.nq, len(tm.segment_bodies) + 1),
        start=tally.start,
        flip_disarm_s=tally.flip_disarm_s,
    )


def replay_plan(sc: Scenario, fp, *, tm: TwinModel | None = None) -> MissionRun:
    """Fly a flight plan (``tetherperch.mission.plan_flight``) in the twin row by row as
    written (:func:`plan_replay`): what the drone does when its stack is sent the plan, on
    the nominal scenario (no perturbation). The outcome is classified as a mission's.

    Raises:
        ValueError: not a plan for this Scenario's rates (:func:`plan_replay`).
    """
    return mission_run(sc, None, swing=fp.summary.swing, perturb=False, tm=tm, replay=fp)


def mission_row(r: MissionRun) -> dict:
    """The run's scalars, one row of ``missions.csv`` (and ``plan --twin``'s ``twin``)."""
    return {
        "seed": r.seed,
        "swing": r.swing,
        "outcome": str(r.outcome),
        "wraps": r.wraps,
        "wound_turns": r.wound_turns,
        "wrap_time_s": r.wrap_time_s,
        "strikes": r.strikes,
        "contact_time_s": r.contact_time_s,
        "drone_side_m": r.drone_side_m,
        "disarm_time_s": r.disarm_time_s,
        "flip_disarm_s": r.flip_disarm_s,
        "flip_energy_j": r.flip_energy_j,
        "max_penetration_m": r.max_penetration_m,
        "sim_s": r.sim_s,
        "wall_s": r.wall_s,
        **_start_columns(r.start),
    }


#: The flip start's columns of a mission row (nan where the run ended before it).
START_COLUMNS = (
    "start_y_m",
    "start_z_m",
    "start_vy_mps",
    "start_vz_mps",
    "start_roll_rad",
    "start_leave_angle_rad",
    "start_winding",
    "start_slack_m",
)


#: Row and summary fields that are NaN by meaning when the mission ended before what they
#: measure (no contact, not one turn, no flip start, no disarm): "never", not a failure.
UNDEFINED_UNLESS_REACHED = (
    "contact_time_s",
    "wrap_time_s",
    "mean_wrap_time_s",
    "drone_side_m",
    "disarm_time_s",
    "flip_disarm_s",
    *START_COLUMNS,
)


def require_stable(rows: list[dict], sc: Scenario, what: str) -> None:
    """Refuse a batch in which MuJoCo diverged: an ``unstable`` run is a numerical failure
    of the twin, not an outcome of the drone, and its NaN state is no result to print.

    Raises:
        UserError: one line naming the runs, their seeds and the Scenario's changed values.
    """
    bad = [r["seed"] for r in rows if r["outcome"] == str(Outcome.UNSTABLE)]
    if bad:
        from tetherperch.errors import UserError
        from tetherperch.guards import scenario_changes

        seeds = ", ".join(map(str, bad[:5])) + (", ..." if len(bad) > 5 else "")
        raise UserError(
            f"{what}: the twin diverged (MuJoCo's bad-acceleration warning) in {len(bad)} of "
            f"{len(rows)} runs (seeds {seeds}) with {scenario_changes(sc)}: a numerical "
            "failure, not an outcome; expected a Scenario the twin integrates (a smaller "
            "twin.timestep_s, or values nearer the preset's)"
        )


def _start_columns(s: FlipStart | None) -> dict[str, float]:
    if s is None:
        return dict.fromkeys(START_COLUMNS, math.nan)
    values = (*s.pos_m, *s.vel_mps, s.roll_rad, s.leave_angle_rad, float(s.winding), s.slack_m)
    return dict(zip(START_COLUMNS, values, strict=True))


def mission_seed(
    sc: Scenario, controller: str, swing: str, perturb: bool, keep: bool, seed: int
) -> tuple[dict, MissionRun | None]:
    """One mission of a batch (run in a worker by :func:`~tetherperch.twin.batch.map_seeds`):
    its row, and the whole run (with its frames) when ``keep``. ``controller`` by name, as
    :func:`~tetherperch.flip.controllers.make_controller` takes it."""
    from tetherperch.flip.controllers import make_controller

    r = mission_run(
        sc, make_controller(controller, sc), swing=swing, seed=seed, perturb=perturb, frames=keep
    )
    return mission_row(r), (r if keep else None)


def mission_batch(
    sc: Scenario,
    seeds,
    *,
    controller: str = "baseline",
    swing: str = "inplane",
    jobs: int = 1,
    perturb: bool = True,
    progress=None,
    keep_first: bool = False,
) -> tuple[list[dict], MissionRun | None]:
    """One mission per seed in ``jobs`` processes (:func:`~tetherperch.twin.batch.map_seeds`);
    rows in seed order, and the whole first run when ``keep_first`` (for its figures).
    ``progress(done, total)`` is called as runs finish."""
    seeds = [int(s) for s in seeds]
    plan_approach(sc, swing)  # fail on a bad design before any process starts
    first = seeds[0] if keep_first and seeds else None
    results = map_seeds(
        mission_seed,
        seeds,
        args=(sc, controller, swing, perturb),
        keep=first,
        jobs=jobs,
        progress=progress,
    )
    rows = [r[0] for r in results]
    return rows, (results[0][1] if first is not None else None)


def summarize_missions(rows: list[dict]) -> dict:
    """``success_rate``, ``runs``, ``outcomes`` (outcome -> count), ``mean_wraps``,
    ``mean_wound_turns``, ``mean_wrap_time_s`` (over runs with a full turn),
    ``max_penetration_m`` (deepest capsule centre inside the branch over all runs),
    ``real_time_factor`` (total simulated over total wall time; one core per run)."""
    n = len(rows)
    counts = {k: sum(r["outcome"] == k for r in rows) for k in MISSION_OUTCOMES}
    wall = sum(r["wall_s"] for r in rows)
    pen = [r["max_penetration_m"] for r in rows if "max_penetration_m" in r]
    return {
        "success_rate": counts["perched"] / n if n else math.nan,
        "runs": n,
        "outcomes": counts,
        "mean_wraps": float(np.mean([r["wraps"] for r in rows])) if n else math.nan,
        "mean_wound_turns": float(np.mean([r["wound_turns"] for r in rows])) if n else math.nan,
        "mean_wrap_time_s": mean_of_reached(r["wrap_time_s"] for r in rows),
        "max_penetration_m": float(max(pen)) if pen else math.nan,
        "real_time_factor": sum(r["sim_s"] for r in rows) / wall if wall > 0 else math.nan,
    }


def monte_carlo(
    sc: Scenario,
    runs: int,
    *,
    seed: int = 0,
    controller: str = "baseline",
    jobs: int = 1,
    swing: str = "inplane",
) -> dict:
    """``runs`` perturbed missions (seeds ``seed`` .. ``seed + runs - 1``), summarised flat
    for a results table: ``success_rate``, ``runs``, ``outcome_<name>`` per outcome,
    ``mean_wraps``, ``mean_wrap_time_s``, ``real_time_factor``.

    ``controller``: ``"baseline"``, ``"policy"`` (the shipped one) or ``"policy:PATH"``.

    Raises:
        UserError: a run diverged (:func:`require_stable`).
    """
    rows, _ = mission_batch(
        sc, range(seed, seed + runs), controller=controller, swing=swing, jobs=jobs
    )
    require_stable(rows, sc, "twin")  # a sweep records it as the trial's error
    s = summarize_missions(rows)
    flat = {k: v for k, v in s.items() if k != "outcomes"}
    flat.update({f"outcome_{k}": v for k, v in s["outcomes"].items()})
    return flat
