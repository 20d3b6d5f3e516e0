"""Planar (y-z) flip dynamics, batched over environments (paper §III-B).

The drone is a point mass with a commanded roll; the tether is a massless, inextensible,
pull-only rope from the attachment point (``attach_offset_m`` below the CoM along body z) to
the branch, a cylinder of radius r on the x axis. The approach winds the rope on the branch
counter-clockwise as seen from +x (the weight swings forward under the branch, up its +y side
and over the top), so the drone's end of the rope leaves the branch in the CLOCKWISE tangent
direction: A = r e_r(psi) + l e_cw(psi), e_r = (cos psi, sin psi), e_cw = (sin psi, -cos psi).
At the flip start the rope runs level from the bottom of the branch (psi = 3 pi / 2) to the
drone on the -y side; as the drone swings down under the branch psi grows to 2 pi and the
rope unwinds (the free length grows by r pi / 2); the drone comes to rest hanging from the
+y side of the branch. With no slip on the branch the difference

    G(A) = l - r psi,   l = sqrt(|A|^2 - r^2) (free length),  psi = theta_A + acos(r/|A|)

is fixed for a taut rope (``rope_budget_m``); the rope is slack while G(A) is below it. G is
a distance function (|grad G| = 1, grad G = (l A - r A_perp) / |A|^2 with A_perp = (-A_z, A_y),
the unit vector from the tangent point to A), which makes the constraint projection exact in
one step.

Integration: velocity Verlet with a RATTLE-type projection of the unilateral constraint, so
that a free swing with thrust and drag off keeps its energy (bounded error, no drift); the
tension is the constraint impulse per control step. The roll is not integrated from torques:
the attitude loop tracks its set-point as a first-order lag with a rate limit (it absorbs the
tether's moment about the CoM). Thrust acts along body z = (-sin a, cos a); drag is quadratic.

All functions are pure: arrays in, arrays (or frozen dataclasses of arrays) out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tetherperch.config import ConfigError, Scenario
from tetherperch.physics.tether import capstan_ratio

__all__ = [
    "FlipParams",
    "FlipState",
    "body_axes",
    "initial_state",
    "inverted_and_slow",
    "make_state",
    "mechanical_energy_j",
    "next_setpoint",
    "rest_position",
    "roll_response",
    "rope",
    "rope_geometry",
    "rope_into",
    "start_free_length_m",
    "step",
]

# The roll set-point stays within this range: a flip from 0 to pi with half a turn of margin.
_SETPOINT_MIN_RAD = -0.5 * math.pi
_SETPOINT_MAX_RAD = 1.5 * math.pi


def start_free_length_m(sc: Scenario) -> float:
    """L_free of ``sc``: the straight rope from the branch's bottom to the tether point at the
    flip start, ``flip.start_distance_fraction`` x ``tether.length_m`` [m]."""
    return sc.flip.start_distance_fraction * sc.tether.length_m


@dataclass(frozen=True)
class FlipParams:
    """The numbers of the flip model, taken once from a Scenario (SI units)."""

    # mass, drag and roll lag: one number, or one per env (N,) under randomisation (flip.env)
    mass_kg: float | np.ndarray
    gravity_mps2: float
    drag_per_mass_1_m: float | np.ndarray  # drag coefficient / mass: a_drag = -k |v| v
    attach_offset_m: float  # attachment point below the CoM along body z
    roll_lag_gain: float | np.ndarray  # 1 - exp(-dt/tau): exact first-order lag per sub-step
    max_roll_rate_rad_s: float
    max_thrust_n: float
    thrust_n: float  # the flip's low thrust (§III-B)
    branch_radius_m: float
    hub_radius_m: float  # centre hub, a disc around the CoM (branch collisions)
    arm_span_m: float  # rotor centres at +-arm_span on body y (roll-plane silhouette)
    rotor_radius_m: float
    rotor_height_m: float  # rotor discs above the CoM along body z
    capstan_limit_n: float  # m_w g exp(mu 2 pi n)
    tether_length_m: float
    # L_free, the start's straight free length: the tether point starts at (-L_free, -r), level
    # with the branch's bottom, where the rope leaves it (flip.start_distance_fraction x
    # tether.length_m). The one number that places the start (see initial_state).
    start_distance_m: float
    start_position_jitter_m: float
    start_velocity_jitter_mps: float
    start_slack_m: float  # rope on the drone's side beyond taut at the start
    control_dt_s: float
    substeps: int
    n_steps: int  # control steps in t_max
    max_roll_step_rad: float
    position_noise_std_m: float
    success_position_tolerance_m: float
    success_roll_tolerance_rad: float
    disarm_speed_mps: float

    @property
    def dt_s(self) -> float:
        """Physics sub-step [s]."""
        return self.control_dt_s / self.substeps

    @classmethod
    def from_scenario(cls, sc: Scenario) -> FlipParams:
        """Collect the flip's numbers from ``sc``.

        Raises:
            ConfigError: the start's free length plus the quarter turn the flip unwinds
                leaves less than one turn of the tether to lie on the branch.
        """
        d, t, f = sc.drone, sc.tether, sc.flip
        g = sc.world.gravity_mps2
        r = sc.branch.radius_m
        start = start_free_length_m(sc)
        unwound = 0.5 * math.pi * r  # the flip unwinds psi from 3 pi / 2 to 2 pi
        # the turns the rest of the tether can lie in on the branch, at most tether.wraps:
        # the twin's approach leaves 2.8 of the paper preset's 3 (docs/flip.md)
        left = (t.length_m - start - unwound) / (2.0 * math.pi * r)
        if left < 1.0:
            raise ConfigError(
                f"flip.start_distance_fraction = {f.start_distance_fraction!r}: expected the "
                f"start's free length ({start:.3g} m) plus the quarter turn the flip unwinds "
                f"({unwound:.3g} m) to leave at least one turn of tether.length_m = "
                f"{t.length_m:g} m on the branch ({left:.2f} left)"
            )
        turns = min(float(t.wraps), left)
        dt = 1.0 / f.control_rate_hz / f.physics_substeps
        return cls(
            mass_kg=d.mass_kg,
            gravity_mps2=g,
            drag_per_mass_1_m=d.drag_coefficient_kg_m / d.mass_kg,
            attach_offset_m=d.attach_offset_m,
            roll_lag_gain=-math.expm1(-dt / d.attitude_time_constant_s),
            max_roll_rate_rad_s=d.max_roll_rate_rad_s,
            max_thrust_n=d.max_thrust_n,
            thrust_n=f.thrust_fraction * d.max_thrust_n,
            branch_radius_m=r,
            hub_radius_m=d.body_radius_m,
            arm_span_m=0.5 * d.diagonal_m * math.sin(d.arm_angle_rad),
            rotor_radius_m=d.rotor_radius_m,
            rotor_height_m=d.rotor_plane_height_m,
            capstan_limit_n=t.weight_mass_kg
            * g
            * float(capstan_ratio(t.friction_coefficient, turns)),  # Euler-Eytelwein
            tether_length_m=t.length_m,
            start_distance_m=start,
            start_position_jitter_m=f.start_position_jitter_m,
            start_velocity_jitter_mps=f.start_velocity_jitter_mps,
            start_slack_m=f.start_slack_m,
            control_dt_s=1.0 / f.control_rate_hz,
            substeps=f.physics_substeps,
            n_steps=max(1, round(f.t_max_s * f.control_rate_hz)),
            max_roll_step_rad=f.max_roll_step_rad,
            position_noise_std_m=f.position_noise_std_m,
            success_position_tolerance_m=f.success_position_tolerance_m,
            success_roll_tolerance_rad=f.success_roll_tolerance_rad,
            disarm_speed_mps=f.disarm_speed_mps,
        )


@dataclass(frozen=True)
class FlipState:
    """State of N flips; position relative to the branch axis, world y-z frame."""

    pos_m: np.ndarray  # (N, 2) CoM (y, z)
    vel_mps: np.ndarray  # (N, 2)
    roll_rad: np.ndarray  # (N,) alpha, 0 upright, pi upside down
    roll_rate_rad_s: np.ndarray  # (N,) over the last sub-step
    roll_setpoint_rad: np.ndarray  # (N,) the attitude loop's input (its lag state is roll)
    thrust_n: np.ndarray  # (N,) collective thrust, per episode; 0 once disarmed
    rope_budget_m: np.ndarray  # (N,) free length - r psi, fixed while the rope holds
    attach_angle_rad: np.ndarray  # (N,) polar angle of the attachment point, unwrapped
    free_length_m: np.ndarray  # (N,) rope beyond the tangent point: budget + r psi
    tension_n: np.ndarray  # (N,) mean tension over the last control step
    time_s: np.ndarray  # (N,)
    disarmed: np.ndarray  # (N,) bool, thrust cut after success

    @property
    def n(self) -> int:
        """Number of environments."""
        return self.roll_rad.shape[0]


def rope(ay, az, hint, r: float):
    """rope_geometry on separate coordinate arrays (N,), without stacking."""
    d2 = np.maximum(ay * ay + az * az, r * r * (1.0 + 1e-12))
    line = np.sqrt(d2 - r * r)
    raw = np.arctan2(az, ay)
    theta = raw + (2.0 * math.pi) * np.rint((hint - raw) * (0.5 / math.pi))
    psi = theta + np.arctan2(line, r)  # acos(r / |A|)
    return line - r * psi, psi, line, (line * ay + r * az) / d2, (line * az - r * ay) / d2, theta


def _tangent_angle_into(ay, az, theta, r, r2, d2, line, psi) -> None:
    """The tangent angle psi of ``rope`` in place: updates theta (the unwrapped polar angle
    of A) and writes d2 = |A|^2, line = l and psi; ``psi`` is also the scratch buffer."""
    np.multiply(ay, ay, out=d2)
    d2 += np.multiply(az, az, out=psi)
    np.maximum(d2, r2 * (1.0 + 1e-12), out=d2)
    np.subtract(d2, r2, out=line)
    np.sqrt(line, out=line)
    np.arctan2(az, ay, out=psi)  # raw polar angle, unwrapped next to theta
    np.subtract(theta, psi, out=theta)
    theta *= 0.5 / math.pi
    np.rint(theta, out=theta)
    theta *= 2.0 * math.pi
    theta += psi
    np.arctan2(line, r, out=psi)  # acos(r / |A|)
    psi += theta


def _attach_into(py, pz, s, c, off, ay, az) -> None:
    """The attachment point A = p + off (s, -c) (body z is (-s, c)) into ``ay``, ``az``."""
    np.multiply(s, off, out=ay)
    ay += py
    np.multiply(c, -off, out=az)
    az += pz


def rope_into(
    ay: np.ndarray,
    az: np.ndarray,
    theta: np.ndarray,
    r: float,
    r2: float,
    d2: np.ndarray,
    raw: np.ndarray,
    g: np.ndarray,
    psi: np.ndarray,
    gy: np.ndarray,
    gz: np.ndarray,
) -> None:
    """:func:`rope` in place, on preallocated buffers (the fast path of :func:`step`): the
    same numbers, bit for bit.

    Args:
        ay, az: the attachment point A (N,), read only.
        theta: the previous unwrapped polar angle of A (N,), the hint; updated to the new one.
        r: branch radius [m].
        r2: ``r * r``.
        d2, raw: scratch (N,); ``d2`` ends as ``|A|^2`` (at least ``r2``).
        g: written with g = l - r psi (N,).
        psi: written with the tangent angle psi (N,).
        gy, gz: written with the unit gradient of g, e_cw(psi) (N,).
    """
    _tangent_angle_into(ay, az, theta, r, r2, d2, g, psi)  # g holds the straight length l
    np.multiply(g, ay, out=gy)  # grad = (l A - r (-A_z, A_y)) / |A|^2
    gy += np.multiply(az, r, out=raw)
    gy /= d2
    np.multiply(g, az, out=gz)
    gz -= np.multiply(ay, r, out=raw)
    gz /= d2
    g -= np.multiply(psi, r, out=raw)


def rope_geometry(attach_m: np.ndarray, angle_hint_rad: np.ndarray, r: float):
    """Tangent-point geometry of the rope for attachment points ``attach_m`` (N, 2).

    Args:
        attach_m: attachment points (N, 2).
        angle_hint_rad: a previous polar angle of each point (N,), to unwrap the new one.
        r: branch radius [m].

    The rope leaves the branch clockwise (module docstring): A = r e_r(psi) + l e_cw(psi).

    Returns:
        (g, psi, line, grad, theta): g = l - r psi (N,), tangent angle psi (N,), straight
        length l (N,), unit gradient of g = direction tangent point -> A, e_cw(psi) (N, 2),
        and the unwrapped polar angle theta of A (N,).
    """
    g, psi, line, gy, gz, theta = rope(attach_m[:, 0], attach_m[:, 1], angle_hint_rad, r)
    return g, psi, line, np.stack([gy, gz], axis=1), theta


def body_axes(roll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of the roll: body y = (c, s), body z = (-s, c)."""
    return np.cos(roll), np.sin(roll)


