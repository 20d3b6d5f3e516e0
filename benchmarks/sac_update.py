"""One SAC update: torch (LeanSAC) against the compiled kernel, and the kernel's matrix
products alone (the floor of any implementation of this update on this CPU).

Run: ``.venv/bin/python benchmarks/sac_update.py`` (``--json`` for the numbers).

Both learners are built as ``tetherperch train`` builds them (``learn.train.new_model``, the
paper preset: 64x64 actor and critics, the asymmetric critic on 18 numbers, batch 256),
filled with ``--steps`` transitions, then timed on ``--updates`` updates (the fastest of
``--repeats`` blocks):

- ``torch``: ``learn.sac.LeanSAC.train`` (SB3's update, autograd and Adam; the reference);
- ``compiled``: ``learn.compiled_sac.CompiledSAC.train`` (batches gathered by the kernel,
  torch's noise, one compiled update each);
- ``products``: the 49 matrix products one update makes (read from torch's profiler on a
  LeanSAC update: shapes and count), done by BLAS in one compiled loop with nothing else,
  through numba's ``np.dot`` as the kernel does them. No update of these sizes can take less
  on this CPU with this BLAS.

One thread (torch and BLAS), as training runs.
"""

from __future__ import annotations

import argparse
import json
import platform
import time


def _products(model, batch: int) -> list[tuple[int, int, int]]:
    """(m, k, n) of every matrix product of one LeanSAC update, from torch's profiler."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        model.train(1, batch)
    out = []
    for e in prof.events():
        if e.name == "aten::addmm":
            (m, k), (_, n) = e.input_shapes[1], e.input_shapes[2]
        elif e.name == "aten::mm":
            (m, k), (_, n) = e.input_shapes[0], e.input_shapes[1]
        else:
            continue
        out.append((m, k, n))
    return out


def _products_loop():
    import numba
    import numpy as np

    @numba.njit(cache=False)
    def run(mats, outs, repeats):
        for _ in range(repeats):
            for i in range(len(outs)):
                np.dot(mats[2 * i], mats[2 * i + 1], outs[i])

    return run


def _time(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--updates", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import numpy as np
    import torch
    from numba.typed import List
    from threadpoolctl import threadpool_limits

    from tetherperch.config import load_scenario
    from tetherperch.learn.train import make_env, new_model

    torch.set_num_threads(1)
    rows = {}
    models = {}
    for backend in ("torch", "numba"):
        sc = load_scenario("paper", sets=[f"learn.backend={backend}"])
        model = new_model(sc, make_env(sc, 0), 0, None)
        model.learn(args.steps)
        models[backend] = model
    batch = load_scenario("paper").learn.batch_size
    shapes = _products(models["torch"], batch)
    for backend, model in models.items():
        model.train(20, batch)  # warm: compiled, caches filled
        s = _time(lambda m=model: m.train(args.updates, batch), args.repeats)
        rows["compiled" if backend == "numba" else "torch"] = s / args.updates
    rng = np.random.default_rng(0)
    mats, outs = List(), List()
    for m, k, n in shapes:
        mats.append(rng.standard_normal((m, k)).astype(np.float32))
        mats.append(rng.standard_normal((k, n)).astype(np.float32))
        outs.append(np.empty((m, n), dtype=np.float32))
    run = _products_loop()
    with threadpool_limits(1, user_api="blas"):
        run(mats, outs, 1)
        s = _time(lambda: run(mats, outs, args.updates), args.repeats)
    rows["products"] = s / args.updates
    flops = 2 * sum(m * k * n for m, k, n in shapes)
    report = {
        "machine": platform.processor() or platform.machine(),
        "batch": batch,
        "products": len(shapes),
        "flop_per_update": flops,
        "ms_per_update": {k: 1e3 * v for k, v in rows.items()},
        "ratio_to_torch": {k: v / rows["torch"] for k, v in rows.items()},
        "products_gflop_per_s": flops / rows["products"] / 1e9,
    }
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"batch {batch}, {len(shapes)} products, {flops / 1e6:.1f} MFLOP an update")
    for k, v in rows.items():
        print(f"{k:10s}{1e3 * v:8.3f} ms an update{v / rows['torch']:8.3f}x torch")
    print(f"the products alone run at {report['products_gflop_per_s']:.1f} GFLOP/s")


if __name__ == "__main__":
    main()
