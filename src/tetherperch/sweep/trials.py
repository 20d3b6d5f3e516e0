"""One trial of a sweep: a design point x a seed through the stages, as one table row.

:func:`run_trial` is the only code a backend runs; the local and the Ray backends call the
same function with the same :class:`Trial` and get the same row (but ``wall_s`` and
``host``). A trial never raises: an invalid Scenario is a row with ``status = "invalid"``
and the reason, a stage that raises is a row with ``status = "error"``, the stage and the
exception, and the metrics of the stages before it.

Headline columns (docs/assumptions.md, "Sweeps: energy per perch"):

- ``success_rate``: the twin's mission success when the twin ran; else the flip's success
  rate of ``sweep.controller`` times the design's feasibility (1 if the tether wraps and
  holds, else 0), which is what the planar flip model alone cannot see;
- ``attempt_energy_j``: the approach energy (electrical power of the drone with its kit along
  the planned approach, ``energy`` stage) plus the controller's mean flip energy;
- ``energy_per_perch_j`` = ``attempt_energy_j / success_rate``: with independent attempts a
  perch takes 1 / p attempts on average, each costing an attempt's energy (inf at p = 0).
"""

from __future__ import annotations

import math
import socket
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from tetherperch.config import ConfigError, Scenario
from tetherperch.sweep.spec import ALIASES, Stages
from tetherperch.twin.outcome import MISSION_OUTCOMES

__all__ = [
    "HEADLINE",
    "ID_COLUMNS",
    "TAIL_COLUMNS",
    "TWIN_OUTCOMES",
    "Trial",
    "failed_row",
    "metric_columns",
    "run_trial",
    "trial_scenario",
]

ID_COLUMNS: tuple[str, ...] = ("trial", "point", "seed", "status", "reason")
HEADLINE: tuple[str, ...] = (
    "success_rate",
    "success_source",
    "attempt_energy_j",
    "energy_per_perch_j",
)
TAIL_COLUMNS: tuple[str, ...] = ("wall_s", "host", "extra")
#: Outcome names of ``twin.mission.monte_carlo`` (``outcome_<name>`` counts); the module
#: imports no MuJoCo until a mission runs.
TWIN_OUTCOMES: tuple[str, ...] = MISSION_OUTCOMES
_FLIP_METRICS = (
    "success_rate",
    "mean_return",
    "mean_time_to_disarm_s",
    "mean_energy_j",
    "max_peak_tension_n",
)
_TRAIN_METRICS = (
    "wall_s",
    "timesteps",
    "polish_generations",
    "kept_policy",
    "best_return_ratio",
    "best_success_rate",
)
_GATED = ("train", "flip", "twin")  # skipped where the design cannot perch


@dataclass(frozen=True)
class Trial:
    """One design point at one seed; what a backend ships to a worker."""

    index: int  # row id in the table, 0..n_trials-1
    point: int  # design point id
    seed: int
    values: tuple[tuple[str, float], ...]  # varied key -> value (aliases as written)
    base: Scenario
    stages: Stages
    controller: str  # headline controller
    skip_infeasible: bool
    folder: str  # absolute folder for this trial's files (training); "" for none


def _design_fields() -> list[str]:
    from tetherperch.kit.design import DesignSummary

    return [f.name for f in fields(DesignSummary)]


def _energy_fields() -> list[str]:
    from tetherperch.kit.energy import EnergyBudget

    return [f.name for f in fields(EnergyBudget)] + ["approach_j", "approach_s"]


def _flip_causes() -> list[str]:
    from tetherperch.flip.checks import FAILURE_CAUSES

    return [c for c in FAILURE_CAUSES if c]


def metric_columns(stages: Stages) -> list[str]:
    """Every metric column the stages write, in order (the table's header lists them all)."""
    cols: list[str] = []
    if stages.design:
        cols += [f"design_{n}" for n in _design_fields()] + ["design_feasible"]
    if stages.energy:
        cols += [f"energy_{n}" for n in _energy_fields()]
    if stages.train:
        cols += [f"train_{n}" for n in _TRAIN_METRICS]
    if stages.flip:
        for c in stages.flip.controllers:
            cols += [f"flip_{c}_{n}" for n in _FLIP_METRICS]
            cols += [f"flip_{c}_failures_{n}" for n in _flip_causes()]
    if stages.twin:
        cols += ["twin_success_rate", "twin_runs"]
        cols += [f"twin_outcome_{n}" for n in TWIN_OUTCOMES]
        cols += ["twin_mean_wraps", "twin_mean_wound_turns", "twin_mean_wrap_time_s"]
        cols += ["twin_max_penetration_m", "twin_real_time_factor"]
    return cols


