"""Convergence checks of the twin's rope against the closed forms (docs/twin.md).

Two small cases, shared by the tests and the convergence table:

- :func:`wrap_study`: the drone held still at the first-contact point of the design
  (:func:`~tetherperch.kit.design.design_summary`), the rope straight and tangent to the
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

__all__ = [
    "CapstanStudy",
    "DynamicCapstanStudy",
    "WrapStudy",
    "capstan_study",
    "dynamic_capstan_study",
    "rope_node_tensions",
    "wound_nodes",
    "wrap_study",
]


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


def _upside_down_on(sc: Scenario, nodes: np.ndarray):
    """A twin with the drone upside down (pi about x: its tether point, body -z, above its
    centre) at the rope's first node and the rope laid on ``nodes``, forward-computed."""
    import mujoco

    from tetherperch.twin.sim import TwinSim

    drone_pos = nodes[0] - np.array([0.0, 0.0, sc.drone.attach_offset_m])
    sim = TwinSim(sc, build_model(sc, drone_free=True, drone_pos_m=tuple(drone_pos)))
    q = sim.tm.free_qpos
    sim.d.qpos[q : q + 3] = drone_pos
    sim.d.qpos[q + 3 : q + 7] = _quat_x(math.pi)
    pose_rope(sim.tm, sim.d, nodes, drone_quat=_quat_x(math.pi))
    mujoco.mj_forward(sim.m, sim.d)
    return sim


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
    sim = _upside_down_on(sc, nodes)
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


# ---------------------------------------------------------------------------- dynamic capstan


@dataclass(frozen=True)
class DynamicCapstanStudy:
    """The rope wound about 1.5 turns on the branch, the drone side pulled up a ramp while
    the weight swings on a short free end: when the wound rope starts to slide, and at what
    tension ratio (issue 17, part 3; :func:`dynamic_capstan_study`).

    Series are per physics step from the start of the ramp (shape (K,)): ``t_s``, the
    rope's slide round the branch ``slid_m``, ``t_drone_n`` and ``t_weight_n`` where the
    rope meets and leaves the branch (MuJoCo's constraint forces), ``phi_rad`` (how far the
    rope's direction turns over the capsules pressed on the branch), the weight's speed.
    """

    wound_rad: float  # the wrap angle the rope is laid with (pi + 2 pi: 1.5 turns)
    free_end_m: float  # rope from the branch to the weight's centre as laid
    swing_mps: float  # the weight's sideways speed given at the start of the ramp
    pull_end_n: float  # the drone side's pull at the end of the ramp
    mu: float  # tether.friction_coefficient
    onset_s: float  # first step with the slide above the onset threshold (nan: never)
    onset_ratio: float  # mean T_drone / mean T_weight over the window before the onset
    onset_phi_rad: float  # mean phi over that window
    max_ratio_held: float  # the highest window-mean ratio before the onset (all, if none)
    phi_at_max_rad: float  # mean phi in that window
    max_penetration_m: float  # deepest capsule centre inside the branch (<= 0: none)
    finite: bool  # no bad acceleration, no NaN
    t_s: np.ndarray
    slid_m: np.ndarray
    t_drone_n: np.ndarray
    t_weight_n: np.ndarray
    phi_rad: np.ndarray
    weight_speed_mps: np.ndarray

    @property
    def slipped(self) -> bool:
        return math.isfinite(self.onset_s)

    @property
    def capstan_ratio(self) -> float:
        """exp(mu phi) at the onset's phi (at the laid wrap angle when it never slid)."""
        phi = self.onset_phi_rad if self.slipped else self.wound_rad
        return math.exp(self.mu * phi)

    @property
    def implied_mu(self) -> float:
        """ln(ratio) / phi at the onset: the friction coefficient the slide implies (nan when
        it never slid)."""
        if not self.slipped or not self.onset_ratio > 0.0:
            return math.nan
        return math.log(self.onset_ratio) / self.onset_phi_rad


