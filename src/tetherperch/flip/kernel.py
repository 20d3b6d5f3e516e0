"""The flip MDP's step compiled with numba: one env's control step as scalar code (§III-B).

This is THE implementation of the flip's sub-step loop (velocity Verlet, the rope's RATTLE
projection, the rate-limited roll lag: ``flip.dynamics``' module docstring) and of the rest
of an env step: the failure checks (``flip.checks``), the disarm test and the observation
(``flip.rules``), the rewards (``flip.rewards``), the counter-based noise and dropouts
(``flip.rng``, ``flip.randomize``) and the resets. The formulas that also have a numpy API
live in those modules as ``@shared`` functions (``flip.kernel_shared``), which this module
calls; what only the step needs (the sub-step loop, the dropout bursts, the bookkeeping of an
episode) is here.

Each env is one row of packed arrays that ``FlipCore`` owns (columns below): ``X`` float64
(the dynamic state, the episode's sums, the per-episode physics, the checks' rope kept for
the next step), ``F`` bool (disarmed, R2's latch, this frame dropped, that rope kept), ``K``
int64 (steps, dropout counters, failure code), ``U`` uint64 (seed key, episode number,
episode hash), ``W`` float64 (N, 2) (reward weights); the Scenario's numbers are one
float64 vector ``P`` (:func:`core_params`).

Bits: no fast-math, numpy's error model; each env's operations run in one order whatever
the batch, its block of :data:`BLOCK` envs or the thread count, so
``tests/test_flip_kernel.py`` replays recorded trajectories bit for bit
(``benchmarks/flip_golden.py``). Speed: a block's sub-steps, the rope at their end and the
step's draws run in phases over a scratch of one row per quantity (:func:`_substeps`,
:func:`_ends`, :func:`_draws`): the compiler turns the arithmetic into SIMD code, and libm's
atan2, sin, cos, log and pow are called one env after another, where the CPU overlaps them
(within one env each waits on the last). Every callee is inlined into its entry
(:data:`INLINE_THRESHOLD`). None of this changes an IEEE operation.
Compiled on the first call (:func:`compiled`), never at import, and kept in numba's on-disk
cache (:mod:`tetherperch.jit`, :func:`cache_dir`: a pickle; about 15 s of compile per
process without it, 1 s to load with it);
``NUMBA_DISABLE_JIT=1`` runs the same code as Python (slowly). Batches of at least
``PARALLEL_MIN_ENVS`` envs are spread over numba's threads (``numba.set_num_threads`` or
``NUMBA_NUM_THREADS``), a block at a time.
"""

from __future__ import annotations

import functools
import math
import sys
import types
from dataclasses import replace
from pathlib import Path

import numpy as np

from tetherperch import jit
from tetherperch.flip import kernel_shared, rewards, rules
from tetherperch.flip.checks import failure_of, outline, rope_at_body
from tetherperch.flip.dynamics import (
    FlipParams,
    FlipState,
    attachment,
    body_axes,
    next_setpoint,
    rest_height,
    roll_change,
    rope_arguments,
    rope_at_angle,
    start_point,
    start_rope,
)
from tetherperch.flip.rng import (
    STREAM_DROPOUT,
    STREAM_OBS,
    STREAM_RESET,
    box_muller,
    counter_base,
    episode_hash,
    normal_pair,
    pair_keys,
    pair_uniforms,
    uniform,
    uniform_key,
)

__all__ = [
    "NX",
    "PARALLEL_MIN_ENVS",
    "cache_dir",
    "compiled",
    "core_params",
    "step_states",
]

PARALLEL_MIN_ENVS = 1024  # smaller batches run on one thread (thread start-up costs more)
# LLVM's inliner threshold for the entries (jit.llvm_inlining): high enough that every
# callee of an entry is inlined (at 1500 env_step and _substeps stayed calls, at 3000 none
# did; LLVM's default is 250)
INLINE_THRESHOLD = 10_000

prange = range  # numba.prange in the parallel build (compiled())

