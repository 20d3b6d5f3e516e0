"""The mission's last phases in the twin: flip start -> flip -> disarm -> hang (§III-B, §V-D).

The tether starts wrapped on the branch as the wrap phase leaves it (§III-A): from the tether
point it runs level to the bottom of the branch, winds counter-clockwise seen from +x (the
weight's sense of rotation when it swung under and over the branch) on a helix whose turns
lie side by side along x, and leaves the branch's -y side with the weight hanging below. The
drone holds its position at the flip start (-L_free, 0) (DESIGN.md) for a moment, then the
controller under test (the constant-roll-rate baseline or the SAC policy, the same callables
``flip`` evaluates) sends roll set-point steps at ``flip.control_rate_hz``; the twin's
attitude loop (twin/control.py) tracks them at the flip's fixed collective thrust
(``flip.thrust_fraction``). When the drone meets the flip MDP's own disarm test (near the
hanging rest point, roll near pi, slow), thrust goes to zero and it hangs for
``twin.hang_s``: the perch holds if the rope does not slip.

Outcomes: ``perched``; ``propeller_strike`` (a rotor disc touches the tether or weight while
armed); ``branch_strike`` (hub or rotor disc touches the branch while armed); ``slip`` (the
wound rope slides round the branch by more than ``twin.slip_tolerance_m``, measured at the
capsule in the middle of the wound run, during the flip or over the hang's second half);
``no_disarm`` (the disarm test is not met before ``flip.t_max_s``); ``unstable`` (MuJoCo's
integrator reported a bad acceleration: a numerical failure, never counted as a perch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario
from tetherperch.twin.control import (
    DroneState,
    Setpoint,
    attitude_control,
    control_params,
    position_control,
    roll_attitude,
)
from tetherperch.twin.model import TwinModel, build_model
from tetherperch.twin.studies import penetration_m

__all__ = [
    "PERCH_OUTCOMES",
    "FlipSchedule",
    "PerchRun",
    "drone_state",
    "flip_and_hang",
    "perch_batch",
    "perch_run",
    "pitch_rad",
    "roll_rad",
    "spare_wrap_m",
    "summarize",
    "wrapped_rope_nodes",
]

PERCH_OUTCOMES = (
    "perched",
    "propeller_strike",
    "branch_strike",
    "slip",
    "no_disarm",
    "unstable",
)

#: A capsule whose middle lies this close to the branch surface is on the branch (the wound
#: run the slip test watches; ``twin.mission.wound_turns``).
ON_BRANCH_M = 0.004

#: Rope centre line this far outside the branch's surface when the wrapped start is built.
_CLEARANCE_M = 0.001


def wrapped_rope_nodes(sc: Scenario, turns_extra: int | None = None) -> tuple[np.ndarray, float]:
    """Node positions of the chain wrapped on the branch, (N + 1, 3), and the wrap angle.

    Node 0 is the tether point of a drone upright at the flip start; node N the weight's
    centre. The wound part is a helix of radius R = sqrt((r_c + c)^2 + (l / 2)^2) (r_c: branch
    plus rope radius, c a 1 mm clearance, l the segment length), so that each straight
    capsule's middle, the point nearest the axis, lies c outside the branch. The helix turns
    from the bottom of the branch through 3 pi / 2 (to the -y side, where the rope leaves
    straight down) plus ``turns_extra`` full turns (default: as many as leave at least one
    segment, with the weight at its end, hanging). Its pitch keeps neighbouring turns two
    rope diameters apart.

    Returns:
        (nodes (N + 1, 3) [m], wrapped angle phi [rad]).

    Raises:
        ValueError: the tether is too short to wind 3 pi / 2 and hang the weight.
    """
    t, n = sc.tether, sc.twin.segments
    seg = t.length_m / n
    rc = sc.branch.radius_m + t.radius_m + _CLEARANCE_M
    big_r = math.hypot(rc, 0.5 * seg)
    # a chord of length l spans this angle on the helix' circle
    chord_angle = 2.0 * math.asin(0.5 * seg / big_r)
    free = sc.flip.start_distance_fraction * t.length_m
    left = t.length_m - free - seg  # rope for the helix; the last segment hangs the weight
    rope_per_rad = seg / chord_angle
    if turns_extra is None:
        turns_extra = math.floor((left / rope_per_rad - 1.5 * math.pi) / (2.0 * math.pi))
    if turns_extra < 0:
        raise ValueError(
            f"tether.length_m = {t.length_m!r}: too short to wind the start wrap and hang "
            f"the weight (needs {1.5 * math.pi * rope_per_rad + free + seg:.3f} m)"
        )
    phi_total = 1.5 * math.pi + 2.0 * math.pi * turns_extra
    pitch = 4.0 * t.radius_m + 2.0 * _CLEARANCE_M  # x advance per turn
    nodes = [np.array([0.0, -free, -big_r])]
    # level run to the bottom of the helix, in whole segments ending at y = 0
    for _ in range(round(free / seg)):
        nodes.append(nodes[-1] + np.array([0.0, seg, 0.0]))
    nodes[-1] = np.array([0.0, 0.0, -big_r])
    # the helix, node by node (chord angle fixed, x advancing with the pitch)
    psi = -0.5 * math.pi
    while psi + chord_angle <= -0.5 * math.pi + phi_total + 1e-9 and len(nodes) <= n:
        psi += chord_angle
        x = pitch * (psi + 0.5 * math.pi) / (2.0 * math.pi)
        nodes.append(np.array([x, big_r * math.cos(psi), big_r * math.sin(psi)]))
    # the rest hangs straight down from the last node
    while len(nodes) <= n:
        nodes.append(nodes[-1] + np.array([0.0, 0.0, -seg]))
    arr = np.array(nodes)
    # helix chords are a little longer than l when x advances; renormalise every link
    for i in range(1, n + 1):
        d = arr[i] - arr[i - 1]
        arr[i] = arr[i - 1] + d * (seg / np.linalg.norm(d))
    return arr, psi + 0.5 * math.pi


def _axis_angle_quat(axis: np.ndarray, angle: float) -> np.ndarray:
    return np.concatenate([[math.cos(0.5 * angle)], math.sin(0.5 * angle) * axis])


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _set_chain(tm: TwinModel, data, nodes: np.ndarray) -> None:
    """Ball-joint quaternions that lay the chain (capsules along local -z) on ``nodes``."""
    rot = np.eye(3)  # drone upright
    for i in range(len(nodes) - 1):
        want = (nodes[i + 1] - nodes[i]) / np.linalg.norm(nodes[i + 1] - nodes[i])
        have = rot @ np.array([0.0, 0.0, -1.0])
        axis = np.cross(have, want)
        s, c = float(np.linalg.norm(axis)), float(np.clip(have @ want, -1.0, 1.0))
        if s < 1e-12:
            q = np.array([1.0, 0.0, 0.0, 0.0])
        else:
            q = _axis_angle_quat(rot.T @ (axis / s), math.atan2(s, c))
        a = tm.rope_qpos[i]
        data.qpos[a : a + 4] = q
        rot = rot @ _quat_matrix(q)


def roll_rad(rot: np.ndarray) -> float:
    """Roll alpha of DESIGN.md: body z = (-sin a, cos a) in (y, z), in (-pi, pi]."""
    return math.atan2(-rot[1, 2], rot[2, 2])


def pitch_rad(rot: np.ndarray) -> float:
    """Pitch of the body (ZYX Euler): -asin of the body x axis' world z component."""
    return -math.asin(float(np.clip(rot[2, 0], -1.0, 1.0)))


