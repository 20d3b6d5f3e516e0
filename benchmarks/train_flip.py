"""Training the flip from scratch to the issue's targets: wall time, env time vs update time.

Run: ``.venv/bin/python benchmarks/train_flip.py`` (``--help`` for options).

Trains with the defaults of ``[learn]`` (``tetherperch train``), then evaluates the best
model on 500 episodes, nominal and randomised, against the baseline on the same seeds, all
scored with the final reward weights. Reports:

- wall time of the run, split into env stepping, SAC updates, evaluation and the rest
  (action sampling, buffer, callbacks); updates per second;
- the first evaluation during training at which every target was met (on 64 + 64 episodes,
  seeds 100000.., then confirmed on 500 + 500, seeds 200000.., ``learn.confirm_episodes``),
  and its wall time: the "time to the targets";
- the 500-episode table policy vs baseline and the ratios; whether each target is met.

The reference in the same run is the baseline controller (its return, success, energy) and
the 5-minute training budget of the issue.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=None, help="default: learn.timesteps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument(
        "--strike-episodes",
        type=int,
        default=10_000,
        help="randomised episodes (seeds 0..N-1) counted for propeller strikes (issue 19)",
    )
    ap.add_argument("--out", default=None, help="training folder (default: a temp folder)")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="section.key=value")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import stable_baselines3
    import torch

    from tetherperch.commands.flip import evaluate, ratios
    from tetherperch.config import load_scenario
    from tetherperch.learn.targets import TARGETS
    from tetherperch.learn.train import train

    sc = load_scenario("paper", sets=args.sets)
    out = Path(args.out or tempfile.mkdtemp(prefix="train_flip_"))
    t0 = time.perf_counter()
    res = train(sc, out, timesteps=args.timesteps, seed=args.seed, progress=False)
    wall = time.perf_counter() - t0
    first = next((h for h in res.history if h["score"] >= 0), None)
    lc = sc.learn
    updates = max(0, res.timesteps - lc.learning_starts) // lc.n_envs * lc.gradient_steps
    table = {}
    for where, rand in (("nominal", False), ("randomised", True)):
        evs = evaluate(sc, f"policy:{res.best_path}", args.episodes, 0, rand)
        base = evaluate(sc, "baseline", args.episodes, 0, rand)["baseline"]
        p, b = evs[f"policy:{res.best_path}"].to_dict(), base.to_dict()
        table[where] = {"policy": p, "baseline": b, "ratios": ratios(p, b)}
    nom, rnd = table["nominal"], table["randomised"]
    # the check: `flip --controller policy --randomize --episodes 10000`
    many = evaluate(sc, f"policy:{res.best_path}", args.strike_episodes, 0, True)
    many_strikes = next(iter(many.values())).failures["propeller_tether"]
    targets = TARGETS.met(
        return_ratio=nom["ratios"]["mean_return"],
        nominal_success_rate=nom["policy"]["success_rate"],
        baseline_nominal_success_rate=nom["baseline"]["success_rate"],
        randomised_success_rate=rnd["policy"]["success_rate"],
        energy_ratio=nom["ratios"]["mean_energy_j"],
        propeller_strikes=nom["policy"]["failures"]["propeller_tether"]
        + rnd["policy"]["failures"]["propeller_tether"],
    )
    targets[f"no propeller strike in {args.strike_episodes} randomised"] = many_strikes == 0
    report = {
        "machine": f"{platform.processor() or platform.machine()}, torch threads "
        f"{lc.torch_threads}",
        "versions": {
            "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
        },
        "timesteps": res.timesteps,
        "wall_s": wall,
        "env_s": res.env_s,
        "update_s": res.update_s,
        "eval_s": res.eval_s,
        "other_s": wall - res.env_s - res.update_s - res.eval_s,
        "updates": updates,
        "updates_per_s": updates / res.update_s if res.update_s else float("nan"),
        "env_steps_per_s": res.timesteps / res.env_s if res.env_s else float("nan"),
        "first_eval_meeting_targets": first,
        "time_to_targets_s": None if first is None else first["wall_s"],
        "budget_s": 300.0,
        "table": table,
        "targets_met": targets,
        "strike_episodes": args.strike_episodes,
        "strikes_in_strike_episodes": many_strikes,
        "out": str(out),
    }
    if args.json:
        print(json.dumps(report, indent=1, default=str))
        return
    print(
        f"trained {res.timesteps} steps in {wall:.1f} s: env {res.env_s:.1f} s, updates "
        f"{res.update_s:.1f} s ({report['updates_per_s']:.0f} updates/s), evaluation "
        f"{res.eval_s:.1f} s, other {report['other_s']:.1f} s"
    )
    if first is None:
        print("no evaluation during training met every target")
    else:
        print(
            f"targets first met at {first['timesteps']} steps, {first['wall_s']:.1f} s "
            f"({first['wall_s'] / 300:.2f} of the 5-minute budget)"
        )
    for where, t in table.items():
        print(f"\n{where}, {args.episodes} episodes (seeds 0..{args.episodes - 1})")
        print(f"{'':24s}{'baseline':>12s}{'policy':>12s}{'ratio':>8s}")
        for k in ("success_rate", "mean_return", "mean_time_to_disarm_s", "mean_energy_j"):
            print(f"{k:24s}{t['baseline'][k]:12.3f}{t['policy'][k]:12.3f}{t['ratios'][k]:8.3f}")
        print(
            f"{'propeller strikes':24s}{t['baseline']['failures']['propeller_tether']:12d}"
            f"{t['policy']['failures']['propeller_tether']:12d}"
        )
    print()
    for k, ok in targets.items():
        print(f"{'met ' if ok else 'MISSED'}  {k}")


if __name__ == "__main__":
    main()