# -- columns of X: the FlipState's numbers, then the core's per-env bookkeeping
S_PY, S_PZ, S_VY, S_VZ, S_ROLL, S_RATE, S_SP, S_THRUST = range(8)
S_BUDGET, S_PSI, S_FREE, S_TENSION, S_TIME = range(8, 13)
C_ENERGY, C_PEAK, C_DISARM_T, C_R2, C_DTARGET, C_DBRANCH = range(13, 19)
C_TARGET_Y, C_TARGET_Z, C_HELD_Y, C_HELD_Z, C_POWER = range(19, 24)
# the episode's physics (flip.randomize): mass, drag / mass, roll-lag gain, position noise
D_MASS, D_DRAG, D_GAIN, D_NOISE = range(24, 28)
# the rope at the state (cos, sin of the roll, straight length, gradient), as the checks
# read it and where the next step's first projection starts; kept while F_ROPE is set.
# Within advance, the sub-steps' own (c, s) and gradient.
R_COS, R_SIN, R_LINE, R_NY, R_NZ = range(28, 33)
# the position observed at the previous control step: what a dropped frame holds or predicts
# from, kept apart from C_HELD so that observing twice in one step gives the same numbers
C_LAST_Y, C_LAST_Z = range(33, 35)
# the sub-steps' work within advance: thrust / mass, the constraint velocity change summed
W_THRUST_ACC, W_IMPULSE = range(35, 37)
NX = 37
# envs whose sub-steps run in turn (_substeps): a block's rows stay in the L1 cache
BLOCK = 16
# -- rows of a block's scratch T (_substeps), each BLOCK floats, given as offsets into T:
# the state the sub-steps carry, then (within a sub-step) the drifted point q, the
# acceleration, the attachment point, |A|^2, the straight length, atan2's arguments and
# result, the roll change
(T_PY, T_PZ, T_VY, T_VZ, T_COS, T_SIN, T_NY, T_NZ, T_THRUST_ACC, T_DRAG, T_SP, T_ROLL,
 T_GAIN, T_PSI, T_BUDGET, T_IMPULSE, T_RATE, T_QY, T_QZ, T_AY, T_AZ, T_ATT_Y, T_ATT_Z,
 T_D2, T_LINE, T_ATAN_Y, T_ATAN_X, T_RAW, T_DROLL) = range(0, 29 * BLOCK, BLOCK)  # fmt: skip
# then what the env steps draw (_draws): the noise's uniforms, log and cos, its normals, R1
T_UNI_A, T_UNI_B, T_LOG_A, T_COS_B, T_N0, T_N1, T_R1 = range(29 * BLOCK, 36 * BLOCK, BLOCK)
NT = 36
# (row of T, column of X): what the sub-steps read, and what they write back
_T_IN = (
    (T_PY, S_PY), (T_PZ, S_PZ), (T_VY, S_VY), (T_VZ, S_VZ), (T_COS, R_COS), (T_SIN, R_SIN),
    (T_NY, R_NY), (T_NZ, R_NZ), (T_THRUST_ACC, W_THRUST_ACC), (T_DRAG, D_DRAG),
    (T_SP, S_SP), (T_ROLL, S_ROLL), (T_GAIN, D_GAIN), (T_PSI, S_PSI), (T_BUDGET, S_BUDGET),
    (T_IMPULSE, W_IMPULSE), (T_RATE, S_RATE),
)  # fmt: skip
_T_OUT = (
    (T_PY, S_PY), (T_PZ, S_PZ), (T_VY, S_VY), (T_VZ, S_VZ), (T_COS, R_COS), (T_SIN, R_SIN),
    (T_NY, R_NY), (T_NZ, R_NZ), (T_ROLL, S_ROLL), (T_PSI, S_PSI), (T_IMPULSE, W_IMPULSE),
    (T_RATE, S_RATE),
)  # fmt: skip
# F (bool), K (int64), U (uint64)
F_DISARMED, F_NEAR, F_DROPPED, F_ROPE = range(4)
NF = 4
K_STEPS, K_DROP_LEFT, K_DROPPED, K_DROP_BUDGET, K_FAILURE = range(5)
NK = 5
U_KEY, U_EPISODE, U_HASH = range(3)
NU = 3

# -- P: the Scenario's numbers (core_params)
P_DT, P_HALF, P_INV_DT, P_OFF_DT, P_MAX_DROLL, P_CDT, P_SUBSTEPS = range(7)
P_OFF, P_R, P_GRAVITY, P_MAX_STEP = range(7, 11)
P_HUB2, P_RB2, P_ARM, P_ROTOR_LO, P_ROTOR_HI, P_ROTOR_H, P_ROTOR_R, P_CAPSTAN = range(11, 19)
P_POS_TOL, P_ROLL_TOL, P_DISARM_SPEED, P_N_STEPS = range(19, 23)
P_T_MAX, P_T_I, P_ROPE_LENGTH, P_DRONE_SIZE, P_POWER_OFF, P_MAX_BURST = range(23, 29)
P_POS_JITTER, P_VEL_JITTER, P_SLACK, P_PREDICT_DROPPED = range(29, 33)
NP_ = 33

_OBS_KEYS = pair_keys(0)
_JITTER_KEYS = (pair_keys(0), pair_keys(1))
_DROPOUT_KEYS = (uniform_key(0), uniform_key(1))
_STREAM_OBS = np.uint64(STREAM_OBS)
_STREAM_RESET = np.uint64(STREAM_RESET)
_STREAM_DROPOUT = np.uint64(STREAM_DROPOUT)
_ZERO = np.uint64(0)