def trial_scenario(base: Scenario, values: tuple[tuple[str, float], ...]) -> Scenario:
    """The base Scenario with the trial's values, validated (ConfigError: the point is invalid).

    Aliases (``branch.diameter_m``) set their field (``branch.radius_m = d / 2``).
    """
    sections: dict[str, dict[str, Any]] = {}
    for key, value in values:
        target, factor = ALIASES.get(key, (key, 1.0))
        section, _, name = target.partition(".")
        sections.setdefault(section, {})[name] = value * factor if factor != 1.0 else value
    return base.with_values(**sections)


def _check(sc: Scenario, trial: Trial) -> None:
    """The flip's own cross-field rules, before any stage runs (ConfigError)."""
    if trial.stages.flip or trial.stages.train:
        from tetherperch.flip.dynamics import FlipParams

        FlipParams.from_scenario(sc)
    if (trial.stages.flip and "baseline" in trial.stages.flip.controllers) or trial.stages.train:
        from tetherperch.flip.baseline import BaselineController

        BaselineController.from_scenario(sc)


# ---------------------------------------------------------------------------- stages


def _design(sc: Scenario, trial: Trial, got: dict[str, Any]) -> dict[str, Any]:
    from tetherperch.kit.design import design_summary

    d = design_summary(sc)
    row = {f"design_{k}": v for k, v in asdict(d).items()}
    row["design_feasible"] = bool(d.length_ok and d.holds and math.isfinite(d.wrap_time_s))
    return row


def approach_energy(sc: Scenario) -> tuple[float, float]:
    """Electrical energy [J] and duration [s] of the planned approach (start to flip start).

    Thrust along the plan is the total mass (drone + rope + weight) times |a + g e_z|: the
    weight's swing is left out of the thrust (docs/assumptions.md). (nan, nan) where the
    design has no contact point.
    """
    from tetherperch.approach import plan_approach
    from tetherperch.kit.energy import electrical_power_w

    try:
        plan = plan_approach(sc)
    except ConfigError:
        return math.nan, math.nan
    m = sc.drone.mass_kg + sc.tether.kit_mass_kg
    acc = plan.acc_mps2 + np.array([0.0, 0.0, sc.world.gravity_mps2])
    power = electrical_power_w(m * np.linalg.norm(acc, axis=1), sc)
    return float(np.trapezoid(power, plan.t_s)), float(plan.t_s[-1] - plan.t_s[0])


_S = TypeVar("_S")


def _stage(stage: _S | None, name: str) -> _S:
    """A stage the trial runs (the runner calls a stage's function only when it is set)."""
    if stage is None:
        raise ValueError(f"stages.{name}: not in this sweep")
    return stage


def _energy(sc: Scenario, trial: Trial, got: dict[str, Any]) -> dict[str, Any]:
    from tetherperch.kit.energy import energy_budget

    kit = _stage(trial.stages.energy, "energy").added_mass == "kit"
    b = energy_budget(sc, sc.tether.kit_mass_kg / sc.drone.mass_kg if kit else None)
    e_j, t_s = approach_energy(sc)
    return {
        **{f"energy_{k}": v for k, v in b.to_dict().items()},
        "energy_approach_j": e_j,
        "energy_approach_s": t_s,
    }


def _train(sc: Scenario, trial: Trial, got: dict[str, Any]) -> dict[str, Any]:
    from tetherperch.learn.callbacks import kept_record
    from tetherperch.learn.train import train

    steps = _stage(trial.stages.train, "train").timesteps or None
    out = Path(trial.folder) / "train"
    res = train(sc, out, timesteps=steps, seed=trial.seed, progress=False, tensorboard=False)
    best = kept_record(res.history)  # None: every evaluated model struck (none kept)
    ref = res.reference.get("return") or math.nan
    return {
        "train_wall_s": res.wall_s,
        "train_timesteps": res.timesteps,
        "train_polish_generations": res.polish_generations,  # 0: SAC met all five, kept none, off
        "train_kept_policy": res.best_path is not None,
        "train_best_return_ratio": best["mean_return"] / ref if best else math.nan,
        "train_best_success_rate": best["success_rate"] if best else math.nan,
        "_policy": "" if res.best_path is None else str(res.best_path),
    }


def _controller(name: str, got: dict[str, Any]) -> str | None:
    """``policy`` is this trial's trained policy when the train stage ran; None when that
    stage kept no model (never the shipped policy in its place)."""
    if name != "policy" or "_policy" not in got:
        return name
    return f"policy:{got['_policy']}" if got["_policy"] else None


def _flip(sc: Scenario, trial: Trial, got: dict[str, Any]) -> dict[str, Any]:
    from tetherperch.flip.evaluate import evaluate_controller
    from tetherperch.learn.train import final_scenario

    fs = _stage(trial.stages.flip, "flip")
    scored = final_scenario(sc)  # every controller scored with the final weights
    row: dict[str, Any] = {}
    for c in fs.controllers:
        name = _controller(c, got)
        if name is None:  # the train stage kept no model: nothing to fly, nothing to score
            row.update({f"flip_{c}_{k}": math.nan for k in _FLIP_METRICS})
            row.update({f"flip_{c}_failures_{k}": math.nan for k in _flip_causes()})
            continue
        ev = evaluate_controller(
            scored,
            name,
            fs.episodes,
            seed=trial.seed * fs.episodes,  # seeds never overlap between trial seeds
            record=None,
            randomize=fs.randomize,
            name=c,
        )
        d = ev.to_dict()
        row.update({f"flip_{c}_{k}": d[k] for k in _FLIP_METRICS})
        row.update({f"flip_{c}_failures_{k}": v for k, v in ev.failures.items()})
    return row


