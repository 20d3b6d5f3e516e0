"""The reproduce report, assembled and written: every paper figure the project can draw and
``report.md`` / ``report.json`` (issue 6; issue 21: the command and the demo both call it).

Runs design (§III-A, Eq. 1-2, Fig. 3, 5), energy (§III-C, Fig. 10), the flip with the
baseline and the shipped policy (§III-B, §V-B, Fig. 7), draws the reward weights and history
of the shipped run (Fig. 4, 6), collects whole missions in the twin (approach, in-plane
wind-up and wrap, the baseline flip, disarm, hang; Fig. 8, 9 of the first, the 16/21 of all
of §V-C) and writes each claim of the paper, its number, ours, the command that gives ours and,
where they differ, why (the claims and the table: :mod:`tetherperch.report.reproduce`).

The twin's missions go in background processes (:func:`start_missions`) while the rest runs.
``tetherperch reproduce`` and ``tetherperch demo`` call :func:`write_report`; the demo hands in
the results it already has.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.io import figure_file, json_safe, write_text_atomic
from tetherperch.kit.energy import energy_budget
from tetherperch.report.design_outputs import FIG_REGION, FIG_WRAP_TIME, design_results
from tetherperch.report.energy_outputs import FIGURE as FIG10
from tetherperch.report.energy_outputs import energy_results
from tetherperch.report.flip_outputs import COMPARISON as FIG7
from tetherperch.report.flip_outputs import check_flip_args, flip_results, write_figures
from tetherperch.report.reproduce import (
    Commands,
    FigureEntry,
    Report,
    ScheduleOnly,
    TwinMissions,
    build_claims,
    skipped_missions,
    twin_missions,
)

if TYPE_CHECKING:
    from tetherperch.flip.evaluate import FlipEvaluation
    from tetherperch.kit.design import DesignSummary
    from tetherperch.kit.energy import EnergyBudget
    from tetherperch.twin.batch import SeedMap

__all__ = [
    "DEFAULT_MISSIONS",
    "MAX_MISSIONS",
    "MISSION_CONTROLLER",
    "MISSION_STEP",
    "MISSION_SWING",
    "REPORT_JSON",
    "REPORT_MD",
    "TRAINING_JSON",
    "StageResults",
    "check_report_inputs",
    "stage_results",
    "start_missions",
    "training_figures",
    "write_report",
    "write_stage_outputs",
]

REPORT_MD = "report.md"
REPORT_JSON = "report.json"
FIG3 = "fig3_geometry.png"
FIG4 = "fig4_reward_weights.png"
FIG6 = "fig6_reward_vs_baseline.png"
FIG8 = "fig8_mission_path.png"
FIG9 = "fig9_mission_attitude.png"
MAX_MISSIONS = 100
DEFAULT_MISSIONS = 2
MISSION_CONTROLLER = "baseline"  # the controller that perches on the paper preset (docs/twin.md)
MISSION_STEP = "twin mission ("  # the label of a step that waits for a mission (demo counts)
MISSION_SWING = "inplane"  # the paper's 16 of 21 were flown in-plane (§V-C, §VI)
TRAINING_JSON = "flip_sac_training.json"  # `tetherperch train`'s training.json, as shipped
_HISTORY_KEYS = {"history", "weights_log", "reference", "timesteps", "total_timesteps"}

#: Called with a label as each step of the report starts (a progress bar).
Step = Callable[[str], None]


def check_report_inputs(sc: Scenario, episodes: int, seed: int, missions: int) -> str:
    """Raise UserError/ConfigError before anything is written; return why the twin is skipped
    ("" when it runs)."""
    check_flip_args("both", episodes, seed, sc)
    from tetherperch.report.energy_outputs import energy_results

    energy_results(sc, None, sc.energy.added_mass_fraction)  # the §III-C claims' mass hovers
    import importlib.util

    if importlib.util.find_spec("stable_baselines3") is None:
        raise UserError(
            "--controller both (the shipped policy): needs stable-baselines3; expected the "
            "learn extra (pip install 'tetherperch[learn]')"
        )
    if not 0 <= missions <= MAX_MISSIONS:
        raise UserError(f"--missions = {missions}: expected an integer in [0, {MAX_MISSIONS}]")
    if missions == 0:
        return "--missions 0"
    try:
        import mujoco  # noqa: F401
    except ImportError as exc:
        return f"`import mujoco` failed ({exc}); pip install 'tetherperch[twin]'"
    from tetherperch.approach import plan_approach
    from tetherperch.config import ConfigError
    from tetherperch.twin.model import build_model

    build_model(sc)  # the twin's own Scenario rules (ConfigError)
    try:
        plan_approach(sc, MISSION_SWING)  # a design the swing cannot wrap
    except ConfigError as exc:
        raise UserError(f"twin mission: {exc}") from None
    return ""


def start_missions(sc: Scenario, missions: int, skip_twin: str) -> SeedMap:
    """Start missions 0..K-1 in background processes (one per core), unless the twin is
    skipped (``skip_twin``, from :func:`check_report_inputs`); the first keeps its whole run.
    ``demo`` starts them before its first stage. Returns a
    :class:`~tetherperch.twin.batch.SeedMap` (no seeds when skipped)."""
    import os

    from tetherperch.twin.batch import SeedMap
    from tetherperch.twin.mission import mission_seed

    seeds = list(range(missions)) if not skip_twin else []
    jobs = max(1, min(len(seeds), os.cpu_count() or 1))
    args = (sc, MISSION_CONTROLLER, MISSION_SWING, True)
    return SeedMap(mission_seed, seeds, args=args, keep=seeds[0] if seeds else None, jobs=jobs)


@dataclass(frozen=True)
class StageResults:
    """The design summary, the energy budget and the flip of both controllers (by name) that
    the report reads."""

    design: DesignSummary
    energy: EnergyBudget
    flip: dict[str, FlipEvaluation]


def stage_results(sc: Scenario, episodes: int, seed: int) -> StageResults:
    """Design, energy and the flip of both controllers, computed and nothing written: a
    stage that refuses the Scenario leaves no file (then :func:`write_stage_outputs`)."""
    design = design_results(sc, None)
    energy = energy_results(sc, None)
    return StageResults(design, energy, flip_results(sc, None, "both", episodes, seed))


def write_stage_outputs(
    sc: Scenario, out: Path, stages: StageResults, seed: int, fmt: str = "png"
) -> StageResults:
    """The figures (and the flip's CSVs) of :func:`stage_results`'s stages in ``out``, as
    ``tetherperch design``, ``energy`` and ``flip --controller both`` write them (design and
    energy computed again: cheap). Returns the stages, as :func:`write_report` takes them."""
    write_figures(stages.flip, out, seed, fmt=fmt)
    design = design_results(sc, out, fmt)
    return StageResults(design, energy_results(sc, out, fmt=fmt), stages.flip)


def _policies_dir() -> Path:
    from tetherperch.learn.policy import shipped_policy_path

    return shipped_policy_path().parent


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def training_figures(
    sc: Scenario, out: Path, policies: Path, fmt: str = "png"
) -> tuple[FigureEntry, str]:
    """Fig. 4 and Fig. 6 from what ships beside the policy (§III-B), as ``fmt`` files.

    With the shipped run's training history (:data:`TRAINING_JSON`, the ``training.json``
    that ``train`` wrote: history, applied weights, baseline reference) both are drawn as
    ``train`` draws them; without it, Fig. 4 is the Scenario's schedule over the shipped
    run's length (from its card) and Fig. 6 is not made.

    Returns:
        (the Fig. 4 entry, a note on Fig. 6: "" when it was drawn).
    """
    from tetherperch.learn.policy import SHIPPED_POLICY
    from tetherperch.learn.schedule import RewardSchedule
    from tetherperch.report.learn_figures import (
        TrainingHistory,
        plot_relative_reward,
        plot_reward_weights,
    )

    files = sorted(p.name for p in policies.iterdir() if not p.name.startswith("_"))
    card = _read_json(policies / Path(SHIPPED_POLICY).with_suffix(".json").name)
    history = _read_json(policies / TRAINING_JSON)
    schedule = RewardSchedule.from_scenario(sc)
    fig4_file, fig6_file = figure_file(FIG4, fmt), figure_file(FIG6, fmt)
    if history.keys() >= _HISTORY_KEYS and history["history"]:
        result = TrainingHistory.from_json(history)
        plot_reward_weights(schedule, result, out / fig4_file)
        plot_relative_reward(result, out / fig6_file)
        fig4 = FigureEntry(
            "Fig. 4",
            f"R1/R2 weights over the shipped run's {result.total_timesteps} steps",
            fig4_file,
            "report.learn_figures.plot_reward_weights",
            f"schedule and the weights applied, from policies/{TRAINING_JSON}",
        )
        return fig4, ""
    total = int(card.get("timesteps", sc.learn.timesteps))
    fig4 = FigureEntry(
        "Fig. 4",
        f"the Scenario's R1/R2 weight schedule over the shipped run's {total} steps",
        fig4_file,
        "report.learn_figures.plot_reward_weights",
        "schedule only: no applied-weights log ships with the policy; "
        "`tetherperch train` draws both from its own run",
    )
    plot_reward_weights(schedule, ScheduleOnly(total, total), out / fig4_file)
    best = card.get("best_timesteps")
    kept = f"; its card gives the final evaluation, kept at {best} of {total} steps" if best else ""
    note = (
        f"Fig. 6: not made. The shipped policy ships without its training history: "
        f"src/tetherperch/policies/ holds {', '.join(files)}, no {TRAINING_JSON}{kept}. "
        f"`tetherperch train` writes fig6_reward_vs_baseline.png from its own run."
    )
    return fig4, note


def write_report(
    sc: Scenario,
    out: Path,
    *,
    episodes: int = 200,
    seed: int = 0,
    missions: int = DEFAULT_MISSIONS,
    options: str = "",
    skip_twin: str | None = None,
    running: SeedMap | None = None,
    step: Step | None = None,
    made_by: str | None = None,
    started: float | None = None,
    design: DesignSummary | None = None,
    energy: EnergyBudget | None = None,
    flip: dict[str, FlipEvaluation] | None = None,
    fmt: str = "png",
) -> Report:
    """Write the figures, ``report.md`` and ``report.json`` into ``out``.

    Args:
        sc: the Scenario.
        out: an existing folder.
        episodes, seed: the flip batch per controller.
        missions: whole twin missions, seeds 0..K-1 (in-plane, baseline flip; §V-C).
        options: the Scenario options of the run, for the commands in the table.
        skip_twin: the result of :func:`check_report_inputs` (None: check here).
        running: the missions, already started by :func:`start_missions` (None: start them
            here); closed on return.
        step: called with a label as each step starts (progress).
        made_by, started: the command that makes the report and its ``time.perf_counter()``
            at the start (default: ``tetherperch reproduce`` with these options, now).
        design, energy, flip: results the caller already has, with their figures in ``out``
            (:func:`write_stage_outputs`, or ``demo``'s stages); computed here when None.
        fmt: the figures' file format: png, pdf or svg.

    Returns:
        The :class:`~tetherperch.report.reproduce.Report` written.
    """
    t0 = time.perf_counter() if started is None else started
    step = step or (lambda label: None)
    if skip_twin is None:
        skip_twin = check_report_inputs(sc, episodes, seed, missions)
    running = running or start_missions(sc, missions, skip_twin)
    given = _Given(design, energy, flip)
    got = _gather(sc, out, episodes, seed, running, step, given, fmt)
    step("Fig. 8 and 9 of the first twin mission, report.md")
    if running.seeds:
        twin = twin_missions(MISSION_CONTROLLER, MISSION_SWING, got.rows)
    else:
        twin = skipped_missions(MISSION_CONTROLLER, MISSION_SWING, skip_twin)
    figures = _figures(sc, out, got, twin, fmt)
    report = Report(
        scenario=sc.name,
        command=made_by
        or f"tetherperch reproduce --episodes {episodes} --seed {seed} "
        f"--missions {missions}{options}",
        wall_s=time.perf_counter() - t0,
        claims=_claims(sc, got, twin, episodes, seed, missions, options),
        figures=figures,
        missions=twin,
        notes=(
            *([got.fig6_note] if got.fig6_note else []),
            *(
                [
                    "Fig. 8 and Fig. 9: not made, and 16/21 not compared: no twin missions "
                    f"({skip_twin})."
                ]
                if skip_twin
                else []
            ),
        ),
    )
    write_text_atomic(out / REPORT_JSON, json.dumps(json_safe(report.to_dict()), indent=2) + "\n")
    write_text_atomic(out / REPORT_MD, report.markdown())
    return report


@dataclass(frozen=True)
class _Given:
    """The results the caller already has (None: compute them, with their figures)."""

    design: DesignSummary | None
    energy: EnergyBudget | None
    flip: dict[str, FlipEvaluation] | None


@dataclass(frozen=True)
class _Gathered:
    """What the report's stages produced: the design, energy and flip results, the training
    figures, and the twin missions' rows (with the first run kept for Fig. 8 and 9)."""

    design: DesignSummary
    energy: EnergyBudget
    flip: dict[str, FlipEvaluation]
    fig4: FigureEntry
    fig6_note: str
    rows: list[dict[str, Any]]
    first: Any  # twin.mission.MissionRun of the first seed, or None


def _gather(
    sc: Scenario,
    out: Path,
    episodes: int,
    seed: int,
    running: SeedMap,
    step: Step,
    given: _Given,
    fmt: str,
) -> _Gathered:
    """Run (or take from the caller) each stage, writing its figures into ``out``; the twin
    missions are collected as they finish (``running`` is closed on return)."""
    try:
        step("design: Eq. 1-2, Fig. 3 geometry, Fig. 5 wrap time")
        design = given.design if given.design is not None else design_results(sc, out, fmt)
        from tetherperch.report.design_figures import plot_fig3_geometry

        plot_fig3_geometry(
            out / figure_file(FIG3, fmt),
            tether_length_m=sc.tether.length_m,
            diameter_m=sc.branch.diameter_m,
            contact_fraction=sc.approach.contact_fraction,
            wraps=sc.tether.wraps,
            gravity_mps2=sc.world.gravity_mps2,
        )
        step("energy: §III-C budget, Fig. 10")
        energy = given.energy if given.energy is not None else energy_results(sc, out, fmt=fmt)
        step(f"flip: baseline vs shipped policy, {episodes} episodes each, Fig. 7")
        flip = given.flip
        if flip is None:
            flip = flip_results(sc, out, "both", episodes, seed, fmt=fmt)
        step("Fig. 4 and 6: the shipped run's reward weights and history")
        fig4, fig6_note = training_figures(sc, out, _policies_dir(), fmt)
        rows, first = [], None
        seeds = running.seeds
        for i, (row, run) in enumerate(running.ordered()):
            step(f"{MISSION_STEP}{MISSION_SWING}, {MISSION_CONTROLLER}): {i + 1} of {len(seeds)}")
            rows.append(row)
            first = run if run is not None else first
    finally:
        running.close()
    return _Gathered(design, energy, flip, fig4, fig6_note, rows, first)


def _claims(
    sc: Scenario,
    got: _Gathered,
    twin: TwinMissions,
    episodes: int,
    seed: int,
    missions: int,
    options: str,
):
    """The paper's claims against ours, with the commands that show each of our numbers."""
    flip_cmd = f"tetherperch flip --controller both --episodes {episodes} --seed {seed}{options}"
    # §III-C's claims are for its 8 % (energy.added_mass_fraction), not the kit's real mass.
    paper_f = sc.energy.added_mass_fraction
    commands = Commands(
        design=f"tetherperch design --json{options}",
        energy=f"tetherperch energy --json --added-mass-fraction {paper_f:g}{options}",
        flip=f"{flip_cmd} --json",
        missions=f"tetherperch simulate --runs {max(missions, 1)} --swing {MISSION_SWING} "
        f"--controller {MISSION_CONTROLLER} --json{options}",
    )
    return build_claims(
        got.design,
        energy_budget(sc, paper_f),
        got.flip,
        twin,
        radius_m=sc.branch.radius_m,
        wrap_margin=sc.approach.wrap_margin,
        commands=commands,
        shipped_scenario=not options,
    )


def _figures(
    sc: Scenario, out: Path, got: _Gathered, twin: TwinMissions, fmt: str = "png"
) -> tuple[FigureEntry, ...]:
    """The report's figure table, Fig. 3 to Fig. 10 (drawing Fig. 8 and 9 here)."""

    def f(name: str) -> str:
        return figure_file(name, fmt)

    fig8, fig9 = _mission_figures(sc, out, got.first, twin, fmt)
    theta = got.design.contact_angle_rad
    return (
        FigureEntry(
            "Fig. 3",
            "Eq. 1's two moments; the design at θ = 0 and π/2",
            f(FIG3),
            "report.design_figures.plot_fig3_geometry",
            f"the paper's sketch is not in its text; read as in docs/geometry.md "
            f"(optimum here: θ = {theta:.3f} rad)",
        ),
        got.fig4,
        FigureEntry(
            "Fig. 5",
            "wait from first contact to n wraps vs branch diameter",
            f(FIG_WRAP_TIME),
            "tetherperch design --out",
            f"with gravity at {sc.approach.wrap_margin:g}x the least taut-wrap speed; the "
            "paper's curve is numerical too, its model not given",
        ),
        FigureEntry(
            "(Fig. 5, region)",
            "designs that wrap and hold over diameter and tether length",
            f(FIG_REGION),
            "tetherperch design --out",
            "not a paper figure; the reachable region of §I",
        ),
        FigureEntry(
            "Fig. 6",
            "reward relative to the baseline during training",
            None if got.fig6_note else f(FIG6),
            "report.learn_figures.plot_relative_reward",
            "the shipped policy ships no training history (below)"
            if got.fig6_note
            else f"the shipped run's evaluations, from policies/{TRAINING_JSON}",
        ),
        FigureEntry(
            "Fig. 7",
            "(a) baseline vs (b) shipped policy, path and roll bars",
            f(FIG7),
            "tetherperch flip --controller both --out",
            "planar flip model, nominal Scenario, first episode",
        ),
        fig8,
        fig9,
        FigureEntry(
            "Fig. 10",
            "operating time vs perched share, kit vs free drone",
            f(FIG10),
            "tetherperch energy --out",
            "the paper's Fig. 10 is the measured battery drop of one manoeuvre vs hovering; "
            "ours is the model's budget",
        ),
    )


def _mission_figures(
    sc: Scenario, out: Path, first: Any, twin: TwinMissions, fmt: str = "png"
) -> tuple[FigureEntry, FigureEntry]:
    """Fig. 8 and Fig. 9 of the first twin mission (or why not), as ``fmt`` files."""
    src8 = "twin.mission.mission_run + report.mission_figures.plot_mission_path"
    src9 = "twin.mission.mission_run + report.mission_figures.plot_mission_attitude"
    shows8 = "the drone's path from the start to the perch, side and top view, by phase"
    shows9 = "roll, pitch and collective thrust over the whole mission, phases shaded"
    why = twin.skipped or ("the first mission recorded nothing" if first is None else "")
    if not why and first.series.t_s.size == 0:
        why = f"the first mission recorded nothing ({first.outcome})"
    if why:
        return (
            FigureEntry("Fig. 8", shows8, None, src8, f"not run: {why}"),
            FigureEntry("Fig. 9", shows9, None, src9, f"not run: {why}"),
        )
    from tetherperch.report.mission_figures import plot_mission_attitude, plot_mission_path

    fig8, fig9 = figure_file(FIG8, fmt), figure_file(FIG9, fmt)
    plot_mission_path(first, out / fig8, sc.branch.radius_m)
    plot_mission_attitude(first, out / fig9, sc.drone.max_thrust_n)
    run = f"twin mission, seed {first.seed}, {first.outcome}"
    return (
        FigureEntry(
            "Fig. 8",
            shows8,
            fig8,
            src8,
            f"{run}: the paper's is a real flight's motion capture, with gaps; ours is the "
            "simulated path, without gaps, its set-points dashed and the weight's path faint",
        ),
        FigureEntry(
            "Fig. 9",
            shows9,
            fig9,
            src9,
            f"{run}: the paper's is a real flight's log; ours is the twin's, thrust as a share "
            "of full thrust",
        ),
    )
