"""Training's strike check against a whole evaluation of the same flips, in one run.

Run: ``.venv/bin/python benchmarks/strike_check.py [--episodes 10000] [--repeats 3] [--json]``.

Rows, each on ``--episodes`` randomised flips (seeds from ``learn.callbacks.STRIKE_SEED``):
- ``evaluate_controller``: every flip flown to t_max (the hang after a disarm included), as
  ``tetherperch flip --randomize`` flies them; the reference of the ratios;
- ``count_propeller_strikes`` (``flip.strikes``): each flip flown until it disarms or ends,
  what ``learn.callbacks.EvalCallback`` runs before it keeps a model (issue 19).

For two controllers: the shipped policy (disarms in every flip) and the baseline plus a
fixed function of the observation (``tests/test_flip_strikes.py``'s ``Perturbed`` at 0.4:
strikes in some flips, flies armed to t_max in most). Both rows must count the same strikes;
the script exits 1 if they do not. Best of ``--repeats``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from tetherperch.config import load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.evaluate import evaluate_controller
from tetherperch.flip.strikes import count_propeller_strikes
from tetherperch.learn.callbacks import STRIKE_SEED
from tetherperch.learn.policy import PolicyController, shipped_policy_path


class Perturbed:
    """The baseline plus 0.4 tanh(obs W), W fixed (the test's mixed case)."""

    def __init__(self, sc) -> None:
        self.base = BaselineController.from_scenario(sc)
        self.w = np.random.default_rng(0).normal(size=(6, 5, 1))[3]

    def reset(self, n: int) -> None:
        if hasattr(self.base, "reset"):
            self.base.reset(n)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(self.base(obs) + 0.4 * np.tanh(obs @ self.w), -1.0, 1.0)


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = load_scenario("paper")
    n = args.episodes
    evaluate_controller(sc, "baseline", 16, 0, record=None)  # compile or load the kernel
    rows, ok = [], True
    for name, make in (
        ("shipped policy", lambda: PolicyController.load(shipped_policy_path())),
        ("perturbed baseline", lambda: Perturbed(sc)),
    ):
        whole_s, whole = _best(
            lambda m=make: evaluate_controller(sc, m(), n, STRIKE_SEED, None, True), args.repeats
        )
        check_s, check = _best(
            lambda m=make: count_propeller_strikes(sc, m(), n, STRIKE_SEED), args.repeats
        )
        strikes = whole.failures["propeller_tether"]  # type: ignore[attr-defined]
        ok &= strikes == check.strikes  # type: ignore[attr-defined]
        rows.append(
            {
                "controller": name,
                "episodes": n,
                "success_rate": whole.success_rate,  # type: ignore[attr-defined]
                "strikes_whole": strikes,
                "strikes_check": check.strikes,  # type: ignore[attr-defined]
                "control_steps_check": check.control_steps,  # type: ignore[attr-defined]
                "whole_s": whole_s,
                "check_s": check_s,
                "speedup": whole_s / check_s,
            }
        )
    if args.json:
        print(json.dumps({"machine": platform.processor(), "rows": rows}, indent=1))
    else:
        for r in rows:
            print(
                f"{r['controller']:20s} strikes {r['strikes_whole']:5d} / {r['strikes_check']:5d}"
                f"  whole {r['whole_s']:6.2f} s  check {r['check_s']:6.2f} s"
                f" ({r['control_steps_check']} steps)  {r['speedup']:.2f}x"
            )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