def core_params(
    p: FlipParams,
    *,
    t_max_s: float = math.nan,
    t_i_s: float = math.nan,
    rope_length_m: float = math.nan,
    drone_size_m: float = math.nan,
    power_off_w: float = math.nan,
    max_burst_steps: int = 0,
    predict_dropped: bool = False,
) -> np.ndarray:
    """The vector P of the kernel: ``p``'s numbers, each computed as the numpy code did,
    and the episode's (t_max, t_I, l_r, d_drone, the electrical power with thrust off, the
    longest dropout burst, whether a dropped frame's position is predicted with the velocity
    or held). ``FlipCore`` passes the episode's from its Scenario; left out
    (``dynamics.step``, which reads none of them) they are NaN, never a plausible number."""
    dt = p.dt_s
    out = np.zeros(NP_)
    out[P_DT], out[P_HALF], out[P_INV_DT] = dt, 0.5 * dt, 1.0 / dt
    out[P_OFF_DT], out[P_MAX_DROLL] = p.attach_offset_m / dt, p.max_roll_rate_rad_s * dt
    out[P_CDT], out[P_SUBSTEPS] = p.control_dt_s, p.substeps
    out[P_OFF], out[P_R], out[P_GRAVITY] = p.attach_offset_m, p.branch_radius_m, p.gravity_mps2
    out[P_MAX_STEP] = p.max_roll_step_rad
    geometry = outline(p)  # offset and r first: P_OFF, P_R above
    out[P_HUB2 : P_CAPSTAN + 1] = geometry[2:]
    out[P_POS_TOL] = p.success_position_tolerance_m
    out[P_ROLL_TOL], out[P_DISARM_SPEED] = p.success_roll_tolerance_rad, p.disarm_speed_mps
    out[P_N_STEPS], out[P_T_MAX], out[P_T_I] = p.n_steps, t_max_s, t_i_s
    out[P_ROPE_LENGTH], out[P_DRONE_SIZE] = rope_length_m, drone_size_m
    out[P_POWER_OFF], out[P_MAX_BURST] = power_off_w, max_burst_steps
    out[P_POS_JITTER], out[P_VEL_JITTER] = p.start_position_jitter_m, p.start_velocity_jitter_mps
    out[P_SLACK] = p.start_slack_m
    out[P_PREDICT_DROPPED] = float(predict_dropped)
    return out


# ------------------------------------------------------------------ the physics (§III-B)


@kernel_shared.shared
def _turn(c, s, droll):
    """(c, s) turned by ``droll``: cd = 1 - d2 (1/2 - d2/24), sd = droll (1 - d2 (1/6 -
    d2/120)), exact to 1e-14 for droll < 0.1."""
    d2 = droll * droll
    cd = 1.0 - (d2 * (-1.0 / 24.0) + 0.5) * d2
    sd = (1.0 - (d2 * (-1.0 / 120.0) + 1.0 / 6.0) * d2) * droll
    return c * cd - s * sd, s * cd + c * sd


@kernel_shared.scalar
def begin(P, X, i, disarmed, roll_step_rad, rope_kept) -> None:
    """Env i's set-point for its next control step and its sub-steps' start
    (:func:`advance`), into its row. Disarmed, the action ``roll_step_rad`` is ignored.
    ``rope_kept``: the row's R_ columns hold the rope at this state."""
    if not rope_kept:  # the rope at the state, for the first projection (RATTLE's old one)
        c, s, line, ny, nz, psi = rope_at_body(
            X[i, S_PY], X[i, S_PZ], X[i, S_ROLL], X[i, S_PSI], P[P_OFF], P[P_R]
        )
        X[i, R_COS], X[i, R_SIN], X[i, R_LINE], X[i, R_NY], X[i, R_NZ] = c, s, line, ny, nz
        X[i, S_PSI] = psi
    # Disarmed, the body swings to hang below its attachment point, through the same lag.
    if disarmed:
        X[i, S_SP] = math.pi + np.arctan2(X[i, R_NY], -X[i, R_NZ])
    else:
        X[i, S_SP] = next_setpoint(X[i, S_SP], roll_step_rad)
    X[i, W_THRUST_ACC] = X[i, S_THRUST] / X[i, D_MASS]
    X[i, W_IMPULSE] = 0.0
    X[i, S_RATE] = 0.0  # the last sub-step's roll change until _end


@kernel_shared.scalar
def _substeps(P, X, lo, hi, T) -> None:
    """The physics sub-steps of envs lo..hi-1 (:func:`advance`), in the block's scratch T.

    A sub-step waits on the one before it (the rope's sqrt and atan2, the projection's
    division), so each sub-step runs for every env of the block in turn. The block's state
    is copied into T, one row of :data:`BLOCK` envs per quantity (:data:`NT` rows), so that
    the compiler runs :func:`_kick` and :func:`_project` on several envs per SIMD
    instruction; libm's atan2 runs between them, one env at a time. Each env's operations
    are those of its own loop, in its order (IEEE: SIMD changes no bits).
    """
    m = hi - lo
    for k in range(m):
        for t, x in _T_IN:
            T[t + k] = X[lo + k, x]
    for _ in range(int(P[P_SUBSTEPS])):
        _kick(P, T, m)
        for k in range(m):
            T[T_RAW + k] = np.arctan2(T[T_ATAN_Y + k], T[T_ATAN_X + k])
        _project(P, T, m)
    for k in range(m):
        for t, x in _T_OUT:
            X[lo + k, x] = T[t + k]


