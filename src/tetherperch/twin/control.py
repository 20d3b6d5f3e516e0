"""Geometric SE(3) controller for the twin's drone (Lee, Leok, McClamroch 2010).

Cascade: position set-point -> desired force (PD + gravity + feed-forward acceleration, with
the Scenario's tilt and thrust limits) -> desired attitude R_d (body z along the force, yaw
from the set-point) -> moment (the attitude error on SO(3)) -> rotor thrusts through the
inverse of twin/model.py's allocation (arm geometry, spin senses, yaw drag coefficient).
The flip (§III-B) feeds a roll set-point and a collective thrust straight to the attitude
loop: :func:`attitude_control`.

Frames (DESIGN.md): world z up, the branch along x; body z is the thrust axis. Rotation
matrices map body to world; angular velocity is in the body frame (MuJoCo's free joint).
Gains come from ``sc.control`` as natural frequencies, scaled by mass and inertia.

The twin runs this loop at ``control.rate_hz`` (500 Hz) in Python between MuJoCo steps, so
the arithmetic is written once on plain floats (the ``_`` functions: rotations as row-major
9-tuples); the array functions below are its public face, for tests and notebooks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tetherperch.config import Scenario

__all__ = [
    "ControlParams",
    "DroneState",
    "Setpoint",
    "allocation_matrix",
    "attitude_control",
    "attitude_error",
    "attitude_from_force",
    "control_params",
    "desired_force",
    "mix",
    "position_control",
    "roll_attitude",
    "tilt_rad",
    "wrench",
]

#: The desired force keeps at least this share of hover thrust along +z, so that a set-point
#: asking to fall faster than g still defines an attitude (numerical, not physical).
_MIN_LIFT_FRACTION = 0.1

Vec = Sequence[float]  # (3,)
Rot = Sequence[float]  # (9,) row-major 3 x 3, body -> world


@dataclass(frozen=True)
class ControlParams:
    """The controller's numbers, all from one Scenario (see :func:`control_params`)."""

    mass_kg: float  # what the position loop carries: drone (+ any kit it is told about)
    inertia_kg_m2: np.ndarray  # (3,) principal inertia of the drone
    gravity_mps2: float
    max_thrust_per_rotor_n: float
    max_tilt_rad: float
    kx_n_m: float  # position gain m w^2
    kv_n_s_m: float  # velocity gain 2 zeta m w
    kr_n_m_rad: np.ndarray  # (3,) attitude gains J w^2
    kw_n_m_s: np.ndarray  # (3,) angular-rate gains 2 zeta J w
    allocation: np.ndarray  # (4, n_rotors) rotor thrusts -> (F, Mx, My, Mz)
    inverse: np.ndarray  # (n_rotors, 4) its pseudo-inverse
    # the same numbers as plain floats, for the loop's arithmetic
    _j: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _kr: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _kw: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _inv: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_j", tuple(map(float, self.inertia_kg_m2)))
        object.__setattr__(self, "_kr", tuple(map(float, self.kr_n_m_rad)))
        object.__setattr__(self, "_kw", tuple(map(float, self.kw_n_m_s)))
        object.__setattr__(self, "_inv", tuple(tuple(map(float, r)) for r in self.inverse))

    @property
    def max_thrust_n(self) -> float:
        """Collective thrust at full throttle [N]."""
        return self.max_thrust_per_rotor_n * self.allocation.shape[1]


@dataclass(frozen=True)
class DroneState:
    """The drone's rigid-body state (one drone)."""

    pos_m: np.ndarray  # (3,) world position of the CoM
    vel_mps: np.ndarray  # (3,) world velocity
    rot: np.ndarray  # (3, 3) body -> world rotation
    omega_rad_s: np.ndarray  # (3,) angular velocity, body frame


@dataclass(frozen=True)
class Setpoint:
    """A position set-point with its feed-forward (one time)."""

    pos_m: np.ndarray  # (3,)
    vel_mps: np.ndarray  # (3,)
    acc_mps2: np.ndarray  # (3,)
    yaw_rad: float = 0.0


def allocation_matrix(sc: Scenario) -> np.ndarray:
    """Rotor thrusts -> body wrench (F, Mx, My, Mz), shape (4, n_rotors).

    Each rotor pushes along body z at its disc centre p (twin/model.py ``rotor_positions``):
    moment p x (0, 0, f) = (p_y f, -p_x f, 0), plus the drag reaction ``+-k_m f`` about z
    with the actuator's spin sign.
    """
    from tetherperch.twin.model import rotor_positions, rotor_spin_signs

    p = rotor_positions(sc)
    km = sc.twin.rotor_torque_coefficient_m
    return np.stack([np.ones(len(p)), p[:, 1], -p[:, 0], km * rotor_spin_signs(sc)])


