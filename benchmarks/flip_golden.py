"""Record golden trajectories of the flip MDP into ``tests/data/flip_golden.npz``.

Run: ``.venv/bin/python benchmarks/flip_golden.py`` (``--out PATH`` to write elsewhere).

The first recording was made with the numpy implementation of the flip's step, before the
step was compiled with numba (issue 19); the one in the repository is the compiled kernel's
with the rope's tangent angle taken in one atan2 (``flip.dynamics.rope``), which moved the
trajectories by at most 7e-15 (relative) from the first recording (BENCHMARKS.md, "The
rope in one atan2"). ``tests/test_flip_kernel.py`` replays it and asks for the same bits
(``np.array_equal``): the shipped policy's card is re-evaluated in the tests and training
must re-create it weight for weight, so a 1-ulp change anywhere is a failure. This script
only records what the current code gives: rerun it to add cases, or after a change of the
physics' operations that is measured against the previous file and re-ships the policy,
never to "fix" a failing replay.

What it records (seeds and actions fixed; actions stored in the file, float32):

- ``core/...``: ``FlipCore`` at n = 1, 16, 257 (300 random-action steps) and 4096 (40
  steps), randomise off and on, with same-step autoresets (``core.reset(done)`` after each
  step, as the SB3 VecEnv does), and ``baseline/...``: 16 envs under the baseline
  controller for 520 steps (they arrive, disarm and hang: the disarmed paths). Per step the
  SHA-1 of every output (obs, reward, terminated, truncated, every info array, the state
  fields, energy, peak tension, critic_state, the reset observations), plus the full arrays
  for n = 1.
- ``env/...``: ``gymnasium.make("tetherperch/Flip-v0")`` (and ``randomize=True``), 600
  random-action steps with ``env.reset()`` at each episode end: obs, reward, flags and
  every info value.
- ``vec/...``: ``FlipVectorEnv`` (next-step autoreset), 16 envs, 200 steps: digests.
- ``dyn/...``: ``dynamics.step`` and ``checks.check_failures`` on 2000 odd states (any
  angle round the branch, any roll, thrust and slack, 30 % disarmed), 30 steps: digests.
"""

from __future__ import annotations

import argparse
import hashlib
import math
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np

from tetherperch.config import load_scenario
from tetherperch.flip import ENV_ID, register_envs
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.checks import check_failures
from tetherperch.flip.dynamics import FlipParams, make_state, step
from tetherperch.flip.env import FlipCore, FlipVectorEnv

OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "flip_golden.npz"
HELD = "learn.dropout_position=held"  # tests/test_flip_kernel.py's

STATE_FIELDS = (
    "pos_m",
    "vel_mps",
    "roll_rad",
    "roll_rate_rad_s",
    "roll_setpoint_rad",
    "thrust_n",
    "rope_budget_m",
    "tangent_angle_rad",
    "free_length_m",
    "tension_n",
    "time_s",
    "disarmed",
)
INFO_KEYS = ("r1", "r2", "failure", "disarmed", "tension_n", "energy_j", "step_energy_j", "time_s")
CORE_NAMES = (
    *("obs", "reward", "terminated", "truncated"),
    *(f"info_{k}" for k in INFO_KEYS),
    *(f"state_{f}" for f in STATE_FIELDS),
    *("energy_j", "peak_tension_n", "disarm_time_s", "r2_near", "critic_state", "reset_obs"),
)
ENV_INFO = ("failure", "disarmed", "tension_n", "energy_j", "time_s", "r1", "r2")


