"""One flight plan for the whole manoeuvre: approach, flip, disarm (paper §III-A, §III-B, §V-C).

The plan is what a flight stack is told to do, row by row:

1. **approach** (``approach.plan_approach``): position, velocity and acceleration
   set-points; attitude and collective thrust follow from the acceleration by differential
   flatness (the thrust vector is m (a + g e_z), the yaw is the plan's);
2. **flip** (``flip.evaluate.run_episodes``): the controller's roll and thrust set-points,
   rolled out once on the *nominal* planar flip model with sensor noise and start scatter
   switched off (so the rollout is deterministic and starts exactly where the approach
   ends); position and velocity are the model's prediction, not set-points;
3. **disarm**: thrust 0 from the model's disarm time on; the rows are the model's hanging
   drone, what the stack should expect to see.

Everything is in tetherperch's world frame (ENU, body FLU, branch along x; DESIGN.md);
:func:`to_ned` gives PX4's NED/FRD (``frames``). All functions are pure.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tetherperch.approach import ApproachPlan, plan_approach
from tetherperch.approach.trajectory import LIMIT_TOLERANCE
from tetherperch.config import ConfigError, Scenario
from tetherperch.errors import UserError
from tetherperch.flip.dynamics import FlipParams
from tetherperch.flip.evaluate import FlipTrajectory
from tetherperch.frames import (
    enu_to_ned,
    flu_enu_to_frd_ned,
    frd_ned_to_flu_enu,
    ned_to_enu,
    quaternion_from_roll,
)
from tetherperch.guards import require_hover

__all__ = [
    "COLUMNS",
    "FlightPlan",
    "PlanSummary",
    "euler_zyx",
    "flatness_attitude",
    "flip_controller",
    "nominal_flip_scenario",
    "plan_flight",
    "to_enu",
    "to_ned",
]

#: The table of a plan, in the order of the CSV columns; ``phase`` is the only text column.
COLUMNS: tuple[str, ...] = (
    "time_s",
    "phase",
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "ax_mps2",
    "ay_mps2",
    "az_mps2",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "qw",
    "qx",
    "qy",
    "qz",
    "thrust",
)


@dataclass(frozen=True)
class PlanSummary:
    """Limits and margins of a plan (SI units; margins > 1 mean within the limit)."""

    controller: str
    swing: str  # the approach's swing: "inplane" or "figure8"
    duration_s: float  # first to last row
    approach_duration_s: float  # the flip starts here
    contact_time_s: float  # the drone at the design's first-contact point
    disarm_time_s: float  # plan time of the disarm; nan when the flip fails
    binding_limit: str  # the approach limit that fixes the run-up ("speed", "acceleration", "tilt")
    brake_clears_branch: bool  # the rotors keep clear of the branch along the approach
    approach_peak_tilt_rad: float  # from vertical, of the flatness attitude
    max_tilt_rad: float  # drone.max_tilt_rad
    peak_speed_mps: float  # over the whole plan (flip rows are the model's prediction)
    max_speed_mps: float  # approach.max_speed_mps
    approach_peak_accel_mps2: float
    max_accel_mps2: float  # approach.max_accel_mps2
    approach_peak_thrust: float  # normalised; above 1 the plan asks more than full throttle
    hover_thrust: float  # normalised, drone plus kit
    flip_thrust: float  # normalised, the flip's set-point
    flip_peak_tension_n: float
    capstan_limit_n: float  # the flip MDP's m_w g exp(mu 2 pi n), n the turns left wound
    tension_margin: float  # capstan_limit / peak tension
    flip_success: bool  # the nominal rollout disarmed without a failure
    flip_failure: str  # '' or the cause
    joint_jump_m: float  # |approach end - flip start|; 0 by construction (checked)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class FlightPlan:
    """Time-stamped rows of the whole manoeuvre in one frame (T rows, batch (time) first)."""

    frame: str  # "ENU/FLU" (tetherperch's world) or "NED/FRD" (PX4's)
    time_s: np.ndarray  # (T,) from 0 at the start of the approach
    phase: np.ndarray  # (T,) str: approach segment names, "flip", "disarm"
    pos_m: np.ndarray  # (T, 3) CoM
    vel_mps: np.ndarray  # (T, 3)
    acc_mps2: np.ndarray  # (T, 3)
    euler_rad: np.ndarray  # (T, 3) roll, pitch, yaw (intrinsic z-y-x), roll unwrapped in time
    quat_wxyz: np.ndarray  # (T, 4) body in world, w >= 0
    thrust: np.ndarray  # (T,) collective thrust / max thrust, as PX4's attitude set-point
    summary: PlanSummary

    def columns(self) -> dict[str, np.ndarray]:
        """The plan as named columns of :data:`COLUMNS`, each (T,)."""
        arrays = [self.pos_m, self.vel_mps, self.acc_mps2, self.euler_rad, self.quat_wxyz]
        numeric = np.column_stack(arrays)
        names = [c for c in COLUMNS if c not in ("time_s", "phase", "thrust")]
        out: dict[str, np.ndarray] = {"time_s": self.time_s, "phase": self.phase}
        out.update({n: numeric[:, i] for i, n in enumerate(names)})
        out["thrust"] = self.thrust
        return out


def euler_zyx(quat_wxyz: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (T, 3) of quaternions (T, 4) (intrinsic z-y-x, PX4's Euler order).

    The roll is unwrapped along the rows, so the flip reads 0 -> pi without a jump at pi.
    """
    q = np.asarray(quat_wxyz, dtype=float)
    ypr = Rotation.from_quat(np.concatenate([q[:, 1:], q[:, :1]], axis=1)).as_euler("ZYX")
    rpy = ypr[:, ::-1].copy()
    rpy[:, 0] = np.unwrap(rpy[:, 0])
    return rpy


