"""The polish phase of a training run: ``learn.polish``'s ES, its centre evaluated and kept
the way SAC's models are (``learn.callbacks.EvalCallback``: 64 + 64 flips, the confirmation,
the strike check, the score).

It runs after SAC's steps when SAC kept a model and that model misses a target, from that
kept model (a finishing step: where every model struck there is none, and the ES from an
untrained actor is slower than SAC, ``benchmarks/es_probe.py``), for at most
``learn.polish_generations``, and stops at the first evaluation that keeps a model meeting
all five. Its evaluations are in
the history with ``polish_generation`` >= 1. The start is written as
``sac_policy.safetensors``: a polish cut short (Ctrl-C, SIGTERM) leaves its records out of
the checkpoint, and ``--resume`` flies it again from the same start (it is deterministic, so
the resumed run keeps what an uncut one keeps); a finished polish is in the checkpoint and
is not flown again; more SAC steps (``--resume --timesteps`` beyond the run's) make it void
(:func:`forget_polish`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tetherperch.io import write_bytes_atomic
from tetherperch.learn import polish as es
from tetherperch.learn.progress import Bar, fly_screens

if TYPE_CHECKING:
    from tetherperch.learn.callbacks import EvalRecord
    from tetherperch.learn.train import TrainingRun

__all__ = [
    "SAC_POLICY",
    "PolishOutcome",
    "forget_polish",
    "needs_polish",
    "restore_sac_kept",
    "run_polish",
    "sac_records",
]

SAC_POLICY = "sac_policy.safetensors"  # the SAC phase's kept model: where the polish starts
ES_STREAM = 19  # the polish's random stream beside the run's seed (issue 19)


@dataclass(frozen=True)
class PolishOutcome:
    """What the polish did this session."""

    generations: int  # flown
    wall_s: float  # its flights and steps; its evaluations count in the evaluator's eval_s
    met: bool  # an evaluation kept a model meeting all five targets
    interrupted: bool = False  # Ctrl-C or SIGTERM cut it (the caller saves the checkpoint)


def sac_records(history: Sequence[EvalRecord]) -> list[EvalRecord]:
    """The SAC phase's evaluations (``polish_generation`` 0)."""
    return [r for r in history if r.polish_generation == 0]


def _kept_misses_a_target(history: Sequence[EvalRecord]) -> bool:
    from tetherperch.learn.callbacks import kept_record

    kept = kept_record([r.to_dict() for r in history])
    return kept is not None and kept["score"] < 0  # score >= 0: all five met (callbacks)


def needs_polish(run: TrainingRun) -> bool:
    """Whether ``run`` polishes: generations asked for, SAC kept a model and it misses a
    target, and no finished polish of this SAC phase is in the history."""
    history = run.evaluator.history
    sac = sac_records(history)
    return (
        run.sc.learn.polish_generations > 0
        and len(sac) == len(history)
        and _kept_misses_a_target(sac)
    )


def forget_polish(run: TrainingRun) -> None:
    """Before more SAC steps: the polish's records leave the history, the kept file is SAC's
    kept model again, and the polish's start is void."""
    from tetherperch.learn.callbacks import best_kept_score

    ev = run.evaluator
    ev.history[:] = sac_records(ev.history)
    ev.pending = [p for p in ev.pending if p.index < len(ev.history)]
    ev.best = best_kept_score(ev.history)
    restore_sac_kept(run.out, ev.history)
    (run.out / SAC_POLICY).unlink(missing_ok=True)


def restore_sac_kept(out: Path, sac_history: Sequence[EvalRecord]) -> None:
    """Make the run's kept file SAC's kept model again (``sac_policy.safetensors``), or none
    where SAC kept none: a polish cut short may have kept a model whose record the checkpoint
    does not hold. Nothing to do when no polish has started."""
    from tetherperch.learn.callbacks import kept_record
    from tetherperch.learn.policy import BEST_POLICY

    start = out / SAC_POLICY
    if not start.is_file():
        return
    if kept_record([r.to_dict() for r in sac_history]) is None:
        (out / BEST_POLICY).unlink(missing_ok=True)
    else:
        write_bytes_atomic(out / BEST_POLICY, start.read_bytes())