def make_state(
    params: FlipParams,
    pos_m,
    vel_mps=None,
    roll_rad=None,
    *,
    thrust_n=None,
    slack_m=0.0,
    roll_setpoint_rad=None,
) -> FlipState:
    """A consistent state from a CoM position, with the rope ``slack_m`` longer than taut.

    The attachment's polar angle is taken in [0, 2 pi), so a tether point beside the branch
    on the -y side, level with its bottom, has psi = 3 pi / 2, and one hanging from the +y
    side has psi = 2 pi (what :func:`rest_position` assumes).

    Args:
        params: the flip's numbers.
        pos_m: CoM positions (N, 2).
        vel_mps: velocities (N, 2), default 0.
        roll_rad: roll (N,), default 0.
        thrust_n: thrust (N,), default ``params.thrust_n``.
        slack_m: extra rope beyond taut (scalar or (N,)); 0 = taut.
        roll_setpoint_rad: default the roll.
    """
    pos = np.array(pos_m, dtype=float).reshape(-1, 2)
    n = pos.shape[0]
    vel = np.zeros((n, 2)) if vel_mps is None else np.array(vel_mps, dtype=float).reshape(n, 2)
    roll = (
        np.zeros(n)
        if roll_rad is None
        else np.broadcast_to(np.asarray(roll_rad, dtype=float), (n,)).copy()
    )
    c, s = body_axes(roll)
    attach = pos - params.attach_offset_m * np.stack([-s, c], axis=1)
    hint = np.mod(np.arctan2(attach[:, 1], attach[:, 0]), 2.0 * math.pi)
    g, psi, _, _, theta = rope_geometry(attach, hint, params.branch_radius_m)
    budget = g + np.broadcast_to(np.asarray(slack_m, dtype=float), (n,))
    thrust = (
        np.full(n, params.thrust_n)
        if thrust_n is None
        else np.broadcast_to(np.asarray(thrust_n, dtype=float), (n,)).copy()
    )
    sp = (
        roll.copy()
        if roll_setpoint_rad is None
        else np.broadcast_to(np.asarray(roll_setpoint_rad, dtype=float), (n,)).copy()
    )
    return FlipState(
        pos_m=pos,
        vel_mps=vel,
        roll_rad=roll,
        roll_rate_rad_s=np.zeros(n),
        roll_setpoint_rad=sp,
        thrust_n=thrust,
        rope_budget_m=budget,
        attach_angle_rad=theta,
        free_length_m=budget + params.branch_radius_m * psi,
        tension_n=np.zeros(n),
        time_s=np.zeros(n),
        disarmed=np.zeros(n, dtype=bool),
    )


