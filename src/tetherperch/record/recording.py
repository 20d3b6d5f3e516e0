"""A run as a recording shows it: T samples of the drone, the rope and the contacts.

:class:`Recording` is what ``simulate``, ``flip`` and ``plan`` hand to the MCAP writer
(record/mcap_file.py), whatever flew it: the twin's mission (record/sources.py
``from_mission``), the flip MDP's episode (``from_flip``) or the flight plan's rows
(``from_plan``). Everything is in tetherperch's world frame, which is ROS's ENU with the
body FLU (REP-103; frames.py): x along the branch axis, y horizontal, z up, the origin on the
branch axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["CONTACT_KINDS", "Recording", "angular_velocity_world", "world_from_body"]

#: What touches what, by the index that :attr:`Recording.contacts` carries.
CONTACT_KINDS: tuple[str, ...] = (
    "rope_on_branch",  # a capsule or the weight on the branch: the wrap
    "drone_on_branch",  # the hub or a rotor disc on the branch: a branch strike
    "rotor_on_rope",  # a rotor disc on a capsule or the weight: a propeller strike
    "rope_on_rope",  # capsules, or the weight and a capsule: the rope touching itself
    "other",  # anything else (the floor)
)


@dataclass(frozen=True)
class Recording:
    """T samples of one run, time first, and what stays fixed over it (SI units, ENU/FLU)."""

    source: str  # the command that flew it: "simulate", "flip" or "plan"
    t_s: np.ndarray  # (T,) increasing, from the run's start
    phase: tuple[str, ...]  # (T,) the phase of each sample
    pos_m: np.ndarray  # (T, 3) the drone's CoM
    quat_wxyz: np.ndarray  # (T, 4) the body (FLU) in the world, (w, x, y, z)
    vel_mps: np.ndarray  # (T, 3) CoM velocity, world frame
    omega_rad_s: np.ndarray  # (T, 3) angular velocity, world frame
    thrust_n: np.ndarray  # (T, K) the thrusts named by ``thrust_labels``
    thrust_labels: tuple[str, ...]  # (K,) "rotor0", ... or "collective"
    rope_m: np.ndarray  # (T, P, 3) the rope from the tether point on (P = 0: none)
    weight_m: np.ndarray  # (T, 3) the weight's centre (nan rows: not modelled)
    outcome: str  # how the run ended: a mission outcome, a flip failure, "disarmed"
    branch_radius_m: float
    branch_length_m: float  # the piece of branch drawn, centred on the origin, along x
    tether_offset_m: float  # the tether point below the CoM along body z
    weight_radius_m: float
    #: (C, 5) sample row, point xyz, CONTACT_KINDS index, by row; None: not modelled
    contacts: np.ndarray | None = None
    metadata: tuple[tuple[str, str], ...] = ()  # (key, value) pairs for the file's metadata

    def __post_init__(self) -> None:
        n = self.t_s.shape[0]
        shapes = {
            "pos_m": (self.pos_m, (n, 3)),
            "quat_wxyz": (self.quat_wxyz, (n, 4)),
            "vel_mps": (self.vel_mps, (n, 3)),
            "omega_rad_s": (self.omega_rad_s, (n, 3)),
            "weight_m": (self.weight_m, (n, 3)),
        }
        for name, (a, shape) in shapes.items():
            if a.shape != shape:
                raise ValueError(f"Recording.{name}: shape {a.shape}, expected {shape}")
        if len(self.phase) != n or self.thrust_n.shape != (n, len(self.thrust_labels)):
            raise ValueError("Recording: phase and thrust_n need one row per sample")
        if self.rope_m.ndim != 3 or self.rope_m.shape[0] != n or self.rope_m.shape[2] != 3:
            raise ValueError(f"Recording.rope_m: shape {self.rope_m.shape}, expected (T, P, 3)")
        if n and not np.all(np.diff(self.t_s) > 0.0):
            raise ValueError("Recording.t_s: expected strictly increasing times")
        c = self.contacts
        if c is not None and (c.ndim != 2 or c.shape[1] != 5 or np.any(np.diff(c[:, 0]) < 0)):
            raise ValueError(f"Recording.contacts: shape {c.shape}, expected (C, 5) by row")

    @property
    def samples(self) -> int:
        return int(self.t_s.shape[0])


def world_from_body(quat_wxyz: np.ndarray, v_body: np.ndarray) -> np.ndarray:
    """Body vectors (T, 3) in the world, rotated by the attitudes ``quat_wxyz`` (T, 4)."""
    q = np.asarray(quat_wxyz, dtype=float)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply(np.asarray(v_body, dtype=float))


def angular_velocity_world(t_s: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """(T, 3) world angular velocity from attitudes sampled at ``t_s``: the rotation from
    each sample to the next over the time between them (the last repeats the one before),
    for sources that record the attitude but not its rate (the flip MDP, the plan)."""
    q = np.asarray(quat_wxyz, dtype=float)
    n = q.shape[0]
    if n < 2:
        return np.zeros((n, 3))
    r = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    step = (r[1:] * r[:-1].inv()).as_rotvec()  # world frame: q_{k+1} = dq q_k
    w = step / np.diff(np.asarray(t_s, dtype=float))[:, None]
    return np.vstack([w, w[-1:]])