def control_params(sc: Scenario, carried_mass_kg: float = 0.0) -> ControlParams:
    """The controller for ``sc``'s drone; gains from ``sc.control`` (docs/control_approach.md).

    Args:
        sc: the Scenario; reads drone (mass, inertia, thrust, tilt), twin (rotor drag),
            world (gravity) and control (frequencies, damping ratios).
        carried_mass_kg: extra mass the position loop should hold up (e.g. the kit hanging
            on the tether); 0 for the drone alone.
    """
    d, c = sc.drone, sc.control
    mass = d.mass_kg + carried_mass_kg
    inertia = np.array([d.inertia_xx_kg_m2, d.inertia_yy_kg_m2, d.inertia_zz_kg_m2])
    w_att = np.array([c.attitude_frequency_rad_s] * 2 + [c.yaw_frequency_rad_s])
    alloc = allocation_matrix(sc)
    return ControlParams(
        mass_kg=mass,
        inertia_kg_m2=inertia,
        gravity_mps2=sc.world.gravity_mps2,
        max_thrust_per_rotor_n=d.max_thrust_per_rotor_n,
        max_tilt_rad=d.max_tilt_rad,
        kx_n_m=mass * c.position_frequency_rad_s**2,
        kv_n_s_m=2.0 * c.position_damping_ratio * mass * c.position_frequency_rad_s,
        kr_n_m_rad=inertia * w_att**2,
        kw_n_m_s=2.0 * c.attitude_damping_ratio * inertia * w_att,
        allocation=alloc,
        inverse=np.linalg.pinv(alloc),
    )


# ---------------------------------------------------------------------------- the float core


def _desired_force(
    p: ControlParams, pos: Vec, vel: Vec, sp_pos: Vec, sp_vel: Vec, sp_acc: Vec
) -> tuple[float, float, float]:
    """Lee et al. Eq. 13 with the limits of :func:`desired_force`."""
    m, g, kx, kv = p.mass_kg, p.gravity_mps2, p.kx_n_m, p.kv_n_s_m
    fx = -kx * (pos[0] - sp_pos[0]) - kv * (vel[0] - sp_vel[0]) + m * sp_acc[0]
    fy = -kx * (pos[1] - sp_pos[1]) - kv * (vel[1] - sp_vel[1]) + m * sp_acc[1]
    fz = -kx * (pos[2] - sp_pos[2]) - kv * (vel[2] - sp_vel[2]) + m * (sp_acc[2] + g)
    fmax = p.max_thrust_n
    fz = min(max(fz, _MIN_LIFT_FRACTION * m * g), fmax)
    h_max = min(math.tan(p.max_tilt_rad) * fz, math.sqrt(max(fmax * fmax - fz * fz, 0.0)))
    norm = math.hypot(fx, fy)
    if norm > h_max:
        fx, fy = fx * h_max / norm, fy * h_max / norm
    return fx, fy, fz


def _attitude_from_force(f: Vec, yaw_rad: float) -> Rot:
    """R_d, row-major: body z along the force, body x as near the yaw heading (Lee §III)."""
    n = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    b3x, b3y, b3z = f[0] / n, f[1] / n, f[2] / n
    cx, cy = math.cos(yaw_rad), math.sin(yaw_rad)
    # b2 = b3 x b1c (b1c = (cx, cy, 0)), normalised; b1 = b2 x b3
    b2x, b2y, b2z = -b3z * cy, b3z * cx, b3x * cy - b3y * cx
    n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    return (b1x, b2x, b3x, b1y, b2y, b3y, b1z, b2z, b3z)


def _attitude_error(r: Rot, rd: Rot) -> tuple[float, float, float]:
    """e_R = vee(R_d^T R - R^T R_d) / 2 (Lee Eq. 10): with A = R_d^T R, vee(A - A^T) / 2."""

    def a(i: int, j: int) -> float:
        return rd[i] * r[j] + rd[3 + i] * r[3 + j] + rd[6 + i] * r[6 + j]

    return (
        0.5 * (a(2, 1) - a(1, 2)),
        0.5 * (a(0, 2) - a(2, 0)),
        0.5 * (a(1, 0) - a(0, 1)),
    )


