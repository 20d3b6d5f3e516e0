"""``tetherperch flip``: evaluate a flip controller on a seeded batch (paper §III-B, Fig. 7).

Runs N episodes in one batch and prints the success rate, mean return, time to disarm,
energy, peak tension and failures by cause; ``--out DIR`` writes the Fig. 7-style plot of the
first episode and its trajectory as CSV. Controllers: ``baseline``, ``policy`` (the shipped
SAC policy), ``policy:PATH`` (a ``.safetensors`` or ``.onnx`` policy, or a train output
folder), ``both`` (baseline and policy side by side, with ratios policy / baseline, and
Fig. 7 a vs b). Every controller is scored with the curriculum's final reward weights
(``learn.final_weight_r1/r2``), so returns compare; ``--randomize`` evaluates under the
training randomisation ranges.
``--twin RUNS`` also flies RUNS seeded whole missions in the MuJoCo twin with each
controller's flip (approach, wrap, way round, flip, disarm, hang; figure-of-eight swing),
flies each flip again in the MDP from the state the twin's drone had when its flip began
(twin/agreement.py), and reports how often the twin perches, why it fails, and how far the
two models agree seed by seed.
``--record FILE.mcap`` writes the first episode (seed ``--seed``) of one controller as ROS 2
messages in an MCAP file (docs/recording.md).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from tetherperch.commands._output import (
    add_common_output,
    check_seed,
    literal,
    out_dir,
    print_json,
    print_table,
)
from tetherperch.commands.simulate import add_record_argument
from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.guards import numerics_checked_after, require_finite, require_hover

FIGURE = "flip_trajectory.png"
TRAJECTORY = "flip_trajectory.csv"
COMPARISON = "flip_fig7_baseline_vs_policy.png"
MAX_EPISODES = 100_000  # one batch lives in memory
MAX_TWIN_RUNS = 10_000
TWIN_SWING = "figure8"  # simulate's default swing (§V-E)
MAX_JOBS = 64
RATIO_KEYS = ("success_rate", "mean_return", "mean_time_to_disarm_s", "mean_energy_j")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``flip``."""
    add_common_output(p)
    p.add_argument(
        "--controller",
        default="baseline",
        help="baseline, policy (shipped), policy:PATH (.safetensors, .onnx or train folder) "
        "or both (default: baseline)",
    )
    p.add_argument("--episodes", type=int, default=200, help="episodes in the batch (default: 200)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the first episode; episode i uses seed + i (default: 0)",
    )
    p.add_argument(
        "--randomize",
        action="store_true",
        help="draw each episode's rope, thrust, mass, noise, lag, dropouts from [learn] ranges",
    )
    p.add_argument(
        "--twin",
        type=int,
        default=0,
        metavar="RUNS",
        help="also fly RUNS seeded whole missions in the MuJoCo twin and their flips again in "
        "the MDP from the twin's flip starts; report both and their agreement (needs the "
        "twin extra; about 5 s of one core per run)",
    )
    p.add_argument("--jobs", type=int, default=1, help="processes for the --twin runs (default: 1)")
    add_record_argument(p, "the first episode (seed --seed) of the MDP")


def _names(controller: str) -> list[str]:
    """The controllers that ``--controller`` asks for."""
    if controller == "both":
        return ["baseline", "policy"]
    return [controller]


def _check_twin(runs: int, jobs: int, sc: Scenario) -> None:
    """The --twin and --jobs options (UserError / ConfigError before anything runs)."""
    if not 0 <= runs <= MAX_TWIN_RUNS:
        raise UserError(f"--twin = {runs}: expected an integer in [0, {MAX_TWIN_RUNS}]")
    if not 1 <= jobs <= MAX_JOBS:
        raise UserError(f"--jobs = {jobs}: expected an integer in [1, {MAX_JOBS}]")
    if runs:
        import importlib.util

        if importlib.util.find_spec("mujoco") is None:
            raise UserError(
                f"--twin = {runs}: needs mujoco; expected the twin extra "
                "(pip install 'tetherperch[twin]')"
            )
        from tetherperch.approach import plan_approach
        from tetherperch.twin.model import build_model

        build_model(sc)  # the twin's own Scenario rules (ConfigError) before any file
        plan_approach(sc, TWIN_SWING)  # a design the approach cannot fly: ConfigError


