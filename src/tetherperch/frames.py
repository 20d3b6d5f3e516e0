"""Frame conventions: tetherperch's world (ENU, body FLU) and PX4's (NED, body FRD).

tetherperch works in the world frame of DESIGN.md: the branch axis is x, y horizontal, z up;
we name it ENU (x east along the branch, y north, z up) with the body frame FLU (forward,
left, up). PX4's local frame is NED (x north, y east, z down) with the body frame FRD
(forward, right, down). The two are related by fixed rotations:

    v_ned = P v_enu,    P = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
    R_ned_frd = P R_enu_flu D,    D = diag(1, -1, -1)

Both P and D are their own inverses, so every conversion is its own inverse too. A roll α
about the body x axis is the same number in both conventions (D R_x(α) D = R_x(α)); a drone
facing along the branch (east) has a PX4 yaw of +π/2. Quaternions are (w, x, y, z), the
order PX4 logs and takes them in.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

__all__ = [
    "ENU_TO_NED",
    "FLU_TO_FRD",
    "PLAN_BRANCH_HEADING_RAD",
    "about_down",
    "enu_to_ned",
    "flu_enu_to_frd_ned",
    "frd_ned_to_flu_enu",
    "ned_to_enu",
    "place_attitude_ned",
    "place_points_ned",
    "place_vectors_ned",
    "place_yaw_ned",
    "quaternion_from_roll",
]

ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v_enu: ArrayLike) -> np.ndarray:
    """World vectors (..., 3) from ENU to NED (positions, velocities, accelerations)."""
    return np.asarray(v_enu, dtype=float) @ ENU_TO_NED.T


def ned_to_enu(v_ned: ArrayLike) -> np.ndarray:
    """World vectors (..., 3) from NED to ENU (the same permutation: it is an involution)."""
    return np.asarray(v_ned, dtype=float) @ ENU_TO_NED.T


def _wxyz_to_rotation(q_wxyz: ArrayLike) -> Rotation:
    q = np.asarray(q_wxyz, dtype=float)
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


def _rotation_to_wxyz(r: Rotation) -> np.ndarray:
    q = r.as_quat()  # scalar last
    q = np.concatenate([q[..., 3:], q[..., :3]], axis=-1)
    # one sign for the double cover: w >= 0
    return np.where(q[..., :1] < 0.0, -q, q)


def _convert(q_wxyz: ArrayLike) -> np.ndarray:
    m = _wxyz_to_rotation(q_wxyz).as_matrix()
    return _rotation_to_wxyz(Rotation.from_matrix(ENU_TO_NED @ m @ FLU_TO_FRD))


def flu_enu_to_frd_ned(q_wxyz: ArrayLike) -> np.ndarray:
    """Attitude quaternions (..., 4) of body FLU in ENU to body FRD in NED (PX4's)."""
    return _convert(q_wxyz)


def frd_ned_to_flu_enu(q_wxyz: ArrayLike) -> np.ndarray:
    """Attitude quaternions (..., 4) of body FRD in NED (PX4's) to body FLU in ENU."""
    return _convert(q_wxyz)


def quaternion_from_roll(roll_rad: ArrayLike) -> np.ndarray:
    """FLU-in-ENU quaternions (N, 4) of the planar flip: a roll about the branch axis x.

    The body faces along the branch (+x); α = 0 upright, α = π upside down (DESIGN.md).
    """
    a = np.asarray(roll_rad, dtype=float)
    return _rotation_to_wxyz(
        Rotation.from_rotvec(np.stack([a, np.zeros_like(a), np.zeros_like(a)], axis=-1))
    )


# ---------------------------------------------------------------- the branch in PX4's local frame

#: Heading from north of the plan's branch axis (+x in ENU, the way the drone faces in the
#: flip): east, the plan's own east-west branch.
PLAN_BRANCH_HEADING_RAD = math.pi / 2


def about_down(angle_rad: float) -> np.ndarray:
    """The rotation (3, 3) by ``angle_rad`` about NED's down axis (a yaw: north towards east)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def place_vectors_ned(v_ned: ArrayLike, heading_rad: float) -> np.ndarray:
    """Plan NED vectors (..., 3) (velocities, accelerations) in a local NED frame whose branch
    axis heads ``heading_rad`` from north: v' = R_z(heading - π/2) v (the plan's branch runs
    east, :data:`PLAN_BRANCH_HEADING_RAD`)."""
    r = about_down(heading_rad - PLAN_BRANCH_HEADING_RAD)
    return np.asarray(v_ned, dtype=float) @ r.T


def place_points_ned(p_ned: ArrayLike, heading_rad: float, branch_ned_m: ArrayLike) -> np.ndarray:
    """Plan NED points (..., 3) (origin on the branch axis) in a local NED frame where the
    branch axis passes through ``branch_ned_m`` heading ``heading_rad`` from north:
    p' = R_z(heading - π/2) p + branch_ned_m."""
    return place_vectors_ned(p_ned, heading_rad) + np.asarray(branch_ned_m, dtype=float)


def place_attitude_ned(q_wxyz: ArrayLike, heading_rad: float) -> np.ndarray:
    """Attitudes (..., 4) of body FRD in the plan's NED, in the placed local NED: the same
    yaw turn applied in the world, q' = q_z(heading - π/2) ⊗ q, w >= 0. Body-frame angles
    (roll, pitch) are unchanged; only the yaw grows by heading - π/2."""
    turn = Rotation.from_rotvec([0.0, 0.0, heading_rad - PLAN_BRANCH_HEADING_RAD])
    return _rotation_to_wxyz(turn * _wxyz_to_rotation(q_wxyz))


def place_yaw_ned(yaw_rad: ArrayLike, heading_rad: float) -> np.ndarray:
    """Plan NED yaws (...,) in the placed local NED, wrapped to [-π, π) (PX4's range)."""
    yaw = np.asarray(yaw_rad, dtype=float) + (heading_rad - PLAN_BRANCH_HEADING_RAD)
    return (yaw + math.pi) % (2.0 * math.pi) - math.pi