def rope_node_tensions(sim) -> np.ndarray:
    """(N + 1,) the rope's tension at each node [N] (> 0 pulls): 0 the tether point, i the
    top of capsule i, N the weight's centre. A ball joint's is the force the parent exerts on
    the child's subtree (``cfrc_int``), a junction's the connect force (``efc_force``), both
    projected on the capsule's axis."""
    import mujoco

    m, d, tm = sim.m, sim.d, sim.tm
    mujoco.mj_rnePostConstraint(m, d)
    bodies = np.append(tm.segment_bodies, tm.weight_body)
    axes = d.xmat[bodies].reshape(-1, 3, 3)[:, :, 2]  # each capsule's +z (to its top), world
    axes[-1] = axes[-2]  # the weight: the last capsule's axis
    force = d.cfrc_int[bodies, 3:].copy()
    if m.neq:
        kind = d.efc_type[: d.nefc]
        eq_rows = np.flatnonzero(kind == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        for k in range(m.neq):
            rows = eq_rows[d.efc_id[eq_rows] == k]
            if rows.size != 3:
                continue
            child = int(np.flatnonzero(bodies == m.eq_obj2id[k])[0])
            force[child] = -d.efc_force[rows]  # J = J(body1) - J(body2): -f acts on body2
    return np.einsum("ij,ij->i", force, axes)


def _turning_rad(ends: np.ndarray, i: int, j: int) -> float:
    """How far the rope's direction (in the y-z plane) turns from capsule i to capsule j."""
    d = np.diff(ends[i : j + 2, 1:], axis=0)
    a = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return float(abs(a[-1] - a[0]))


def wound_nodes(
    sc: Scenario, wound_rad: float, free_end_m: float
) -> tuple[np.ndarray, int, int, float]:
    """The rope of the dynamic capstan case: (nodes (N + 1, 3), first and last node of the
    helix, its wrap angle).

    The drone side hangs straight down on the branch's +y side, the rope winds
    counter-clockwise seen from +x (over the top) on a helix whose capsule middles sit 1 mm
    outside the branch, and leaves it on the -y side (polar angle pi + 2 pi k) hanging
    straight down to the weight. The capsules are whole: the last ones (about
    ``free_end_m``) hang free, as many before them as make the angle nearest ``wound_rad``
    lie on the helix, the rest is the drone side.

    Args:
        sc: the Scenario (its tether, branch and twin segments).
        wound_rad: the wrap angle to wind, nearest in whole capsules [rad].
        free_end_m: the free end's length towards the weight, nearest in whole capsules [m].

    Returns:
        (nodes (N + 1, 3), the helix's first node, its last node, its wrap angle [rad]).

    Raises:
        ValueError: the tether is too short for that wrap and free end with a drone side.
    """
    t = sc.tether
    lengths = segment_lengths_m(sc)
    n = lengths.size
    # the free end: whole capsules from the weight up, the nearest to free_end_m
    tail = np.cumsum(lengths[::-1])
    n_free = int(np.argmin(np.abs(tail - free_end_m))) + 1
    k_exit = n - n_free  # the node where the rope leaves the branch
    rc = sc.branch.radius_m + t.radius_m + 0.001
    # chords from the exit backwards until the angle is nearest wound_rad
    turned, k_entry, big_r = 0.0, k_exit, rc
    for k in range(k_exit - 1, -1, -1):
        r = math.hypot(rc, 0.5 * float(lengths[k:k_exit].max()))
        a = float(np.sum(2.0 * np.arcsin(0.5 * lengths[k:k_exit] / r)))
        if abs(a - wound_rad) > abs(turned - wound_rad) and turned > 0.0:
            break
        turned, k_entry, big_r = a, k, r
    if k_entry < 1 or turned < 0.5 * wound_rad:
        raise ValueError(
            f"tether.length_m = {t.length_m!r}: too short to wind {wound_rad:.3f} rad with "
            f"{free_end_m!r} m free and a drone side (expected a longer tether)"
        )
    chord = 2.0 * np.arcsin(0.5 * lengths[k_entry:k_exit] / big_r)
    psi_exit = math.pi + 2.0 * math.pi * math.floor(turned / (2.0 * math.pi))
    psi = psi_exit - turned  # the entry's polar angle (from +y towards +z)
    pitch = 4.0 * t.radius_m + 0.002  # x advance per turn: the turns lie side by side
    helix = [np.array([0.0, big_r * math.cos(psi), big_r * math.sin(psi)])]
    for c in chord:
        psi += c
        x = pitch * (psi - psi_exit + turned) / (2.0 * math.pi)
        helix.append(np.array([x, big_r * math.cos(psi), big_r * math.sin(psi)]))
    entry, exit_ = helix[0], helix[-1]
    # the drone side arrives along the entry's tangent (straight up on the +y side)
    a0 = psi_exit - turned
    back = np.array([0.0, math.sin(a0), -math.cos(a0)])
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    drone_side = [entry + back * (arc[k_entry] - arc[i]) for i in range(k_entry)]
    weight_side = [
        exit_ + np.array([0.0, 0.0, -(arc[i] - arc[k_exit])]) for i in range(k_exit + 1, n + 1)
    ]
    nodes = np.array(drone_side + helix + weight_side)
    # helix chords are a little longer than l where x advances: renormalise every link
    for i in range(1, n + 1):
        d = nodes[i] - nodes[i - 1]
        nodes[i] = nodes[i - 1] + d * (lengths[i - 1] / np.linalg.norm(d))
    return nodes, k_entry, k_exit, turned


def _require_positive(**values: float) -> None:
    """ValueError naming the first value that is not a finite number > 0."""
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r}: expected a finite number > 0")


