"""The whole perching mission in the twin (paper §IV-V): approach, wrap, flip, disarm, hang.

One run flies the approach of :func:`tetherperch.approach.plan_approach` (hold, descend,
the wind-up and throw, hover while the weight wraps, round the branch to the flip start)
with the SE(3) position loop (twin/control.py), then hands the drone to the flip
controller under test, the baseline or the SAC policy, exactly as ``twin/perch.py`` does
(their roll set-points fed to the attitude loop; the flip MDP's own disarm test; thrust to
zero; ``twin.hang_s`` hanging).

What the wrap phase measures (docs/twin.md):

- ``wraps``: turns of the weight round the branch axis from the first contact of the
  tether with the branch to the end of the wrap hover (its unwrapped polar angle / 2 pi);
- ``wound_turns``: rope lying on the branch at the end of the wrap hover, the polar angle
  spanned by the run of capsules within a rope radius of its surface / 2 pi;
- strikes: the weight touching the rope, or the rope's drone side touching its weight
  side (the paper's in-plane failure, §V-C: "a collision of the tether with itself").

Outcomes (``MISSION_OUTCOMES``): ``perched``; ``no_wrap`` (fewer turns wound than the
capstan needs to hold the drone, ``design_summary().wraps_to_hold``, and no strike);
``self_strike`` (as no_wrap, after a strike); ``slip``, ``branch_strike``,
``propeller_strike``, ``no_disarm`` as in the perch phases (and a rotor or the hub
touching the branch, or a rotor the rope, during the approach); ``unstable`` (MuJoCo's
bad-acceleration warning: a numerical failure, never a perch).

Each run of :func:`monte_carlo` is perturbed by its seed (ranges in ``[twin]``): the start
position, the wind-up's timing and acceleration (so the contact speed), a wind gust (a
horizontal force pulse on the drone), and motion-capture noise on the position the
approach loop feeds back.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from dataclasses import dataclass, replace

import numpy as np

from tetherperch.approach import ApproachPlan, plan_approach
from tetherperch.approach.windup import plan_windup, scaled_windup
from tetherperch.config import Scenario
from tetherperch.physics.design import design_summary
from tetherperch.twin.control import Setpoint, control_params, position_control
from tetherperch.twin.model import TwinModel, build_model
from tetherperch.twin.perch import (
    ON_BRANCH_M,
    FlipSchedule,
    drone_state,
    flip_and_hang,
    pitch_rad,
    roll_rad,
    spare_wrap_m,
)
from tetherperch.twin.studies import penetration_m

__all__ = [
    "MISSION_OUTCOMES",
    "MissionRun",
    "drone_side_m",
    "mission_batch",
    "mission_row",
    "mission_run",
    "monte_carlo",
    "replay_plan",
    "summarize_missions",
]

MISSION_OUTCOMES = (
    "perched",
    "no_wrap",
    "self_strike",
    "slip",
    "branch_strike",
    "propeller_strike",
    "no_disarm",
    "unstable",
)

#: Phase index of each recorded row (``MissionRun.phase``).
PHASES = ("approach", "wrap", "to-flip", "flip", "hang")

#: Capsules this close to the branch surface count as its wrapped part when telling the
#: tether's drone side from its weight side in the strike test (the wound run and the rope
#: just lifting off it).
_NEAR_BRANCH_M = 0.05

#: Frames per second kept for the animation.
FRAME_RATE_HZ = 12.5


@dataclass(frozen=True)
class MissionRun:
    """One mission in the twin; series at ``flip.control_rate_hz`` (batch = time first)."""

    outcome: str  # one of MISSION_OUTCOMES
    swing: str  # "inplane" or "figure8"
    seed: int
    contact_time_s: float  # first tether-branch contact, mission time; nan: none
    wraps: float  # turns of the weight round the branch, contact to end of the wrap hover
    wound_turns: float  # rope lying on the branch at the end of the wrap hover
    wrap_time_s: float  # contact to the weight's last full turn; nan: not one turn
    drone_side_m: float  # rope from the tether point to the branch at the flip start
    strikes: int  # control steps with the weight on the rope or the two sides touching
    disarm_time_s: float  # mission time of the disarm; nan: never
    flip_energy_j: float  # electrical energy of the flip until the disarm
    max_penetration_m: float  # deepest capsule centre inside the branch
    sim_s: float  # simulated time
    wall_s: float  # wall time of the run
    t_s: np.ndarray  # (T,) mission time
    phase: np.ndarray  # (T,) index into PHASES
    pos_m: np.ndarray  # (T, 3) drone CoM
    setpoint_m: np.ndarray  # (T, 3) the approach's position set-point (nan in the flip)
    roll_rad: np.ndarray  # (T,)
    pitch_rad: np.ndarray  # (T,)
    thrust_n: np.ndarray  # (T,) collective
    weight_pos_m: np.ndarray  # (T, 3)
    frame_t_s: np.ndarray  # (F,) times of the recorded frames (FRAME_RATE_HZ)
    frame_qpos: np.ndarray  # (F, nq) MuJoCo positions, for the animation
    rope_yz_m: np.ndarray  # (F, N + 2, 3) drone tether point, capsule joints, weight

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.nan


@dataclass(frozen=True)
class _Perturbation:
    start_m: np.ndarray  # (3,) offset of the start position
    time_scale: float  # the wind-up's durations times this
    accel_scale: float  # its accelerations times this
    gust_n: np.ndarray  # (3,) horizontal force
    gust_start_s: float
    noise_m: float  # std of the fed-back position


def _perturbation(
    sc: Scenario, seed: int, perturb: bool, plan: ApproachPlan | None
) -> _Perturbation:
    tw = sc.twin
    if not perturb or plan is None:
        return _Perturbation(np.zeros(3), 1.0, 1.0, np.zeros(3), math.inf, 0.0)
    rng = np.random.default_rng([seed, 0x6D15])  # its own stream: the flip draws its own
    u = rng.uniform(-1.0, 1.0, size=6)
    wu_start = plan.segments[2].t0_s
    direction = rng.uniform(0.0, 2.0 * math.pi)
    return _Perturbation(
        start_m=tw.perturb_start_m * np.array([u[0], u[1], 0.0]),
        time_scale=1.0 + tw.perturb_timing_spread * u[2],
        accel_scale=1.0 + tw.perturb_speed_spread * u[3],
        gust_n=abs(u[4])
        * tw.perturb_gust_n
        * np.array([math.cos(direction), math.sin(direction), 0.0]),
        # somewhere in the descent or the wind-up
        gust_start_s=float(rng.uniform(sc.approach.hold_s, wu_start + plan.windup.duration_s)),
        noise_m=tw.perturb_position_noise_m,
    )


def _perturbed_plan(sc: Scenario, swing: str, p: _Perturbation) -> ApproachPlan:
    """The plan the drone is sent, under its perturbation: a start offset, a faster or slower
    and harder or softer wind-up (the same shape: its contact speed changes)."""
    if p.time_scale == 1.0 and p.accel_scale == 1.0 and not p.start_m.any():
        return plan_approach(sc, swing)
    wu = scaled_windup(plan_windup(sc), p.time_scale, p.accel_scale)
    return plan_approach(sc, swing, windup=wu, start_offset_m=tuple(p.start_m))


def _flip_leg(sc: Scenario, at_m: np.ndarray, planned_m: np.ndarray, t0_s: float) -> list:
    """The way round the branch to the flip start, planned from where the drone is when the
    wrap hover ends: its distance from the branch axis is then the taut length of its side of
    the tether, which the fixed plan cannot know (the whip of the wrap pulls the drone down by
    a varying amount, winding more of its side on). The flip start keeps that distance, level
    with the branch's bottom (§III-B's start, at the rope the drone has), so the flip starts
    on a taut tether as in the flip MDP; a flight computer can apply the same rule from the
    motion capture. Then it holds ``approach.hold_s``."""
    from tetherperch.approach.trajectory import Quintic, round_the_branch

    off = np.array([0.0, 0.0, sc.drone.attach_offset_m])
    rc = sc.branch.radius_m + sc.tether.radius_m
    side = float(np.linalg.norm((at_m - off)[1:]))
    # the tether point beside the branch, level with its bottom: the side plus the quarter
    # turn that unwinds as the leaving point moves from the near side to the bottom
    reach = math.sqrt(max((side + 0.5 * math.pi * rc) ** 2 - rc**2, 0.0))
    flip = np.array([planned_m[0], -reach, -rc]) + off
    arc = round_the_branch(t0_s, sc.approach.to_flip_s, at_m, flip)
    end = arc[-1].t0_s + arc[-1].duration_s
    hold = np.zeros((6, 3))
    hold[0] = flip  # at rest there
    return [*arc, Quintic(end, sc.approach.hold_s, hold, "hold")]


@dataclass(frozen=True)
class _Track:
    """What the approach loop is sent: set-points held from each row's time on (rows at
    ``control.rate_hz``), the end of the wrap hover and the flip start [s]."""

    pos_m: np.ndarray  # (T, 3)
    vel_mps: np.ndarray
    acc_mps2: np.ndarray
    t_wrap_end_s: float
    t_flip_s: float


def _track_of_approach(plan: ApproachPlan) -> _Track:
    names = [s.name for s in plan.segments]
    wrap = plan.segments[names.index("wrap")]
    last = plan.segments[-1]
    return _Track(
        plan.pos_m,
        plan.vel_mps,
        plan.acc_mps2,
        wrap.t0_s + wrap.duration_s,
        last.t0_s + last.duration_s,
    )


def plan_replay(sc: Scenario, fp) -> tuple[_Track, FlipSchedule]:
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
    track = _Track(
        fp.pos_m[app],
        fp.vel_mps[app],
        fp.acc_mps2[app],
        float(t[wrap[-1]] + dt_app),
        float(t[flip[0]]),
    )
    schedule = FlipSchedule(
        roll_setpoint_rad=fp.euler_rad[flip, 0].copy(),
        thrust_n=fp.thrust[flip] * sc.drone.max_thrust_n,
        disarms=bool(np.any(phase[flip[-1] + 1 :] == "disarm")),
    )
    return track, schedule


def _eval_leg(leg: list, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    starts = [s.t0_s for s in leg]
    seg = leg[max(0, min(len(leg) - 1, int(np.searchsorted(starts, t, side="right")) - 1))]
    tt = np.array([t])
    return seg.eval(tt, 0)[0], seg.eval(tt, 1)[0], seg.eval(tt, 2)[0]


def _polar_turns(yz: np.ndarray) -> float:
    """Unwrapped polar angle travelled along the points (K, 2) round the axis / 2 pi."""
    if len(yz) < 2:
        return 0.0
    a = np.unwrap(np.arctan2(yz[:, 1], yz[:, 0]))
    return float(abs(a[-1] - a[0]) / (2.0 * math.pi))


def _rope_points(tm: TwinModel, data) -> np.ndarray:
    """The tether point, the capsules' joints and the weight's centre (N + 2, 3)."""
    tether_pt = data.xpos[tm.segment_bodies[0]]
    return np.vstack([tether_pt, data.xpos[tm.segment_bodies[1:]], data.xpos[tm.weight_body]])


def wound_turns(sc: Scenario, tm: TwinModel, data) -> float:
    """Turns of rope lying on the branch: the longest run of capsules whose middles lie
    within ``ON_BRANCH_M`` of the surface, its polar angle / 2 pi (chord ends included)."""
    seg = data.xpos[tm.segment_bodies]  # body frames sit at each capsule's top end
    ends = np.vstack([seg, data.xpos[tm.weight_body][None]])[:, 1:]
    mids = 0.5 * (ends[:-1] + ends[1:])
    rc = sc.branch.radius_m + sc.tether.radius_m
    on = np.linalg.norm(mids, axis=1) <= rc + ON_BRANCH_M
    best, run = (0, 0), None
    for i, flag in enumerate([*on.tolist(), False]):
        if flag and run is None:
            run = i
        elif not flag and run is not None:
            if i - run > best[1] - best[0]:
                best = (run, i)
            run = None
    if best[1] == best[0]:
        return 0.0
    return _polar_turns(ends[best[0] : best[1] + 1])


def drone_side_m(sc: Scenario, tm: TwinModel, data) -> float:
    """Rope from the tether point to the first capsule lying on the branch [m] (the whole
    tether when none does)."""
    seg = data.xpos[tm.segment_bodies]
    ends = np.vstack([seg, data.xpos[tm.weight_body][None]])[:, 1:]
    mids = 0.5 * (ends[:-1] + ends[1:])
    rc = sc.branch.radius_m + sc.tether.radius_m
    on = np.flatnonzero(np.linalg.norm(mids, axis=1) <= rc + ON_BRANCH_M)
    n = len(tm.segment_bodies)
    return tm.segment_length_m * (int(on[0]) + 0.5 if on.size else n)


def _drone_side_touching(tm: TwinModel, data, first_on: int, last_on: int) -> bool:
    """The weight on the rope, or a capsule of the drone side on one of the weight side."""
    segs = {int(g): i for i, g in enumerate(tm.segment_geoms)}
    n = len(segs)
    for k in range(data.ncon):
        c = data.contact[k]
        if c.dist >= 0.0:
            continue
        g1, g2 = int(c.geom1), int(c.geom2)
        i1, i2 = segs.get(g1), segs.get(g2)
        if (g1 == tm.weight_geom and i2 is not None and i2 < n - 2) or (
            g2 == tm.weight_geom and i1 is not None and i1 < n - 2
        ):
            return True
        if i1 is not None and i2 is not None:
            lo, hi = min(i1, i2), max(i1, i2)
            if lo < first_on and hi > last_on:
                return True
    return False


def mission_run(
    sc: Scenario,
    controller,
    *,
    swing: str = "inplane",
    seed: int = 0,
    perturb: bool = True,
    tm: TwinModel | None = None,
    until_wrap: bool = False,
    replay=None,
) -> MissionRun:
    """Fly one mission in the twin and classify its outcome (module docstring).

    Args:
        sc: the Scenario (approach, twin, flip, control, drone, tether, branch).
        controller: a flip controller, ``obs (1, 5) -> action (1, 1)`` (``flip`` evaluates
            the same callables), e.g. ``BaselineController.from_scenario(sc)``.
        swing: ``"inplane"`` (the paper's) or ``"figure8"`` (§V-E).
        seed: draws the perturbation and the flip's observation noise.
        perturb: False flies the nominal plan without gust or noise (the flip's position
            noise and start scatter stay, as in ``perch_run``).
        tm: a model built by ``build_model(sc, drone_pos_m=...)`` to reuse (any start).
        until_wrap: stop at the end of the wrap hover (outcome "" when it wrapped): the
            approach and wrap alone, for tuning the swing.
        replay: a ``FlightPlan`` to fly row by row as written (:func:`plan_replay`) instead
            of the approach plan: no re-planned way round, the flip rows open loop
            (``controller`` unused), no perturbation.

    Returns:
        The :class:`MissionRun`.
    """
    import mujoco

    t_wall = time.perf_counter()
    schedule = None
    if replay is not None:
        track, schedule = plan_replay(sc, replay)
        pert = _perturbation(sc, seed, False, None)
    else:
        nominal = plan_approach(sc, swing)
        pert = _perturbation(sc, seed, perturb, nominal)
        track = _track_of_approach(_perturbed_plan(sc, swing, pert))
    rng = np.random.default_rng(seed)
    tm = tm or build_model(sc, drone_pos_m=tuple(track.pos_m[0]))
    m = tm.model
    data = mujoco.MjData(m)
    q = tm.free_qpos
    data.qpos[q : q + 3] = track.pos_m[0]
    data.qpos[q + 3 : q + 7] = [1.0, 0.0, 0.0, 0.0]
    data.qpos[tm.rope_qpos[0] : tm.rope_qpos[0] + 4] = [1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(m, data)

    g = sc.world.gravity_mps2
    params = control_params(sc, carried_mass_kg=0.0)
    # the hanging kit's weight, fed forward before contact (the loop has no integrator)
    kit_ff = np.array([0.0, 0.0, sc.tether.kit_mass_kg * g / sc.drone.mass_kg])
    dt = m.opt.timestep
    inner = max(1, round(1.0 / (sc.control.rate_hz * dt)))
    outer = max(1, round(1.0 / (sc.flip.control_rate_hz * dt)))
    rotors = set(tm.rotor_geoms.tolist())
    rope = set(tm.segment_geoms.tolist()) | {tm.weight_geom}
    branch_geom = tm.branch_geom
    bad = mujoco.mjtWarning.mjWARN_BADQACC
    t_wrap_end, t_end = track.t_wrap_end_s, track.t_flip_s
    t_stop = t_wrap_end + 2 * dt if until_wrap else t_end
    gust_end = pert.gust_start_s + sc.twin.perturb_gust_s

    rows: list[tuple] = []
    frames: list[tuple] = []
    outcome = ""
    contact_t, strikes, worst = math.nan, 0, -math.inf
    polar: list[tuple[float, float]] = []  # (t, weight's polar angle) from contact on
    wound, first_on, last_on = 0.0, -1, -1
    seg_ids = tm.segment_bodies
    rc = sc.branch.radius_m + sc.tether.radius_m
    n_steps = round(t_stop / dt)
    u = np.zeros(m.nu)
    leg = None  # the way round to the flip start, planned when the wrap hover ends
    setpoint_now = track.pos_m[0]
    for i in range(n_steps):
        t = i * dt
        if i % inner == 0:
            st = drone_state(tm, data)
            if pert.noise_m > 0.0:
                st = replace(st, pos_m=st.pos_m + pert.noise_m * rng.standard_normal(3))
            if t >= t_wrap_end and leg is None and replay is None:
                leg = _flip_leg(sc, st.pos_m, track.pos_m[-1], t)
            if leg is not None:
                p, v, a = _eval_leg(leg, t)
            else:
                k = min(int(t * sc.control.rate_hz), len(track.pos_m) - 1)
                p, v, a = track.pos_m[k], track.vel_mps[k], track.acc_mps2[k]
            setpoint_now = p
            # the kit hangs from the drone until the tether touches the branch; then the
            # branch carries the weight and the loop's feedback takes the tether's pull
            sp = Setpoint(p, v, a + (kit_ff if math.isnan(contact_t) else 0.0))
            u = position_control(params, st, sp)[0]
        data.ctrl[:] = u
        if pert.gust_start_s <= t < gust_end:
            data.xfrc_applied[tm.drone_body, :3] = pert.gust_n
        else:
            data.xfrc_applied[tm.drone_body, :3] = 0.0
        mujoco.mj_step(m, data)
        if data.warning[bad].number:
            outcome = "unstable"
            break
        if i % outer:
            continue
        # --- once per control step of the flip rate: record and watch
        w = data.xpos[tm.weight_body]
        touching = False
        for c in range(data.ncon):
            con = data.contact[c]
            g1, g2 = int(con.geom1), int(con.geom2)
            if con.dist >= 0.0:
                continue
            other = g2 if g1 == branch_geom else g1 if g2 == branch_geom else None
            if other is not None and other in rope:
                touching = True
            if other is not None and (other in rotors or other == tm.hub_geom):
                outcome = "branch_strike"
            if (g1 in rotors and g2 in rope) or (g2 in rotors and g1 in rope):
                outcome = "propeller_strike"
        if outcome:
            break
        if touching and math.isnan(contact_t):
            contact_t = t
        if not math.isnan(contact_t) and t <= t_wrap_end:
            polar.append((t, math.atan2(w[2], w[1])))
            mids = data.xpos[seg_ids][:, 1:]
            on = np.flatnonzero(np.linalg.norm(mids, axis=1) <= rc + _NEAR_BRANCH_M)
            if on.size:
                first_on, last_on = int(on[0]), int(on[-1])
                if _drone_side_touching(tm, data, first_on, last_on):
                    strikes += 1
        if t <= t_wrap_end < t + outer * dt:
            wound = wound_turns(sc, tm, data)
            worst = max(worst, penetration_m(tm, data, sc))
        if t >= len(frames) / FRAME_RATE_HZ:
            frames.append((t, data.qpos.copy(), _rope_points(tm, data)))
        st = drone_state(tm, data)
        ph = 0 if math.isnan(contact_t) else (1 if t <= t_wrap_end else 2)
        rows.append(
            (
                t,
                ph,
                st.pos_m,
                setpoint_now.copy(),
                roll_rad(st.rot),
                pitch_rad(st.rot),
                float(np.sum(data.ctrl)),
                w.copy(),
            )
        )

    wraps, wrap_time = 0.0, math.nan
    if len(polar) > 1:
        tp, ap_ = np.array(polar).T
        turned = np.abs(np.unwrap(ap_) - ap_[0]) / (2.0 * math.pi)
        wraps = float(turned[-1])
        whole = np.flatnonzero(turned >= math.floor(turned.max()))
        if turned.max() >= 1.0 and whole.size:
            wrap_time = float(tp[whole[0]] - contact_t)
    des = design_summary(sc)
    need = float(des.wraps_to_hold) if math.isfinite(des.wraps_to_hold) else 1.0
    disarm_abs, energy = math.nan, 0.0
    if not outcome and (math.isnan(contact_t) or wound < need):
        outcome = "self_strike" if strikes else "no_wrap"
    free = math.nan
    if not outcome and not until_wrap:
        # The rope on the drone's side is measured, not known: the flip's disarm test asks
        # for the drone hanging under the branch (perch.flip_and_hang, target None).
        free = drone_side_m(sc, tm, data)
        frows: list[tuple] = []
        outcome, disarm_t, energy, worst = flip_and_hang(
            sc,
            tm,
            data,
            controller,
            rng,
            target=None,
            rows=frows,
            worst=worst,
            t0_s=t_end,
            frames=frames,
            frame_rate_hz=FRAME_RATE_HZ,
            rope_points=_rope_points,
            slide_limit_m=spare_wrap_m(sc, wound),
            schedule=schedule,
        )
        disarm_abs = t_end + disarm_t
        for tt, pos, roll, _sp, thr, wpos, pitch in frows:
            ph = 3 if math.isnan(disarm_abs) or tt < disarm_abs else 4
            rows.append((tt, ph, pos, np.full(3, np.nan), roll, pitch, thr, wpos))
    cols = list(zip(*rows, strict=True)) if rows else [[] for _ in range(8)]
    sim_s = float(data.time)
    return MissionRun(
        outcome=outcome,
        swing=swing,
        seed=seed,
        contact_time_s=contact_t,
        wraps=wraps,
        wound_turns=wound,
        wrap_time_s=wrap_time,
        drone_side_m=free,
        strikes=strikes,
        disarm_time_s=disarm_abs,
        flip_energy_j=energy,
        max_penetration_m=worst,
        sim_s=sim_s,
        wall_s=time.perf_counter() - t_wall,
        t_s=np.asarray(cols[0], dtype=float),
        phase=np.asarray(cols[1], dtype=int),
        pos_m=np.asarray(cols[2], dtype=float).reshape(-1, 3),
        setpoint_m=np.asarray(cols[3], dtype=float).reshape(-1, 3),
        roll_rad=np.unwrap(np.asarray(cols[4], dtype=float)),
        pitch_rad=np.asarray(cols[5], dtype=float),
        thrust_n=np.asarray(cols[6], dtype=float),
        weight_pos_m=np.asarray(cols[7], dtype=float).reshape(-1, 3),
        frame_t_s=np.array([f[0] for f in frames]),
        frame_qpos=np.array([f[1] for f in frames]).reshape(len(frames), m.nq),
        rope_yz_m=np.array([f[2] for f in frames]).reshape(len(frames), -1, 3),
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
        "outcome": r.outcome,
        "wraps": r.wraps,
        "wound_turns": r.wound_turns,
        "wrap_time_s": r.wrap_time_s,
        "strikes": r.strikes,
        "contact_time_s": r.contact_time_s,
        "drone_side_m": r.drone_side_m,
        "disarm_time_s": r.disarm_time_s,
        "flip_energy_j": r.flip_energy_j,
        "max_penetration_m": r.max_penetration_m,
        "sim_s": r.sim_s,
        "wall_s": r.wall_s,
    }


def _one(args: tuple[Scenario, str, str, int, bool, bool]) -> tuple[dict, MissionRun | None]:
    from tetherperch.flip.evaluate import make_controller

    sc, controller, swing, seed, perturb, keep = args
    r = mission_run(sc, make_controller(controller, sc), swing=swing, seed=seed, perturb=perturb)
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
    """One mission per seed, in ``jobs`` processes (forkserver: MuJoCo and torch do not
    survive a plain fork well); rows in seed order, and the whole first run when
    ``keep_first`` (for its figures). ``progress(done, total)`` is called as runs finish."""
    seeds = [int(s) for s in seeds]
    plan_approach(sc, swing)  # fail on a bad design before any process starts
    args = [(sc, controller, swing, s, perturb, keep_first and i == 0) for i, s in enumerate(seeds)]
    out: dict[int, dict] = {}
    first: MissionRun | None = None

    def take(res: tuple[dict, MissionRun | None]) -> None:
        nonlocal first
        out[res[0]["seed"]] = res[0]
        first = res[1] if res[1] is not None else first
        if progress:
            progress(len(out), len(seeds))

    if jobs <= 1 or len(seeds) <= 1:
        for a in args:
            take(_one(a))
    else:
        ctx = mp.get_context("forkserver")
        with ctx.Pool(min(jobs, len(seeds))) as pool:
            for res in pool.imap_unordered(_one, args):
                take(res)
    return [out[s] for s in seeds], first


def summarize_missions(rows: list[dict]) -> dict:
    """``success_rate``, ``runs``, ``outcomes`` (outcome -> count), ``mean_wraps``,
    ``mean_wound_turns``, ``mean_wrap_time_s`` (over runs with a full turn),
    ``real_time_factor`` (total simulated over total wall time; one core per run)."""
    n = len(rows)
    counts = {k: sum(r["outcome"] == k for r in rows) for k in MISSION_OUTCOMES}
    wt = [r["wrap_time_s"] for r in rows if math.isfinite(r["wrap_time_s"])]
    wall = sum(r["wall_s"] for r in rows)
    return {
        "success_rate": counts["perched"] / n if n else math.nan,
        "runs": n,
        "outcomes": counts,
        "mean_wraps": float(np.mean([r["wraps"] for r in rows])) if n else math.nan,
        "mean_wound_turns": float(np.mean([r["wound_turns"] for r in rows])) if n else math.nan,
        "mean_wrap_time_s": float(np.mean(wt)) if wt else math.nan,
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
    """
    rows, _ = mission_batch(
        sc, range(seed, seed + runs), controller=controller, swing=swing, jobs=jobs
    )
    s = summarize_missions(rows)
    flat = {k: v for k, v in s.items() if k != "outcomes"}
    flat.update({f"outcome_{k}": v for k, v in s["outcomes"].items()})
    return flat
