"""``tetherperch reproduce``: every paper figure the project can draw and ``report.md``.

Runs design (Eq. 1-2, Fig. 3, 5), energy (§III-C, Fig. 10), the flip with the baseline and
the shipped policy (§V-B, Fig. 7), draws the reward weights of the shipped run (Fig. 4) and
the twin's flip and hang (Fig. 9-like, needs mujoco), and writes ``report.md`` (and
``report.json``): each claim of the paper, its number, ours, the command that gives ours and,
where they differ, why. The twin's perch runs go in background processes while the rest runs.
``demo`` calls :func:`produce` as its last stage with the results it already has.
"""

from __future__ import annotations

import argparse
import json
import shlex
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tetherperch.commands._output import _clean, out_dir, print_json
from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.report.reproduce import (
    Commands,
    FigureEntry,
    PerchPhase,
    Report,
    ScheduleOnly,
    build_claims,
    perch_phase,
)

DEFAULT_OUT = "tetherperch-out/reproduce"
REPORT_MD = "report.md"
REPORT_JSON = "report.json"
FIG3 = "fig3_geometry.png"
FIG4 = "fig4_reward_weights.png"
FIG6 = "fig6_reward_vs_baseline.png"
FIG9 = "fig9_twin_flip_hang.png"
MAX_PERCH_SEEDS = 16
PERCH_CONTROLLER = "baseline"  # the controller that perches on the paper preset (docs/twin.md)

Step = Callable[[str], None]


def add_report_arguments(p: argparse.ArgumentParser) -> None:
    """The options the report reads (``reproduce`` and ``demo`` share them)."""
    p.add_argument(
        "--episodes", type=int, default=200, help="flip episodes per controller (default: 200)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the first flip episode (0)")
    p.add_argument(
        "--perch-seeds",
        type=int,
        default=2,
        metavar="K",
        help="twin perch-phase runs, seeds 0..K-1, ~30 s each, one per core; 0: none (default: 2)",
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``reproduce``."""
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"(default: {DEFAULT_OUT})")
    p.add_argument("--json", action="store_true", help="print report.json on stdout too")
    add_report_arguments(p)


def scenario_options(args: argparse.Namespace) -> str:
    """The Scenario options of this run, as they would be typed (empty for the defaults)."""
    parts: list[str] = []
    if getattr(args, "preset", "paper") != "paper":
        parts += ["--preset", args.preset]
    if getattr(args, "config", None):
        parts += ["--config", args.config]
    for s in getattr(args, "sets", []) or []:
        parts += ["--set", s]
    return "".join(f" {shlex.quote(x)}" for x in parts)


def check(sc: Scenario, episodes: int, seed: int, perch_seeds: int) -> str:
    """Raise UserError/ConfigError before anything is written; return why the twin is skipped
    ("" when it runs)."""
    from tetherperch.commands.flip import _check as check_flip

    check_flip("both", episodes, seed, sc)
    import importlib.util

    if importlib.util.find_spec("stable_baselines3") is None:
        raise UserError(
            "--controller both (the shipped policy): needs stable-baselines3; expected the "
            "learn extra (pip install 'tetherperch[learn]')"
        )
    if not 0 <= perch_seeds <= MAX_PERCH_SEEDS:
        raise UserError(
            f"--perch-seeds = {perch_seeds}: expected an integer in [0, {MAX_PERCH_SEEDS}]"
        )
    if perch_seeds == 0:
        return "--perch-seeds 0"
    try:
        import mujoco  # noqa: F401
    except ImportError as exc:
        return f"`import mujoco` failed ({exc}); pip install 'tetherperch[twin]'"
    from tetherperch.twin.model import build_model
    from tetherperch.twin.perch import wrapped_rope_nodes

    build_model(sc)  # the twin's own Scenario rules (ConfigError)
    try:
        wrapped_rope_nodes(sc)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    return ""


def _perch_one(sc: Scenario, seed: int):
    """One perch-phase run of the twin (a worker process)."""
    from tetherperch.flip.evaluate import make_controller
    from tetherperch.twin.perch import perch_run

    return perch_run(sc, make_controller(PERCH_CONTROLLER, sc), seed=seed)


def _start_perch(sc: Scenario, seeds: Sequence[int]):
    """Start the perch runs in background processes: (pool, futures)."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    jobs = max(1, min(len(seeds), os.cpu_count() or 1))
    # forkserver: MuJoCo and torch do not survive a plain fork well (twin.perch.perch_batch)
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("forkserver"))
    return pool, [pool.submit(_perch_one, sc, int(s)) for s in seeds]