def initial_state(
    params: FlipParams, normals: np.ndarray, start_distance_m=None, thrust_n=None
) -> FlipState:
    """Start states: upright at rest, the rope ``start_slack_m`` longer than taut, plus jitter.

    The tether point (``attach_offset_m`` below the CoM) sits level with the branch's bottom
    (z = -r), L_free beside it on the -y side: (-L_free, -r), the rope running level from the
    tangent point at the bottom (psi = 3 pi / 2); the CoM is at (-L_free, -r + offset). The
    position and velocity jitter are added to that (the slack counted from the jittered
    point).

    Args:
        params: the flip's numbers.
        normals: standard normal draws (N, 4): position (y, z) and velocity (y, z) jitter.
        start_distance_m: per-env L_free (N,) (randomisation); default
            ``params.start_distance_m``.
        thrust_n: per-env thrust (N,) (randomisation); default the params'.
    """
    n = normals.shape[0]
    free = params.start_distance_m if start_distance_m is None else start_distance_m
    pos = np.column_stack(
        [
            np.broadcast_to(-np.asarray(free, dtype=float), (n,)),
            np.full(n, params.attach_offset_m - params.branch_radius_m),
        ]
    )
    pos = pos + params.start_position_jitter_m * normals[:, 0:2]
    vel = params.start_velocity_jitter_mps * normals[:, 2:4]
    return make_state(params, pos, vel, thrust_n=thrust_n, slack_m=params.start_slack_m)


