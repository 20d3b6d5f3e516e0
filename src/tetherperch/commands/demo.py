"""``tetherperch demo``: the whole story on the chosen preset (default: the paper's).

Runs each stage (design, energy, the flip baseline vs the shipped policy, the flight plan,
and last the reproduce report with one whole twin mission, flown in a background process from
the start), writes its JSON and figures to ``--out`` (default ``tetherperch-out/``), shows
progress as it goes and ends with a one-screen summary (with the twin mission's outcome and
wraps), the path of its Fig. 8 and the path of ``report.md``. The stages' results and the
report are library functions (report/*_outputs.py, report/paper_report.py).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tetherperch.commands._output import json_safe, out_dir, stage_progress
from tetherperch.config import Scenario
from tetherperch.io import write_text_atomic

DEMO_MISSIONS = 1


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``demo``."""
    p.add_argument(
        "--out",
        metavar="DIR",
        default="tetherperch-out",
        help="folder for the tables and figures (default: tetherperch-out)",
    )
    from tetherperch.commands.reproduce import add_report_arguments

    # episodes, seed, missions: the demo hands them to the report; one twin mission keeps the
    # demo under 3 minutes on a 2-core machine
    add_report_arguments(p, missions=DEMO_MISSIONS)


@dataclass
class _Context:
    """What the stages share: the results as objects (the report reuses them) and a way to
    show a sub-step's label."""

    label: Callable[[str], None]
    twin_skip: str  # why the report's twin stage is skipped ("" when it runs)
    started: float  # time.perf_counter() when the demo started
    missions: Any = None  # twin.batch.SeedMap of paper_report.start_missions, from the start
    objects: dict[str, Any] = field(default_factory=dict)


def _compute(sc: Scenario, args: argparse.Namespace, ctx: _Context) -> None:
    """Every stage's numbers but the report's, before anything is written: a Scenario or
    option that one stage refuses leaves no file of the stages before it."""
    from tetherperch.mission import plan_flight
    from tetherperch.report.design_outputs import design_results as design
    from tetherperch.report.energy_outputs import energy_results as energy
    from tetherperch.report.flip_outputs import flip_results as flip

    ctx.label("checking every stage before writing: design, energy")
    ctx.objects["design"] = design(sc, None)
    ctx.objects["energy"] = energy(sc, None)
    ctx.label("checking every stage before writing: flight plan")
    ctx.objects["plan"] = plan_flight(sc, "policy")
    ctx.label(f"checking every stage before writing: flip, {args.episodes} episodes x 2")
    ctx.objects["flip"] = flip(sc, None, "both", args.episodes, args.seed)


def _design(sc: Scenario, out: Path, args: argparse.Namespace, ctx: _Context) -> dict[str, Any]:
    from tetherperch.report.design_outputs import design_results

    # the figures (the numbers again: cheap)
    ctx.objects["design"] = design_results(sc, out, args.format)
    return ctx.objects["design"].to_dict()


def _energy(sc: Scenario, out: Path, args: argparse.Namespace, ctx: _Context) -> dict[str, Any]:
    from tetherperch.report.energy_outputs import energy_results

    ctx.objects["energy"] = energy_results(sc, out, fmt=args.format)
    return ctx.objects["energy"].to_dict()


def _flip(sc: Scenario, out: Path, args: argparse.Namespace, ctx: _Context) -> dict[str, Any]:
    from tetherperch.report.flip_outputs import write_figures

    evs = ctx.objects["flip"]
    write_figures(evs, out, args.seed, fmt=args.format)
    return {name: ev.to_dict() for name, ev in evs.items()}


def _plan(sc: Scenario, out: Path, args: argparse.Namespace, ctx: _Context) -> dict[str, Any]:
    from tetherperch.commands.plan import write_plan

    plan = ctx.objects["plan"]
    paths = write_plan(plan, out, fmt=args.format)
    return {**plan.summary.to_dict(), "rows": int(plan.time_s.size), "paths": paths}


