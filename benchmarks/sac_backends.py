"""SAC updates per second: stable-baselines3 (torch) against sbx-rl (JAX), same env and sizes.

Run: ``.venv/bin/python benchmarks/sac_backends.py`` (``--help`` for options). sbx-rl is not a
dependency of tetherperch (it needs JAX, ~820 MB); install it into the environment that runs
this script (``pip install sbx-rl jax``, with the constraints file); without it only the
torch rows are measured.

Issue 4: "If stable-baselines3's update loop is the bottleneck, measure its drop-in JAX
sibling on the same run and report both; keep one default." Updates are ~76 % of a default
training run's wall time (BENCHMARKS.md). Each backend trains SAC on the same batched flip env
(``FlipSB3VecEnv``, 16 envs, randomised) with the ``[learn]`` numbers (64x64, batch 256, one
update per 4 transitions, gamma, tau, learning rate, target entropy) for ``--timesteps``
steps, and the time spent in ``train()`` (the gradient updates) is measured, with the first
call (JAX compiles there) apart. Rows:

- ``sb3``: stable-baselines3 with the plain MLP policy on the 5 observed numbers (the
  reference of the ratio);
- ``sb3-critic-state``: the default, an asymmetric actor-critic on 5 + 13 numbers
  (``learn.critic_state``; torch only);
- ``lean``: what ``tetherperch train`` runs with ``learn.backend = "torch"``:
  ``learn.sac.LeanSAC`` (SB3's update in fewer operations, the same bits) with the
  asymmetric critic, Adam's foreach arithmetic and the relabelling replay buffer
  (``learn.train.sac_arguments``);
- ``compiled``: what it runs by default (``learn.backend = "numba"``):
  ``learn.compiled_sac.CompiledSAC``, the same learner with its update compiled (numba
  compiles it in the first call, or loads it from its cache);
- ``sbx``: sbx-rl's SAC with the plain MLP policy on the 5 observed numbers.

The rewards are the env's but in the ``lean`` and ``compiled`` rows (no relabelling buffer:
sbx does not take tetherperch's torch policy; the buffer's sampling is part of those rows'
time). One torch thread, as in training; JAX uses what it finds (``XLA_FLAGS`` unset).
"""

from __future__ import annotations

import argparse
import json
import platform
import time


def _run(backend: str, sc, timesteps: int, seed: int) -> dict:
    from tetherperch.flip.sb3 import FlipSB3VecEnv
    from tetherperch.learn.train import sac_numbers

    lc = sc.learn
    critic = backend in ("sb3-critic-state", "lean", "compiled")
    env = FlipSB3VecEnv(lc.n_envs, sc, seed=seed, randomize=True, critic_state=critic)
    kwargs = {"learning_rate": lc.learning_rate, **sac_numbers(sc), "seed": seed, "verbose": 0}
    if backend == "sbx":
        from sbx import SAC

        model = SAC("MlpPolicy", env, **kwargs)
    elif backend in ("lean", "compiled"):  # tetherperch train's learners, whole
        from tetherperch.learn.compiled_sac import CompiledSAC
        from tetherperch.learn.sac import LeanSAC
        from tetherperch.learn.train import sac_arguments

        learner = CompiledSAC if backend == "compiled" else LeanSAC
        model = learner(env=env, **sac_arguments(sc, seed, None))
    else:
        from stable_baselines3 import SAC

        from tetherperch.learn.critic import AsymmetricSACPolicy

        policy = AsymmetricSACPolicy if critic else "MlpPolicy"
        model = SAC(policy, env, device="cpu", **kwargs)
    if hasattr(model, "set_logger"):  # SB3: no SB3-<date> folder in the temp folder
        from stable_baselines3.common.logger import Logger

        model.set_logger(Logger(folder=None, output_formats=[]))
    calls: list[float] = []
    train = model.train

    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return train(*a, **k)
        finally:
            calls.append(time.perf_counter() - t)

    model.train = timed
    t0 = time.perf_counter()
    model.learn(timesteps)
    wall = time.perf_counter() - t0
    updates_per_call = lc.gradient_steps
    rest = calls[1:]
    return {
        "backend": backend,
        "wall_s": wall,
        "update_calls": len(calls),
        "updates": len(calls) * updates_per_call,
        "first_call_s": calls[0] if calls else float("nan"),
        "update_s": sum(calls),
        "updates_per_s": len(rest) * updates_per_call / sum(rest) if rest else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import torch

    from tetherperch.config import load_scenario

    sc = load_scenario("paper")
    torch.set_num_threads(sc.learn.torch_threads)
    backends = ["sb3", "sb3-critic-state", "lean", "compiled"]
    try:
        import sbx  # noqa: F401

        backends.append("sbx")
    except ImportError:
        pass
    rows = [_run(b, sc, args.timesteps, args.seed) for b in backends]
    ref = rows[0]["updates_per_s"]
    for r in rows:
        r["speed_vs_sb3"] = r["updates_per_s"] / ref
    versions = {"torch": torch.__version__}
    for mod in ("stable_baselines3", "sbx", "jax"):
        try:
            versions[mod] = __import__(mod).__version__
        except ImportError:
            versions[mod] = None
    report = {
        "machine": platform.processor() or platform.machine(),
        "timesteps": args.timesteps,
        "versions": versions,
        "rows": rows,
    }
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"{args.timesteps} steps, versions {versions}")
    head = ("updates/s", 10), ("x sb3", 7), ("first call", 11), ("updates", 9), ("wall", 8)
    print(f"{'backend':18s}" + "".join(f"{h:>{w}s}" for h, w in head))
    for r in rows:
        print(
            f"{r['backend']:18s}{r['updates_per_s']:10.0f}{r['speed_vs_sb3']:7.2f}"
            f"{r['first_call_s']:10.2f}s{r['updates']:9d}{r['wall_s']:7.1f}s"
        )
    if "sbx" not in backends:
        print("sbx-rl not installed here: only the torch rows (pip install sbx-rl jax)")


if __name__ == "__main__":
    main()