def drone_state(tm: TwinModel, data) -> DroneState:
    """The drone's state from MuJoCo (free joint: world position, body angular velocity)."""
    q, v = tm.free_qpos, tm.free_dof
    return DroneState(
        pos_m=data.qpos[q : q + 3].copy(),
        vel_mps=data.qvel[v : v + 3].copy(),
        rot=_quat_matrix(data.qpos[q + 3 : q + 7]),
        omega_rad_s=data.qvel[v + 3 : v + 6].copy(),
    )


@dataclass(frozen=True)
class PerchRun:
    """One flip-and-hang in the twin; series sampled at ``flip.control_rate_hz``."""

    outcome: str  # one of PERCH_OUTCOMES
    wrap_angle_rad: float  # rope wound on the branch at the start
    disarm_time_s: float  # since the flip started; nan when never disarmed
    energy_j: float  # electrical energy of the flip until disarm (or t_max)
    max_penetration_m: float  # deepest capsule centre inside the branch (<= 0: none)
    t_s: np.ndarray  # (T,) since the flip started
    pos_m: np.ndarray  # (T, 3) drone CoM
    roll_rad: np.ndarray  # (T,) unwrapped roll
    roll_setpoint_rad: np.ndarray  # (T,)
    thrust_n: np.ndarray  # (T,) collective commanded
    weight_pos_m: np.ndarray  # (T, 3)


