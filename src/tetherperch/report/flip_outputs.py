"""The flip's results and figures (paper §III-B, §V-B, Fig. 7): what ``tetherperch flip``
prints and writes, and what the reproduce report reads.

A controller (``baseline``, ``policy``: the shipped SAC policy, ``policy:PATH``, or ``both``)
is evaluated on a seeded batch, scored with the curriculum's final reward weights so returns
compare; the first episode's trajectory is written as CSV and figure, and for two
controllers Fig. 7 a vs b. :func:`twin_summaries` flies whole missions in the MuJoCo twin
with each controller's flip and compares them with the MDP flown from the same starts.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.guards import numerics_checked_after, require_finite, require_hover
from tetherperch.io import check_seed, figure_file

__all__ = [
    "COMPARISON",
    "FIGURE",
    "MAX_EPISODES",
    "MAX_JOBS",
    "MAX_TWIN_RUNS",
    "RATIO_KEYS",
    "TRAJECTORY",
    "TWIN_SWING",
    "UNDEFINED_FIELDS",
    "check_flip_args",
    "check_twin",
    "controller_names",
    "evaluate",
    "flip_results",
    "ratios",
    "scored_scenario",
    "twin_summaries",
    "write_figures",
]

FIGURE = "flip_trajectory.png"
TRAJECTORY = "flip_trajectory.csv"
COMPARISON = "flip_fig7_baseline_vs_policy.png"
MAX_EPISODES = 100_000  # one batch lives in memory
MAX_TWIN_RUNS = 10_000
TWIN_SWING = "figure8"  # simulate's default swing (§V-E)
MAX_JOBS = 64
RATIO_KEYS = ("success_rate", "mean_return", "mean_time_to_disarm_s", "mean_energy_j")

#: Fields of an evaluation where nan means "none": no episode disarmed.
UNDEFINED_FIELDS = ("mean_time_to_disarm_s",)


def controller_names(controller: str) -> list[str]:
    """The controllers that ``--controller`` asks for."""
    if controller == "both":
        return ["baseline", "policy"]
    return [controller]


def check_twin(runs: int, jobs: int, sc: Scenario) -> None:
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
    for n in controller_names(controller):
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
    if "baseline" in controller_names(controller):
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
    ctrls = {n: _controller(n, sc) for n in controller_names(controller)}  # load before running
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


def flip_results(
    sc: Scenario,
    out: Path | None,
    controller: str = "baseline",
    episodes: int = 200,
    seed: int = 0,
    randomize: bool = False,
    fmt: str = "png",
):
    """Evaluate ``controller``; figures (``fmt``: png, pdf or svg) and CSV go to ``out`` when
    given (:func:`write_figures`).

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
