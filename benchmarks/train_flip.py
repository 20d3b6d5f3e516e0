"""Training the flip from scratch to the issue's targets: wall time, env time vs update time.

Run: ``.venv/bin/python benchmarks/train_flip.py`` (``--help`` for options).

Trains with the defaults of ``[learn]`` (``tetherperch train``), then evaluates the best
model on 500 episodes, nominal and randomised, against the baseline on the same seeds, all
scored with the final reward weights. Reports:

- wall time of the run, split into env stepping, SAC updates, evaluation and the rest
  (action sampling, buffer, callbacks); updates per second. The evaluations during SAC's
  steps fly on a worker thread beside them (``learn.beside``; ``--in-turn``: between
  them): ``eval_beside_s`` is the worker's share of ``eval_s``, ``eval_wait_s`` the
  training's wait for it, and ``other_s`` counts only what the training's thread spent;
- the first evaluation during training at which every target was met (on 64 + 64 episodes,
  seeds 100000.., then confirmed on 500 + 500, seeds 200000.., ``learn.confirm_episodes``),
  and its wall time: the "time to the targets";
- the 500-episode table policy vs baseline and the ratios; whether each target is met.

The reference in the same run is the baseline controller (its return, success, energy) and
the 5-minute training budget of the issue.

``--seeds 0-9`` trains each seed in turn (one at a time, so the wall times mean something)
and ends with issue 19's table: per seed the wall time to a model meeting every target
(confirmed), and the median. ``--ship NOTES.json`` (one seed) writes the run as the shipped
policy: ``src/tetherperch/policies/flip_sac.{safetensors,json,md}`` and
``flip_sac_training.json``, the card's notes from NOTES.json (a list of Markdown lines).
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path


def _seeds(text: str) -> list[int]:
    """``"3"``, ``"0-9"`` or ``"1,4,7"`` as a list of seeds."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        out += list(range(int(lo), int(hi) + 1)) if sep else [int(lo)]
    return out