def flatness_attitude(
    acc_mps2: np.ndarray, yaw_rad: np.ndarray, mass_kg: float, gravity_mps2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Attitude and thrust that realise the accelerations (T, 3) (differential flatness).

    A multirotor's only translational control is thrust along body z, so the thrust vector is
    f = m (a + g e_z) and body z is f / |f|; body x is the yaw heading projected on the plane
    normal to body z (Mellinger & Kumar 2011, "Minimum snap trajectory generation and control
    for quadrotors", §III; the same map as the twin's SE(3) controller, twin/control.py).

    Returns:
        Quaternions (T, 4) wxyz of body FLU in ENU, and the thrust magnitude (T,) [N].
    """
    f = mass_kg * (np.asarray(acc_mps2, dtype=float) + np.array([0.0, 0.0, gravity_mps2]))
    thrust_n = np.linalg.norm(f, axis=1)
    z_b = f / thrust_n[:, None]
    x_c = np.column_stack([np.cos(yaw_rad), np.sin(yaw_rad), np.zeros_like(yaw_rad)])
    y_b = np.cross(z_b, x_c)
    y_b /= np.linalg.norm(y_b, axis=1)[:, None]
    x_b = np.cross(y_b, z_b)
    q = Rotation.from_matrix(np.stack([x_b, y_b, z_b], axis=2)).as_quat()
    q = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    return np.where(q[:, :1] < 0.0, -q, q), thrust_n


def nominal_flip_scenario(sc: Scenario) -> Scenario:
    """``sc`` with the flip's sensor noise and start scatter off: one deterministic rollout.

    With the scatter off the flip starts at rest at exactly (-L_free, -r + offset), where the
    approach's last hold ends, so the plan's position is continuous at the joint.
    """
    return sc.with_values(
        flip={
            "position_noise_std_m": 0.0,
            "start_position_jitter_m": 0.0,
            "start_velocity_jitter_mps": 0.0,
        }
    )


def flip_controller(name: str, sc: Scenario):
    """The flip controller ``name`` (``flip.controllers.controller_names``) for ``sc``.

    Raises:
        UserError: unknown name, or no trained policy to load.
    """
    from tetherperch.flip.controllers import controller_names, make_controller

    if name not in controller_names():
        raise UserError(f"--controller {name!r}: expected one of {', '.join(controller_names())}")

    if name == "baseline":
        return make_controller(name, sc)
    try:
        return make_controller(name, sc)
    except ImportError as exc:
        raise UserError(
            f"--controller policy: cannot load the policy (missing {exc.name or exc}); "
            "install the learn extras or use --controller baseline"
        ) from None


def _flip_rollout(nominal: Scenario, ctrl) -> tuple[FlipTrajectory, float]:
    """One nominal flip episode (seed 0; no randomness is left to draw) and its peak tension."""
    from tetherperch.flip.evaluate import run_episodes

    batch = run_episodes(nominal, ctrl, np.array([0]))
    assert batch.trajectory is not None
    return batch.trajectory, float(batch.peak_tension_n[0])


def _phases(ap: ApproachPlan) -> np.ndarray:
    """Segment name of each approach row; a name that comes back gets -2, -3 (the two
    holds); consecutive pieces of one move (the arc round the branch) share theirs."""
    names: list[str] = []
    seen: dict[str, int] = {}
    for k, seg in enumerate(ap.segments):
        if k and seg.name == ap.segments[k - 1].name:  # pieces of one move (the arc)
            names.append(names[-1])
            continue
        seen[seg.name] = seen.get(seg.name, 0) + 1
        names.append(seg.name if seen[seg.name] == 1 else f"{seg.name}-{seen[seg.name]}")
    starts = np.array([s.t0_s for s in ap.segments])
    idx = np.searchsorted(starts, ap.t_s, side="right") - 1
    return np.array(names, dtype=object)[idx]


def plan_flight(sc: Scenario, controller: str = "baseline", swing: str = "figure8") -> FlightPlan:
    """The whole manoeuvre for ``sc`` as one plan in ENU/FLU (§III-A approach, §III-B flip).

    Args:
        sc: the Scenario (approach, design, flip, drone, tether, world, control sections).
        controller: the flip controller, ``"baseline"`` or ``"policy"``.
        swing: the approach's swing, ``"inplane"`` (the paper's) or ``"figure8"`` (§V-E).

    Returns:
        The :class:`FlightPlan`: the approach at ``control.rate_hz``, then the flip and the
        disarmed tail at ``flip.control_rate_hz``, to the flip's t_max.

    Raises:
        UserError: unknown controller or no policy; ConfigError: an infeasible Scenario.
    """
    require_hover(sc)  # a drone that cannot lift itself and the kit has no plan (issue 18)
    nominal = nominal_flip_scenario(sc)
    ctrl = flip_controller(controller, nominal)  # a bad name fails before any work
    ap = plan_approach(sc, swing)
    traj, peak_tension = _flip_rollout(nominal, ctrl)
    d, g = sc.drone, sc.world.gravity_mps2
    # The kit hangs from the drone until the weight wraps: the approach carries its weight.
    carried_kg = d.mass_kg + sc.tether.kit_mass_kg
    q_app, thrust_app_n = flatness_attitude(ap.acc_mps2, ap.yaw_rad, carried_kg, g)

    t_flip0 = ap.segments[-1].t0_s + ap.segments[-1].duration_s
    k = traj.time_s.size
    x_last = ap.pos_m[-1, 0]
    pos_f = np.column_stack([np.full(k, x_last), traj.pos_m])
    vel_f = np.column_stack([np.zeros(k), traj.vel_mps])
    # The flip model records no acceleration: central differences of its velocity.
    acc_f = np.gradient(vel_f, traj.time_s, axis=0)
    disarmed = traj.time_s >= traj.disarm_time_s  # all False when it never disarms (nan)
    # Before the disarm the stack is sent the roll set-point; after it, nothing is sent and
    # the rows show the model's hanging roll. A stack holds row k's set-point from t_k to
    # t_k+1: that is the model's set-point of the step that starts at row k, which the
    # rollout records at the row that ends the step (k + 1).
    sp_next = np.append(traj.roll_setpoint_rad[1:], traj.roll_setpoint_rad[-1])
    thrust_next = np.append(traj.thrust_n[1:], traj.thrust_n[-1])
    # (the row that ends the last armed step records the disarmed thrust, 0)
    thrust_next = np.where(np.append(disarmed[1:], True), traj.thrust_n, thrust_next)
    roll_f = np.where(disarmed, traj.roll_rad, sp_next)
    q_f = quaternion_from_roll(roll_f)
    thrust_f_n = np.where(disarmed, 0.0, thrust_next)

    q = np.vstack([q_app, q_f])
    time_s = np.concatenate([ap.t_s, t_flip0 + traj.time_s])
    phase = np.concatenate(
        [_phases(ap), np.where(disarmed, "disarm", "flip").astype(object)]
    ).astype(str)
    pos = np.vstack([ap.pos_m, pos_f])
    vel = np.vstack([ap.vel_mps, vel_f])
    thrust = np.concatenate([thrust_app_n, thrust_f_n]) / d.max_thrust_n
    _require_setpoints(sc, time_s, phase, thrust, np.linalg.norm(vel, axis=1))

    tilt_app = np.arccos(np.clip(1.0 - 2.0 * (q_app[:, 1] ** 2 + q_app[:, 2] ** 2), -1.0, 1.0))
    limit = FlipParams.from_scenario(sc).capstan_limit_n  # the MDP's check, §III-A
    success = traj.failure == "" and np.isfinite(traj.disarm_time_s)
    summary = PlanSummary(
        controller=controller,
        swing=swing,
        duration_s=float(time_s[-1]),
        approach_duration_s=float(t_flip0),
        contact_time_s=float(ap.contact_time_s),
        disarm_time_s=float(t_flip0 + traj.disarm_time_s),
        binding_limit=ap.binding_limit,
        brake_clears_branch=bool(ap.brake_clears_branch),
        approach_peak_tilt_rad=float(tilt_app.max()),
        max_tilt_rad=d.max_tilt_rad,
        peak_speed_mps=float(np.linalg.norm(vel, axis=1).max()),
        max_speed_mps=sc.approach.max_speed_mps,
        approach_peak_accel_mps2=float(np.linalg.norm(ap.acc_mps2, axis=1).max()),
        max_accel_mps2=sc.approach.max_accel_mps2,
        approach_peak_thrust=float(thrust_app_n.max() / d.max_thrust_n),
        hover_thrust=carried_kg * g / d.max_thrust_n,
        flip_thrust=sc.flip.thrust_fraction,
        flip_peak_tension_n=peak_tension,
        capstan_limit_n=limit,
        tension_margin=limit / peak_tension if peak_tension > 0 else float("inf"),
        flip_success=bool(success),
        flip_failure=traj.failure or ("" if success else "no disarm by flip.t_max_s"),
        joint_jump_m=float(np.linalg.norm(ap.pos_m[-1] - pos_f[0])),
    )
    return FlightPlan(
        frame="ENU/FLU",
        time_s=time_s,
        phase=phase,
        pos_m=pos,
        vel_mps=vel,
        acc_mps2=np.vstack([ap.acc_mps2, acc_f]),
        euler_rad=euler_zyx(q),
        quat_wxyz=q,
        thrust=thrust,
        summary=summary,
    )


def _require_setpoints(
    sc: Scenario, time_s: np.ndarray, phase: np.ndarray, thrust: np.ndarray, speed: np.ndarray
) -> None:
    """Refuse a plan with a thrust set-point outside [0, 1] of full thrust or a speed past
    ``approach.max_speed_mps`` (the flip's fall included): a set-point PX4 cannot follow is
    not clipped into one it can (the plan would then not be the one checked), it is an
    error naming the binding limit (docs/assumptions.md, issue 18).

    Raises:
        ConfigError: naming drone.max_thrust_per_rotor_n or approach.max_speed_mps.
    """
    k = int(np.argmax(thrust))
    if not np.all(np.isfinite(thrust)) or thrust[k] > 1.0 or thrust.min() < 0.0:
        need = thrust[k] * sc.drone.max_thrust_n
        raise ConfigError(
            f"drone.max_thrust_per_rotor_n = {sc.drone.max_thrust_per_rotor_n:g}: the plan's "
            f"{phase[k]} at {time_s[k]:.2f} s needs {need:.3g} N, {thrust[k]:.3g} of full "
            f"thrust; expected set-points in [0, 1] (at least "
            f"{need / sc.drone.rotor_count:.3g} N per rotor)"
        )
    k = int(np.argmax(speed))
    limit = sc.approach.max_speed_mps
    if speed[k] > limit * (1.0 + LIMIT_TOLERANCE):
        raise ConfigError(
            f"approach.max_speed_mps = {limit:g}: the plan's {phase[k]} at {time_s[k]:.2f} s "
            f"moves at {speed[k]:.3g} m/s; expected at least {speed[k]:.3g} m/s"
        )


def _converted(plan: FlightPlan, frame: str, vec, quat) -> FlightPlan:
    q = quat(plan.quat_wxyz)
    return replace(
        plan,
        frame=frame,
        pos_m=vec(plan.pos_m),
        vel_mps=vec(plan.vel_mps),
        acc_mps2=vec(plan.acc_mps2),
        quat_wxyz=q,
        euler_rad=euler_zyx(q),
    )


def to_ned(plan: FlightPlan) -> FlightPlan:
    """The plan in PX4's conventions: world NED, body FRD (``frames``); thrust unchanged.

    Raises:
        ValueError: the plan is not in ENU/FLU.
    """
    if plan.frame != "ENU/FLU":
        raise ValueError(f"plan frame {plan.frame!r}: expected 'ENU/FLU'")
    return _converted(plan, "NED/FRD", enu_to_ned, flu_enu_to_frd_ned)


def to_enu(plan: FlightPlan) -> FlightPlan:
    """The plan back in tetherperch's ENU/FLU from PX4's NED/FRD.

    Raises:
        ValueError: the plan is not in NED/FRD.
    """
    if plan.frame != "NED/FRD":
        raise ValueError(f"plan frame {plan.frame!r}: expected 'NED/FRD'")
    return _converted(plan, "ENU/FLU", ned_to_enu, frd_ned_to_flu_enu)