def _touches(data, geoms_a: set[int], geoms_b: set[int]) -> bool:
    for k in range(data.ncon):
        c = data.contact[k]
        g1, g2 = int(c.geom1), int(c.geom2)
        pair = (g1 in geoms_a and g2 in geoms_b) or (g2 in geoms_a and g1 in geoms_b)
        if pair and c.dist < 0.0:
            return True
    return False


def perch_run(
    sc: Scenario,
    controller,
    *,
    seed: int = 0,
    settle_s: float = 0.5,
    tm: TwinModel | None = None,
) -> PerchRun:
    """Fly the flip from the wrapped start in the twin, disarm, hang; classify the outcome.

    Args:
        sc: the Scenario (flip: rates, thrust, disarm test, noise, start scatter; twin:
            model, ``hang_s``, ``slip_tolerance_m``; control: gains).
        controller: a flip controller, ``obs (1, 5) -> action (1, 1)`` in [-1, 1] (with an
            optional ``reset(n)``), e.g. ``BaselineController.from_scenario(sc)``.
        seed: draws the start scatter and the position noise.
        settle_s: hold at the flip start before the flip, so that the contacts settle.
        tm: a model built by ``build_model(sc)`` to reuse.

    Returns:
        The :class:`PerchRun`.
    """
    import mujoco

    from tetherperch.flip.env import FlipCore

    rng = np.random.default_rng(seed)
    f = sc.flip
    tm = tm or build_model(sc)
    m = tm.model
    data = mujoco.MjData(m)
    nodes, phi = wrapped_rope_nodes(sc)
    start = nodes[0] + np.array([0.0, 0.0, sc.drone.attach_offset_m])
    q = tm.free_qpos
    data.qpos[q : q + 3] = start
    data.qpos[q + 3 : q + 7] = [1.0, 0.0, 0.0, 0.0]
    _set_chain(tm, data, nodes)
    mujoco.mj_forward(m, data)

    core = FlipCore(sc, 1)
    core.reset(seeds=[seed])
    params = control_params(sc, carried_mass_kg=0.0)
    dt = m.opt.timestep
    inner = max(1, round(1.0 / (sc.control.rate_hz * dt)))

    # hold the flip start (the drone carries nothing: the weight hangs from the branch)
    # the flip MDP's start scatter: where the drone holds its start point
    held = start.copy()
    held[1:] += f.start_position_jitter_m * rng.standard_normal(2)
    hold = Setpoint(held, np.zeros(3), np.zeros(3))
    for i in range(round(settle_s / dt)):
        if i % inner == 0:
            data.ctrl[:] = position_control(params, drone_state(tm, data), hold)[0]
        mujoco.mj_step(m, data)
    worst = penetration_m(tm, data, sc)

    rows: list[tuple] = []
    outcome, disarm_t, energy, worst = flip_and_hang(
        sc,
        tm,
        data,
        controller,
        rng,
        target=core.target[0],
        rows=rows,
        worst=worst,
        slide_limit_m=spare_wrap_m(sc, phi / (2.0 * math.pi)),
    )
    cols = list(zip(*rows, strict=True)) if rows else [[] for _ in range(7)]
    return PerchRun(
        outcome=outcome,
        wrap_angle_rad=phi,
        disarm_time_s=disarm_t,
        energy_j=energy,
        max_penetration_m=worst,
        t_s=np.asarray(cols[0], dtype=float),
        pos_m=np.asarray(cols[1], dtype=float).reshape(-1, 3),
        roll_rad=np.asarray(cols[2], dtype=float),
        roll_setpoint_rad=np.asarray(cols[3], dtype=float),
        thrust_n=np.asarray(cols[4], dtype=float),
        weight_pos_m=np.asarray(cols[5], dtype=float).reshape(-1, 3),
    )