def rest_position(params: FlipParams, rope_budget_m: np.ndarray) -> np.ndarray:
    """Where the CoM hangs at rest, upside down, thrust off: the flip's final point (N, 2).

    The rope then leaves the branch at its +y side (psi = 2 pi, a quarter turn on from the
    start's 3 pi / 2: the flip unwinds r pi / 2), straight down: free length
    budget + 2 pi r, tether point (r, -free), the CoM ``attach_offset_m`` below it.
    """
    r = params.branch_radius_m
    free = np.asarray(rope_budget_m, dtype=float) + r * (2.0 * math.pi)
    return np.column_stack([np.full_like(free, r), -free - params.attach_offset_m])


def mechanical_energy_j(params: FlipParams, state: FlipState) -> np.ndarray:
    """Kinetic plus potential energy of the drone (N,) [J] (z = 0 at the branch axis)."""
    v2 = np.sum(state.vel_mps**2, axis=1)
    return params.mass_kg * (0.5 * v2 + params.gravity_mps2 * state.pos_m[:, 1])


def inverted_and_slow(
    params: FlipParams, roll_rad: np.ndarray, speed_mps: np.ndarray
) -> np.ndarray:
    """The roll and speed half of the disarm test (§III-B): roll within
    ``success_roll_tolerance_rad`` of pi and speed under ``disarm_speed_mps``; bool like the
    inputs."""
    roll_ok = np.abs(np.asarray(roll_rad) - math.pi) < params.success_roll_tolerance_rad
    return roll_ok & (np.asarray(speed_mps) < params.disarm_speed_mps)


