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

All functions are pure: arrays in, arrays (or frozen dataclasses of arrays) out. The
sub-step loop itself is compiled (``flip.kernel``, numba, on the first :func:`step`); the
functions marked ``@shared`` here (the rope's geometry, the start, the attitude lag, the
set-point's range, the rest point) are the one definition that both the numpy API below and
the compiled step run (``flip.kernel_shared``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetherperch.config import ConfigError, Scenario
from tetherperch.flip.kernel_shared import shared
from tetherperch.physics.tether import capstan_ratio

__all__ = [
    "FlipParams",
    "FlipState",
    "attachment",
    "body_axes",
    "initial_state",
    "inverted_and_slow",
    "make_state",
    "mechanical_energy_j",
    "next_setpoint",
    "rest_height",
    "rest_position",
    "roll_change",
    "roll_response",
    "rope",
    "rope_arguments",
    "rope_at_angle",
    "rope_geometry",
    "slow_and_inverted",
    "start_free_length_m",
    "start_point",
    "start_rope",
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
    tangent_angle_rad: np.ndarray  # (N,) psi, unwrapped: the hint of the next step's rope
    free_length_m: np.ndarray  # (N,) rope beyond the tangent point: budget + r psi
    tension_n: np.ndarray  # (N,) mean tension over the last control step
    time_s: np.ndarray  # (N,)
    disarmed: np.ndarray  # (N,) bool, thrust cut after success

    @property
    def n(self) -> int:
        """Number of environments."""
        return self.roll_rad.shape[0]


@shared
def rope(ay, az, hint, r: float):
    """rope_geometry on separate coordinates (arrays (N,) or one env's scalars), unstacked:
    (g, psi, line, grad_y, grad_z)."""
    d2, line, y, x = rope_arguments(ay, az, r)
    return rope_at_angle(np.arctan2(y, x), ay, az, d2, line, hint, r)


@shared
def rope_arguments(ay, az, r: float):
    """The first half of :func:`rope`: (|A|^2, straight length l, and the y and x whose
    atan2 is the tangent point's polar angle, unwrapped by :func:`rope_at_angle`)."""
    d2 = np.maximum(ay * ay + az * az, r * r * (1.0 + 1e-12))
    line = np.sqrt(d2 - r * r)
    # e_r(psi) = (r A + l A_perp) / |A|^2: psi = theta_A + acos(r / |A|) in one atan2
    return d2, line, r * az + line * ay, r * ay - line * az


@shared
def rope_at_angle(raw, ay, az, d2, line, hint, r: float):
    """The second half of :func:`rope`, from the atan2 ``raw`` of :func:`rope_arguments`:
    (g, psi unwrapped to within pi of ``hint``, line, grad_y, grad_z)."""
    psi = raw + (2.0 * math.pi) * np.rint((hint - raw) * (0.5 / math.pi))
    return line - r * psi, psi, line, (line * ay + r * az) / d2, (line * az - r * ay) / d2


def rope_geometry(attach_m: np.ndarray, angle_hint_rad: np.ndarray, r: float):
    """Tangent-point geometry of the rope for attachment points ``attach_m`` (N, 2).

    Args:
        attach_m: attachment points (N, 2).
        angle_hint_rad: an angle within pi of each point's tangent angle (N,), to unwrap
            it: the previous psi, or the polar angle of A (psi - theta_A is in [0, pi / 2]).
        r: branch radius [m].

    The rope leaves the branch clockwise (module docstring): A = r e_r(psi) + l e_cw(psi).

    Returns:
        (g, psi, line, grad): g = l - r psi (N,), the unwrapped tangent angle psi (N,),
        straight length l (N,), unit gradient of g = direction tangent point -> A,
        e_cw(psi) (N, 2).
    """
    g, psi, line, gy, gz = rope(attach_m[:, 0], attach_m[:, 1], angle_hint_rad, r)
    return g, psi, line, np.stack([gy, gz], axis=1)


@shared
def body_axes(roll):
    """cos and sin of the roll: body y = (c, s), body z = (-s, c)."""
    return np.cos(roll), np.sin(roll)


@shared
def attachment(py, pz, c, s, off):
    """The tether point of CoMs at (py, pz) whose body axes are (c, s) (:func:`body_axes`):
    ``off`` below the CoM along body z = (-s, c)."""
    return py + off * s, pz - off * c


@shared
def start_rope(py, pz, roll, slack, off: float, r: float):
    """(rope budget, tangent angle psi, free length) of a CoM at (py, pz) with ``roll``, the
    rope ``slack`` longer than taut; the attachment's polar angle is taken in [0, 2 pi) (see
    :func:`make_state`)."""
    c, s = body_axes(roll)
    ay, az = attachment(py, pz, c, s, off)
    hint = np.mod(np.arctan2(az, ay), 2.0 * math.pi)
    g, psi, _, _, _ = rope(ay, az, hint, r)
    budget = g + slack
    return budget, psi, budget + r * psi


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
    slack = np.broadcast_to(np.asarray(slack_m, dtype=float), (n,))
    budget, psi, free = start_rope(
        pos[:, 0], pos[:, 1], roll, slack, params.attach_offset_m, params.branch_radius_m
    )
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
        tangent_angle_rad=psi,
        free_length_m=free,
        tension_n=np.zeros(n),
        time_s=np.zeros(n),
        disarmed=np.zeros(n, dtype=bool),
    )


@shared
def start_point(free, normals0, normals1, normals2, normals3, off, r, pos_jitter, vel_jitter):
    """The start's CoM (y, z) and velocity (vy, vz) (:func:`initial_state`): the tether point
    at (-L_free, -r), the CoM ``off`` above it, plus the jitter of four standard normals."""
    return (
        -free + pos_jitter * normals0,
        (off - r) + pos_jitter * normals1,
        vel_jitter * normals2,
        vel_jitter * normals3,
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
    py, pz, vy, vz = start_point(
        np.broadcast_to(np.asarray(free, dtype=float), (n,)),
        normals[:, 0],
        normals[:, 1],
        normals[:, 2],
        normals[:, 3],
        params.attach_offset_m,
        params.branch_radius_m,
        params.start_position_jitter_m,
        params.start_velocity_jitter_mps,
    )
    pos, vel = np.column_stack([py, pz]), np.column_stack([vy, vz])
    return make_state(params, pos, vel, thrust_n=thrust_n, slack_m=params.start_slack_m)


@shared
def rest_height(rope_budget_m, r: float, off: float):
    """z of :func:`rest_position` (its y is r): the tether point a free length
    budget + 2 pi r below the branch's +y side, the CoM ``off`` below it."""
    return -(rope_budget_m + r * (2.0 * math.pi)) - off


def rest_position(params: FlipParams, rope_budget_m: np.ndarray) -> np.ndarray:
    """Where the CoM hangs at rest, upside down, thrust off: the flip's final point (N, 2).

    The rope then leaves the branch at its +y side (psi = 2 pi, a quarter turn on from the
    start's 3 pi / 2: the flip unwinds r pi / 2), straight down: free length
    budget + 2 pi r, tether point (r, -free), the CoM ``attach_offset_m`` below it.
    """
    r = params.branch_radius_m
    z = rest_height(np.asarray(rope_budget_m, dtype=float), r, params.attach_offset_m)
    return np.column_stack([np.full_like(z, r), z])


def mechanical_energy_j(params: FlipParams, state: FlipState) -> np.ndarray:
    """Kinetic plus potential energy of the drone (N,) [J] (z = 0 at the branch axis)."""
    v2 = np.sum(state.vel_mps**2, axis=1)
    return params.mass_kg * (0.5 * v2 + params.gravity_mps2 * state.pos_m[:, 1])


@shared
def slow_and_inverted(roll, speed, roll_tolerance: float, disarm_speed: float):
    """Roll within ``roll_tolerance`` of pi and speed under ``disarm_speed`` (bool)."""
    return (np.abs(roll - math.pi) < roll_tolerance) & (speed < disarm_speed)


def inverted_and_slow(
    params: FlipParams, roll_rad: np.ndarray, speed_mps: np.ndarray
) -> np.ndarray:
    """The roll and speed half of the disarm test (§III-B): roll within
    ``success_roll_tolerance_rad`` of pi and speed under ``disarm_speed_mps``; bool like the
    inputs."""
    return slow_and_inverted(
        np.asarray(roll_rad),
        np.asarray(speed_mps),
        params.success_roll_tolerance_rad,
        params.disarm_speed_mps,
    )


@shared
def next_setpoint(setpoint_rad, roll_step_rad):
    """The roll set-point after a step: old + change, kept within [-pi/2, 3 pi/2]."""
    return np.minimum(
        np.maximum(setpoint_rad + roll_step_rad, _SETPOINT_MIN_RAD), _SETPOINT_MAX_RAD
    )


@shared
def roll_change(setpoint_rad, roll_rad, gain, max_droll):
    """One sub-step of the attitude loop: the roll's change clip((sp - roll) gain, +-max), a
    rate-limited first-order lag (gain = 1 - exp(-dt/tau))."""
    return np.minimum(np.maximum((setpoint_rad - roll_rad) * gain, -max_droll), max_droll)


def step(params: FlipParams, state: FlipState, roll_step_rad: np.ndarray) -> FlipState:
    """Advance N flips by one control step (the compiled sub-step loop of ``flip.kernel``,
    compiled on the first call).

    Args:
        params: the flip's numbers (mass, drag and roll lag may be per env (N,)).
        state: the current state.
        roll_step_rad: change of the roll set-point (N,) [rad]; ignored once disarmed
            (the drone then hangs: its roll turns to align body z with the rope).

    Returns:
        The new state; its ``tension_n`` is the mean over this control step.
    """
    from tetherperch.flip.kernel import step_states

    return step_states(params, state, roll_step_rad)


def roll_response(
    params: FlipParams, setpoints_rad: np.ndarray, roll0_rad: float = 0.0
) -> np.ndarray:
    """Roll after each control step for a sequence of set-points (K,), the loop of ``step``.

    The attitude loop alone (lag and rate limit, no translation): :func:`roll_change`, as
    :func:`step` runs it, so that a run of ``step`` with these set-points has exactly these
    rolls.
    """
    gain, max_droll = params.roll_lag_gain, params.max_roll_rate_rad_s * params.dt_s
    roll = np.array([roll0_rad], dtype=float)
    out = np.empty(len(setpoints_rad))
    for k, sp in enumerate(np.asarray(setpoints_rad, dtype=float)):
        for _ in range(params.substeps):
            roll = roll + roll_change(sp, roll, gain, max_droll)
        out[k] = roll[0]
    return out