def twin_summaries(
    sc: Scenario, controller: str, runs: int, seed: int, jobs: int
) -> dict[str, dict[str, Any]]:
    """Per controller name: the twin's flips of ``runs`` whole missions (perched share of
    the flips, outcomes, mean time to disarm since the flip began) and their agreement with
    the MDP flown from the same starts (twin/agreement.py)."""
    from tetherperch.twin.agreement import flip_agreement
    from tetherperch.twin.mission import require_stable

    seeds = range(seed, seed + runs)
    out = {}
    for n in _names(controller):
        a = flip_agreement(sc, seeds, controller=n, swing=TWIN_SWING, jobs=jobs)
        ends = [(p.seed, p.twin) for p in a.pairs]
        ends += list(zip(a.no_flip, a.no_flip_outcomes, strict=False))
        require_stable([{"seed": s, "outcome": o} for s, o in ends], sc, f"flip --twin ({n})")
        counts: dict[str, int] = {}
        for p in a.pairs:
            counts[p.twin] = counts.get(p.twin, 0) + 1
        disarmed = [p.twin_disarm_s for p in a.pairs if math.isfinite(p.twin_disarm_s)]
        out[n] = {
            "runs": runs,
            "flips": a.flips,
            "success_rate": counts.get("perched", 0) / a.flips if a.flips else math.nan,
            "outcomes": counts,
            "mean_disarm_time_s": sum(disarmed) / len(disarmed) if disarmed else math.nan,
            "agreement": a.to_dict(),
        }
    return out


#: Fields of an evaluation where nan means "none": no episode disarmed.
UNDEFINED_FIELDS = ("mean_time_to_disarm_s",)


def check_flip_args(controller: str, episodes: int, seed: int, sc: Scenario) -> None:
    """Raise UserError (or ConfigError) before anything runs or is written."""
    from tetherperch.flip.dynamics import FlipParams

    ok = controller in ("baseline", "policy", "both") or (
        controller.startswith("policy:") and len(controller) > len("policy:")
    )
    if not ok:
        raise UserError(
            f"--controller {controller!r}: expected baseline, policy, policy:PATH or both"
        )
    if not 1 <= episodes <= MAX_EPISODES:
        raise UserError(f"--episodes = {episodes}: expected an integer in [1, {MAX_EPISODES}]")
    check_seed(seed)  # for callers other than the CLI, which checked it first
    FlipParams.from_scenario(sc)  # the flip's own cross-field rules (ConfigError)
    require_hover(sc)  # the flip starts from a hover beside the branch (§III-B)
    if "baseline" in _names(controller):
        from tetherperch.flip.baseline import BaselineController

        BaselineController.from_scenario(sc)


def _controller(name: str, sc: Scenario):
    if name.startswith("policy"):
        from tetherperch.learn.policy import PolicyController

        path = name.partition(":")[2] or None
        try:
            return PolicyController.load(path)
        except UserError as exc:
            raise UserError(str(exc).replace("--controller policy:PATH", "--controller")) from None
    from tetherperch.flip.controllers import make_controller

    return make_controller(name, sc)


def scored_scenario(sc: Scenario) -> Scenario:
    """``sc`` with the curriculum's final weights: how every controller is scored."""
    w1, w2 = sc.learn.final_weight_r1, sc.learn.final_weight_r2
    return sc.with_values(flip={"reward_weight_r1": w1, "reward_weight_r2": w2})


def evaluate(
    sc: Scenario, controller: str, episodes: int, seed: int, randomize: bool = False
) -> dict[str, Any]:
    """Evaluations by name (``{"baseline": FlipEvaluation, ...}``), final weights."""
    check_flip_args(controller, episodes, seed, sc)
    from tetherperch.flip.evaluate import evaluate_controller

    scored = scored_scenario(sc)
    ctrls = {n: _controller(n, sc) for n in _names(controller)}  # load before running
    return {
        n: evaluate_controller(scored, c, episodes, seed, randomize=randomize, name=n)
        for n, c in ctrls.items()
    }