TRAINING_JSON = "training.json"  # what `tetherperch train` writes beside its policy
_HISTORY_KEYS = {"history", "weights_log", "reference", "timesteps", "total_timesteps"}


def _policies_dir() -> Path:
    from tetherperch.learn.policy import shipped_policy_path

    return shipped_policy_path().parent


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def training_figures(sc: Scenario, out: Path, policies: Path) -> tuple[FigureEntry, str]:
    """Fig. 4 and Fig. 6 from what ships beside the policy (§III-B).

    With a ``training.json`` (a TrainResult: history, applied weights, baseline reference)
    both are drawn as ``train`` draws them; without one, Fig. 4 is the Scenario's schedule
    over the shipped run's length (from its card) and Fig. 6 is not made.

    Returns:
        (the Fig. 4 entry, a note on Fig. 6: "" when it was drawn).
    """
    from types import SimpleNamespace

    from tetherperch.learn.policy import SHIPPED_POLICY
    from tetherperch.learn.schedule import RewardSchedule
    from tetherperch.report.learn_figures import plot_relative_reward, plot_reward_weights

    files = sorted(p.name for p in policies.iterdir() if not p.name.startswith("_"))
    card = _read_json(policies / Path(SHIPPED_POLICY).with_suffix(".json").name)
    history = _read_json(policies / TRAINING_JSON)
    schedule = RewardSchedule.from_scenario(sc)
    if history.keys() >= _HISTORY_KEYS and history["history"]:
        result = SimpleNamespace(**history)
        plot_reward_weights(schedule, result, out / FIG4)
        plot_relative_reward(result, out / FIG6)
        fig4 = FigureEntry(
            "Fig. 4",
            f"R1/R2 weights over the shipped run's {result.total_timesteps} steps",
            FIG4,
            "report.learn_figures.plot_reward_weights",
            f"schedule and the weights applied, from policies/{TRAINING_JSON}",
        )
        return fig4, ""
    total = int(card.get("timesteps", sc.learn.timesteps))
    fig4 = FigureEntry(
        "Fig. 4",
        f"the Scenario's R1/R2 weight schedule over the shipped run's {total} steps",
        FIG4,
        "report.learn_figures.plot_reward_weights",
        "schedule only: no applied-weights log ships with the policy; "
        "`tetherperch train` draws both from its own run",
    )
    plot_reward_weights(schedule, ScheduleOnly(total, total), out / FIG4)
    best = card.get("best_timesteps")
    kept = f"; its card gives the final evaluation, kept at {best} of {total} steps" if best else ""
    note = (
        f"Fig. 6: not made. The shipped policy ships without its training history: "
        f"src/tetherperch/policies/ holds {', '.join(files)}, no {TRAINING_JSON}{kept}. "
        f"`tetherperch train` writes fig6_reward_vs_baseline.png from its own run."
    )
    return fig4, note