def _moment(p: ControlParams, r: Rot, omega: Vec, rd: Rot, omega_d: Vec | None) -> Vec:
    """Lee Eq. 16 without the Omega_d-dot term: -k_R e_R - k_W e_W + W x J W."""
    er = _attitude_error(r, rd)
    ew = list(omega)
    if omega_d is not None:  # e_W = W - R^T R_d W_d
        wd = [sum(rd[3 * k + i] * omega_d[i] for i in range(3)) for k in range(3)]  # R_d W_d
        for i in range(3):
            ew[i] -= r[i] * wd[0] + r[3 + i] * wd[1] + r[6 + i] * wd[2]
    j, kr, kw = p._j, p._kr, p._kw
    wx, wy, wz = omega
    jx, jy, jz = j[0] * wx, j[1] * wy, j[2] * wz
    return (
        -kr[0] * er[0] - kw[0] * ew[0] + (wy * jz - wz * jy),
        -kr[1] * er[1] - kw[1] * ew[1] + (wz * jx - wx * jz),
        -kr[2] * er[2] - kw[2] * ew[2] + (wx * jy - wy * jx),
    )


def _mix(p: ControlParams, collective_n: float, moment: Vec) -> list[float]:
    """Wrench -> rotor thrusts in [0, max], saturating by priority (see :func:`mix`)."""
    fmax = p.max_thrust_per_rotor_n
    inv = p._inv
    mx, my, mz = moment
    exact = [r[0] * collective_n + r[1] * mx + r[2] * my + r[3] * mz for r in inv]
    if min(exact) >= 0.0 and max(exact) <= fmax:
        return exact
    u_rp = [r[1] * mx + r[2] * my for r in inv]
    span = max(u_rp) - min(u_rp)
    if span > fmax:
        u_rp = [u * (fmax / span) for u in u_rp]
    # collective c feasible iff every u_rp + c u_col lies in [0, fmax]
    lo = max(-u / r[0] for u, r in zip(u_rp, inv, strict=True))
    hi = min((fmax - u) / r[0] for u, r in zip(u_rp, inv, strict=True))
    c = min(max(collective_n, lo), hi)
    base = [u + c * r[0] for u, r in zip(u_rp, inv, strict=True)]
    u_yaw = [r[3] * mz for r in inv]
    k = 1.0
    for b, y in zip(base, u_yaw, strict=True):
        if y > 0.0:
            k = min(k, (fmax - b) / y)
        elif y < 0.0:
            k = min(k, -b / y)
    k = min(max(k, 0.0), 1.0)
    return [min(max(b + k * y, 0.0), fmax) for b, y in zip(base, u_yaw, strict=True)]


def attitude_thrusts(
    p: ControlParams, r: Rot, omega: Vec, rd: Rot, collective_n: float
) -> list[float]:
    """The attitude loop on floats: rotor thrusts tracking ``rd`` at ``collective_n``."""
    return _mix(p, collective_n, _moment(p, r, omega, rd, None))


def position_thrusts(
    p: ControlParams,
    pos: Vec,
    vel: Vec,
    r: Rot,
    omega: Vec,
    sp_pos: Vec,
    sp_vel: Vec,
    sp_acc: Vec,
    yaw_rad: float = 0.0,
) -> tuple[list[float], Rot]:
    """The whole cascade on floats: (rotor thrusts, R_d row-major); as
    :func:`position_control`."""
    f = _desired_force(p, pos, vel, sp_pos, sp_vel, sp_acc)
    rd = _attitude_from_force(f, yaw_rad)
    # Lee Eq. 15: the force projected on the current body z (the third column of R)
    collective = min(max(f[0] * r[2] + f[1] * r[5] + f[2] * r[8], 0.0), p.max_thrust_n)
    return _mix(p, collective, _moment(p, r, omega, rd, None)), rd


def roll_rot(roll_rad: float) -> Rot:
    """Rx(roll), row-major: body z is (0, -sin a, cos a) (DESIGN.md), yaw 0."""
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    return (1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)


# ---------------------------------------------------------------------------- array API


def _rot9(rot: np.ndarray) -> list[float]:
    return np.asarray(rot, dtype=float).reshape(9).tolist()


def _mat(r: Rot) -> np.ndarray:
    return np.array(r, dtype=float).reshape(3, 3)