def next_setpoint(setpoint_rad: np.ndarray, roll_step_rad: np.ndarray) -> np.ndarray:
    """The roll set-point after a step: old + change, kept within [-pi/2, 3 pi/2]."""
    return np.clip(setpoint_rad + roll_step_rad, _SETPOINT_MIN_RAD, _SETPOINT_MAX_RAD)


def _attitude_into(sp, roll, c, s, droll, d2, cd, sd, t1, t2, gain, max_droll) -> None:
    """One sub-step of the attitude loop in place: ``roll`` += ``droll`` and (c, s) turned by
    it (``droll``, ``d2``, ``cd``, ``sd``, ``t1``, ``t2`` are written)."""
    # Attitude loop: droll = clip((sp - roll) gain, +-max), a rate-limited first-order lag.
    np.subtract(sp, roll, out=droll)
    droll *= gain
    np.maximum(droll, -max_droll, out=droll)
    np.minimum(droll, max_droll, out=droll)
    roll += droll
    # Rotate (c, s) by droll: cd = 1 - d2 (1/2 - d2/24), sd = droll (1 - d2 (1/6 - d2/120)),
    # exact to 1e-14 for droll < 0.1.
    np.multiply(droll, droll, out=d2)
    np.multiply(d2, -1.0 / 24.0, out=cd)
    cd += 0.5
    cd *= d2
    np.subtract(1.0, cd, out=cd)
    np.multiply(d2, -1.0 / 120.0, out=sd)
    sd += 1.0 / 6.0
    sd *= d2
    np.subtract(1.0, sd, out=sd)
    sd *= droll
    np.multiply(s, sd, out=t1)
    np.multiply(c, sd, out=t2)
    c *= cd
    c -= t1
    s *= cd
    s += t2