def produce(
    sc: Scenario,
    out: Path,
    *,
    episodes: int = 200,
    seed: int = 0,
    perch_seeds: int = 2,
    options: str = "",
    skip_twin: str | None = None,
    step: Step | None = None,
    made_by: str | None = None,
    started: float | None = None,
    design=None,
    energy=None,
    flip: dict[str, Any] | None = None,
) -> Report:
    """Write the figures, ``report.md`` and ``report.json`` into ``out`` (shared with demo).

    Args:
        sc: the Scenario.
        out: an existing folder.
        episodes, seed: the flip batch per controller.
        perch_seeds: twin perch runs, seeds 0..K-1.
        options: the Scenario options of the run, for the commands in the table.
        skip_twin: the result of :func:`check` (None: check here).
        step: called with a label as each step starts (progress).
        made_by, started: the command that makes the report and its ``time.perf_counter()``
            at the start (default: this ``reproduce`` call, now).
        design, energy, flip: results the caller already has, with their figures in ``out``
            (``demo``); computed here when None.

    Returns:
        The :class:`~tetherperch.report.reproduce.Report` written.
    """
    t0 = time.perf_counter() if started is None else started
    step = step or (lambda label: None)
    if skip_twin is None:
        skip_twin = check(sc, episodes, seed, perch_seeds)
    seeds = list(range(perch_seeds)) if not skip_twin else []
    pool, futures = _start_perch(sc, seeds) if seeds else (None, [])
    try:
        step("design: Eq. 1-2, Fig. 3 geometry, Fig. 5 wrap time")
        if design is None:
            from tetherperch.commands.design import produce as produce_design

            design = produce_design(sc, out)
        from tetherperch.report.design_figures import plot_fig3_geometry

        plot_fig3_geometry(
            out / FIG3,
            tether_length_m=sc.tether.length_m,
            diameter_m=sc.branch.diameter_m,
            contact_fraction=sc.approach.contact_fraction,
            wraps=sc.tether.wraps,
            gravity_mps2=sc.world.gravity_mps2,
        )
        step("energy: §III-C budget, Fig. 10")
        if energy is None:
            from tetherperch.commands.energy import produce as produce_energy

            energy = produce_energy(sc, out)
        step(f"flip: baseline vs shipped policy, {episodes} episodes each, Fig. 7")
        if flip is None:
            from tetherperch.commands.flip import produce as produce_flip

            flip = produce_flip(sc, out, "both", episodes, seed)
        step("Fig. 4 and 6: the shipped run's reward weights and history")
        fig4, fig6_note = training_figures(sc, out, _policies_dir())
        runs = []
        for i, fut in enumerate(futures):
            step(f"twin perch phase ({PERCH_CONTROLLER}): run {i + 1} of {len(futures)}")
            runs.append(fut.result())
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    step("Fig. 9-like twin series, report.md")
    if seeds:
        perch = perch_phase(PERCH_CONTROLLER, seeds, runs)
    else:
        perch = PerchPhase(PERCH_CONTROLLER, (), (), (), (), skipped=skip_twin)
    figures = _figures(sc, out, design, fig4, fig6_note, runs, perch)
    flip_cmd = f"tetherperch flip --controller both --episodes {episodes} --seed {seed}{options}"
    commands = Commands(
        design=f"tetherperch design --json{options}",
        energy=f"tetherperch energy --json{options}",
        flip=f"{flip_cmd} --json",
        perch=f"tetherperch reproduce --perch-seeds {max(perch_seeds, 1)}{options}",
    )
    claims = build_claims(
        design,
        energy,
        flip,
        perch,
        radius_m=sc.branch.radius_m,
        speed_factor=sc.approach.contact_speed_factor,
        commands=commands,
        shipped_scenario=not options,
    )
    notes = (
        *([fig6_note] if fig6_note else []),
        "Fig. 8 and the full Fig. 9: not made. The twin's flown mission (approach and wrap, "
        "then the flip) is not built yet; the Fig. 9-like figure is the perch phase only.",
        "16/21 perched: not reproduced; the twin's Monte Carlo of whole missions needs the "
        "flown approach and wrap.",
    )
    report = Report(
        scenario=sc.name,
        command=made_by
        or f"tetherperch reproduce --episodes {episodes} --seed {seed} "
        f"--perch-seeds {perch_seeds}{options}",
        wall_s=time.perf_counter() - t0,
        claims=claims,
        figures=figures,
        perch=perch,
        notes=notes,
    )
    (out / REPORT_JSON).write_text(json.dumps(_clean(report.to_dict()), indent=2) + "\n")
    (out / REPORT_MD).write_text(report.markdown())
    return report


