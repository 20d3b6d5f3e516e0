"""The training's own thread on every core: a polish generation split over the cores, and
a strike check narrowed to its live flips and flown a chunk per core (issue 19).

Run: ``.venv/bin/python benchmarks/both_cores.py [--policy FILE] [--repeat N] [--json]``.

Each row is timed against its reference in the same run (the fastest of ``--repeat``):

- ``fly_generation`` of the polish (24 antithetic pairs around ``--policy``, 16 nominal and
  64 randomised flips each), its members on one thread (``jit.cores`` forced to 1) against
  split over :func:`tetherperch.jit.cores` threads;
- the 30 000-flip strike check of ``--policy`` (randomised, seeds from 300 000), the whole
  batch stepped to its last flip (the controller declaring state, as before) against the
  live flips alone, in turn and a chunk per core (``spread=True``).

torch on one thread, as a training sets it. Every row checks that its numbers equal the
reference's. Default policy: the shipped one (a polished model whose chunks each hold a flip
flying armed to t_max is the slow case: pass its file).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def _fastest(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


class _Declared:
    """The controller with a no-op ``reset``: fly_while_armed then steps its whole batch."""

    def __init__(self, controller) -> None:
        self.controller = controller

    def reset(self, n: int) -> None:
        pass

    def __call__(self, obs):
        return self.controller(obs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=None, help="policy file (default: the shipped one)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import numpy as np
    import torch
    from safetensors.numpy import load_file

    from tetherperch import jit
    from tetherperch.config import load_scenario
    from tetherperch.flip.strikes import count_propeller_strikes
    from tetherperch.learn import polish as es
    from tetherperch.learn.callbacks import STRIKE_SEED
    from tetherperch.learn.policy import PolicyController, shipped_policy_path
    from tetherperch.learn.train import final_scenario

    torch.set_num_threads(1)
    path = Path(args.policy) if args.policy else shipped_policy_path()
    sc = final_scenario(load_scenario("paper"))
    start = load_file(str(path))
    shapes = {k: tuple(v.shape) for k, v in start.items()}
    theta = es.flatten(start)
    eps = np.random.default_rng(0).standard_normal((24, theta.size))
    members = np.concatenate([theta + 0.01 * eps, theta - 0.01 * eps])
    wide, armed = es.widened(sc, 1.25), es.armed_limit_s(sc, 1.24)
    cores = jit.cores()

    def generation(n: int):
        real = jit.cores
        jit.cores = lambda: n  # type: ignore[assignment]
        try:
            return es.fly_generation(sc, wide, members, shapes, 1, 16, 64, armed)
        finally:
            jit.cores = real  # type: ignore[assignment]

    generation(cores)  # compile or load the kernels
    one_s, one = _fastest(lambda: generation(1), args.repeat)
    split_s, split = _fastest(lambda: generation(cores), args.repeat)
    same = np.array_equal(one.nominal.episode_return, split.nominal.episode_return) and (
        np.array_equal(one.randomised.failure, split.randomised.failure)
    )

    ctl = PolicyController.load(path)

    def check(controller, spread: bool):
        return count_propeller_strikes(sc, controller, 30_000, STRIKE_SEED, True, True, spread)

    whole_s, whole = _fastest(lambda: check(_Declared(ctl), False), 1)
    live_s, live = _fastest(lambda: check(ctl, False), args.repeat)
    spread_s, spread = _fastest(lambda: check(ctl, True), args.repeat)
    rows = {
        "cores": cores,
        "policy": str(path),
        "generation_one_thread_s": one_s,
        "generation_split_s": split_s,
        "generation_speedup": one_s / split_s,
        "generation_same_numbers": bool(same),
        "check_whole_batch_s": whole_s,
        "check_live_flips_s": live_s,
        "check_live_flips_spread_s": spread_s,
        "check_speedup_live": whole_s / live_s,
        "check_speedup_live_spread": whole_s / spread_s,
        "check_same_count": whole == live == spread,
        "check": {"episodes": live.episodes, "strikes": live.strikes, "steps": live.control_steps},
    }
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(f"{cores} cores, policy {path}")
    print(f"polish generation: one thread {one_s:.2f} s, split {split_s:.2f} s "
          f"({rows['generation_speedup']:.2f}x), same numbers: {same}")  # fmt: skip
    print(f"strike check (30 000 flips, {live.control_steps} control steps): whole batch "
          f"{whole_s:.2f} s, live flips {live_s:.2f} s ({rows['check_speedup_live']:.2f}x), "
          f"a chunk per core {spread_s:.2f} s ({rows['check_speedup_live_spread']:.2f}x), "
          f"same count: {rows['check_same_count']}")  # fmt: skip


if __name__ == "__main__":
    main()