@kernel_shared.scalar
def _kick(P, T, m) -> None:
    """A sub-step's first half for the m envs of T (:func:`_substeps`): the roll lag, the
    forces, the first half kick and drift, and the rope's arguments at the drifted point."""
    dt, half, r, off = P[P_DT], P[P_HALF], P[P_R], P[P_OFF]
    max_droll, gravity = P[P_MAX_DROLL], P[P_GRAVITY]
    for k in range(m):
        vy, vz, thrust_acc = T[T_VY + k], T[T_VZ + k], T[T_THRUST_ACC + k]
        droll = roll_change(T[T_SP + k], T[T_ROLL + k], T[T_GAIN + k], max_droll)
        c, s = _turn(T[T_COS + k], T[T_SIN + k], droll)
        # Forces: a = thrust/m (-s, c) - g z - k |v| v (drag at the sub-step start).
        kv = np.sqrt(vy * vy + vz * vz) * T[T_DRAG + k]
        ay = s * -thrust_acc - kv * vy
        az = c * thrust_acc - gravity - kv * vz
        # Velocity Verlet: v += a dt/2; q = p + v dt.
        vy += ay * half
        vz += az * half
        qy = vy * dt + T[T_PY + k]
        qz = vz * dt + T[T_PZ + k]
        # Rope at the attachment point A = q + off (s, -c): g = l - r psi (_project).
        att_y, att_z = attachment(qy, qz, c, s, off)
        d2, line, atan_y, atan_x = rope_arguments(att_y, att_z, r)
        T[T_COS + k], T[T_SIN + k], T[T_DROLL + k] = c, s, droll
        T[T_VY + k], T[T_VZ + k], T[T_AY + k], T[T_AZ + k] = vy, vz, ay, az
        T[T_QY + k], T[T_QZ + k], T[T_ATT_Y + k], T[T_ATT_Z + k] = qy, qz, att_y, att_z
        T[T_D2 + k], T[T_LINE + k], T[T_ATAN_Y + k], T[T_ATAN_X + k] = d2, line, atan_y, atan_x


@kernel_shared.scalar
def _project(P, T, m) -> None:
    """A sub-step's second half for the m envs of T (:func:`_substeps`), from the atan2 of
    :func:`_kick`'s arguments: the rope's projection, the second half kick, the pull-only
    velocity correction."""
    half, r, inv_dt, off_dt = P[P_HALF], P[P_R], P[P_INV_DT], P[P_OFF_DT]
    for k in range(m):
        g, psi, _, gy, gz = rope_at_angle(
            T[T_RAW + k], T[T_ATT_Y + k], T[T_ATT_Z + k], T[T_D2 + k], T[T_LINE + k],
            T[T_PSI + k], r,
        )  # fmt: skip
        ny, nz, c, s, droll = T[T_NY + k], T[T_NZ + k], T[T_COS + k], T[T_SIN + k], T[T_DROLL + k]
        # Unilateral rope, position: q -= mu n_old, mu = max(g - budget, 0) /
        # (grad . n_old), and the half-step velocity it implies, then the second half kick.
        g -= T[T_BUDGET + k]
        taut = 1.0 if g > 0.0 else 0.0
        mu = np.maximum(g, 0.0) / (gy * ny + gz * nz)
        py = T[T_QY + k] - mu * ny
        pz = T[T_QZ + k] - mu * nz
        mu *= inv_dt
        vy = T[T_VY + k] - mu * ny + T[T_AY + k] * half
        vz = T[T_VZ + k] - mu * nz + T[T_AZ + k] * half
        # Velocity: a taut rope stops the attachment point moving outwards (pull only);
        # A moves with v + (off droll/dt) (c, s).
        t1 = droll * off_dt
        vn = np.maximum((t1 * c + vy) * gy + (t1 * s + vz) * gz, 0.0) * taut
        T[T_PY + k], T[T_PZ + k], T[T_VY + k], T[T_VZ + k] = py, pz, vy - vn * gy, vz - vn * gz
        T[T_ROLL + k] += droll
        T[T_NY + k], T[T_NZ + k], T[T_PSI + k], T[T_RATE + k] = gy, gz, psi, droll
        T[T_IMPULSE + k] = T[T_IMPULSE + k] + mu + vn


