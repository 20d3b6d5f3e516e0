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

The evaluation, the twin's missions and the figures: report/flip_outputs.py (the reproduce
report reads the same); here the options, the table and the recording.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from tetherperch.commands._output import (
    add_common_output,
    literal,
    out_dir,
    print_json,
    print_table,
)
from tetherperch.commands.simulate import add_record_argument
from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.report.flip_outputs import (
    check_flip_args,
    check_twin,
    flip_results,
    ratios,
    twin_summaries,
)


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
    check_twin(args.twin, args.jobs, sc)
    if args.record is not None:
        _check_record(args.record, args.controller)
    out = out_dir(args.out)
    res = flip_results(
        sc, out, args.controller, args.episodes, args.seed, args.randomize, args.format
    )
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