def ratios(policy: dict[str, Any], baseline: dict[str, Any]) -> dict[str, float]:
    """policy / baseline for the headline numbers (nan where the baseline's is 0 or nan)."""
    out = {}
    for k in RATIO_KEYS:
        a, b = policy[k], baseline[k]
        out[k] = a / b if b and math.isfinite(a) and math.isfinite(b) else float("nan")
    return out


def produce(
    sc: Scenario,
    out: Path | None,
    controller: str = "baseline",
    episodes: int = 200,
    seed: int = 0,
    randomize: bool = False,
    fmt: str = "png",
):
    """Evaluate ``controller``; figures (``fmt``: png, pdf or svg) and CSV go to ``out`` when
    given (shared with demo).

    Returns:
        The FlipEvaluation of a single controller; for ``both`` a dict of the two.
    """
    with numerics_checked_after("flip", sc):
        evs = evaluate(sc, controller, episodes, seed, randomize)
    for name, ev in evs.items():
        require_finite(ev.to_dict(), f"flip ({name})", sc, allow_nan=UNDEFINED_FIELDS)
    if out is not None:
        write_figures(evs, out, seed, randomize, fmt)
    return evs if len(evs) > 1 else next(iter(evs.values()))


def write_figures(
    evs: dict[str, Any], out: Path, seed: int, randomize: bool = False, fmt: str = "png"
) -> None:
    """The first episode's trajectory (CSV, figure) per controller, and Fig. 7 a vs b for
    two; ``evs`` by controller name, as :func:`evaluate` returns them (demo writes them
    after every stage has been computed); figures as ``fmt`` (png, pdf or svg)."""
    from tetherperch.commands._output import figure_file
    from tetherperch.report.flip_figures import plot_flip_comparison, plot_flip_trajectory

    where = "randomised" if randomize else "nominal"
    for name, ev in evs.items():
        traj = ev.batch.trajectory
        suffix = "" if len(evs) == 1 else f"_{name}"
        traj.to_csv(out / TRAJECTORY.replace(".csv", f"{suffix}.csv"))
        plot_flip_trajectory(
            traj,
            out / figure_file(FIGURE.replace(".png", f"{suffix}.png"), fmt),
            title=f"Flip, {name} controller (seed {seed}, {where}), cf. Fig. 7",
        )
    if len(evs) == 2:
        plot_flip_comparison(
            [evs["baseline"].batch.trajectory, evs["policy"].batch.trajectory],
            [f"(a) baseline, seed {seed}", f"(b) learned policy, seed {seed}"],
            out / figure_file(COMPARISON, fmt),
        )


def _fmt(x: float, spec: str, unit: str) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:{spec}} {unit}".rstrip()


def _rows(ev) -> list[tuple[str, str]]:
    return [
        ("success rate", f"{ev.success_rate:.1%}"),
        ("mean return", f"{ev.mean_return:.1f}"),
        ("mean time to disarm", _fmt(ev.mean_time_to_disarm_s, ".2f", "s")),
        ("mean energy", _fmt(ev.mean_energy_j, ".1f", "J")),
        ("max peak tension", f"{ev.max_peak_tension_n:.1f} N"),
        *[(f"failures: {cause}", str(n)) for cause, n in ev.failures.items()],
    ]