@kernel_shared.scalar
def _ends(P, X, lo, hi, T) -> None:
    """The state of envs lo..hi-1 after their sub-steps: the rope at it (the R_ columns,
    from the roll itself: :func:`checks.rope_at_body`'s operations), the free length, the
    roll rate, the step's mean tension and the time. In phases over the block, as in
    :func:`_substeps`: libm's sin, cos and atan2 one env at a time, the arithmetic between
    them for every env of the block."""
    m, r, off = hi - lo, P[P_R], P[P_OFF]
    for k in range(m):
        T[T_COS + k], T[T_SIN + k] = body_axes(X[lo + k, S_ROLL])
    for k in range(m):
        # The rope at the final (projected) point: the free length budget + r psi is the
        # state's own, and the checks read the same numbers.
        att_y, att_z = attachment(X[lo + k, S_PY], X[lo + k, S_PZ], T[T_COS + k], T[T_SIN + k], off)
        d2, line, atan_y, atan_x = rope_arguments(att_y, att_z, r)
        T[T_ATT_Y + k], T[T_ATT_Z + k], T[T_D2 + k], T[T_LINE + k] = att_y, att_z, d2, line
        T[T_ATAN_Y + k], T[T_ATAN_X + k] = atan_y, atan_x
    for k in range(m):
        T[T_RAW + k] = np.arctan2(T[T_ATAN_Y + k], T[T_ATAN_X + k])
    for k in range(m):
        i = lo + k
        _, psi, line, gy, gz = rope_at_angle(
            T[T_RAW + k], T[T_ATT_Y + k], T[T_ATT_Z + k], T[T_D2 + k], T[T_LINE + k],
            X[i, S_PSI], r,
        )  # fmt: skip
        X[i, R_COS], X[i, R_SIN], X[i, R_LINE] = T[T_COS + k], T[T_SIN + k], line
        X[i, R_NY], X[i, R_NZ], X[i, S_PSI], X[i, S_FREE] = gy, gz, psi, X[i, S_BUDGET] + r * psi
        X[i, S_RATE] = X[i, S_RATE] / P[P_DT]
        X[i, S_TENSION] = X[i, D_MASS] * X[i, W_IMPULSE] / P[P_CDT]
        X[i, S_TIME] += P[P_CDT]


@kernel_shared.scalar
def advance(P, X, lo, hi, T) -> None:
    """One control step of the physics of envs lo..hi-1 (§III-B), in place, each row set up
    by :func:`begin`: physics_substeps sub-steps (in the block's scratch T, :data:`NT` x
    :data:`BLOCK` floats), then :func:`_ends`.

    ``flip.dynamics``' module docstring: velocity Verlet with the RATTLE projection of the
    pull-only rope, the set-point tracked by a rate-limited first-order lag, quadratic drag.
    Writes position, velocity, roll and its rate, tangent angle, free length, the mean
    tension of the step, the time and the rope at the new state (the R_ columns).
    """
    _substeps(P, X, lo, hi, T)
    _ends(P, X, lo, hi, T)


# ----------------------------------------------------------- one env's MDP step (§III-B)


@kernel_shared.scalar
def _dropouts(P, F, K, i, ep_hash) -> None:
    """Whether env i loses this frame's position: bursts of 1 .. max_burst frames, at most
    its budget of frames an episode, a burst only after a clean frame (flip.randomize)."""
    base = counter_base(ep_hash, np.uint64(K[i, K_STEPS]), _STREAM_DROPOUT)
    u0 = uniform(base, _DROPOUT_KEYS[0])
    u1 = uniform(base, _DROPOUT_KEYS[1])
    max_burst = int(P[P_MAX_BURST])
    burst = max(max_burst, 1)
    share = K[i, K_DROP_BUDGET] / int(P[P_N_STEPS])
    # Burst starts per clean frame so that the expected dropped share is the budget's.
    p_start = share / (0.5 * (1 + burst) * np.maximum(1.0 - share, 1e-9))
    room = K[i, K_DROP_BUDGET] - K[i, K_DROPPED]
    going = K[i, K_DROP_LEFT] > 0
    start = (not F[i, F_DROPPED]) and room > 0 and u0 < p_start and max_burst > 0
    length = min(1 + int(np.floor(u1 * burst)), room)
    if going:
        K[i, K_DROP_LEFT] -= 1
    elif start:
        K[i, K_DROP_LEFT] = length - 1
    else:
        K[i, K_DROP_LEFT] = 0
    F[i, F_DROPPED] = going or start
    if going or start:
        K[i, K_DROPPED] += 1


@kernel_shared.scalar
def observe(P, X, F, K, U, i, low, high, obs, j, randomize) -> None:
    """Env i's observation into ``obs[j]`` (5 float32): its position plus Gaussian noise (the
    counter-based stream of its episode and step), roll, velocity, clipped to the bounds;
    under randomisation a dropped frame (Fig. 8) has the last observed position carried on
    by the velocity over the control step (``learn.dropout_position = "predicted"``) or
    repeated (``"held"``)."""
    base = counter_base(U[i, U_HASH], np.uint64(K[i, K_STEPS]), _STREAM_OBS)
    n0, n1 = normal_pair(base, _OBS_KEYS[0], _OBS_KEYS[1])
    _observed(P, X, F, i, low, high, obs, j, randomize, n0, n1)


@kernel_shared.scalar
def _observed(P, X, F, i, low, high, obs, j, randomize, n0, n1) -> None:
    """:func:`observe` with the step's standard normals n0, n1 drawn."""
    oy = X[i, S_PY] + X[i, D_NOISE] * n0
    oz = X[i, S_PZ] + X[i, D_NOISE] * n1
    if randomize:
        if F[i, F_DROPPED] and P[P_PREDICT_DROPPED] != 0.0:
            oy = X[i, C_LAST_Y] + X[i, S_VY] * P[P_CDT]
            oz = X[i, C_LAST_Z] + X[i, S_VZ] * P[P_CDT]
        elif F[i, F_DROPPED]:
            oy, oz = X[i, C_LAST_Y], X[i, C_LAST_Z]
        X[i, C_HELD_Y], X[i, C_HELD_Z] = oy, oz
    obs[j, 0] = rules.bounded(np.float32(oy), low[0], high[0])
    obs[j, 1] = rules.bounded(np.float32(oz), low[1], high[1])
    obs[j, 2] = rules.bounded(np.float32(X[i, S_ROLL]), low[2], high[2])
    obs[j, 3] = rules.bounded(np.float32(X[i, S_VY]), low[3], high[3])
    obs[j, 4] = rules.bounded(np.float32(X[i, S_VZ]), low[4], high[4])