def run_seed(sc, seed: int, out: Path, args) -> dict:
    """Train ``seed`` into ``out``, evaluate the kept model; the report of one run."""
    import stable_baselines3
    import torch

    from tetherperch.learn.callbacks import kept_record
    from tetherperch.learn.train import train

    t0 = time.perf_counter()
    res = train(
        sc, out, timesteps=args.timesteps, seed=seed, progress=False, beside=not args.in_turn
    )
    wall = time.perf_counter() - t0
    first = next((h for h in res.history if h["score"] >= 0), None)
    best = kept_record(res.history)
    lc = sc.learn
    updates = max(0, res.timesteps - lc.learning_starts) // lc.n_envs * lc.gradient_steps
    table, targets, many_strikes = _kept_model_table(sc, res, args)
    return {
        "seed": seed,
        "machine": f"{platform.processor() or platform.machine()}, torch threads "
        f"{lc.torch_threads}",
        "versions": {
            "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
        },
        "timesteps": res.timesteps,
        "best_timesteps": None if best is None else best["timesteps"],
        "wall_s": wall,
        "env_s": res.env_s,
        "update_s": res.update_s,
        "eval_s": res.eval_s,
        "eval_beside_s": res.eval_beside_s,
        "eval_wait_s": res.eval_wait_s,
        "polish_s": res.polish_s,
        "polish_generations": res.polish_generations,
        # what the training's own thread spent: evaluations beside it count only as its wait
        "other_s": wall
        - res.env_s
        - res.update_s
        - (res.eval_s - res.eval_beside_s + res.eval_wait_s)
        - res.polish_s,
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


def _kept_model_table(sc, res, args) -> tuple[dict, dict[str, bool], int | None]:
    """The kept model against the baseline on the card's episodes, the targets it meets and
    its strikes in ``--strike-episodes`` randomised flips; a run that kept none meets none."""
    from tetherperch.learn.targets import TARGETS
    from tetherperch.report.flip_outputs import evaluate, ratios

    if res.best_path is None:
        return {}, {"a model kept (every evaluated model struck a propeller)": False}, None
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
    return table, targets, many_strikes


def _print_run(report: dict, episodes: int) -> None:
    first = report["first_eval_meeting_targets"]
    print(
        f"seed {report['seed']}: trained {report['timesteps']} steps in {report['wall_s']:.1f} "
        f"s: env {report['env_s']:.1f} s, updates {report['update_s']:.1f} s "
        f"({report['updates_per_s']:.0f} updates/s), evaluation {report['eval_s']:.1f} s "
        f"({report['eval_beside_s']:.1f} s beside the training, which waited "
        f"{report['eval_wait_s']:.1f} s for them), "
        f"polish {report['polish_s']:.1f} s ({report['polish_generations']} generations), "
        f"other {report['other_s']:.1f} s"
    )
    if first is None:
        print("no evaluation during training met every target")
    else:
        print(
            f"targets first met at {first['timesteps']} steps, {first['wall_s']:.1f} s "
            f"({first['wall_s'] / 300:.2f} of the 5-minute budget)"
        )
    for where, t in report["table"].items():
        print(f"\n{where}, {episodes} episodes (seeds 0..{episodes - 1})")
        print(f"{'':24s}{'baseline':>12s}{'policy':>12s}{'ratio':>8s}")
        for k in ("success_rate", "mean_return", "mean_time_to_disarm_s", "mean_energy_j"):
            print(f"{k:24s}{t['baseline'][k]:12.3f}{t['policy'][k]:12.3f}{t['ratios'][k]:8.3f}")
        print(
            f"{'propeller strikes':24s}{t['baseline']['failures']['propeller_tether']:12d}"
            f"{t['policy']['failures']['propeller_tether']:12d}"
        )
    print()
    for k, ok in report["targets_met"].items():
        print(f"{'met ' if ok else 'MISSED'}  {k}")


def seeds_table(reports: list[dict]) -> dict:
    """Issue 19's table: per seed the wall time to a model meeting every target, the median
    over the seeds (a seed that never gets there counts as infinitely slow), and how many
    got there within 60 s and 120 s."""
    import statistics

    times = [r["time_to_targets_s"] for r in reports]
    met = [t for t in times if t is not None]
    ranked = sorted(t if t is not None else float("inf") for t in times)
    return {
        "seeds": [r["seed"] for r in reports],
        "time_to_targets_s": times,
        "all_targets_met_by_the_kept_model": [all(r["targets_met"].values()) for r in reports],
        "median_time_to_targets_s": statistics.median(ranked) if ranked else None,
        "within_60_s": sum(t <= 60.0 for t in met),
        "within_120_s": sum(t <= 120.0 for t in met),
    }


def ship(report: dict, notes: list[str], sc) -> None:
    """Write ``report``'s run (of Scenario ``sc``) as the shipped policy, its card and its
    training history."""
    import shutil

    import gymnasium
    import numpy

    import tetherperch
    from tetherperch.io import write_text_atomic
    from tetherperch.learn.card import model_card
    from tetherperch.learn.train import train_command

    src = Path(report["out"])
    dst = Path(tetherperch.__file__).parent / "policies"
    first = report["first_eval_meeting_targets"]
    info = {
        "command": f"{train_command(sc, report['seed'])} --out tetherperch-out/train",
        **{k: report[k] for k in ("seed", "timesteps", "best_timesteps", "wall_s", "env_s")},
        **{k: report[k] for k in ("update_s", "eval_s", "time_to_targets_s")},
        **{k: report.get(k, 0) for k in ("polish_s", "polish_generations")},
        "targets_first_met_timesteps": None if first is None else first["timesteps"],
        "machine": report["machine_words"],
        "versions": {
            "tetherperch": tetherperch.__version__,
            **report["versions"],
            "gymnasium": gymnasium.__version__,
            "numpy": numpy.__version__,
        },
        "table": _shipped_labels(report["table"]),
        **{k: report[k] for k in ("targets_met", "strike_episodes")},
        "strikes_in_strike_episodes": report["strikes_in_strike_episodes"],
        "notes": notes,
    }
    shutil.copyfile(src / "best_policy.safetensors", dst / "flip_sac.safetensors")
    shutil.copyfile(src / "training.json", dst / "flip_sac_training.json")
    write_text_atomic(dst / "flip_sac.json", json.dumps(info, indent=2) + "\n")
    model_card(info, dst / "flip_sac.md")


def _shipped_labels(table: dict) -> dict:
    """``table`` with the trained policy's rows labelled ``policy``, as `flip --controller
    policy` labels the shipped file, not by the run's (temporary) folder."""
    out = json.loads(json.dumps(table))
    for where in out.values():
        where["policy"]["controller"] = "policy"
    return out


def main() -> None:
    from tetherperch.commands.train import quiet_openmp_workers

    quiet_openmp_workers()  # as tetherperch train does, before torch loads
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=None, help="default: learn.timesteps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", default=None, help="several seeds, one after the other: 0-9")
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument(
        "--strike-episodes",
        type=int,
        default=10_000,
        help="randomised episodes (seeds 0..N-1) counted for propeller strikes (issue 19)",
    )
    ap.add_argument("--out", default=None, help="training folder (default: a temp folder)")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="section.key=value")
    ap.add_argument("--ship", metavar="NOTES.json", help="write the run as the shipped policy")
    ap.add_argument(
        "--machine",
        default="this project's 2-core CPU machine, alone on it (one torch thread)",
        help="the card's words for where it ran (--ship)",
    )
    ap.add_argument(
        "--in-turn",
        action="store_true",
        help="fly SAC's evaluations between its steps, not beside them (train(beside=False))",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from tetherperch.config import load_scenario

    sc = load_scenario("paper", sets=args.sets)
    seeds = _seeds(args.seeds) if args.seeds else [args.seed]
    if args.ship and len(seeds) != 1:
        ap.error("--ship ships one run: give --seed, not --seeds")
    notes = json.loads(Path(args.ship).read_text()) if args.ship else None
    base = Path(args.out or tempfile.mkdtemp(prefix="train_flip_"))
    reports = []
    for seed in seeds:
        out = base / f"seed{seed}" if len(seeds) > 1 else base
        reports.append(run_seed(sc, seed, out, args))
        if not args.json:
            _print_run(reports[-1], args.episodes)
    if args.ship:
        ship({**reports[0], "machine_words": args.machine}, notes, sc)
    if len(reports) == 1:
        if args.json:
            print(json.dumps(reports[0], indent=1, default=str))
        return
    table = seeds_table(reports)
    if args.json:
        print(json.dumps({"runs": reports, "table": table}, indent=1, default=str))
        return
    print(f"\n{'seed':>5}{'to targets [s]':>16}{'kept meets all':>16}")
    for seed, t, ok in zip(
        table["seeds"],
        table["time_to_targets_s"],
        table["all_targets_met_by_the_kept_model"],
        strict=True,
    ):
        print(f"{seed:>5}{'never' if t is None else f'{t:.0f}':>16}{ok!s:>16}")
    print(
        f"median {table['median_time_to_targets_s']:.0f} s; within 60 s: "
        f"{table['within_60_s']}, within 120 s: {table['within_120_s']} of {len(reports)}"
    )


if __name__ == "__main__":
    main()