def _report(sc: Scenario, out: Path, args: argparse.Namespace, ctx: _Context) -> dict[str, Any]:
    from tetherperch.commands.reproduce import scenario_options
    from tetherperch.report.paper_report import write_report

    options = scenario_options(args)
    report = write_report(
        sc,
        out,
        episodes=args.episodes,
        seed=args.seed,
        missions=args.missions,
        options=options,
        skip_twin=ctx.twin_skip,
        running=ctx.missions,
        step=lambda label: ctx.label(f"reproduce report: {label}"),
        made_by=f"tetherperch demo --episodes {args.episodes} --seed {args.seed} "
        f"--missions {args.missions}{options}",
        started=ctx.started,
        design=ctx.objects["design"],
        energy=ctx.objects["energy"],
        flip=ctx.objects["flip"],
        fmt=args.format,
    )
    return report.to_dict()


Stage = Callable[[Scenario, Path, argparse.Namespace, _Context], dict[str, Any]]
STAGES: list[tuple[str, str, Stage]] = [
    ("design", "design calculator (Eq. 1-2, capstan, Fig. 5)", _design),
    ("energy", "energy budget (§III-C)", _energy),
    ("flip", "flip-over, baseline vs the shipped SAC policy (§III-B, Fig. 7)", _flip),
    ("plan", "flight plan: approach + learned flip + disarm (ENU and PX4 NED)", _plan),
    ("report", "reproduce report: the paper's claims and figures, twin mission", _report),
]


def _summary_rows(results: dict[str, dict[str, Any]]) -> list[tuple[str, str]]:
    d, e = results["design"], results["energy"]
    rows = [
        ("min tether length (Eq. 2)", f"{d['min_tether_length_m']:.3f} m"),
        ("wraps that hold (capstan)", f"{d['wraps_to_hold']}  (margin {d['holding_margin']:.1f}x)"),
        (
            "contact speed / angle (Eq. 1)",
            f"{d['contact_speed_mps']:.2f} m/s at {d['contact_angle_rad']:.3f} rad (paper pi/2)",
        ),
        ("wrap time", f"{d['wrap_time_s']:.2f} s  (paper: about 1.6 s)"),
        ("hover power", f"{e['hover_power_w']:.0f} W"),
        (
            f"flight time lost to the kit ({e['added_mass_fraction']:.1%} mass)",
            f"{e['flight_time_loss']:.1%}  (paper: about 12 % for 8 %)",
        ),
        ("break-even perching share", f"{e['break_even_perch_share']:.1%}  (paper: >= 12 %)"),
    ]
    b, p = results["flip"]["baseline"], results["flip"]["policy"]
    w1, w2 = b["reward_weights"]
    rows += [
        ("flip success, baseline / policy", f"{b['success_rate']:.1%} / {p['success_rate']:.1%}"),
        (
            f"flip return (w1 = {w1:g}, w2 = {w2:g})",
            f"{b['mean_return']:.0f} / {p['mean_return']:.0f}  "
            f"(x{p['mean_return'] / b['mean_return']:.2f}; paper: about x1.18)",
        ),
        (
            "flip time to disarm",
            f"{b['mean_time_to_disarm_s']:.2f} s / {p['mean_time_to_disarm_s']:.2f} s",
        ),
        ("flip energy", f"{b['mean_energy_j']:.0f} J / {p['mean_energy_j']:.0f} J"),
    ]
    pl = results["plan"]
    rows += [
        ("plan duration / disarm at", f"{pl['duration_s']:.1f} s / {pl['disarm_time_s']:.1f} s"),
        (
            "plan: rotors clear the branch",
            "yes" if pl["brake_clears_branch"] else "NO: the approach passes the branch",
        ),
    ]
    rep = results["report"]
    agree = sum(c["status"] == "agrees" for c in rep["claims"])
    rows += [
        *mission_rows(rep["missions"]),
        ("paper claims that agree", f"{agree} of {len(rep['claims'])} (report.md)"),
    ]
    return rows


