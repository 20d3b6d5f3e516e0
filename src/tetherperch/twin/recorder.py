"""What a run in the twin keeps: samples at the flip's control rate and animation frames.

:class:`Recorder` is filled by the phases (twin/phases.py) as they fly; :meth:`series`
freezes it into a :class:`Series` of arrays (time first) that the figures, the CSV and the
animation read, and the run's MCAP recording (record/twin.py) reads the rest: the attitude,
the velocities, each rotor's thrust and, with the frames, the rope and the contacts at every
sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

__all__ = ["PHASES", "Phase", "Recorder", "Series"]


class Phase(IntEnum):
    """The mission's phases, in flight order (``Series.phase`` holds their values)."""

    APPROACH = 0  # hold, descend, the wind-up and throw, until the rope first touches
    WRAP = 1  # from the first touch to the end of the wrap hover
    TO_FLIP = 2  # round the branch to the flip start, and the hold there
    FLIP = 3  # the flip controller's roll set-points, until the disarm
    HANG = 4  # thrust off, hanging from the wrap

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", "-")


#: Phase names by value (the figures' legend).
PHASES: tuple[str, ...] = tuple(p.label for p in Phase)


@dataclass(frozen=True)
class Series:
    """A run's samples (T rows at ``flip.control_rate_hz``) and frames (F)."""

    t_s: np.ndarray  # (T,) mission time
    phase: np.ndarray  # (T,) Phase values
    pos_m: np.ndarray  # (T, 3) drone CoM
    setpoint_m: np.ndarray  # (T, 3) the position set-point (nan while the flip flies roll)
    roll_rad: np.ndarray  # (T,) unwrapped
    roll_setpoint_rad: np.ndarray  # (T,) the flip's roll set-point (nan outside the flip)
    pitch_rad: np.ndarray  # (T,)
    thrust_n: np.ndarray  # (T,) collective
    weight_pos_m: np.ndarray  # (T, 3)
    frame_t_s: np.ndarray  # (F,) times of the kept frames
    frame_qpos: np.ndarray  # (F, nq) MuJoCo positions, for the animation
    rope_m: np.ndarray  # (F, N + 1, 3) the rope's end points (tether point ... weight)
    quat_wxyz: np.ndarray  # (T, 4) the drone's attitude, MuJoCo's free-joint quaternion
    vel_mps: np.ndarray  # (T, 3) CoM velocity, world frame
    omega_rad_s: np.ndarray  # (T, 3) angular velocity, body frame
    rotor_thrust_n: np.ndarray  # (T, R) each rotor's thrust being applied (actuator order)
    sample_rope_m: np.ndarray  # (T, N + 1, 3) the rope at each sample (T = 0 without frames)
    contacts: np.ndarray  # (C, 6) sample row, point xyz, geom ids (C = 0 without frames)


def roll_rad(rot) -> float:
    """Roll alpha of DESIGN.md from a row-major rotation (9,): body z = (-sin a, cos a)."""
    return math.atan2(-rot[5], rot[8])


def pitch_rad(rot) -> float:
    """Pitch of the body (ZYX Euler) from a row-major rotation (9,)."""
    return -math.asin(min(1.0, max(-1.0, rot[6])))


class Recorder:
    """Collects a run's samples and, when ``frame_rate_hz`` > 0, its frames and the rope and
    contacts at every sample (what a recording shows; the batch's other runs skip them)."""

    def __init__(self, frame_rate_hz: float = 0.0) -> None:
        self.frame_rate_hz = frame_rate_hz
        self._rows: list[tuple] = []
        self._frames: list[tuple] = []
        self._ropes: list[np.ndarray] = []
        self._contacts: list[np.ndarray] = []
        self._roll = 0.0  # unwrapped roll
        self._roll_prev = 0.0

    def sample(
        self, sim, phase: Phase, setpoint_m, thrust_n: float, roll_setpoint_rad: float = math.nan
    ) -> None:
        """One row now: the drone, its position set-point (None while the flip flies roll),
        the collective thrust and the flip's roll set-point."""
        pos, vel, rot, omega = sim.drone()
        q = sim.tm.free_qpos
        r = roll_rad(rot)
        self._roll += (r - self._roll_prev + math.pi) % (2.0 * math.pi) - math.pi
        self._roll_prev = r
        sp = (math.nan,) * 3 if setpoint_m is None else tuple(setpoint_m)
        self._rows.append(
            (
                sim.time_s,
                int(phase),
                pos,
                sp,
                self._roll,
                roll_setpoint_rad,
                pitch_rad(rot),
                thrust_n,
                sim.weight_pos(),
                tuple(sim.d.qpos[q + 3 : q + 7]),
                vel,
                omega,
                sim.d.ctrl.copy(),
            )
        )
        if self.frame_rate_hz <= 0.0:
            return
        if sim.time_s >= len(self._frames) / self.frame_rate_hz:
            self._frames.append((sim.time_s, sim.d.qpos.copy(), sim.rope_ends()))
        self._ropes.append(sim.rope_ends())
        self._contacts.append(_contact_rows(sim.d, len(self._rows) - 1))

    def series(self, nq: int, n_points: int) -> Series:
        """The samples and frames as arrays."""
        cols = list(zip(*self._rows, strict=True)) if self._rows else [()] * 13
        fr = self._frames
        n_rotors = len(self._rows[0][12]) if self._rows else 0
        return Series(
            t_s=np.asarray(cols[0], dtype=float),
            phase=np.asarray(cols[1], dtype=int),
            pos_m=np.asarray(cols[2], dtype=float).reshape(-1, 3),
            setpoint_m=np.asarray(cols[3], dtype=float).reshape(-1, 3),
            roll_rad=np.asarray(cols[4], dtype=float),
            roll_setpoint_rad=np.asarray(cols[5], dtype=float),
            pitch_rad=np.asarray(cols[6], dtype=float),
            thrust_n=np.asarray(cols[7], dtype=float),
            weight_pos_m=np.asarray(cols[8], dtype=float).reshape(-1, 3),
            frame_t_s=np.array([f[0] for f in fr], dtype=float),
            frame_qpos=np.array([f[1] for f in fr], dtype=float).reshape(len(fr), nq),
            rope_m=np.array([f[2] for f in fr], dtype=float).reshape(len(fr), n_points, 3),
            quat_wxyz=np.asarray(cols[9], dtype=float).reshape(-1, 4),
            vel_mps=np.asarray(cols[10], dtype=float).reshape(-1, 3),
            omega_rad_s=np.asarray(cols[11], dtype=float).reshape(-1, 3),
            rotor_thrust_n=np.asarray(cols[12], dtype=float).reshape(len(self._rows), n_rotors),
            sample_rope_m=np.array(self._ropes, dtype=float).reshape(-1, n_points, 3),
            contacts=np.concatenate([np.zeros((0, 6)), *self._contacts]),
        )


def _contact_rows(d, row: int) -> np.ndarray:
    """(K, 6) the penetrating contacts of MuJoCo data ``d`` now: ``row``, point, geom ids."""
    n = d.ncon
    if n == 0:
        return np.zeros((0, 6))
    c = d.contact
    keep = c.dist[:n] < 0.0
    k = int(keep.sum())
    return np.column_stack([np.full(k, float(row)), c.pos[:n][keep], c.geom[:n][keep]])
