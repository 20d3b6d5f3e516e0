"""Recordings of what the commands fly: a twin mission, a flip episode, a flight plan.

Each function turns one command's result into a
:class:`~tetherperch.record.recording.Recording`, sample for sample as the command keeps it:

- :func:`from_mission`: the twin's run (``simulate``), its samples at ``flip.control_rate_hz``
  (twin/recorder.py): MuJoCo's pose, velocities, each rotor's thrust, the rope's capsule
  ends, the weight and the penetrating contacts.
- :func:`from_flip`: the flip MDP's recorded episode (``flip``, §III-B): the planar state in
  the y-z plane (x = 0), the collective thrust, the straight rope from the tether point to
  where it leaves the branch (the MDP's taut rope, flip/dynamics.py); no weight, no contacts.
- :func:`from_plan`: the plan's rows (``plan``): the set-points the drone is sent, the
  collective thrust as newtons; no rope, no weight, no contacts.

Where a source keeps the attitude but not its rate (flip, plan), the angular velocity is
the rotation from each sample to the next over their time step.
"""

from __future__ import annotations

import math

import numpy as np

from tetherperch.config import Scenario
from tetherperch.record.recording import (
    CONTACT_KINDS,
    Recording,
    angular_velocity_world,
    world_from_body,
)

__all__ = ["contact_kinds", "from_flip", "from_mission", "from_plan"]


def _common(sc: Scenario) -> dict:
    return {
        "branch_radius_m": sc.branch.radius_m,
        "branch_length_m": sc.twin.branch_length_m,
        "tether_offset_m": sc.drone.attach_offset_m,
        "weight_radius_m": sc.tether.weight_radius_m,
    }


def contact_kinds(tm, geoms: np.ndarray) -> np.ndarray:
    """(C,) the :data:`CONTACT_KINDS` index of each contact's geom pair ``geoms`` (C, 2) in
    the twin ``tm`` (a ``TwinModel``), as float (a column of :attr:`Recording.contacts`)."""
    from tetherperch.twin import sim

    branch, hub, rotor, rope = sim.BRANCH, sim.HUB, sim.ROTOR, sim.CAPSULE
    cls = sim.geom_kinds(tm)
    cls[cls == sim.WEIGHT] = rope  # the weight counts as the rope
    a, b = cls[geoms[:, 0]], cls[geoms[:, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    kinds = np.full(len(a), float(CONTACT_KINDS.index("other")))
    kinds[(lo == branch) & (hi == rope)] = CONTACT_KINDS.index("rope_on_branch")
    kinds[(lo == branch) & ((hi == hub) | (hi == rotor))] = CONTACT_KINDS.index("drone_on_branch")
    kinds[(lo == rotor) & (hi == rope)] = CONTACT_KINDS.index("rotor_on_rope")
    kinds[(lo == rope) & (hi == rope)] = CONTACT_KINDS.index("rope_on_rope")
    return kinds


def from_mission(run, sc: Scenario, tm=None, **metadata: str) -> Recording:
    """The twin's run ``run`` (a ``MissionRun`` flown with its frames kept, as ``simulate``
    keeps its first run) of Scenario ``sc``; ``tm`` its ``TwinModel`` (built when None).

    Raises:
        ValueError: the run was flown without frames (no rope and contacts per sample).
    """
    from tetherperch.twin.recorder import Phase

    s = run.series
    n = s.t_s.size
    if s.sample_rope_m.shape[0] != n:
        raise ValueError("record: the run kept no rope per sample (flown with frames=False)")
    if tm is None:
        from tetherperch.twin.model import build_model

        tm = build_model(sc)
    c = s.contacts
    contacts = np.column_stack([c[:, :4], contact_kinds(tm, c[:, 4:6].astype(int))])
    return Recording(
        source="simulate",
        t_s=s.t_s,
        phase=tuple(Phase(int(p)).label for p in s.phase),
        pos_m=s.pos_m,
        quat_wxyz=s.quat_wxyz,
        vel_mps=s.vel_mps,
        omega_rad_s=world_from_body(s.quat_wxyz, s.omega_rad_s),
        thrust_n=s.rotor_thrust_n,
        thrust_labels=tuple(f"rotor{i}" for i in range(s.rotor_thrust_n.shape[1])),
        rope_m=s.sample_rope_m,
        weight_m=s.weight_pos_m,
        outcome=str(run.outcome),
        contacts=contacts,
        metadata=tuple({"seed": str(run.seed), "swing": run.swing, **metadata}.items()),
        **_common(sc),
    )


def from_flip(traj, sc: Scenario, **metadata: str) -> Recording:
    """The flip MDP's recorded episode ``traj`` (a ``FlipTrajectory``) of Scenario ``sc``."""
    from tetherperch.flip.dynamics import FlipParams, rope_geometry
    from tetherperch.frames import quaternion_from_roll

    p = FlipParams.from_scenario(sc)
    n = traj.time_s.size
    zeros = np.zeros((n, 1))
    pos = np.hstack([zeros, traj.pos_m])
    s, c = np.sin(traj.roll_rad), np.cos(traj.roll_rad)
    attach = traj.pos_m + p.attach_offset_m * np.column_stack([s, -c])  # body z = (-s, c)
    hint = np.mod(np.arctan2(attach[:, 1], attach[:, 0]), 2.0 * math.pi)
    _, psi, _, _ = rope_geometry(attach, hint, p.branch_radius_m)
    leave = p.branch_radius_m * np.column_stack([np.cos(psi), np.sin(psi)])
    rope = np.stack([np.hstack([zeros, attach]), np.hstack([zeros, leave])], axis=1)
    quat = quaternion_from_roll(traj.roll_rad)
    ended = "disarmed" if math.isfinite(traj.disarm_time_s) else "no_disarm"
    outcome = traj.failure or ended
    return Recording(
        source="flip",
        t_s=traj.time_s,
        phase=("flip",) * n,
        pos_m=pos,
        quat_wxyz=quat,
        vel_mps=np.hstack([zeros, traj.vel_mps]),
        omega_rad_s=angular_velocity_world(traj.time_s, quat),
        thrust_n=traj.thrust_n.reshape(n, 1),
        thrust_labels=("collective",),
        rope_m=rope,
        weight_m=np.full((n, 3), np.nan),
        outcome=outcome,
        metadata=tuple(metadata.items()),
        **_common(sc),
    )


def from_plan(plan, sc: Scenario, **metadata: str) -> Recording:
    """The flight plan ``plan`` (a ``FlightPlan``, either frame) of Scenario ``sc``."""
    from tetherperch.mission import to_enu

    if plan.frame != "ENU/FLU":
        plan = to_enu(plan)
    n = plan.time_s.size
    sm = plan.summary
    outcome = "disarmed" if sm.flip_success else (sm.flip_failure or "no_disarm")
    return Recording(
        source="plan",
        t_s=plan.time_s,
        phase=tuple(str(x) for x in plan.phase),
        pos_m=plan.pos_m,
        quat_wxyz=plan.quat_wxyz,
        vel_mps=plan.vel_mps,
        omega_rad_s=angular_velocity_world(plan.time_s, plan.quat_wxyz),
        thrust_n=(plan.thrust * sc.drone.max_thrust_n).reshape(n, 1),
        thrust_labels=("collective",),
        rope_m=np.zeros((n, 0, 3)),
        weight_m=np.full((n, 3), np.nan),
        outcome=outcome,
        metadata=tuple({"controller": sm.controller, "swing": sm.swing, **metadata}.items()),
        **_common(sc),
    )