def _kick_drift_into(p: FlipParams, py, pz, vy, vz, c, s, thrust_acc, kv, ay, az, qy, qz, t1):
    """Forces, the first half kick and the drift of velocity Verlet in place: writes the
    acceleration (``ay``, ``az``), the half-step velocity and the unprojected point q."""
    half, dt = 0.5 * p.dt_s, p.dt_s
    # Forces: a = thrust/m (-s, c) - g z - k |v| v (drag at the sub-step start).
    np.multiply(vy, vy, out=kv)
    kv += np.multiply(vz, vz, out=t1)
    np.sqrt(kv, out=kv)
    kv *= p.drag_per_mass_1_m
    np.multiply(s, -thrust_acc, out=ay)
    ay -= np.multiply(kv, vy, out=t1)
    np.multiply(c, thrust_acc, out=az)
    az -= p.gravity_mps2
    az -= np.multiply(kv, vz, out=t1)
    # Velocity Verlet: v += a dt/2; q = p + v dt.
    vy += np.multiply(ay, half, out=t1)
    vz += np.multiply(az, half, out=t1)
    np.multiply(vy, dt, out=qy)
    qy += py
    np.multiply(vz, dt, out=qz)
    qz += pz


def _project_into(
    p: FlipParams, g, budget, gy, gz, ny, nz, mu, raw, qy, qz, py, pz, vy, vz, ay, az, t1
):
    """RATTLE's position projection of the unilateral rope along the old gradient n, the
    velocity it implies and the second half kick, in place; returns where the rope is taut
    (``mu`` holds the projection's velocity change)."""
    half, dt = 0.5 * p.dt_s, p.dt_s
    # Unilateral rope, position: q -= mu n_old, mu = max(g - budget, 0) / (grad . n_old).
    g -= budget
    taut = g > 0.0
    np.multiply(gy, ny, out=mu)
    mu += np.multiply(gz, nz, out=raw)
    np.maximum(g, 0.0, out=g)
    np.divide(g, mu, out=mu)
    np.subtract(qy, np.multiply(mu, ny, out=raw), out=py)
    np.subtract(qz, np.multiply(mu, nz, out=raw), out=pz)
    # ... and the half-step velocity it implies, then the second half kick.
    mu *= 1.0 / dt
    vy -= np.multiply(mu, ny, out=raw)
    vz -= np.multiply(mu, nz, out=raw)
    vy += np.multiply(ay, half, out=t1)
    vz += np.multiply(az, half, out=t1)
    return taut


def _stop_outward_into(off, dt, droll, c, s, vy, vz, ny, nz, vn, t1, t2, taut) -> None:
    """The taut rope's velocity constraint in place: ``vn``, the attachment point's outward
    speed along n (pull only), is taken off the velocity."""
    # Velocity: a taut rope stops the attachment point moving outwards (pull only);
    # A moves with v + (off droll/dt) (c, s).
    np.multiply(droll, off / dt, out=t1)
    np.multiply(t1, c, out=t2)
    t2 += vy
    np.multiply(t2, ny, out=vn)
    np.multiply(t1, s, out=t2)
    t2 += vz
    t2 *= nz
    vn += t2
    np.maximum(vn, 0.0, out=vn)
    vn *= taut
    vy -= np.multiply(vn, ny, out=t1)
    vz -= np.multiply(vn, nz, out=t1)