def roll_attitude(roll_rad: float, yaw_rad: float = 0.0) -> np.ndarray:
    """R = Rz(yaw) Rx(roll), (3, 3): body z is (0, -sin a, cos a) at yaw 0 (DESIGN.md)."""
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ _mat(roll_rot(roll_rad))


def tilt_rad(rot: np.ndarray) -> np.ndarray:
    """Angle between body z and world z, shape (...) for rotations (..., 3, 3)."""
    return np.arccos(np.clip(np.asarray(rot)[..., 2, 2], -1.0, 1.0))


def desired_force(params: ControlParams, state: DroneState, sp: Setpoint) -> np.ndarray:
    """Lee et al. Eq. 13's force -k_x e_x - k_v e_v + m g e_3 + m a_d, limited, shape (3,).

    The limits keep at least ``_MIN_LIFT_FRACTION`` of hover lift, at most the drone's full
    thrust, and the force within ``max_tilt_rad`` of vertical (horizontal part shortened,
    so height wins over position when the drone cannot do both).
    """
    f = _desired_force(
        params,
        np.asarray(state.pos_m, float).tolist(),
        np.asarray(state.vel_mps, float).tolist(),
        np.asarray(sp.pos_m, float).tolist(),
        np.asarray(sp.vel_mps, float).tolist(),
        np.asarray(sp.acc_mps2, float).tolist(),
    )
    return np.array(f)


def attitude_from_force(force_n: np.ndarray, yaw_rad: float) -> np.ndarray:
    """R_d with body z along the force and body x as close to the yaw heading (Lee §III)."""
    return _mat(_attitude_from_force(np.asarray(force_n, float).tolist(), yaw_rad))


def attitude_error(rot: np.ndarray, rot_des: np.ndarray) -> np.ndarray:
    """e_R = vee(R_d^T R - R^T R_d) / 2 (Lee Eq. 10), shape (3,)."""
    return np.array(_attitude_error(_rot9(rot), _rot9(rot_des)))


def wrench(params: ControlParams, thrusts_n: np.ndarray) -> np.ndarray:
    """Rotor thrusts (..., n) -> body wrench (..., 4) = (F, Mx, My, Mz)."""
    return np.asarray(thrusts_n) @ params.allocation.T


def mix(params: ControlParams, collective_n: float, moment_n_m: np.ndarray) -> np.ndarray:
    """Body wrench -> rotor thrusts in [0, max] (n,), saturating by priority.

    Roll/pitch moment first (scaled down as a whole, direction kept, when the rotors'
    range cannot hold it), then the collective (clipped to what is left), then yaw (scaled
    into the remaining margin): attitude keeps the drone upright, yaw is the least urgent.
    Inside the limits this is the exact inverse of :func:`wrench`.
    """
    return np.array(_mix(params, float(collective_n), np.asarray(moment_n_m, float).tolist()))


def attitude_control(
    params: ControlParams,
    state: DroneState,
    rot_des: np.ndarray,
    collective_n: float,
    omega_des_rad_s: np.ndarray | None = None,
) -> np.ndarray:
    """Attitude loop alone: track ``rot_des`` at a given collective thrust; rotor thrusts (n,).

    This is how the flip's roll set-point and thrust (§III-B) reach the twin:
    ``attitude_control(p, s, roll_attitude(alpha), thrust)``.
    """
    w_d = None if omega_des_rad_s is None else np.asarray(omega_des_rad_s, float).tolist()
    m = _moment(
        params,
        _rot9(state.rot),
        np.asarray(state.omega_rad_s, float).tolist(),
        _rot9(rot_des),
        w_d,
    )
    return np.array(_mix(params, float(collective_n), m))


def position_control(
    params: ControlParams, state: DroneState, sp: Setpoint
) -> tuple[np.ndarray, np.ndarray]:
    """Full cascade: position set-point -> (rotor thrusts (n,), desired attitude (3, 3)).

    The collective is the desired force projected on the current body z (Lee Eq. 15), so a
    drone still turning towards R_d does not push the wrong way with full thrust.
    """
    u, rd = position_thrusts(
        params,
        np.asarray(state.pos_m, float).tolist(),
        np.asarray(state.vel_mps, float).tolist(),
        _rot9(state.rot),
        np.asarray(state.omega_rad_s, float).tolist(),
        np.asarray(sp.pos_m, float).tolist(),
        np.asarray(sp.vel_mps, float).tolist(),
        np.asarray(sp.acc_mps2, float).tolist(),
        sp.yaw_rad,
    )
    return np.array(u), _mat(rd)
