"""The flip's rules in one place (§III-B): what the flight computer observes, how an action
moves the roll set-point, and when the drone has arrived and may disarm.

The planar MDP (``flip.env``) and the MuJoCo twin's flip (``twin.phases``) both call these,
so the two models observe, steer and disarm by the same rules; only their physics differ.
The ``@shared`` cores are also what the compiled step (``flip.kernel``) runs, on one env's
scalars (``flip.kernel_shared``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from tetherperch.config import Scenario
from tetherperch.flip.dynamics import FlipParams, slow_and_inverted
from tetherperch.flip.kernel_shared import shared

__all__ = [
    "MAX_SPEED_MPS",
    "arrived",
    "arrived_at",
    "bounded",
    "distance_m",
    "norm",
    "observation",
    "observation_bounds",
    "roll_step",
    "roll_step_rad",
]

MAX_SPEED_MPS = 20.0  # observation bound only; the swing stays far below it


def observation_bounds(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 (5,) of the observation (y, z, roll, vy, vz): the tether plus the
    drone's size about the branch, the roll set-point's range, +-20 m/s."""
    lim = sc.tether.length_m + sc.drone.diagonal_m
    low = np.array([-lim, -lim, -0.5 * math.pi, -MAX_SPEED_MPS, -MAX_SPEED_MPS], dtype=np.float32)
    high = -low
    high[2] = 1.5 * math.pi
    return low, high


@shared
def bounded(x, low, high):
    """``x`` clipped to ``[low, high]`` (an observation's bounds)."""
    return np.minimum(np.maximum(x, low), high)


def observation(pos_m: ArrayLike, roll_rad: ArrayLike, vel_mps: ArrayLike, low, high) -> np.ndarray:
    """The observation (N, 5) float32: the (y, z) position relative to the branch axis as the
    flight computer has it (noise and dropouts already applied by the caller), the roll, the
    (vy, vz) velocity; clipped to ``(low, high)``."""
    return bounded(np.column_stack([pos_m, roll_rad, vel_mps]).astype(np.float32), low, high)


@shared
def roll_step(action, max_roll_step_rad: float):
    """The roll set-point change of an action: clip(action, -1, 1) x the maximum step."""
    return np.minimum(np.maximum(action, -1.0), 1.0) * max_roll_step_rad


def roll_step_rad(p: FlipParams, action) -> np.ndarray:
    """The roll set-point change of an action in [-1, 1] (clipped): action x
    ``flip.max_roll_step_rad`` (``dynamics.next_setpoint`` adds it and keeps the set-point
    within [-pi/2, 3 pi/2])."""
    return roll_step(np.asarray(action, dtype=float), p.max_roll_step_rad)


@shared
def norm(dy, dz):
    """Length of (dy, dz)."""
    return np.sqrt(dy * dy + dz * dz)  # np.hypot is 5x slower


def distance_m(a_m: ArrayLike, b_m: ArrayLike) -> np.ndarray:
    """Distances (N,) between rows of (N, 2) points (b may broadcast)."""
    v = np.asarray(a_m, dtype=float) - np.asarray(b_m, dtype=float)
    return norm(v[:, 0], v[:, 1])


@shared
def arrived_at(d_target_m, roll_rad, speed_mps, position_tolerance, roll_tolerance, disarm_speed):
    """:func:`arrived` with its tolerances as numbers."""
    near = d_target_m < position_tolerance
    return near & slow_and_inverted(roll_rad, speed_mps, roll_tolerance, disarm_speed)


def arrived(p: FlipParams, d_target_m, roll_rad, speed_mps) -> np.ndarray:
    """The disarm test (§III-B): within ``flip.success_position_tolerance_m`` of the final
    point, the roll within ``flip.success_roll_tolerance_rad`` of pi and slower than
    ``flip.disarm_speed_mps`` (``speed_mps``: the drone's whole speed)."""
    return arrived_at(
        np.asarray(d_target_m),
        np.asarray(roll_rad),
        np.asarray(speed_mps),
        p.success_position_tolerance_m,
        p.success_roll_tolerance_rad,
        p.disarm_speed_mps,
    )