def digest(a) -> np.ndarray:
    """SHA-1 of an array's dtype, shape and bytes (20 uint8)."""
    a = np.ascontiguousarray(a)
    if a.dtype == object:  # failure names: hash the text, not the pointers
        a = a.astype(str)
    h = hashlib.sha1(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return np.frombuffer(h.digest(), dtype=np.uint8).copy()


def core_outputs(core: FlipCore, out, reset_obs) -> list[np.ndarray]:
    """The arrays of one step in CORE_NAMES order."""
    obs, reward, term, trunc, info = out
    s = core.state
    return [
        obs,
        reward,
        term,
        trunc,
        *(info[k] for k in INFO_KEYS),
        *(getattr(s, f) for f in STATE_FIELDS),
        core.energy_j,
        core.peak_tension_n,
        core.disarm_time_s,
        core.r2_near,
        core.critic_state(),
        reset_obs,
    ]


def run_core(core: FlipCore, seeds, actions, controller=None, full: bool = False):
    """Step ``core`` through ``actions`` (T, N) (or the controller's), resetting ended envs
    at once; returns (digests (T, len(CORE_NAMES), 20), full arrays or None, actions used)."""
    obs = core.reset(seeds=seeds)
    first = [digest(obs), *(digest(getattr(core.state, f)) for f in STATE_FIELDS)]
    first.append(digest(core.critic_state()))
    steps = actions.shape[0]
    dig = np.empty((steps, len(CORE_NAMES), 20), dtype=np.uint8)
    fulls: list[list[np.ndarray]] = []
    used = np.empty_like(actions)
    for t in range(steps):
        a = actions[t] if controller is None else controller(obs)[:, 0].astype(np.float32)
        used[t] = a
        out = core.step(a)
        done = out[2] | out[3]
        obs = out[0].copy()
        reset_obs = np.zeros((0, 5), dtype=np.float32)
        arrays = core_outputs(core, out, reset_obs)  # before the reset changes the state
        arrays = [np.array(x, copy=True) for x in arrays]
        if done.any():
            reset_obs = core.reset(done)
            obs[done] = reset_obs
        arrays[-1] = reset_obs
        dig[t] = [digest(x) for x in arrays]
        if full:
            fulls.append(arrays)
    return np.array(first), dig, fulls, used


def actions_for(rng: np.random.Generator, steps: int, n: int) -> np.ndarray:
    """Actions in [-1.2, 1.2] (a few beyond the clip) on a grid of 0.01, float32 (the grid
    keeps the file small)."""
    return (rng.integers(-120, 121, (steps, n)) / 100.0).astype(np.float32)


def record_core(sc, data: dict) -> None:
    rng = np.random.default_rng(19)
    for n, steps in ((1, 300), (16, 300), (257, 300), (4096, 40)):
        acts = actions_for(rng, steps, n)
        seeds = [1000 * n + i for i in range(n)]
        data[f"core/n{n}/actions"] = acts
        data[f"core/n{n}/seeds"] = np.array(seeds, dtype=np.int64)
        for rand in (False, True):
            key = f"core/n{n}/{'rand' if rand else 'nominal'}"
            first, dig, fulls, _ = run_core(FlipCore(sc, n, rand), seeds, acts, full=n == 1)
            data[f"{key}/first"] = first
            data[f"{key}/digests"] = dig
            if fulls:
                for j, name in enumerate(CORE_NAMES):
                    if name == "reset_obs":
                        continue
                    data[f"{key}/full/{name}"] = np.stack([f[j] for f in fulls])
    for rand in (False, True):
        key = f"baseline/n16/{'rand' if rand else 'nominal'}"
        n, steps = 16, 520
        ctrl = BaselineController.from_scenario(sc)
        seeds = list(range(500, 500 + n))
        first, dig, _, used = run_core(
            FlipCore(sc, n, rand), seeds, np.zeros((steps, n), np.float32), controller=ctrl
        )
        data[f"{key}/actions"] = used
        data[f"{key}/seeds"] = np.array(seeds, dtype=np.int64)
        data[f"{key}/first"] = first
        data[f"{key}/digests"] = dig


def record_env(sc, data: dict) -> None:
    rng = np.random.default_rng(7)
    for rand in (False, True):
        key = f"env/{'rand' if rand else 'nominal'}"
        env = gym.make(ENV_ID, scenario=sc, randomize=rand)
        steps = 600
        acts = actions_for(rng, steps, 1)
        obs0, _ = env.reset(seed=42)
        rows = {k: [] for k in ("obs", "reward", "terminated", "truncated", *ENV_INFO)}
        resets = [obs0]
        for t in range(steps):
            obs, reward, term, trunc, info = env.step(acts[t])
            rows["obs"].append(obs)
            rows["reward"].append(reward)
            rows["terminated"].append(term)
            rows["truncated"].append(trunc)
            for k in ENV_INFO:
                rows[k].append(info[k])
            if term or trunc:
                o, _ = env.reset()
                resets.append(o)
        data[f"{key}/actions"] = acts
        for k, v in rows.items():
            data[f"{key}/{k}"] = np.array(v)
        data[f"{key}/reset_obs"] = np.array(resets)
        env.close()


def record_vec(sc, data: dict) -> None:
    rng = np.random.default_rng(11)
    n, steps = 16, 200
    for rand in (False, True):
        key = f"vec/{'rand' if rand else 'nominal'}"
        venv = FlipVectorEnv(n, sc, randomize=rand)
        acts = actions_for(rng, steps, n)[:, :, None]
        obs, _ = venv.reset(seed=3)
        dig = [[digest(obs)]]
        for t in range(steps):
            obs, reward, term, trunc, infos = venv.step(acts[t])
            row = [digest(obs), digest(reward), digest(term), digest(trunc)]
            row += [digest(infos[k]) for k in INFO_KEYS]
            dig.append(row)
        data[f"{key}/actions"] = acts
        data[f"{key}/first"] = np.array(dig[0])
        data[f"{key}/digests"] = np.array(dig[1:])


def random_states(p: FlipParams, n: int, seed: int):
    """States the flip sees and some it does not: any angle round the branch, 0.3-1.2 m from
    it, 2 m/s of velocity noise, any roll, thrust and slack, 30 % disarmed."""
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * math.pi, n)
    dist = rng.uniform(0.3, 1.2, n)
    roll = rng.uniform(-0.5 * math.pi, 1.5 * math.pi, n)
    state = make_state(
        p,
        np.column_stack([dist * np.cos(ang), dist * np.sin(ang)]),
        rng.normal(0.0, 2.0, (n, 2)),
        roll,
        slack_m=rng.choice([0.0, 0.005, 0.1], n),
        thrust_n=rng.uniform(0.0, p.max_thrust_n, n),
        roll_setpoint_rad=roll + rng.normal(0.0, 0.3, n),
    )
    return replace(state, disarmed=rng.random(n) < 0.3), rng.uniform(-0.1, 0.1, n)


def record_dynamics(sc, data: dict) -> None:
    p = FlipParams.from_scenario(sc)
    state, action = random_states(p, 2000, 0)
    data["dyn/start"] = np.array([digest(getattr(state, f)) for f in STATE_FIELDS])
    data["dyn/action"] = action
    for f in STATE_FIELDS:
        data[f"dyn/start/{f}"] = getattr(state, f)
    dig = []
    for _ in range(30):
        state = step(p, state, action)
        dig.append([digest(getattr(state, f)) for f in STATE_FIELDS])
        dig[-1].append(digest(check_failures(p, state)))
    data["dyn/digests"] = np.array(dig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    register_envs()
    # dropped frames held, as the file was first recorded (before learn.dropout_position)
    sc = load_scenario("paper", sets=[HELD])
    data: dict[str, np.ndarray] = {
        "core_names": np.array(CORE_NAMES),
        "state_fields": np.array(STATE_FIELDS),
        "info_keys": np.array(INFO_KEYS),
        "env_info": np.array(ENV_INFO),
    }
    record_core(sc, data)
    record_env(sc, data)
    record_vec(sc, data)
    record_dynamics(sc, data)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **data)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB, {len(data)} arrays)")


if __name__ == "__main__":
    main()