def mission_rows(m: dict[str, Any]) -> list[tuple[str, str]]:
    """The summary's twin-mission lines: the outcome (or k/K perched and the outcomes) and
    the turns of the weight (§V-D; the paper's 16/21 beside k/K).

    Args:
        m: the report's ``missions`` object (``report.reproduce.twin_missions`` as a dict,
            with ``perched``).

    Returns:
        (label, value) rows for the summary table; one row naming why where not run.
    """
    label = f"twin mission ({m['swing']}, {m['controller']} flip)"
    if m["skipped"]:
        return [(label, f"not run: {m['skipped']}")]
    n = len(m["seeds"])
    if n == 1:
        wrap = m["wrap_time_s"][0]  # None in JSON where not one turn
        wt = f", wrap time {wrap:.2f} s" if wrap is not None and math.isfinite(wrap) else ""
        return [
            (label, f"{m['outcomes'][0]} (seed {m['seeds'][0]})"),
            (
                "twin mission: turns of the weight",
                f"{m['wraps'][0]:.2f} ({m['wound_turns'][0]:.2f} wound on the branch{wt})",
            ),
        ]
    counts: dict[str, int] = {}
    for o in m["outcomes"]:
        counts[o] = counts.get(o, 0) + 1
    mean = sum(m["wraps"]) / n
    return [
        (
            f"twin missions ({m['swing']}, {m['controller']} flip)",
            f"{m['perched']}/{n} perched ({', '.join(f'{o} {c}' for o, c in counts.items())}; "
            "paper: 16/21)",
        ),
        ("twin missions: mean turns of the weight", f"{mean:.2f}"),
    ]


def _fig8_path(out: Path, report: dict[str, Any]) -> Path | None:
    """The twin mission's Fig. 8, where the report drew it."""
    for f in report["figures"]:
        if f["figure"] == "Fig. 8" and f["file"]:
            return (out / f["file"]).resolve()
    return None


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Run every stage, writing ``NAME.json`` and figures into the output folder."""
    from tetherperch.commands._output import print_table
    from tetherperch.report.paper_report import (
        MISSION_STEP,
        REPORT_MD,
        check_report_inputs,
        start_missions,
    )

    twin_skip = check_report_inputs(sc, args.episodes, args.seed, args.missions)  # before any write
    results: dict[str, dict[str, Any]] = {}
    t0 = time.perf_counter()
    with stage_progress() as progress:
        # the report's twin missions count as steps: it advances one as each finishes
        n_missions = 0 if twin_skip else args.missions
        task = progress.add_task("demo", total=len(STAGES) + n_missions)

        waiting = [False]  # the last label was the report waiting for a mission

        def show(text: str) -> None:
            if waiting[0]:
                progress.advance(task)  # the mission it waited for has finished
            waiting[0] = text.startswith(f"reproduce report: {MISSION_STEP}")
            progress.update(task, description=text)

        ctx = _Context(show, twin_skip, t0)
        # the twin missions fly in background processes from the start (the longest part);
        # the report stage collects them
        ctx.missions = start_missions(sc, args.missions, twin_skip)
        try:
            _compute(sc, args, ctx)  # every stage's numbers, before any file
            out = out_dir(args.out)
            assert out is not None
            for key, label, stage in STAGES:
                progress.update(task, description=label)
                results[key] = stage(sc, out, args, ctx)
                write_text_atomic(
                    out / f"{key}.json", json.dumps(json_safe(results[key]), indent=2) + "\n"
                )
                progress.advance(task)
        finally:
            ctx.missions.close()
    write_text_atomic(out / "summary.json", json.dumps(json_safe(results), indent=2) + "\n")
    print_table(
        f"tetherperch demo: {sc.name} preset ({time.perf_counter() - t0:.1f} s)",
        _summary_rows(results),
    )
    print(f"tables and figures: {out.resolve()}")
    fig8 = _fig8_path(out, results["report"])
    if fig8 is not None:
        print(f"Fig. 8, the twin mission's path: {fig8}")
    print(f"report: {(out / REPORT_MD).resolve()}")
    return 0
