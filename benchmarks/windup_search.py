"""The wind-up search (``approach.windup._plans``): its time on seven Scenarios, and its
numbers bit for bit against a recording.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/windup_search.py [--record F.npz |
--compare F.npz]``. ``--record`` writes every searched plan's numbers (T1, T2, each swing's
outputs, the best set) to an ``.npz``; ``--compare`` exits 1 unless this code gives the same
bytes (record with one commit, compare with another). Prints the seconds of each search
(uncached; best of one).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tetherperch.approach import windup
from tetherperch.config import ConfigError, load_scenario

SETS = (
    (),
    ("tether.length_m=1.4",),
    ("tether.length_m=1.8",),
    ("approach.contact_angle_rad=0.5",),
    ("branch.diameter_m=0.08",),
    ("approach.swing_accel_mps2=3.0",),
    ("tether.wraps=3",),
)


def _arrays(sets: tuple[str, ...]) -> tuple[dict[str, np.ndarray], float]:
    sc = load_scenario("paper", sets=list(sets))
    name = ",".join(sets) or "paper"
    t0 = time.perf_counter()
    try:
        t1, t2, r, best = windup._plans(sc)
    except ConfigError as exc:  # an infeasible design is an outcome too
        return {f"{name}/error": np.array(str(exc))}, time.perf_counter() - t0
    wall = time.perf_counter() - t0
    out = {f"{name}/t1": t1, f"{name}/t2": t2, f"{name}/best": best}
    out.update({f"{name}/{k}": v for k, v in r.items()})
    return out, wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", metavar="F.npz")
    ap.add_argument("--compare", metavar="F.npz")
    args = ap.parse_args()
    found: dict[str, np.ndarray] = {}
    total = 0.0
    for sets in SETS:
        arrays, wall = _arrays(sets)
        found.update(arrays)
        total += wall
        print(f"{','.join(sets) or 'paper':36s} {wall:6.2f} s")
    print(f"{'all seven':36s} {total:6.2f} s")
    if args.record:
        np.savez(args.record, **found)
    if args.compare:
        with np.load(args.compare, allow_pickle=False) as ref:
            differ = sorted(
                k for k in set(ref.files) | set(found)
                if k not in ref.files or k not in found or ref[k].tobytes() != found[k].tobytes()
            )  # fmt: skip
        print("the same bytes" if not differ else f"differ: {', '.join(differ)}")
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
