"""Convergence checks of the twin's rope against the closed forms (docs/twin.md).

Two small cases, shared by the tests and the convergence table:

- :func:`wrap_study`: the drone held still at the first-contact point of the design
  (:func:`~tetherperch.physics.design.design_summary`), the rope straight and tangent to the
  branch, the weight's part swinging at a margin above the least taut-wrap speed: the times
  at which the weight completes each wrap against the ODE of
  :mod:`tetherperch.physics.wrapping` (Fig. 5).
- :func:`capstan_study`: the rope draped over the branch, the weight on one side, the drone
  hanging on the other with a lift that ramps its pull down slowly: the tension ratio at which
  the rope starts to slip against the Euler-Eytelwein law exp(mu phi) (§III-A, [28]).

Both run at the Scenario's contact step (``twin.timestep_s``), return frozen dataclasses and
report the deepest rope-centre penetration into the branch (the rope must never pass through
it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario
from tetherperch.physics import wrapping
from tetherperch.twin.model import build_model, pose_rope, segment_lengths_m, set_rope_velocity

__all__ = ["CapstanStudy", "WrapStudy", "capstan_study", "wrap_study"]


def _quat_x(angle_rad: float) -> np.ndarray:
    return np.array([math.cos(0.5 * angle_rad), math.sin(0.5 * angle_rad), 0.0, 0.0])


@dataclass(frozen=True)
class WrapStudy:
    """Per-wrap completion times of the twin against the ODE, shape (n_wraps,)."""

    segments: int
    timestep_s: float
    twin_times_s: np.ndarray  # (n,) time since first contact at which wrap k completes
    ode_times_s: np.ndarray  # (n,) the same from physics.wrapping
    max_penetration_m: float  # deepest capsule centre inside the branch (<= 0: none)
    max_junction_gap_m: float  # widest opening of a sub-chain junction (0: serial chain)
    finite: bool  # no NaN in the state
    wall_s: float  # wall time of the simulation

    @property
    def relative_error(self) -> np.ndarray:
        """(twin - ODE) / ODE per wrap, shape (n,); inf where the twin did not finish it."""
        return (self.twin_times_s - self.ode_times_s) / self.ode_times_s


def _weight_angle(y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.unwrap(np.arctan2(z, y))


def _wrap_case_model(sc: Scenario, drone_pos_m: np.ndarray, k: int):
    """The welded-drone model of the wrap case, with the drone and the rope's drone side
    (capsules before the tangency node ``k``) out of the weight's way: the ODE has neither,
    so the case measures the wrap, not a strike (missions count strikes). The drone side
    still lies on the branch (collision bits: drone side 2, weight side 1, branch both)."""
    tm = build_model(sc, drone_free=False, drone_pos_m=tuple(drone_pos_m))
    m = tm.model
    drone = np.concatenate([[tm.hub_geom], tm.rotor_geoms])
    m.geom_contype[drone] = m.geom_conaffinity[drone] = 0
    side = tm.segment_geoms[:k]
    m.geom_contype[side] = m.geom_conaffinity[side] = 2
    m.geom_contype[tm.branch_geom] = m.geom_conaffinity[tm.branch_geom] = 3
    return tm


def wrap_study(sc: Scenario, *, wraps: int | None = None, speed_factor: float = 1.2) -> WrapStudy:
    """Wrap the weight's part of the rope around the branch from the design's first contact.

    The drone (welded) holds the tether point where the design puts it at first contact; the
    rope runs straight along +y, touching the bottom of the branch (the design's contact
    angle theta = 0, §III-A); its part beyond the tangency node (the node nearest the
    contact fraction of the rope) turns rigidly about the branch axis through that node at
    ``v / l0``. v is ``speed_factor`` times the design's least taut-wrap speed (the design's
    own swing speed is 1.03 x that limit on the paper preset). The ODE is solved for the
    rope's centre line (radius r + rope radius). A wrap completes when the weight's polar
    angle passes the ODE's angle psi0 + 2 pi k + atan(l_k / r) (the free part then leaves the
    tangency point psi0 + 2 pi k).

    Args:
        sc: the Scenario (its twin section sets the rope model, N and the step).
        wraps: wraps to time (default ``tether.wraps``).
        speed_factor: contact speed over the least taut-wrap speed.

    Returns:
        The :class:`WrapStudy`.
    """
    import time

    import mujoco

    from tetherperch.twin.sim import TwinSim

    n = sc.tether.wraps if wraps is None else wraps
    g = sc.world.gravity_mps2
    rc = sc.branch.radius_m + sc.tether.radius_m
    lengths = segment_lengths_m(sc)
    n_seg = lengths.size
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    # the tangency node: the one nearest the design's contact fraction of the rope
    k = int(np.argmin(np.abs(arc - sc.approach.contact_fraction * sc.tether.length_m)))
    l0 = sc.tether.length_m - float(arc[k])
    attach = np.array([0.0, -arc[k], -rc])
    pos = attach + np.array([0.0, 0.0, sc.drone.attach_offset_m])
    sim = TwinSim(sc, _wrap_case_model(sc, pos, k))
    # A 3 deg yaw of the weight's part makes its wrap a helix whose turns lie beside each
    # other, as the flown wrap's do; it changes the lengths in the plane by cos 3 deg.
    yaw = math.radians(3.0)
    ahead = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    nodes = np.where(
        (np.arange(n_seg + 1) <= k)[:, None],
        attach + np.outer(arc, [0.0, 1.0, 0.0]),
        attach + np.array([0.0, arc[k], 0.0]) + np.outer(arc - arc[k], ahead),
    )
    pose_rope(sim.tm, sim.d, nodes)
    mujoco.mj_kinematics(sim.m, sim.d)
    v0 = speed_factor * float(wrapping.taut_wrap_speed(rc, l0, n, 0.0, g))
    omega = np.zeros((n_seg, 3))
    omega[k:, 0] = v0 / l0  # about +x: the weight rises on the +y side
    top_vel = np.cross(omega, nodes[:-1] - nodes[k])
    set_rope_velocity(sim.tm, sim.d, omega, top_vel)
    mujoco.mj_forward(sim.m, sim.d)
    traj = wrapping.wrap_trajectory(rc, l0, v0, n, contact_angle_rad=0.0, gravity_mps2=g)
    ode_beta = _weight_angle(traj.weight_y_m, traj.weight_z_m)
    lk = l0 - 2.0 * math.pi * rc * np.arange(1, n + 1)
    # angle travelled by the weight's polar angle when wrap k completes
    targets = 2.0 * math.pi * np.arange(1, n + 1) + np.arctan2(lk, rc) - math.atan2(l0, rc)
    # the ODE's angle is monotone in time: invert it by interpolation
    ode_times = np.interp(targets, ode_beta - ode_beta[0], traj.t_s)
    dt = sim.timestep_s
    steps = int(1.3 * traj.t_s[-1] / dt)
    ys, zs = np.empty(steps), np.empty(steps)
    worst, gap = -np.inf, 0.0
    w0 = sim.weight_pos()
    t_wall = time.perf_counter()
    finite = True
    for i in range(steps):
        if not sim.step():
            finite = False
            ys[i:], zs[i:] = np.nan, np.nan
            break
        w = sim.d.xpos[sim.tm.weight_body]
        ys[i], zs[i] = w[1], w[2]
        if i % 10 == 0:
            worst = max(worst, sim.penetration_m())
            gap = max(gap, sim.junction_gap_m())
    wall = time.perf_counter() - t_wall
    finite = finite and bool(np.all(np.isfinite(sim.d.qpos)))
    beta = _weight_angle(np.nan_to_num(ys), np.nan_to_num(zs)) - math.atan2(w0[2], w0[1])
    t = (np.arange(steps) + 1) * dt
    twin_times = np.array(
        [t[np.argmax(beta >= b)] if np.any(beta >= b) else math.inf for b in targets]
    )
    return WrapStudy(n_seg, dt, twin_times, ode_times, worst, gap, finite, wall)


@dataclass(frozen=True)
class CapstanStudy:
    """Slip onset of the rope over the branch against exp(mu phi)."""

    wrap_angle_rad: float  # phi, the rope's contact angle on the branch
    slip_ratio: float  # T_high / T_low at which the rope started to slip (nan: never)
    capstan_ratio: float  # exp(mu phi)
    max_penetration_m: float  # deepest capsule centre inside the branch (<= 0: none)

    @property
    def relative_error(self) -> float:
        """(measured - exp(mu phi)) / exp(mu phi)."""
        return self.slip_ratio / self.capstan_ratio - 1.0


def _drape(sc: Scenario) -> tuple[np.ndarray, int, int]:
    """The rope over the branch top: (capsule directions' world angles (N,), capsules on the
    drone side, capsules over the top). Angle a: direction (0, sin a, -cos a); up = pi. The
    drone's side ends near the middle of the rope; the arc's chords turn by equal angles."""
    rc = sc.branch.radius_m + sc.tether.radius_m
    lengths = segment_lengths_m(sc)
    n_seg = lengths.size
    mid = int(np.searchsorted(np.cumsum(lengths), 0.5 * sc.tether.length_m))
    seg = float(lengths[mid])
    # Over the top the rope is a polygon of n_arc chords; its inradius must clear rc.
    n_arc = max(2, math.ceil(0.5 * math.pi / math.atan(0.5 * seg / rc)))
    n_side = max(1, mid - n_arc // 2)  # drone side; the weight side takes the rest
    angles = np.concatenate(
        [
            np.full(n_side, math.pi),
            math.pi - math.pi * (np.arange(n_arc) + 0.5) / n_arc,
            np.zeros(n_seg - n_side - n_arc),
        ]
    )
    return angles, n_side, n_arc


def capstan_study(
    sc: Scenario,
    *,
    ratio_start: float = 1.5,
    ratio_end: float = 4.0,
    ramp_s: float = 4.0,
    settle_s: float = 0.4,
    slip_m: float = 0.005,
) -> CapstanStudy:
    """Drape the rope over the branch top (phi = pi) and pull one end harder until it slips.

    The drone, upside down so that the rope leaves its tether point upwards, hangs on the -y
    side; the weight hangs on the +y side. An upward force on the drone sets the drone side's
    pull T_high = ratio x (weight side's pull at the branch); the ratio ramps linearly from
    ``ratio_start`` to ``ratio_end``. Slip onset: the weight has risen ``slip_m`` above where
    it settled. Tensions at the branch include the hanging rope's own weight.

    Args:
        sc: the Scenario.
        ratio_start, ratio_end: the ramp of T_high / T_low.
        ramp_s: ramp duration [s] (slow: the result must not depend on the loading rate).
        settle_s: time at ``ratio_start`` before the ramp [s].
        slip_m: weight rise that counts as slip [m].

    Returns:
        The :class:`CapstanStudy`.
    """
    import mujoco

    from tetherperch.twin.sim import TwinSim

    g, t = sc.world.gravity_mps2, sc.tether
    rc = sc.branch.radius_m + t.radius_m
    lengths = segment_lengths_m(sc)
    n_seg = lengths.size
    angles, n_side, n_arc = _drape(sc)
    steps = lengths[:, None] * np.stack([np.zeros(n_seg), np.sin(angles), -np.cos(angles)], 1)
    rel = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])  # nodes from the tether point
    # centre the arc over the axis, at the lowest height that keeps every chord centre 1 mm
    # outside the rope's contact radius
    arc = rel[n_side : n_side + n_arc + 1]
    y_mid = 0.5 * (arc[0, 1] + arc[-1, 1])
    mids = 0.5 * (arc[1:] + arc[:-1]) - [0.0, y_mid, 0.0]
    lift_z = max(
        math.sqrt(max((rc + 0.001) ** 2 - y**2, 0.0)) - z
        for y, z in zip(mids[:, 1], mids[:, 2], strict=True)
    )
    nodes = rel - [0.0, y_mid, 0.0] + [0.0, 0.0, lift_z]
    # the drone upside down (pi about x): its tether point (body -z) is above its centre
    drone_pos = nodes[0] - np.array([0.0, 0.0, sc.drone.attach_offset_m])
    sim = TwinSim(sc, build_model(sc, drone_free=True, drone_pos_m=tuple(drone_pos)))
    q = sim.tm.free_qpos
    sim.d.qpos[q : q + 3] = drone_pos
    sim.d.qpos[q + 3 : q + 7] = _quat_x(math.pi)
    pose_rope(sim.tm, sim.d, nodes, drone_quat=_quat_x(math.pi))
    mujoco.mj_forward(sim.m, sim.d)
    h_drone = float(lengths[:n_side].sum())
    h_weight = float(lengths[n_side + n_arc :].sum())
    t_low = (t.weight_mass_kg + t.linear_density_kg_m * h_weight) * g
    rope_drone = t.linear_density_kg_m * h_drone * g

    def lift(ratio: float) -> float:
        return sc.drone.mass_kg * g - (ratio * t_low - rope_drone)

    dt = sim.timestep_s
    z_ref = None
    worst, ratio_at_slip = -np.inf, math.nan
    for i in range(int((settle_s + ramp_s) / dt)):
        now = i * dt
        ratio = ratio_start + (ratio_end - ratio_start) * max(0.0, now - settle_s) / ramp_s
        sim.push_drone([0.0, 0.0, lift(ratio)])
        if not sim.step():
            break
        if i % 20 == 0:
            worst = max(worst, sim.penetration_m())
        z = float(sim.d.xpos[sim.tm.weight_body, 2])
        if z_ref is None and now >= settle_s:
            z_ref = z
        if z_ref is not None and z - z_ref > slip_m:
            ratio_at_slip = ratio
            break
    mu = t.friction_coefficient
    return CapstanStudy(math.pi, ratio_at_slip, math.exp(mu * math.pi), worst)