@kernel_shared.scalar
def _draws(P, X, K, U, baseline, lo, hi, T) -> None:
    """What the coming env steps of envs lo..hi-1 (:func:`env_step`) compute before any
    branch, into T: the observation's normals (:func:`observe`'s counter-based draw of the
    step's counter) and R1. In phases over the block, as in :func:`_substeps`: the hashes,
    then libm's log, cos and pow one env at a time."""
    m, n_steps = hi - lo, int(P[P_N_STEPS])
    for k in range(m):
        base = counter_base(U[lo + k, U_HASH], np.uint64(K[lo + k, K_STEPS] + 1), _STREAM_OBS)
        T[T_UNI_A + k], T[T_UNI_B + k] = pair_uniforms(base, _OBS_KEYS[0], _OBS_KEYS[1])
    for k in range(m):
        T[T_LOG_A + k] = np.log(T[T_UNI_A + k])
    for k in range(m):
        T[T_COS_B + k] = np.cos(T[T_UNI_B + k])
    for k in range(m):
        T[T_N0 + k], T[T_N1 + k] = box_muller(T[T_LOG_A + k], T[T_COS_B + k], T[T_UNI_B + k])
    for k in range(m):
        i, steps = lo + k, K[lo + k, K_STEPS] + 1
        T[T_R1 + k] = rewards.r1(
            X[i, S_ROLL], baseline[min(steps, n_steps) - 1], X[i, S_TIME], P[P_T_MAX], P[P_T_I]
        )


@kernel_shared.scalar
def env_step(P, X, F, K, U, W, i, low, high, obs, randomize, n0, n1, r1):
    """The rest of env i's control step (§III-B) after its physics (:func:`begin`,
    :func:`advance`) and its draws (:func:`_draws`: the observation's normals n0, n1 and
    R1): the checks, the disarm test, the rewards and the next observation (into
    ``obs[i]``). Returns (reward, r1, r2, this step's electrical energy, terminated,
    truncated).

    Checks: geometry only while armed (motors off, a touch harms nothing); the capstan always
    (a perch that slips is lost). Success disarms: thrust 0, the drone hangs to t_max.
    """
    disarmed = F[i, F_DISARMED]
    steps = K[i, K_STEPS] + 1
    K[i, K_STEPS] = steps
    if randomize:
        _dropouts(P, F, K, i, U[i, U_HASH])
    step_energy = X[i, C_POWER] * P[P_CDT]  # the thrust before this step's disarm
    X[i, C_ENERGY] += step_energy
    py, pz = X[i, S_PY], X[i, S_PZ]
    c, s, line, gy, gz = X[i, R_COS], X[i, R_SIN], X[i, R_LINE], X[i, R_NY], X[i, R_NZ]
    F[i, F_ROPE] = True  # advance left the rope at the state in R_
    code = failure_of(
        py, pz, c, s, line, gy, gz, X[i, S_TENSION], P[P_OFF], P[P_HUB2], P[P_RB2],
        P[P_ARM], P[P_ROTOR_LO], P[P_ROTOR_HI], P[P_ROTOR_H], P[P_ROTOR_R], P[P_CAPSTAN],
    )  # fmt: skip
    if disarmed and code != 1:
        code = 0
    X[i, C_PEAK] = np.maximum(X[i, C_PEAK], X[i, S_TENSION])
    d_target = rules.norm(X[i, S_PY] - X[i, C_TARGET_Y], X[i, S_PZ] - X[i, C_TARGET_Z])
    d_branch = rules.norm(X[i, S_PY] - 0.0, X[i, S_PZ] - 0.0)
    speed = rules.norm(X[i, S_VY] - 0.0, X[i, S_VZ] - 0.0)
    if (
        not disarmed
        and code == 0
        and rules.arrived_at(
            d_target, X[i, S_ROLL], speed, P[P_POS_TOL], P[P_ROLL_TOL], P[P_DISARM_SPEED]
        )
    ):
        X[i, S_THRUST] = 0.0
        F[i, F_DISARMED] = True
        X[i, C_DISARM_T] = X[i, S_TIME]
        X[i, C_POWER] = P[P_POWER_OFF]
    n_steps = int(P[P_N_STEPS])
    near = F[i, F_NEAR]
    r2 = rewards.r2(
        X[i, C_R2], X[i, C_DTARGET], d_target, X[i, C_DBRANCH], d_branch,
        P[P_ROPE_LENGTH], P[P_DRONE_SIZE], near,
    )  # fmt: skip
    F[i, F_NEAR] = rewards.near_case(d_target, P[P_DRONE_SIZE], near)
    X[i, C_R2], X[i, C_DTARGET], X[i, C_DBRANCH] = r2, d_target, d_branch
    K[i, K_FAILURE] = code
    terminated = code != 0
    truncated = steps >= n_steps and not terminated
    X[i, C_LAST_Y], X[i, C_LAST_Z] = X[i, C_HELD_Y], X[i, C_HELD_Z]
    _observed(P, X, F, i, low, high, obs, i, randomize, n0, n1)
    reward = rewards.weighted(r1, r2, W[i, 0], W[i, 1])
    return reward, r1, r2, step_energy, terminated, truncated