@dataclass(frozen=True)
class FlipSchedule:
    """The flip rows of a flight plan as a flight stack replays them (``mission.py``): from
    row k's time on it flies row k's roll set-point at row k's collective, one row per
    ``flip.control_rate_hz`` step, and disarms when the rows end (the plan's first
    ``disarm`` row); a plan whose flip never disarms ends without a disarm."""

    roll_setpoint_rad: np.ndarray  # (K,)
    thrust_n: np.ndarray  # (K,) collective
    disarms: bool  # the plan disarms after its last flip row

    def __post_init__(self) -> None:
        if self.roll_setpoint_rad.shape != self.thrust_n.shape or self.thrust_n.ndim != 1:
            raise ValueError("FlipSchedule: roll set-points and thrusts must be (K,) alike")


def spare_wrap_m(sc: Scenario, wound_turns: float) -> float:
    """Rope that may slide off the branch before fewer turns stay wound than the capstan
    needs to hold the drone (``design_summary().wraps_to_hold``, Euler-Eytelwein) [m]; <= 0
    when the wrap is already too short."""
    from tetherperch.physics.design import design_summary

    need = design_summary(sc).wraps_to_hold
    rc = sc.branch.radius_m + sc.tether.radius_m
    return (wound_turns - need) * 2.0 * math.pi * rc if math.isfinite(need) else 0.0


