"""The flip's rules in one place (§III-B): what the flight computer observes, how an action
moves the roll set-point, and when the drone has arrived and may disarm.

The planar MDP (``flip.env``) and the MuJoCo twin's flip (``twin.phases``) both call these,
so the two models observe, steer and disarm by the same rules; only their physics differ.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from tetherperch.config import Scenario
from tetherperch.flip.dynamics import FlipParams, inverted_and_slow

__all__ = [
    "MAX_SPEED_MPS",
    "arrived",
    "distance_m",
    "observation",
    "observation_bounds",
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


def observation(pos_m: ArrayLike, roll_rad: ArrayLike, vel_mps: ArrayLike, low, high) -> np.ndarray:
    """The observation (N, 5) float32: the (y, z) position relative to the branch axis as the
    flight computer has it (noise and dropouts already applied by the caller), the roll, the
    (vy, vz) velocity; clipped to ``(low, high)``."""
    obs = np.column_stack([pos_m, roll_rad, vel_mps]).astype(np.float32)
    return np.minimum(np.maximum(obs, low), high)


def roll_step_rad(p: FlipParams, action) -> np.ndarray:
    """The roll set-point change of an action in [-1, 1] (clipped): action x
    ``flip.max_roll_step_rad`` (``dynamics.next_setpoint`` adds it and keeps the set-point
    within [-pi/2, 3 pi/2])."""
    return np.clip(np.asarray(action, dtype=float), -1.0, 1.0) * p.max_roll_step_rad


def distance_m(a_m: ArrayLike, b_m: ArrayLike) -> np.ndarray:
    """Distances (N,) between rows of (N, 2) points (b may broadcast)."""
    v = np.asarray(a_m, dtype=float) - np.asarray(b_m, dtype=float)
    return np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1])  # np.hypot is 5x slower


def arrived(p: FlipParams, d_target_m, roll_rad, speed_mps) -> np.ndarray:
    """The disarm test (§III-B): within ``flip.success_position_tolerance_m`` of the final
    point, the roll within ``flip.success_roll_tolerance_rad`` of pi and slower than
    ``flip.disarm_speed_mps`` (``speed_mps``: the drone's whole speed)."""
    near = np.asarray(d_target_m) < p.success_position_tolerance_m
    return near & inverted_and_slow(p, roll_rad, speed_mps)