def _start_tensors(run: TrainingRun) -> dict[str, np.ndarray]:
    """The polish's start: ``sac_policy.safetensors`` if a polish of this SAC phase started
    before, else SAC's kept model, written there first."""
    from safetensors.numpy import load_file

    from tetherperch.learn.policy import BEST_POLICY
    from tetherperch.learn.weights import load_policy

    start = run.out / SAC_POLICY
    if not start.is_file():
        write_bytes_atomic(start, (run.out / BEST_POLICY).read_bytes())
    load_policy(start, "--resume")  # every field checked before the weights are read
    restore_sac_kept(run.out, sac_records(run.evaluator.history))
    return {k: v for k, v in load_file(str(start)).items()}


def _ensure_logger(run: TrainingRun) -> Any:
    """SB3's logger of the run (made as ``learn`` makes it when no step ran this session)."""
    from stable_baselines3.common.utils import configure_logger

    model = run.model
    if getattr(model, "_logger", None) is None:
        model.set_logger(configure_logger(0, model.tensorboard_log, "sac", False))
    if getattr(run.evaluator, "model", None) is None:
        run.evaluator.init_callback(model)
    return model.logger


def run_polish(run: TrainingRun, progress: bool) -> PolishOutcome:
    """Polish ``run``'s kept model (module docstring); Ctrl-C ends it (``interrupted``)."""
    import torch

    t0 = time.perf_counter()
    lc, ev, ref = run.sc.learn, run.evaluator, run.reference
    eval_before = ev.eval_s
    start = _start_tensors(run)
    shapes = {k: tuple(v.shape) for k, v in start.items()}
    theta, adam = es.flatten(start), es.AdamState.zeros(sum(v.size for v in start.values()))
    rng = np.random.default_rng([run.seed, ES_STREAM])
    scored, steps = ev.sc, int(run.model.num_timesteps)
    wide = es.widened(scored, lc.polish_widen)
    armed_s = es.armed_limit_s(scored, ref.time_to_disarm_s)
    logger = _ensure_logger(run)
    bar = Bar("polish", lc.polish_generations) if progress else None
    g, met, cut = 0, False, False
    try:
        for g in range(1, lc.polish_generations + 1):
            eps = rng.standard_normal((lc.polish_pairs, theta.size))
            members = np.concatenate([theta + lc.polish_sigma * eps, theta - lc.polish_sigma * eps])
            flown = es.fly_generation(
                scored, wide, members, shapes, g,
                lc.polish_nominal_episodes, lc.polish_randomised_episodes, armed_s,
            )  # fmt: skip
            fit = es.fitness(flown, ref.mean_return, ref.energy_j)
            theta, adam = es.adam_step(
                theta, es.es_gradient(fit, eps, lc.polish_sigma), adam, lc.polish_learning_rate
            )
            logger.record("polish/fitness_mean", float(fit.mean()))
            logger.record("polish/fitness_max", float(fit.max()))
            if bar is not None:
                bar.update(1)
            if g % lc.polish_eval_every and g != lc.polish_generations:
                logger.dump(steps + g)
                continue
            tensors = es.unflatten(theta, shapes)
            centre = ev.freeze({k: torch.from_numpy(v) for k, v in tensors.items()})
            rec = ev.evaluate(centre, steps, g)
            logger.dump(steps + g)
            if rec.score >= 0 and rec.strikes == 0:  # all five met, kept: done
                met = True
                break
        fly_screens(ev, progress)  # none met all five: the best centre that passes its screen
    except KeyboardInterrupt:
        cut = True
    finally:
        if bar is not None:
            bar.close()
    return PolishOutcome(g, time.perf_counter() - t0 - (ev.eval_s - eval_before), met, cut)