def flip_and_hang(
    sc: Scenario,
    tm: TwinModel,
    data,
    controller,
    rng: np.random.Generator,
    *,
    target: np.ndarray | None,
    rows: list[tuple],
    worst: float = -math.inf,
    t0_s: float = 0.0,
    frames: list[tuple] | None = None,
    frame_rate_hz: float = 25.0,
    rope_points=None,
    slide_limit_m: float | None = None,
    schedule: FlipSchedule | None = None,
) -> tuple[str, float, float, float]:
    """From the drone held at the flip start: flip, disarm by the MDP's test, hang (§III-B).

    The controller under test sends roll set-point steps at ``flip.control_rate_hz`` with
    the observation the flip MDP gives; the attitude loop tracks them at the flip's
    collective. The disarm test is the MDP's (near ``target``, roll near pi, slow); then
    thrust is cut for ``twin.hang_s``.

    Args:
        sc, tm, data: the Scenario, the compiled twin and its state (advanced in place).
        controller: a flip controller, ``obs (1, 5) -> action (1, 1)``.
        rng: draws the position noise of the observation.
        target: (2,) the hanging rest point (y, z) the disarm test measures against; None:
            the rope on the drone's side is not known (a flown wrap), and the test asks for
            the drone under the branch's -y side instead: within the MDP's position
            tolerance of y = -r and more than L_free / 2 below the axis.
        rows: receives (t, pos (3,), roll, roll set-point, thrust, weight pos (3,), pitch)
            at the flip rate, t since ``t0_s`` offset (appended in place).
        worst: deepest capsule centre inside the branch so far.
        t0_s: time stamp of the flip's start in ``rows``.
        frames: receives (t, qpos, rope_points(tm, data)) at ``frame_rate_hz`` (an
            animation's frames; t since ``t0_s`` offset), when given with ``rope_points``.
        slide_limit_m: how far the wound rope may slide round the branch during the flip
            before it is a slip (default ``twin.slip_tolerance_m``): the first pull of the
            swing under settles the turns by a few centimetres, and a wrap holds while what
            stays wound is at least what the capstan needs (the callers pass that).
        schedule: fly these roll set-points and collectives open loop instead of asking the
            controller (pass None), and disarm when they end instead of by the MDP's test:
            the replay of a flight plan's flip rows.

    Returns:
        (outcome, one of ``PERCH_OUTCOMES``; disarm time since the flip's start, nan when
        never; electrical energy of the flip until the disarm or t_max [J]; deepest capsule
        centre inside the branch [m]).
    """
    import mujoco

    from tetherperch.flip.env import FlipCore
    from tetherperch.physics.energy import electrical_power_w

    f, tw = sc.flip, sc.twin
    m = tm.model
    core = FlipCore(sc, 1)
    params = control_params(sc, carried_mass_kg=0.0)
    thrust = f.thrust_fraction * params.max_thrust_n
    dt = m.opt.timestep
    inner = max(1, round(1.0 / (sc.control.rate_hz * dt)))
    outer = max(1, round(1.0 / (f.control_rate_hz * dt)))
    rope = set(tm.segment_geoms.tolist()) | {tm.weight_geom}
    rotors = set(tm.rotor_geoms.tolist())
    drone_geoms = rotors | {tm.hub_geom}
    branch = {tm.branch_geom}
    bad = mujoco.mjtWarning.mjWARN_BADQACC

    def unstable() -> bool:
        return bool(data.warning[bad].number)

    if schedule is None and hasattr(controller, "reset"):
        controller.reset(1)
    setpoint, roll_prev, roll_unwrapped = 0.0, 0.0, 0.0
    outcome, disarm_t, energy = "", math.nan, 0.0
    n_flip = round(f.t_max_s / dt)
    step = 0

    # Slip: the wound rope sliding round the branch. The capsule in the middle of the run
    # lying on the branch keeps its polar angle while the rope holds; rope slid over the
    # surface turns it by slid / r. (The weight's height or reach would also move with the
    # short free end's swing, and the leaving point moves as the drone swings.)
    rc = sc.branch.radius_m + sc.tether.radius_m
    mids = 0.5 * (data.xpos[tm.segment_bodies][:-1, 1:] + data.xpos[tm.segment_bodies][1:, 1:])
    on = np.flatnonzero(np.linalg.norm(mids, axis=1) <= rc + ON_BRANCH_M)
    probe = int(tm.segment_bodies[on[on.size // 2]]) if on.size else int(tm.weight_body)

    def probe_angle() -> float:
        p = data.xpos[probe]
        return math.atan2(p[2], p[1])

    slid = [0.0, probe_angle()]  # unwrapped turn of the probe [rad], its last angle
    limit = max(tw.slip_tolerance_m, slide_limit_m or 0.0)

    def slid_m() -> float:
        a = probe_angle()
        slid[0] += (a - slid[1] + math.pi) % (2.0 * math.pi) - math.pi
        slid[1] = a
        return abs(slid[0]) * rc

    def keep_frame(t_abs: float) -> None:
        if frames is not None and rope_points is not None and t_abs >= len(frames) / frame_rate_hz:
            frames.append((t_abs, data.qpos.copy(), rope_points(tm, data)))

    while step < n_flip and not outcome:
        keep_frame(t0_s + step * dt)
        st = drone_state(tm, data)
        r = roll_rad(st.rot)
        roll_unwrapped += (r - roll_prev + math.pi) % (2.0 * math.pi) - math.pi
        roll_prev = r
        t = step * dt
        rows.append(
            (
                t0_s + t,
                st.pos_m,
                roll_unwrapped,
                setpoint,
                thrust,
                data.xpos[tm.weight_body].copy(),
                pitch_rad(st.rot),
            )
        )
        if schedule is not None:
            k_row = step // outer
            if k_row >= schedule.thrust_n.size:
                break  # the plan's flip rows ended without a disarm
            setpoint = float(schedule.roll_setpoint_rad[k_row])
            thrust = float(schedule.thrust_n[k_row])
        else:
            rel = st.pos_m[1:] + f.position_noise_std_m * rng.standard_normal(2)
            obs = np.array([[rel[0], rel[1], roll_unwrapped, st.vel_mps[1], st.vel_mps[2]]])
            obs = np.clip(obs, core.obs_low, core.obs_high).astype(np.float32)
            action = float(np.clip(np.asarray(controller(obs)).reshape(-1)[0], -1.0, 1.0))
            setpoint = float(
                np.clip(setpoint + action * f.max_roll_step_rad, -0.5 * math.pi, 1.5 * math.pi)
            )
        for k in range(outer):
            if k % inner == 0:
                st = drone_state(tm, data)
                data.ctrl[:] = attitude_control(params, st, roll_attitude(setpoint), thrust)
            mujoco.mj_step(m, data)
            energy += float(electrical_power_w(float(np.sum(data.ctrl)), sc)) * dt
            if unstable():
                outcome = "unstable"
                break
            if _touches(data, rotors, rope):
                outcome = "propeller_strike"
                break
            if _touches(data, drone_geoms, branch):
                outcome = "branch_strike"
                break
            if slid_m() > limit:
                outcome = "slip"  # the drone side pulls the rope round the branch
                break
        step += outer
        worst = max(worst, penetration_m(tm, data, sc))
        st = drone_state(tm, data)
        if schedule is not None:
            if schedule.disarms and step // outer >= schedule.thrust_n.size and not outcome:
                disarm_t = step * dt  # the plan's disarm row: thrust off, whatever the state
                break
            continue
        if target is not None:
            near = np.linalg.norm(st.pos_m[1:] - target) < f.success_position_tolerance_m
        else:
            under = abs(st.pos_m[1] + sc.branch.radius_m) < f.success_position_tolerance_m
            near = under and st.pos_m[2] < -0.5 * f.start_distance_fraction * sc.tether.length_m
        arrive = (
            near
            and abs(roll_unwrapped - math.pi) < f.success_roll_tolerance_rad
            and np.linalg.norm(st.vel_mps) < f.disarm_speed_mps
        )
        if arrive and not outcome:
            disarm_t = step * dt
            break
    if not outcome and math.isnan(disarm_t):
        outcome = "no_disarm"
    if not outcome:
        data.ctrl[:] = 0.0
        settle = round(0.5 * tw.hang_s / dt)
        ref_slid = None
        for i in range(round(tw.hang_s / dt)):
            mujoco.mj_step(m, data)
            if unstable():
                outcome = "unstable"
                break
            if i == settle:
                ref_slid = slid_m()
            if i % outer == 0:
                slid_m()  # keeps the probe's angle unwrapped
                keep_frame(t0_s + disarm_t + i * dt)
                st = drone_state(tm, data)
                r = roll_rad(st.rot)  # the hanging body still turns: record its real roll
                roll_unwrapped += (r - roll_prev + math.pi) % (2.0 * math.pi) - math.pi
                roll_prev = r
                rows.append(
                    (
                        t0_s + disarm_t + i * dt,
                        st.pos_m,
                        roll_unwrapped,
                        setpoint,
                        0.0,
                        data.xpos[tm.weight_body].copy(),
                        pitch_rad(st.rot),
                    )
                )
        if not outcome:
            slipped = abs(slid_m() - ref_slid) > tw.slip_tolerance_m
            outcome = "slip" if slipped else "perched"
        worst = max(worst, penetration_m(tm, data, sc))
    return outcome, disarm_t, energy, worst


def _one(args: tuple[Scenario, str, int]) -> dict:
    import time

    from tetherperch.flip.evaluate import make_controller

    sc, controller, seed = args
    t0 = time.perf_counter()
    run = perch_run(sc, make_controller(controller, sc), seed=seed)
    sim_s = (run.t_s[-1] if run.t_s.size else 0.0) + 0.5  # + the settle at the start
    return {
        "seed": seed,
        "outcome": run.outcome,
        "disarm_time_s": run.disarm_time_s,
        "energy_j": run.energy_j,
        "simulated_s": float(sim_s),
        "wall_s": time.perf_counter() - t0,
    }


def perch_batch(
    sc: Scenario, seeds: list[int], *, controller: str = "baseline", jobs: int = 1
) -> list[dict]:
    """:func:`perch_run` for each seed, in ``jobs`` processes; one dict per run, seed order.

    Each dict: seed, outcome, disarm_time_s, energy_j, simulated_s, wall_s. The processes
    are started with ``forkserver`` (MuJoCo and torch do not survive a plain fork well).
    """
    work = [(sc, controller, int(s)) for s in seeds]
    if jobs <= 1:
        return [_one(w) for w in work]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        return list(pool.map(_one, work))


def summarize(rows: list[dict]) -> dict:
    """Success rate, outcome counts, means and real-time factor of :func:`perch_batch` rows.

    ``success_rate`` is the share of ``perched`` runs; the disarm time and energy are means
    over the runs that disarmed (nan when none did).
    """
    counts = {name: 0 for name in PERCH_OUTCOMES}
    for r in rows:
        counts[r["outcome"]] += 1
    disarmed = [r for r in rows if math.isfinite(r["disarm_time_s"])]
    wall = sum(r["wall_s"] for r in rows)

    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in disarmed])) if disarmed else math.nan

    return {
        "runs": len(rows),
        "success_rate": counts["perched"] / len(rows) if rows else math.nan,
        "outcomes": counts,
        "mean_disarm_time_s": mean("disarm_time_s"),
        "mean_energy_j": mean("energy_j"),
        "real_time_factor": sum(r["simulated_s"] for r in rows) / wall if wall else math.nan,
    }
