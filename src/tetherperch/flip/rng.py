"""Counter-based random numbers: draws are a hash of (seed, episode, step, stream) per env.

Env i of a batch then draws exactly what a single env with the same seed draws, in any
batch layout, without a Python loop over envs (a numpy Generator per env would need one).
The hash is splitmix64's finaliser; normals come from Box-Muller.

The hash and the draws are :func:`~tetherperch.flip.kernel_shared.shared` functions: the
numpy API below runs them on arrays, the compiled step (``flip.kernel``) on one env's
scalars, with the same bits.
"""

from __future__ import annotations

import math

import numpy as np

from tetherperch.flip.kernel_shared import shared

__all__ = [
    "STREAM_DOMAIN",
    "STREAM_DROPOUT",
    "STREAM_OBS",
    "STREAM_RESET",
    "as_keys",
    "box_muller",
    "counter_base",
    "counter_normals",
    "counter_uniforms",
    "episode_hash",
    "normal_pair",
    "pair_keys",
    "pair_uniforms",
    "uniform",
    "uniform_key",
]

# start jitter, observation noise, per-episode randomisation, per-step mocap dropouts
STREAM_RESET, STREAM_OBS, STREAM_DOMAIN, STREAM_DROPOUT = 0, 1, 2, 3
_U64 = np.uint64
# uint64 constants as np.uint64: numba would turn uint64 op int64 into int64 or float64
_S11, _S27, _S30, _S31 = _U64(11), _U64(27), _U64(30), _U64(31)
_MIX1, _MIX2 = _U64(0xBF58476D1CE4E5B9), _U64(0x94D049BB133111EB)
_SEED_XOR, _GOLDEN = _U64(0x5DEECE66D), _U64(0x9E3779B97F4A7C15)
_ONE, _FOUR = _U64(1), _U64(4)
_ULP = 2.0**-53  # (u >> 11) * 2^-53: a uniform in [0, 1) from 53 random bits
_TWO_PI_ULP = 2.0 * math.pi * 2.0**-53


@shared
def _mix(x):
    """splitmix64 finaliser: a bijective, well-mixing hash of uint64 (arrays or scalars)."""
    x = (x ^ (x >> _S30)) * _MIX1
    x = (x ^ (x >> _S27)) * _MIX2
    return x ^ (x >> _S31)


@shared
def episode_hash(keys, episodes):
    """One uint64 per env for (seed key, episode number)."""
    return _mix(_mix(keys ^ _SEED_XOR) ^ (episodes * _GOLDEN))


@shared
def counter_base(ep_hash, counter, stream):
    """The hash of (episode, counter, stream) that one draw's values are made from; all
    three uint64."""
    return _mix(ep_hash ^ _mix(counter * _FOUR + stream + _ONE))


def pair_keys(j: int) -> tuple[np.uint64, np.uint64]:
    """The two keys of the j-th pair of normals of a draw."""
    return (
        _U64(0x9E3779B97F4A7C15 * (2 * j + 1) % 2**64),
        _U64(0x9E3779B97F4A7C15 * (2 * j + 2) % 2**64),
    )


def uniform_key(j: int) -> np.uint64:
    """The key of the j-th uniform of a draw."""
    return _U64(0xD1B54A32D192ED03 * (j + 1) % 2**64)


@shared
def normal_pair(base, key1, key2):
    """Two standard normals (Box-Muller) from a draw's ``base`` and a pair's keys."""
    a, b = pair_uniforms(base, key1, key2)
    return box_muller(np.log(a), np.cos(b), b)


@shared
def pair_uniforms(base, key1, key2):
    """The two uniforms of :func:`normal_pair`: a in (0, 1], the angle b in [0, 2 pi)."""
    a = 1.0 - (_mix(base ^ key1) >> _S11) * _ULP  # (0, 1]
    b = (_mix(base ^ key2) >> _S11) * _TWO_PI_ULP
    return a, b


@shared
def box_muller(log_a, cos_b, b):
    """:func:`normal_pair`'s normals from log(a), cos(b) and b (:func:`pair_uniforms`)."""
    rad = np.sqrt(-2.0 * log_a)
    # sin from cos (float64 sin is the slow one): positive for b < pi
    sin_b = np.copysign(rad * np.sqrt(np.maximum(1.0 - cos_b * cos_b, 0.0)), math.pi - b)
    return rad * cos_b, sin_b


@shared
def uniform(base, key):
    """A uniform in [0, 1) from a draw's ``base`` and its key."""
    return (_mix(base ^ key) >> _S11) * _ULP


def counter_normals(
    ep_hash: np.ndarray, counter: np.ndarray, stream: int, pairs: int
) -> np.ndarray:
    """Standard normals (N, 2 pairs) from a hash of (episode, counter, stream) per env."""
    base = counter_base(ep_hash, counter.astype(_U64), _U64(stream))
    out = np.empty((ep_hash.shape[0], 2 * pairs))
    for j in range(pairs):
        out[:, 2 * j], out[:, 2 * j + 1] = normal_pair(base, *pair_keys(j))
    return out


def counter_uniforms(ep_hash: np.ndarray, counter: np.ndarray, stream: int, k: int) -> np.ndarray:
    """Uniforms in [0, 1) (N, k) from a hash of (episode, counter, stream) per env."""
    base = counter_base(ep_hash, counter.astype(_U64), _U64(stream))
    out = np.empty((ep_hash.shape[0], k))
    for j in range(k):
        out[:, j] = uniform(base, uniform_key(j))
    return out


def as_keys(seeds) -> np.ndarray:
    """Seeds (Python ints, any sign) as uint64 keys."""
    return np.array([int(s) % 2**64 for s in seeds], dtype=_U64)
