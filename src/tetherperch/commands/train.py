"""``tetherperch train``: learn the flip with SAC (paper §III-B, Fig. 4, 6; §V-E).

Checkpoints every ``learn.checkpoint_interval`` steps and on Ctrl-C; ``--resume DIR`` goes on
where the run in DIR stopped. Every parameter is in the ``[learn]`` section of the Scenario
(``--set learn.KEY=VALUE``); see docs/learning.md.
"""

from __future__ import annotations

import argparse
import os

from tetherperch.commands._output import check_seed, print_json, print_table
from tetherperch.config import Scenario
from tetherperch.errors import UserError

DEFAULT_OUT = "tetherperch-out/train"
MAX_TIMESTEPS = 100_000_000


def _positive_int(option: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{option} {text!r}: expected a positive integer"
            ) from None
        return value

    return parse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``train``."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument(
        "--timesteps",
        type=_positive_int("--timesteps"),
        help="total environment steps (default: learn.timesteps; on --resume the run's)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of SAC and the envs (default: 0)")
    p.add_argument("--out", metavar="DIR", help=f"output folder (default: {DEFAULT_OUT})")
    p.add_argument("--resume", metavar="DIR", help="continue the run whose output is DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _check(args: argparse.Namespace) -> None:
    """UserError before anything is written."""
    from pathlib import Path

    from tetherperch.learn.train import read_state

    if args.timesteps is not None and not 1 <= args.timesteps <= MAX_TIMESTEPS:
        raise UserError(
            f"--timesteps {args.timesteps}: expected a positive integer <= {MAX_TIMESTEPS}"
        )
    check_seed(args.seed)
    if args.resume is not None:
        if args.out is not None and Path(args.out).resolve() != Path(args.resume).resolve():
            raise UserError(
                f"--out {args.out!r}: a resumed run writes to its own folder; "
                f"expected no --out or --out {args.resume!r}"
            )
        state = read_state(args.resume)
        if args.timesteps is not None and args.timesteps < int(state["num_timesteps"]):
            raise UserError(
                f"--timesteps {args.timesteps}: the run is at {state['num_timesteps']} steps; "
                f"expected at least that many"
            )
    elif args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise UserError(f"--out {args.out!r}: is a file; expected a folder")


def _scenario(args: argparse.Namespace, sc: Scenario) -> Scenario:
    """On --resume the run's own Scenario, with the --set values laid over it: train refuses
    any that differ from the run's (and a --config or --preset that changes a field)."""
    if args.resume is None:
        return sc
    from tetherperch.config import parse_set
    from tetherperch.learn.checkpoint import scenario_from_state
    from tetherperch.learn.train import read_state

    stored = scenario_from_state(read_state(args.resume))
    if args.config or args.preset != "paper":
        return sc  # train names the first field where it differs from the run's
    for item in args.sets:
        stored = stored.with_values(**parse_set(item))
    return stored


def _kept_words(res) -> str:
    """The table's "best policy" cell: the kept file, or why there is none."""
    if res.best_path is not None:
        return str(res.best_path)
    waiting = sum(bool(h.get("screen_pending")) for h in res.history)
    if waiting:  # cut before the deferred strike screens flew (learn.callbacks)
        return f"none yet: {waiting} strike screens wait (--resume flies them)"
    if res.history:  # evaluated, and every model struck: a strike is a crash (issue 19)
        return "none kept: every model evaluated struck a propeller"
    return "none yet"


def _polish_words(res) -> str:
    """The table's "polish" cell (docs/learning.md, step 6 of "What a run does")."""
    flown = max((h.get("polish_generation", 0) for h in res.history), default=0)
    if res.polish_generations:
        return f"{res.polish_generations} generations, {res.polish_s:.0f} s"
    if flown:
        return f"{flown} generations (an earlier session)"
    if res.best_path is None:
        return "none: no model kept to polish"
    return "not needed (a model meeting all five kept)" if _met(res) else "none"


def _met(res) -> bool:
    from tetherperch.learn.callbacks import kept_record

    best = kept_record(res.history)
    return best is not None and best["score"] >= 0


def quiet_openmp_workers() -> None:
    """``OMP_WAIT_POLICY=PASSIVE`` unless it is set, before torch loads its OpenMP runtime
    (which numba's parallel kernels then share): idle workers sleep instead of spinning on
    the core a second training's SAC updates need. Two trainings at once took 2.8x as long
    each, one alone no longer (BENCHMARKS.md, "Two trainings at once")."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Train; print where the policy is and how it scored."""
    _check(args)
    sc = _scenario(args, sc)
    quiet_openmp_workers()
    from tetherperch.learn.train import train

    out = args.resume or args.out or DEFAULT_OUT
    res = train(
        sc,
        out,
        timesteps=args.timesteps,
        seed=args.seed,
        resume=args.resume is not None,
        progress=not args.no_progress and not args.json,
    )
    from tetherperch.report.learn_figures import training_figures

    training_figures(sc, res, res.out, args.format)  # Fig. 4 and Fig. 6
    from tetherperch.learn.callbacks import kept_record

    best = kept_record(res.history)
    info = {
        "out": str(res.out),
        "best_policy": None if res.best_path is None else str(res.best_path),
        "timesteps": res.timesteps,
        "total_timesteps": res.total_timesteps,
        "seed": res.seed,
        "interrupted": res.interrupted,
        "wall_s": res.wall_s,
        "env_s": res.env_s,
        "update_s": res.update_s,
        "eval_s": res.eval_s,
        "eval_beside_s": res.eval_beside_s,
        "polish_s": res.polish_s,
        "polish_generations": res.polish_generations,
        "best": best,
        "baseline": res.reference,
    }
    if args.json:
        print_json(info)
    else:
        rows = [
            ("steps", f"{res.timesteps} of {res.total_timesteps}"),
            (
                "wall time",
                f"{res.wall_s:.0f} s (env {res.env_s:.0f} s, updates "
                f"{res.update_s:.0f} s, evaluation {res.eval_s:.0f} s, "
                f"{res.eval_beside_s:.0f} s of it beside the updates)",
            ),
            ("polish", _polish_words(res)),
            ("best policy", _kept_words(res)),
        ]
        if best is not None:
            gen = best.get("polish_generation", 0)
            rows += [
                (
                    "best at",
                    f"{best['timesteps']} steps" + (f", polish generation {gen}" if gen else ""),
                ),
                ("return / baseline", f"{best['mean_return'] / res.reference['return']:.3f}"),
                (
                    "success nominal / randomised",
                    f"{best['success_rate']:.1%} / {best['rand_success_rate']:.1%}",
                ),
                ("energy / baseline", f"{best['energy_j'] / res.reference['energy_j']:.3f}"),
            ]
        print_table("SAC training of the flip (§III-B), then the polish", rows)
    if res.interrupted:
        import sys

        sys.stderr.write(
            f"tetherperch train: interrupted at {res.timesteps} steps; checkpoint saved; "
            f"continue with: tetherperch train --resume {res.out}\n"
        )
        return 130
    return 0