@kernel_shared.scalar
def env_reset(P, X, F, K, U, i, free_m, thrust_n, power_w, low, high, obs, j, randomize) -> None:
    """A new episode in env i (its key, episode and hash already set): the start of
    ``flip.dynamics.initial_state`` (L_free ``free_m``, thrust ``thrust_n``, jitter from the
    reset stream), its final point, zeroed sums, and its first observation into ``obs[j]``."""
    base = counter_base(U[i, U_HASH], _ZERO, _STREAM_RESET)
    n0, n1 = normal_pair(base, _JITTER_KEYS[0][0], _JITTER_KEYS[0][1])
    n2, n3 = normal_pair(base, _JITTER_KEYS[1][0], _JITTER_KEYS[1][1])
    py, pz, vy, vz = start_point(
        free_m, n0, n1, n2, n3, P[P_OFF], P[P_R], P[P_POS_JITTER], P[P_VEL_JITTER]
    )
    budget, psi, free = start_rope(py, pz, 0.0, P[P_SLACK], P[P_OFF], P[P_R])
    X[i, S_PY], X[i, S_PZ], X[i, S_VY], X[i, S_VZ] = py, pz, vy, vz
    X[i, S_ROLL], X[i, S_RATE], X[i, S_SP], X[i, S_THRUST] = 0.0, 0.0, 0.0, thrust_n
    X[i, S_BUDGET], X[i, S_PSI], X[i, S_FREE] = budget, psi, free
    X[i, S_TENSION], X[i, S_TIME] = 0.0, 0.0
    F[i, F_DISARMED], F[i, F_NEAR], F[i, F_DROPPED], F[i, F_ROPE] = False, False, False, False
    K[i, K_STEPS], K[i, K_DROP_LEFT], K[i, K_DROPPED], K[i, K_FAILURE] = 0, 0, 0, 0
    X[i, C_TARGET_Y] = P[P_R]
    X[i, C_TARGET_Z] = rest_height(budget, P[P_R], P[P_OFF])
    X[i, C_DTARGET] = rules.norm(py - X[i, C_TARGET_Y], pz - X[i, C_TARGET_Z])
    X[i, C_DBRANCH] = rules.norm(py - 0.0, pz - 0.0)
    X[i, C_R2], X[i, C_ENERGY], X[i, C_PEAK], X[i, C_DISARM_T] = 0.0, 0.0, 0.0, np.nan
    X[i, C_POWER] = power_w
    observe(P, X, F, K, U, i, low, high, obs, j, randomize)


# ---------------------------------------------------------------- the compiled entries


@kernel_shared.scalar
def _block(b, n):
    """The rows lo..hi-1 of block ``b`` of ``n`` envs (:data:`BLOCK` each, the last partial)."""
    return b * BLOCK, min(n, (b + 1) * BLOCK)