def _twin(sc: Scenario, trial: Trial, got: dict[str, Any]) -> dict[str, Any]:
    from tetherperch.approach import plan_approach
    from tetherperch.twin.mission import monte_carlo  # lazy: mujoco

    ts = _stage(trial.stages.twin, "twin")
    try:
        plan_approach(sc, ts.swing)
    except ConfigError:
        # the wind-up cannot swing this kit onto the branch: no mission can perch
        out = {"twin_success_rate": 0.0, "twin_runs": 0}
        return out | {f"twin_outcome_{n}": 0 for n in TWIN_OUTCOMES}
    controller = _controller(trial.controller, got)
    if controller is None:  # the train stage kept no model: no mission flown
        return {"twin_success_rate": math.nan, "twin_runs": 0} | {
            f"twin_outcome_{n}": 0 for n in TWIN_OUTCOMES
        }
    res = monte_carlo(
        sc,
        ts.runs,
        seed=trial.seed,
        controller=controller,
        jobs=ts.jobs,
        swing=ts.swing,
    )
    return {f"twin_{k}": v for k, v in res.items()}


STAGES = {"design": _design, "energy": _energy, "train": _train, "flip": _flip, "twin": _twin}


# ---------------------------------------------------------------------------- rows


def headline(got: dict[str, Any], controller: str) -> dict[str, Any]:
    """success_rate, its source, attempt energy and energy per perch (module docstring)."""
    nan = math.nan
    flip_p = got.get(f"flip_{controller}_success_rate")
    feasible = got.get("design_feasible")
    if got.get("twin_success_rate") is not None:
        p, source = float(got["twin_success_rate"]), "twin"
    elif flip_p is not None:
        p = float(flip_p) * (1.0 if feasible in (None, True) else 0.0)
        source = "flip" if feasible is None else "design+flip"
    elif feasible is False:
        p, source = 0.0, "design"
    else:
        p, source = nan, ""
    e = got.get("energy_approach_j", nan) + got.get(f"flip_{controller}_mean_energy_j", nan)
    per = nan if math.isnan(p) or math.isnan(e) else (e / p if p > 0 else math.inf)
    return {
        "success_rate": p,
        "success_source": source,
        "attempt_energy_j": e,
        "energy_per_perch_j": per,
    }


def _message(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}"[:500]


def failed_row(trial: Trial, reason: str, wall_s: float = math.nan) -> dict[str, Any]:
    """The row of a trial whose worker raised or died (the backends' fallback)."""
    return {
        "trial": trial.index,
        "point": trial.point,
        "seed": trial.seed,
        "status": "error",
        "reason": " ".join(reason.split())[:500],
        **dict(trial.values),
        "wall_s": wall_s,
        "host": socket.gethostname(),
    }


def run_trial(trial: Trial) -> dict[str, Any]:
    """Run the trial's stages in order; one row (never raises for a stage's error).

    Returns:
        ``trial, point, seed, status ("ok" | "invalid" | "error"), reason``, the varied
        values, every stage's metrics, the headline columns, ``wall_s`` and ``host``;
        metrics a stage did not produce are absent (empty in the table).
    """
    t0 = time.perf_counter()
    row: dict[str, Any] = {
        "trial": trial.index,
        "point": trial.point,
        "seed": trial.seed,
        "status": "ok",
        "reason": "",
        **dict(trial.values),
    }
    try:
        sc = trial_scenario(trial.base, trial.values)
        _check(sc, trial)
    except ConfigError as exc:
        row.update(status="invalid", reason=" ".join(str(exc).split()))
        return {**row, "wall_s": time.perf_counter() - t0, "host": socket.gethostname()}
    got: dict[str, Any] = {}
    skipped = []
    for name in trial.stages.names():
        if name in _GATED and trial.skip_infeasible and got.get("design_feasible") is False:
            skipped.append(name)
            continue
        try:
            got.update(STAGES[name](sc, trial, got))
        except Exception as exc:  # recorded, not raised: the sweep goes on
            row.update(status="error", reason=f"{name}: {_message(exc)}")
            break
    if skipped and row["status"] == "ok":
        row["reason"] = f"design does not wrap or hold: {', '.join(skipped)} skipped"
    row.update({k: v for k, v in got.items() if not k.startswith("_")})
    row.update(headline(got, trial.controller))
    return {**row, "wall_s": time.perf_counter() - t0, "host": socket.gethostname()}
