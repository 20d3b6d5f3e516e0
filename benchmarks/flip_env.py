"""Flip env throughput: env steps per second at 1, 256 and 4096 envs, in one run.

Run: ``.venv/bin/python benchmarks/flip_env.py`` (``--help`` for options).

Rows:
- 1 env through the gymnasium API (``gymnasium.make("tetherperch/Flip-v0")``): the reference
  all ratios are taken against;
- SyncVectorEnv over 256 single envs: gymnasium's generic way to batch, for comparison;
- the native FlipVectorEnv (``gymnasium.make_vec(..., vectorization_mode=
  "vector_entry_point")``) at 256 envs, and at 4096 envs on 1 thread and on every core
  (numba's threads, ``numba.set_num_threads``; batches from ``flip.kernel.PARALLEL_MIN_ENVS``
  envs are spread over them);
- the SB3 VecEnv at 4096 envs (builds one info dict per env per step, as SB3 wants).

Each env step is one control step (20 ms) of ``flip.physics_substeps`` physics sub-steps.
Actions are uniform in [-1, 1] and the same for every row, so episodes fail early and the
autoresets are part of the cost. Best of ``--repeats`` timings; the first calls (numba's
compile, or its load from the on-disk cache, ``flip.kernel.cache_dir``) are timed apart.
Targets (issue 19): >= 20,000 steps/s for 1 env, >= 2,000,000 at 4096 envs.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import gymnasium as gym
import numba
import numpy as np

from tetherperch.config import load_scenario
from tetherperch.flip import ENV_ID, register_envs


def _time(step, actions: np.ndarray, repeats: int) -> float:
    """Best seconds per call of ``step`` over ``repeats`` passes through ``actions``."""
    for a in actions[:5]:
        step(a)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in actions:
            step(a)
        best = min(best, (time.perf_counter() - t0) / len(actions))
    return best


def first_calls() -> tuple[float, float]:
    """Seconds of the process's first reset + step of one env, then of its first step of
    4096 envs (the compiled step, serial then parallel: compiled or loaded from the cache)."""
    t0 = time.perf_counter()
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    t1 = time.perf_counter()
    venv = gym.make_vec(ENV_ID, num_envs=4096, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    venv.step(np.zeros((4096, 1), dtype=np.float32))
    return t1 - t0, time.perf_counter() - t1


def bench_single(steps: int, repeats: int) -> float:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, 1)).astype(np.float32)

    def one(a):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()

    return 1.0 / _time(one, acts, repeats)


def bench_sync(n: int, steps: int, repeats: int) -> float:
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync")
    venv.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    return n / _time(venv.step, acts, repeats)


def bench_vector(n: int, steps: int, repeats: int, threads: int | None = None) -> float:
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    before = numba.get_num_threads()
    numba.set_num_threads(before if threads is None else threads)
    try:
        return n / _time(venv.step, acts, repeats)
    finally:
        numba.set_num_threads(before)


def bench_sb3(n: int, steps: int, repeats: int) -> float:
    from tetherperch.flip.sb3 import FlipSB3VecEnv

    venv = FlipSB3VecEnv(n, load_scenario("paper"), seed=0)
    venv.reset()
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    return n / _time(venv.step, acts, repeats)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="timed steps per row (default 200)")
    ap.add_argument("--repeats", type=int, default=3, help="timings per row, best kept")
    ap.add_argument("--no-sb3", action="store_true", help="skip the SB3 row (imports torch)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    register_envs()
    sc = load_scenario("paper")
    first_1, first_4096 = first_calls()
    cores = numba.config.NUMBA_NUM_THREADS
    rows: list[tuple[str, int, float]] = []
    rows.append(("gymnasium.make, 1 env", 1, bench_single(args.steps * 50, args.repeats)))
    rows.append(("SyncVectorEnv of 256 single envs", 256, bench_sync(256, args.steps, 1)))
    rows.append(("FlipVectorEnv, 256 envs", 256, bench_vector(256, args.steps, args.repeats)))
    for threads in sorted({1, cores}):
        rate = bench_vector(4096, args.steps, args.repeats, threads)
        rows.append((f"FlipVectorEnv, 4096 envs, {threads} thread(s)", 4096, rate))
    if not args.no_sb3:
        rows.append(
            ("FlipSB3VecEnv, 4096 envs", 4096, bench_sb3(4096, args.steps // 2, args.repeats))
        )
    ref = rows[0][2]
    meta = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "numba": numba.__version__,
        "numba_threads": cores,
        "substeps": sc.flip.physics_substeps,
        "control_rate_hz": sc.flip.control_rate_hz,
        "first_reset_step_1_env_s": first_1,
        "first_step_4096_envs_s": first_4096,
    }
    if args.json:
        print(
            json.dumps(
                {
                    "meta": meta,
                    "rows": [
                        {
                            "name": name,
                            "envs": n,
                            "env_steps_per_s": rate,
                            "ratio_vs_1_env": rate / ref,
                        }
                        for name, n, rate in rows
                    ],
                },
                indent=2,
            )
        )
        return 0
    print(
        f"flip env throughput ({meta['substeps']} physics sub-steps per env step, "
        f"numpy {meta['numpy']}, numba {meta['numba']}, {meta['machine']})"
    )
    print(
        f"first calls: 1 env reset + step {first_1:.2f} s, 4096 envs step {first_4096:.2f} s "
        f"(compile, or load from flip.kernel.cache_dir())"
    )
    print(f"{'':40s} {'envs':>6s} {'env steps/s':>14s} {'x 1 env':>9s}")
    for name, n, rate in rows:
        print(f"{name:40s} {n:6d} {rate:14,.0f} {rate / ref:9.1f}")
    batch = max(rate for name, n, rate in rows if name.startswith("FlipVectorEnv, 4096"))
    print(f"target >= 20,000 steps/s for 1 env: {'met' if ref >= 2e4 else 'MISSED'}")
    print(f"target >= 2,000,000 env steps/s at 4096 envs: {'met' if batch >= 2e6 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