def _figures(
    sc: Scenario, out: Path, design, fig4: FigureEntry, fig6_note: str, runs, perch: PerchPhase
) -> tuple[FigureEntry, ...]:
    from tetherperch.commands.design import FIG_REGION, FIG_WRAP_TIME
    from tetherperch.commands.energy import FIGURE as FIG10
    from tetherperch.commands.flip import COMPARISON as FIG7

    if runs:
        from tetherperch.report.reproduce import plot_twin_flip_hang

        first = runs[0]
        plot_twin_flip_hang(
            first,
            out / FIG9,
            f"Twin, flip and hang only (cf. Fig. 9): {PERCH_CONTROLLER}, seed "
            f"{perch.seeds[0]}, {first.outcome}",
        )
        fig9 = FigureEntry(
            "Fig. 9 (like)",
            "twin, flip and hang only: roll and set-point, thrust, position",
            FIG9,
            "twin.perch.perch_run + report.reproduce.plot_twin_flip_hang",
            "the perch phase from a wound start, not the flown manoeuvre; thrust in N, "
            "not the paper's motor-load share",
        )
    else:
        fig9 = FigureEntry(
            "Fig. 9 (like)",
            "twin, flip and hang only",
            None,
            "twin.perch.perch_run",
            f"not run: {perch.skipped}",
        )
    theta = design.contact_angle_rad
    return (
        FigureEntry(
            "Fig. 3",
            "Eq. 1's two moments; the design at θ = 0 and π/2",
            FIG3,
            "report.design_figures.plot_fig3_geometry",
            f"the paper's sketch is not in its text; read as in docs/geometry.md "
            f"(optimum here: θ = {theta:.3f} rad)",
        ),
        fig4,
        FigureEntry(
            "Fig. 5",
            "wait from first contact to n wraps vs branch diameter",
            FIG_WRAP_TIME,
            "tetherperch design --out",
            f"with gravity at {sc.approach.contact_speed_factor:g}x the Eq. 1 speed; the "
            "paper's curve is numerical too, its model not given",
        ),
        FigureEntry(
            "(Fig. 5, region)",
            "designs that wrap and hold over diameter and tether length",
            FIG_REGION,
            "tetherperch design --out",
            "not a paper figure; the reachable region of §I",
        ),
        FigureEntry(
            "Fig. 6",
            "reward relative to the baseline during training",
            None if fig6_note else FIG6,
            "report.learn_figures.plot_relative_reward",
            "the shipped policy ships no training history (below)" if fig6_note else "",
        ),
        FigureEntry(
            "Fig. 7",
            "(a) baseline vs (b) shipped policy, path and roll bars",
            FIG7,
            "tetherperch flip --controller both --out",
            "planar flip model, nominal Scenario, first episode",
        ),
        FigureEntry(
            "Fig. 8",
            "position over the whole flown manoeuvre",
            None,
            "-",
            "the twin's flown mission is not built yet",
        ),
        fig9,
        FigureEntry(
            "Fig. 10",
            "operating time vs perched share, kit vs free drone",
            FIG10,
            "tetherperch energy --out",
            "the paper's Fig. 10 is the measured battery drop of one manoeuvre vs hovering; "
            "ours is the model's budget",
        ),
    )


def _progress_steps(perch_seeds: int, skip: str) -> int:
    return 5 + (0 if skip else perch_seeds)


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Regenerate the figures and write report.md; print its table's status and path."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    skip = check(sc, args.episodes, args.seed, args.perch_seeds)
    out = out_dir(args.out)
    assert out is not None
    console = Console(stderr=True)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=console,
    ) as progress:
        task = progress.add_task("reproduce", total=_progress_steps(args.perch_seeds, skip))
        started = [False]

        def step(label: str) -> None:
            if started[0]:
                progress.advance(task)
            started[0] = True
            progress.update(task, description=label)

        report = produce(
            sc,
            out,
            episodes=args.episodes,
            seed=args.seed,
            perch_seeds=args.perch_seeds,
            options=scenario_options(args),
            skip_twin=skip,
            step=step,
        )
        progress.advance(task)
    if args.json:
        print_json(report.to_dict())
        return 0
    _print_summary(report, out)
    return 0


def _print_summary(report: Report, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"tetherperch reproduce: {report.scenario} ({report.wall_s:.1f} s)")
    for col in ("claim", "paper", "ours", "status"):
        table.add_column(col)
    for c in report.claims:
        table.add_row(c.claim, c.paper, c.ours, c.status)
    Console().print(table)
    made = [f.file for f in report.figures if f.file]
    print(f"figures: {len(made)} in {out}")
    print(f"report: {(out / REPORT_MD).resolve()}")