def _step_envs(
    P, X, F, K, U, W, actions, baseline, low, high, randomize,
    obs, reward, r1, r2, failure, disarmed, tension, energy, step_energy, time, term, trunc,
):  # fmt: skip
    """One control step of every env, in blocks of :data:`BLOCK` (:func:`begin`,
    :func:`advance`, :func:`_draws`, :func:`env_step`), each block with its scratch; the
    info arrays are written from the rows after it."""
    n = X.shape[0]
    for b in prange((n + BLOCK - 1) // BLOCK):
        lo, hi = _block(b, n)
        for i in range(lo, hi):
            step = rules.roll_step(actions[i], P[P_MAX_STEP])
            begin(P, X, i, F[i, F_DISARMED], step, F[i, F_ROPE])
        T = np.empty(NT * BLOCK)
        advance(P, X, lo, hi, T)
        _draws(P, X, K, U, baseline, lo, hi, T)
        for i in range(lo, hi):
            k = i - lo
            n0, n1, r1_i = T[T_N0 + k], T[T_N1 + k], T[T_R1 + k]
            out = env_step(P, X, F, K, U, W, i, low, high, obs, randomize, n0, n1, r1_i)
            reward[i], r1[i], r2[i], step_energy[i], term[i], trunc[i] = out
            failure[i] = K[i, K_FAILURE]
            disarmed[i] = F[i, F_DISARMED]
            tension[i], energy[i], time[i] = X[i, S_TENSION], X[i, C_ENERGY], X[i, S_TIME]


# what _episodes does to each env of idx (bits)
NEW_KEY, NEW_EPISODE, RESET, OBSERVE = 1, 2, 4, 8


def _episodes(
    P, X, F, K, U, idx, what, keys, free_m, thrust_n, power_w, low, high, obs, randomize
):  # fmt: skip
    """Episode bookkeeping of the envs ``idx`` (the bits of ``what``): NEW_KEY, the key
    ``keys[j]`` and episode 0, or NEW_EPISODE, the next episode of the env's key (either
    sets the episode's hash); RESET, :func:`env_reset` with ``free_m[j]``, ``thrust_n[j]``,
    ``power_w[j]``; OBSERVE (without RESET), :func:`observe`. Observations into ``obs[j]``."""
    for j in range(idx.shape[0]):
        i = idx[j]
        if what & NEW_KEY:
            U[i, U_KEY] = keys[j]
            U[i, U_EPISODE] = 0
        elif what & NEW_EPISODE:
            U[i, U_EPISODE] += np.uint64(1)
        if what & (NEW_KEY | NEW_EPISODE):
            U[i, U_HASH] = episode_hash(U[i, U_KEY], U[i, U_EPISODE])
        if what & RESET:
            env_reset(
                P, X, F, K, U, i, free_m[j], thrust_n[j], power_w[j], low, high, obs, j,
                randomize,
            )  # fmt: skip
        elif what & OBSERVE:
            observe(P, X, F, K, U, i, low, high, obs, j, randomize)


def _advance_envs(P, X, disarmed, roll_step_rad):
    """:func:`begin` and :func:`advance` for every row of X (the numpy API's dynamics.step)."""
    n = X.shape[0]
    for b in prange((n + BLOCK - 1) // BLOCK):
        lo, hi = _block(b, n)
        for i in range(lo, hi):
            begin(P, X, i, disarmed[i], roll_step_rad[i], False)
        advance(P, X, lo, hi, np.empty(NT * BLOCK))


def _sources() -> set[str]:
    """The files compiled in: this one, ``kernel_shared`` and each module with a shared
    function."""
    fns = kernel_shared.compiled_functions()
    return {sys.modules[fn.__module__].__file__ or "" for fn in fns} | {
        __file__,
        kernel_shared.__file__,
    }


def cache_dir() -> Path:
    """Where the compiled entries are cached (:func:`tetherperch.jit.cache_dir` of the files
    compiled in)."""
    return jit.cache_dir(_sources())


@functools.lru_cache(maxsize=1)
def compiled() -> types.SimpleNamespace:
    """The compiled entries (imports numba; each compiles on its first call, or loads from
    :func:`cache_dir`, about 15 s of CPU a process without it): ``step`` (serial),
    ``step_parallel`` (prange over envs), ``episodes``, ``advance`` and
    ``advance_parallel``."""
    kernel_shared.register()
    return jit.njit_entries(
        _sources(),
        {
            "step": (_step_envs, False),
            "step_parallel": (_step_envs, True),
            "episodes": (_episodes, False),
            "advance": (_advance_envs, False),
            "advance_parallel": (_advance_envs, True),
        },
        inline_threshold=INLINE_THRESHOLD,
    )


def step_states(params: FlipParams, state: FlipState, roll_step_rad) -> FlipState:
    """``flip.dynamics.step``: N flips advanced one control step by :func:`advance`."""
    n = state.n
    X = np.zeros((n, NX))
    X[:, S_PY : S_PZ + 1] = state.pos_m
    X[:, S_VY : S_VZ + 1] = state.vel_mps
    for col, arr in (
        (S_ROLL, state.roll_rad),
        (S_SP, state.roll_setpoint_rad),
        (S_THRUST, state.thrust_n),
        (S_BUDGET, state.rope_budget_m),
        (S_PSI, state.tangent_angle_rad),
        (S_TIME, state.time_s),
        (D_MASS, params.mass_kg),
        (D_DRAG, params.drag_per_mass_1_m),
        (D_GAIN, params.roll_lag_gain),
    ):
        X[:, col] = arr
    roll_step = np.ascontiguousarray(np.broadcast_to(np.asarray(roll_step_rad, float), (n,)))
    disarmed = np.ascontiguousarray(np.broadcast_to(state.disarmed, (n,)), dtype=bool)
    k = compiled()
    run = k.advance_parallel if n >= PARALLEL_MIN_ENVS else k.advance
    run(core_params(params), X, disarmed, roll_step)
    return replace(
        state,
        pos_m=X[:, S_PY : S_PZ + 1].copy(),
        vel_mps=X[:, S_VY : S_VZ + 1].copy(),
        roll_rad=X[:, S_ROLL].copy(),
        roll_rate_rad_s=X[:, S_RATE].copy(),
        roll_setpoint_rad=X[:, S_SP].copy(),
        tangent_angle_rad=X[:, S_PSI].copy(),
        free_length_m=X[:, S_FREE].copy(),
        tension_n=X[:, S_TENSION].copy(),
        time_s=X[:, S_TIME].copy(),
    )