def _twin_rows(summary: dict[str, Any] | None) -> list[tuple[str, str]]:
    if not summary:
        return []
    counts = ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items() if v)
    a = summary["agreement"]
    return [
        (
            f"twin: perched of {summary['flips']} flips ({summary['runs']} missions)",
            _fmt(summary["success_rate"], ".0%", ""),
        ),
        ("twin: outcomes", counts or "-"),
        ("twin: mean time to disarm", _fmt(summary["mean_disarm_time_s"], ".2f", "s")),
        ("MDP vs twin: same end", _fmt(a["agreement"], ".1%", "")),
        ("MDP vs twin: time to disarm", _fmt(a["disarm_ratio"], ".3f", "x")),
    ]


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Evaluate the controller(s) and print the summary (table, or --json)."""
    check_flip_args(args.controller, args.episodes, args.seed, sc)
    _check_twin(args.twin, args.jobs, sc)
    if args.record is not None:
        _check_record(args.record, args.controller)
    out = out_dir(args.out)
    res = produce(sc, out, args.controller, args.episodes, args.seed, args.randomize, args.format)
    evs = res if isinstance(res, dict) else {args.controller: res}
    dicts = {n: {**ev.to_dict(), "randomized": args.randomize} for n, ev in evs.items()}
    twin = twin_summaries(sc, args.controller, args.twin, args.seed, args.jobs) if args.twin else {}
    for n, summary in twin.items():
        dicts[n]["twin"] = summary
    if args.record is not None:
        _write_record(args.record, sc, next(iter(evs.values())), args)
    if len(evs) == 2:
        obj = {**dicts, "ratios": ratios(dicts["policy"], dicts["baseline"])}
    else:
        obj = next(iter(dicts.values()))
    if args.json:
        print_json(obj)
        return 0
    first = next(iter(evs.values()))
    where = "randomised" if args.randomize else f"{sc.name} preset"
    head = (
        f"{first.episodes} episodes (seeds {first.seed}..{first.seed + first.episodes - 1}), "
        f"w1 = {first.reward_weights[0]:g}, w2 = {first.reward_weights[1]:g}"
    )
    if len(evs) == 1:
        rows = [("episodes", head), *_rows(first)]
        rows.insert(5, ("capstan limit", f"{first.capstan_limit_n:.0f} N"))
        rows += _twin_rows(twin.get(args.controller))
        print_table(f"Flip-over, {first.controller} controller ({where}, §III-B)", rows)
    else:
        from rich.console import Console
        from rich.table import Table

        table = Table(title=literal(f"Flip-over, baseline vs policy ({where}); {head}"))
        for col in ("quantity", "baseline", "policy", "policy / baseline"):
            table.add_column(col, justify="left" if col == "quantity" else "right")
        rb, rp = _rows(evs["baseline"]), _rows(evs["policy"])
        rat = obj["ratios"]
        keys = ["success_rate", "mean_return", "mean_time_to_disarm_s", "mean_energy_j"]
        for i, ((k, vb), (_, vp)) in enumerate(zip(rb, rp, strict=True)):
            r = _fmt(rat[keys[i]], ".3f", "") if i < len(keys) else ""
            table.add_row(k, vb, vp, r)
        if twin:
            tb, tp = _twin_rows(twin["baseline"]), _twin_rows(twin["policy"])
            for (k, vb), (_, vp) in zip(tb, tp, strict=True):
                table.add_row(k, vb, vp, "")
        Console().print(table)
    if out is not None:
        print(f"figures and trajectories: {out}")
    if args.record is not None:
        print(f"recording: {args.record}")
    return 0


def _check_record(path: str, controller: str) -> None:
    """``--record FILE.mcap``: a writable .mcap path, and one controller to record."""
    from tetherperch.record.mcap_file import check_record_path

    if controller == "both":
        raise UserError(
            f"--record {path!r} with --controller both: expected one controller to record "
            "(baseline, policy or policy:PATH)"
        )
    check_record_path(path)


def _write_record(path: str, sc: Scenario, ev, args: argparse.Namespace) -> None:
    """The evaluation's recorded episode (its first) as an MCAP file."""
    from tetherperch.record.mcap_file import write_recording
    from tetherperch.record.sources import from_flip

    meta = {"controller": ev.controller, "seed": str(args.seed), "scenario": sc.name}
    meta["randomized"] = str(bool(args.randomize)).lower()
    write_recording(path, from_flip(ev.batch.trajectory, sc, **meta))