def step(params: FlipParams, state: FlipState, roll_step_rad: np.ndarray) -> FlipState:
    """Advance N flips by one control step.

    Args:
        params: the flip's numbers.
        state: the current state.
        roll_step_rad: change of the roll set-point (N,) [rad]; ignored once disarmed
            (the drone then hangs: its roll turns to align body z with the rope).

    Returns:
        The new state; its ``tension_n`` is the mean over this control step.
    """
    p = params
    dt = p.dt_s
    r, off = p.branch_radius_m, p.attach_offset_m
    roll = state.roll_rad.copy()
    c, s = body_axes(roll)
    py, pz = state.pos_m[:, 0].copy(), state.pos_m[:, 1].copy()
    vy, vz = state.vel_mps[:, 0].copy(), state.vel_mps[:, 1].copy()
    budget = state.rope_budget_m
    thrust_acc = state.thrust_n / p.mass_kg
    max_droll = p.max_roll_rate_rad_s * dt
    # The sub-steps work in place on preallocated buffers (a third faster at 4096 envs
    # than fresh temporaries); each block names the formula it evaluates.
    n = state.n
    buf = np.empty((21, n))
    droll, d2, cd, sd, t1, t2, kv, ay, az, qy, qz, lsq, gy, gz, ny, nz, psi, raw, g, mu, vn = buf
    theta = state.attach_angle_rad.copy()
    impulse = np.zeros(n)  # constraint velocity change summed over the sub-steps
    gain, r2 = p.roll_lag_gain, r * r
    # Gradient at the current point A = p + off (s, -c), for the first projection (RATTLE
    # uses the old one).
    _attach_into(py, pz, s, c, off, t1, t2)
    rope_into(t1, t2, theta, r, r2, lsq, raw, g, psi, ny, nz)
    # Armed: the policy moves the set-point. Disarmed: the body swings to hang below its
    # attachment point (body z along the rope, away from the branch), through the same lag.
    sp = np.where(
        state.disarmed,
        math.pi + np.arctan2(ny, -nz),
        next_setpoint(state.roll_setpoint_rad, roll_step_rad),
    )
    for _ in range(p.substeps):
        _attitude_into(sp, roll, c, s, droll, d2, cd, sd, t1, t2, gain, max_droll)
        _kick_drift_into(p, py, pz, vy, vz, c, s, thrust_acc, kv, ay, az, qy, qz, t1)
        # Rope at the attachment point A = q + off (s, -c): g = l - r psi and its gradient.
        _attach_into(qy, qz, s, c, off, t1, t2)
        rope_into(t1, t2, theta, r, r2, lsq, raw, g, psi, gy, gz)
        taut = _project_into(
            p, g, budget, gy, gz, ny, nz, mu, raw, qy, qz, py, pz, vy, vz, ay, az, t1
        )
        ny, gy = gy, ny
        nz, gz = gz, nz
        _stop_outward_into(off, dt, droll, c, s, vy, vz, ny, nz, vn, t1, t2, taut)
        impulse += mu
        impulse += vn
    # The tangent angle at the final (projected) point, so that the free length budget + r psi
    # is the state's own (the loop's psi is the unprojected point's).
    _attach_into(py, pz, s, c, off, t1, t2)
    _tangent_angle_into(t1, t2, theta, r, r2, lsq, raw, psi)
    return replace(
        state,
        pos_m=np.column_stack([py, pz]),
        vel_mps=np.column_stack([vy, vz]),
        roll_rad=roll,
        roll_rate_rad_s=droll / dt,
        roll_setpoint_rad=sp,
        attach_angle_rad=theta,
        free_length_m=budget + r * psi,
        tension_n=p.mass_kg * impulse / p.control_dt_s,
        time_s=state.time_s + p.control_dt_s,
    )


def roll_response(
    params: FlipParams, setpoints_rad: np.ndarray, roll0_rad: float = 0.0
) -> np.ndarray:
    """Roll after each control step for a sequence of set-points (K,), the loop of ``step``.

    The attitude loop alone (lag and rate limit, no translation), with the same arithmetic
    as :func:`step`, so that a run of ``step`` with these set-points has exactly these rolls.
    """
    gain, max_droll = params.roll_lag_gain, params.max_roll_rate_rad_s * params.dt_s
    roll = np.array([roll0_rad], dtype=float)
    out = np.empty(len(setpoints_rad))
    for k, sp in enumerate(np.asarray(setpoints_rad, dtype=float)):
        for _ in range(params.substeps):
            roll = roll + np.clip((sp - roll) * gain, -max_droll, max_droll)
        out[k] = roll[0]
    return out