def _swing_free_end(sim, k_exit: int, swing_mps: float) -> None:
    """Give the rope's free end a rigid swing about its exit node at ``swing_mps`` (towards
    -y for > 0: the weight below the pivot moves away from the branch); the rest at rest."""
    import mujoco

    ends = sim.rope_ends()
    pivot = ends[k_exit]
    arm = max(float(np.linalg.norm(ends[-1] - pivot)), 1e-6)
    omega = np.zeros((len(ends) - 1, 3))
    omega[k_exit:, 0] = -swing_mps / arm  # about -x
    top_vel = np.cross(omega, ends[:-1] - pivot)
    sim.d.qvel[:] = 0.0
    set_rope_velocity(sim.tm, sim.d, omega, top_vel)
    mujoco.mj_forward(sim.m, sim.d)


def _ramp_rows(sim, rows: np.ndarray, lifts: list[float], k_entry: int, k_exit: int):
    """Step the case with the drone lifted by ``lifts[i]`` at step i, writing per step (time,
    slide round the branch, T_drone, T_weight, the turn phi between them, the weight's
    speed) into ``rows``; returns (all steps finite, the deepest penetration seen)."""
    import mujoco

    dt = sim.timestep_s
    probe = int(sim.tm.segment_bodies[(k_entry + k_exit) // 2])

    def angle() -> float:
        p = sim.d.xpos[probe]
        return math.atan2(p[2], p[1])

    last, turned_probe, worst = angle(), 0.0, -np.inf
    for i, lift in enumerate(lifts):
        sim.push_drone([0.0, 0.0, lift])
        if not sim.step():
            return False, worst
        if i % 20 == 0:
            worst = max(worst, sim.penetration_m())
        a = angle()
        turned_probe += (a - last + math.pi) % (2.0 * math.pi) - math.pi
        last = a
        tens = rope_node_tensions(sim)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(sim.m, sim.d, mujoco.mjtObj.mjOBJ_BODY, sim.tm.weight_body, vel, 0)
        # the capsules next to the wrap as laid stay off the branch until the rope has slid
        # a capsule's length: their tensions are the wrap's two ends, the turn between their
        # directions the wrap angle the tension turns through
        rows[i] = [
            i * dt + dt,
            abs(turned_probe) * sim.rc_m,
            tens[k_entry - 1],
            tens[k_exit + 1],
            _turning_rad(sim.rope_ends(), k_entry - 1, k_exit),
            float(np.linalg.norm(vel[3:])),
        ]
    return True, worst


def _onset(rows: np.ndarray, onset_m: float, w: int):
    """(the onset's row or -1, the ratio and phi over the ``w`` rows before it, the best
    (ratio, phi) held before it) of a case's rows."""
    _, slid, t_d, t_w, phi, _ = rows.T
    hit = np.flatnonzero(slid > onset_m)
    k = int(hit[0]) if hit.size else -1

    def window(end: int) -> tuple[float, float]:
        sl = slice(max(0, end - w), end + 1)
        return float(np.nanmean(t_d[sl]) / np.nanmean(t_w[sl])), float(np.nanmean(phi[sl]))

    held = [window(j) for j in range(w, (k if k >= 0 else len(rows)) + 1, max(1, w // 4))]
    held = [h for h in held if math.isfinite(h[0])]
    best = max(held, default=(math.nan, math.nan))
    on_ratio, on_phi = window(k) if k >= 0 else (math.nan, math.nan)
    return k, on_ratio, on_phi, best


def dynamic_capstan_study(
    sc: Scenario,
    *,
    wound_rad: float = 3.0 * math.pi,
    free_end_m: float = 0.3,
    swing_mps: float = 1.0,
    pull_start_n: float | None = None,
    pull_end_n: float = 20.0,
    ramp_s: float = 0.3,
    hold_s: float = 0.2,
    settle_s: float = 0.2,
    onset_m: float = 0.005,
    window_s: float = 0.02,
) -> DynamicCapstanStudy:
    """The capstan in motion: the rope wound ``wound_rad`` on the branch, the weight swinging
    on a free end of ``free_end_m``, the drone side pulled up a ramp (§III-A, [28]).

    The drone, upside down so that the rope leaves its tether point upwards, hangs from the
    branch's +y side; the rope winds over the top (:func:`wound_nodes`) and leaves the -y
    side to the weight. An upward force on the drone sets the drone side's pull: it holds at
    ``pull_start_n`` (default twice the weight side's hanging load, well inside the capstan)
    for ``settle_s`` while the rope settles, then the weight's free end is given a rigid
    swing about the exit node at ``swing_mps`` (towards -y: away from the branch; 0: at
    rest) and the pull ramps to ``pull_end_n`` over ``ramp_s`` and holds for ``hold_s``.
    Euler-Eytelwein holds the rope while T_drone / T_weight < exp(mu phi).

    Slip onset: the capsule in the middle of the helix has slid ``onset_m`` round the branch
    since the ramp began. The ratio at the onset is mean T_drone / mean T_weight over the
    ``window_s`` before it (the tensions ring at a few ms), each read where the rope meets
    and leaves the capsules pressed on the branch (MuJoCo's constraint forces,
    :func:`rope_node_tensions`).

    Args:
        sc: the Scenario (its twin section sets the rope and the contacts; the case runs at
            ``twin.timestep_s`` with the Newton solver, as the flip).
        wound_rad: the wrap angle to lay (whole capsules: the nearest reached).
        free_end_m: rope from the branch to the weight (whole capsules: the nearest).
        swing_mps: the weight's sideways speed at the start of the ramp [m/s].
        pull_start_n, pull_end_n: the drone side's pull before and at the end of the ramp [N].
        ramp_s, hold_s, settle_s: the phases [s].
        onset_m: slide round the branch that counts as slip [m].
        window_s: the averaging window before the onset [s].

    Returns:
        The :class:`DynamicCapstanStudy`.

    Raises:
        ValueError: a wrap angle, free end, pull or phase that is not a positive number, or
            a tether too short for the wrap.
    """
    _require_positive(
        wound_rad=wound_rad,
        free_end_m=free_end_m,
        pull_end_n=pull_end_n,
        ramp_s=ramp_s,
        onset_m=onset_m,
        window_s=window_s,
    )
    g, t = sc.world.gravity_mps2, sc.tether
    lengths = segment_lengths_m(sc)
    nodes, k_entry, k_exit, turned = wound_nodes(sc, wound_rad, free_end_m)
    free_end = float(lengths[k_exit:].sum())
    sim = _upside_down_on(sc, nodes)
    t_low = (t.weight_mass_kg + t.linear_density_kg_m * free_end) * g
    rope_drone = t.linear_density_kg_m * float(lengths[:k_entry].sum()) * g
    start = 2.0 * t_low if pull_start_n is None else pull_start_n

    def lift(pull_n: float) -> float:  # the drone side's pull at the branch is pull_n
        return sc.drone.mass_kg * g - (pull_n - rope_drone)

    dt = sim.timestep_s
    worst, finite = -np.inf, True
    for i in range(round(settle_s / dt)):
        sim.push_drone([0.0, 0.0, lift(start)])
        if not sim.step():
            finite = False
            break
        if i % 20 == 0:
            worst = max(worst, sim.penetration_m())
    _swing_free_end(sim, k_exit, swing_mps)
    steps = round((ramp_s + hold_s) / dt)
    rows = np.full((steps, 6), np.nan)
    if finite:
        pulls = [start + (pull_end_n - start) * min(1.0, i * dt / ramp_s) for i in range(steps)]
        finite, ramp_worst = _ramp_rows(sim, rows, [lift(f) for f in pulls], k_entry, k_exit)
        worst = max(worst, ramp_worst)
    finite = finite and bool(np.all(np.isfinite(sim.d.qpos)))
    ts, slid, t_d, t_w, phi, speed = rows.T
    k, on_ratio, on_phi, best = _onset(rows, onset_m, max(1, round(window_s / dt)))
    return DynamicCapstanStudy(
        wound_rad=turned,
        free_end_m=free_end,
        swing_mps=swing_mps,
        pull_end_n=pull_end_n,
        mu=t.friction_coefficient,
        onset_s=float(ts[k]) if k >= 0 else math.nan,
        onset_ratio=on_ratio,
        onset_phi_rad=on_phi,
        max_ratio_held=best[0],
        phi_at_max_rad=best[1],
        max_penetration_m=worst,
        finite=finite,
        t_s=ts,
        slid_m=slid,
        t_drone_n=t_d,
        t_weight_n=t_w,
        phi_rad=phi,
        weight_speed_mps=speed,
    )
