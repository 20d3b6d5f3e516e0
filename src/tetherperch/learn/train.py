"""Train the flip with stable-baselines3 SAC: curriculum, randomisation, checkpoints, resume.

``train(sc, out)`` runs SAC on the batched ``FlipSB3VecEnv`` (randomised per episode unless
``learn.randomize = false``) with the curriculum of Fig. 4, evaluates every
``learn.eval_interval`` steps (keeping the best model), checkpoints every
``learn.checkpoint_interval`` steps and on Ctrl-C, and writes TensorBoard logs; when the
model it kept misses a target, it then polishes that model on the score itself
(``learn.polish``, ``learn.polish_run``). ``train(sc, out, resume=True)`` continues the run in
``out`` where it stopped. Fig. 4 and
Fig. 6 of a run are the caller's (``report.learn_figures.training_figures``; ``tetherperch
train`` draws them).

Output folder::

    best_policy.safetensors   the best evaluation so far that struck no propeller in every
                        check it flew (what ``tetherperch flip`` uses); absent when every
                        model struck
    final_policy.safetensors  SAC's actor at the end of the run
    sac_policy.safetensors    where the polish started (SAC's kept model), when it ran
    checkpoint/         what --resume reads: weights, optimizers, replay buffer, state
                        (``learn.checkpoint``; no pickle anywhere)
    training.json       evaluation history, applied weights, baseline reference, timings
    tb/                 TensorBoard logs
"""

from __future__ import annotations

import json
import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.io import write_text_atomic
from tetherperch.learn.checkpoint import CHECKPOINT, STATE, find_checkpoint, scenario_from_state
from tetherperch.learn.schedule import RewardSchedule, learning_rate_at

if TYPE_CHECKING:  # callbacks imports stable-baselines3: only when a run opens
    from stable_baselines3 import SAC

    from tetherperch.flip.sb3 import FlipSB3VecEnv
    from tetherperch.learn.callbacks import Evaluation
    from tetherperch.learn.polish_run import PolishOutcome

__all__ = [
    "TrainResult",
    "TrainingRun",
    "final_scenario",
    "finish",
    "fit",
    "make_env",
    "new_model",
    "open_run",
    "polish",
    "read_state",
    "sac_arguments",
    "sac_numbers",
    "train",
]

_MAX_STEPS = 10**12  # a step count beyond this is an edited file, not a run


@dataclass(frozen=True)
class TrainResult:
    """What a run did; times in seconds of wall clock (this run's share on resume)."""

    out: Path
    timesteps: int  # reached
    total_timesteps: int  # asked for
    seed: int
    wall_s: float  # whole run, all sessions
    env_s: float  # stepping the env (this session)
    update_s: float  # SAC gradient updates (this session)
    eval_s: float  # evaluations during training (this session), the polish's included
    interrupted: bool
    # the kept model's file; None when the run kept none (every evaluated model struck a
    # propeller, or none was evaluated yet)
    best_path: Path | None
    # as training.json stores them (EvalRecord.to_dict, Evaluation.to_dict): what callers read
    history: list[dict[str, Any]] = field(repr=False)
    weights_log: list[tuple[int, float, float]] = field(repr=False)
    reference: dict[str, Any] = field(repr=False)
    polish_s: float = 0.0  # the polish's flights and steps (this session; its evaluations: eval_s)
    polish_generations: int = 0  # flown (this session)
    eval_beside_s: float = 0.0  # of eval_s, flown beside SAC's steps (learn.beside)
    eval_wait_s: float = 0.0  # the training's wait for the evaluations beside


def final_scenario(sc: Scenario) -> Scenario:
    """``sc`` with the schedule's final weights as the env weights: how controllers are scored."""
    w1, w2 = RewardSchedule.from_scenario(sc).final
    return sc.with_values(flip={"reward_weight_r1": w1, "reward_weight_r2": w2})


def _check_state(state: dict[str, Any]) -> None:
    """ValueError unless the run state has the fields and types train writes."""
    from tetherperch.learn.callbacks import EvalRecord, Evaluation

    for key in ("num_timesteps", "total_timesteps", "seed", "n_updates", "episode_num"):
        v = state[key]
        if type(v) is not int or not 0 <= v <= _MAX_STEPS:
            raise ValueError(f"{key} = {v!r}, expected an integer in [0, {_MAX_STEPS}]")
    if not 0 <= state["seed"] < 2**32 or state["total_timesteps"] < 1:
        raise ValueError("seed or total_timesteps out of range")
    [EvalRecord.from_dict(r) for r in state["history"]]
    for w in state["weights_log"]:
        if len(w) != 3 or not all(isinstance(x, int | float) for x in w):
            raise ValueError(f"weights_log entry {w!r}, expected (steps, w1, w2)")
    Evaluation.from_dict(state["reference"])
    if not isinstance(state["wall_s"], int | float):
        raise ValueError("wall_s is not a number")
    for e in state.get("pending", []):  # learn.callbacks.EvalCallback.pending_state
        if type(e["index"]) is not int or type(e["confirmed"]) is not bool:
            raise ValueError(f"pending entry {e!r}, expected an index and a confirmed flag")
    for e in state.get("due", []):  # learn.callbacks.EvalCallback.due_state
        if type(e["timesteps"]) is not int or not 0 <= e["timesteps"] <= _MAX_STEPS:
            raise ValueError(f"due entry {e!r}, expected a step count")


def read_state(folder: str | Path, option: str = "--resume") -> dict[str, Any]:
    """The run state of a training folder's newest complete checkpoint (reads only).

    Raises:
        UserError: no checkpoint, one of the old pickled format, or an unreadable one.
    """
    d = Path(folder)
    if (d / CHECKPOINT / "model.zip").exists() or (d / CHECKPOINT / "replay_buffer.pkl").exists():
        raise UserError(
            f"{option} {str(folder)!r}: a checkpoint of the old format (pickled model.zip and "
            f"replay_buffer.pkl) is not read; expected one written by this tetherperch train"
        )
    found = find_checkpoint(d) if d.is_dir() else None
    if found is None:
        raise UserError(
            f"{option} {str(folder)!r}: no complete checkpoint there; expected a folder "
            f"written by tetherperch train (with {CHECKPOINT}/{STATE})"
        )
    state = found[1]
    try:
        _check_state(state)
        scenario_from_state(state, option)
    except UserError:
        raise
    except (ValueError, KeyError, TypeError, AttributeError, OverflowError) as exc:
        raise UserError(
            f"{option} {str(folder)!r}: corrupt {CHECKPOINT}/{STATE} ({exc.__class__.__name__}: "
            f"{str(exc)[:80]}); expected the state a tetherperch train checkpoint writes"
        ) from None
    return state


def _atomic_json(path: Path, obj: Any) -> None:
    write_text_atomic(path, json.dumps(obj, indent=1))


def make_env(sc: Scenario, seed: int) -> FlipSB3VecEnv:
    """The training env: ``learn.n_envs`` batched flips (randomised per episode unless
    ``learn.randomize = false``; the critic's extra state where ``learn.critic_state``).

    Args:
        sc: the Scenario to train on.
        seed: the env's seed (a resumed run passes its seed plus the steps already taken).

    Returns:
        The stable-baselines3 VecEnv over the batched flip core.
    """
    from tetherperch.flip.sb3 import FlipSB3VecEnv

    lc = sc.learn
    env = FlipSB3VecEnv(
        lc.n_envs,
        sc,
        seed=seed,
        randomize=lc.randomize,
        critic_state=lc.critic_state,
    )
    return env


@dataclass(frozen=True)
class LearningRate:
    """SB3's learning-rate schedule (of progress remaining, 1 -> 0): ``learning_rate_at``.

    A frozen dataclass, not a closure: its numbers show in its repr (SB3's logs).
    """

    start: float
    final: float
    decay_from: float

    def __call__(self, progress_remaining: float) -> float:
        return learning_rate_at(1.0 - progress_remaining, self.start, self.final, self.decay_from)


def sac_numbers(sc: Scenario) -> dict[str, Any]:
    """SAC's numbers from ``[learn]`` as stable-baselines3 (and sbx-rl) take them, besides
    the learning rate, the policy, the replay buffer and the seed."""
    lc = sc.learn
    return {
        "buffer_size": lc.buffer_size,
        "learning_starts": lc.learning_starts,
        "batch_size": lc.batch_size,
        "tau": lc.tau,
        "gamma": lc.gamma,
        "train_freq": 1,
        "gradient_steps": lc.gradient_steps,
        "ent_coef": f"auto_{lc.ent_coef_init!r}",
        "target_entropy": float(lc.target_entropy),
        "policy_kwargs": {"net_arch": [lc.hidden_units, lc.hidden_units]},
    }


def sac_arguments(sc: Scenario, seed: int, tb: Path | None) -> dict[str, Any]:
    """Every argument of the run's SAC learner but the env: the policy (the asymmetric critic
    where ``learn.critic_state``), :func:`sac_numbers`, the learning-rate schedule
    (:class:`LearningRate`), the relabelling replay buffer, the seed, the CPU."""
    from tetherperch.learn.buffer import RelabelReplayBuffer
    from tetherperch.learn.critic import AsymmetricSACPolicy

    lc = sc.learn
    numbers = sac_numbers(sc)
    # Adam's foreach implementation: the same arithmetic per element, fewer calls (learn.sac)
    numbers["policy_kwargs"] = {**numbers["policy_kwargs"], "optimizer_kwargs": {"foreach": True}}
    return {
        "policy": AsymmetricSACPolicy if lc.critic_state else "MlpPolicy",
        "learning_rate": LearningRate(
            lc.learning_rate, lc.learning_rate_final, lc.transition_end_fraction
        ),
        **numbers,
        "replay_buffer_class": RelabelReplayBuffer,
        "replay_buffer_kwargs": {
            "reward_scale": lc.reward_scale,
            "energy_weight": lc.energy_weight,
            "gamma": lc.tail_discount if lc.fold_disarmed_tail else None,
        },
        "tensorboard_log": None if tb is None else str(tb),
        "seed": seed,
        "device": "cpu",
        "verbose": 0,
    }


def new_model(sc: Scenario, env: FlipSB3VecEnv, seed: int, tb: Path | None) -> SAC:
    """A fresh SAC learner on ``env`` with :func:`sac_arguments`, by ``learn.backend``: a
    :class:`~tetherperch.learn.compiled_sac.CompiledSAC` ("numba", the update compiled) or
    a :class:`~tetherperch.learn.sac.LeanSAC` ("torch", SB3's update with the same bits in
    fewer operations).

    Args:
        sc: the Scenario to train on.
        env: the training env (:func:`make_env`).
        seed: SAC's seed.
        tb: the TensorBoard log folder; None: no logs.

    Returns:
        The untrained model (a resumed run loads its checkpoint into it).
    """
    from stable_baselines3.common.logger import Logger

    from tetherperch.learn.compiled_sac import CompiledSAC
    from tetherperch.learn.sac import LeanSAC

    learner = CompiledSAC if sc.learn.backend == "numba" else LeanSAC
    model = learner(env=env, **sac_arguments(sc, seed, tb))
    if tb is None:
        # SB3's own logger would make an empty SB3-<date> folder in the system temp folder
        model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def train_command(sc: Scenario, seed: int) -> str:
    """The command that trains ``sc`` from ``seed``: ``tetherperch train --seed S`` with a
    ``--set section.key=value`` for each value that differs from ``sc``'s preset (from
    the paper preset when ``sc``'s name is no preset's); a policy file's ``source``."""
    from tetherperch.config import available_presets, load_scenario
    from tetherperch.learn.checkpoint import scenario_diff

    preset = sc.name if sc.name in available_presets() else "paper"
    diff = scenario_diff(load_scenario(preset), sc)
    sets = "".join(f" --set {key}={_toml(value)}" for key, _, value in diff)
    head = "" if preset == "paper" else f" --preset {preset}"
    return f"tetherperch train{head} --seed {seed}{sets}"


def _toml(value: Any) -> str:
    """A value as ``--set`` reads it (``true``, ``0.2``, ``numba``)."""
    return json.dumps(value) if isinstance(value, bool) else str(value)


def _save_actor(model, meta, path: Path) -> None:
    """The live actor as a weights-only policy file (``learn.weights``)."""
    from tetherperch.learn.weights import actor_tensors, save_policy

    save_policy(actor_tensors(model.policy.actor), meta, path)


def _freezer(model, meta, out: Path):
    """``EvalCallback``'s ``freeze``: a Candidate of given actor tensors, or of the live
    actor's now (a copy: SAC's updates go on), kept as ``best_policy.safetensors``."""
    from tetherperch.learn.callbacks import Candidate
    from tetherperch.learn.policy import BEST_POLICY, PolicyController
    from tetherperch.learn.weights import SafeActor, actor_tensors, save_policy

    def freeze(tensors=None) -> Candidate:
        own = actor_tensors(model.policy.actor) if tensors is None else dict(tensors)
        actor = SafeActor(dict(own), meta)  # the live actor's arithmetic, bit for bit

        def save() -> None:
            save_policy(own, meta, out / BEST_POLICY)

        return Candidate(own, PolicyController(actor), save)

    return freeze


def _resumed_scenario(sc: Scenario, state: dict[str, Any], out: Path) -> Scenario:
    """The run's own Scenario; ``sc`` must be it (a resumed run keeps its Scenario).

    Raises:
        UserError: ``sc`` differs, naming the first field that does.
    """
    from tetherperch.learn.checkpoint import scenario_diff

    stored = scenario_from_state(state)
    diff = scenario_diff(sc, stored)
    if diff:
        key, given, kept = diff[0]
        raise UserError(
            f"--set {key}={given!r}: the run in {str(out)!r} was trained with {key} = "
            f"{kept!r}; expected no --set/--config on --resume (a resumed run keeps its "
            f"Scenario), or a new --out"
        )
    return stored


def _resume_into(model, out: Path, state: dict[str, Any], evaluator) -> None:
    """Load the run's checkpoint into a fresh ``model`` and its pending strike screens into
    ``evaluator`` (finishing a swap a kill cut)."""
    from tetherperch.learn.callbacks import DUE_PREFIX
    from tetherperch.learn.checkpoint import load_checkpoint, load_pending, settle

    settle(out)
    try:
        load_checkpoint(out / CHECKPOINT, state, model)
        held = load_pending(out / CHECKPOINT, state)
        due = {k: v for k, v in held.items() if k.startswith(DUE_PREFIX)}
        screens = {k: v for k, v in held.items() if k not in due}
        evaluator.restore_pending(state.get("pending", []), screens)
        evaluator.restore_due(state.get("due", []), due)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise UserError(
            f"--resume {str(out)!r}: cannot load the checkpoint ({exc.__class__.__name__}); "
            f"expected the files tetherperch train wrote for this Scenario"
        ) from None
    if hasattr(model.replay_buffer, "forget_pending"):
        model.replay_buffer.forget_pending()


@dataclass(frozen=True)
class TrainingRun:
    """An opened training run: its model, env, callbacks and the numbers it keeps."""

    out: Path
    sc: Scenario
    seed: int
    total: int
    reference: Evaluation  # the baseline's, on the training evaluations' seeds
    env: Any  # FlipSB3VecEnv
    model: Any  # stable_baselines3.SAC
    meta: Any  # learn.weights.PolicyMeta
    evaluator: Any  # learn.callbacks.EvalCallback
    curriculum: Any  # learn.callbacks.CurriculumCallback
    timer: Any  # learn.callbacks.UpdateTimer

    def wall_s(self) -> float:
        """Wall time of the run so far, all sessions."""
        return self.evaluator.wall_offset_s + time.perf_counter() - self.evaluator._t0


def _total_steps(timesteps: int | None, state: dict[str, Any] | None, default: int) -> int:
    total = int(timesteps if timesteps is not None else (state or {}).get("total_timesteps", 0))
    total = total or default
    if total < 1:
        raise UserError(f"--timesteps {total}: expected a positive integer")
    return total


def open_run(
    sc: Scenario,
    out: Path,
    timesteps: int | None,
    seed: int,
    resume: bool,
    tensorboard: bool,
    on_eval=None,
    beside: bool = True,
) -> TrainingRun:
    """A new run in ``out`` (the baseline's reference evaluated, SAC made), or the run in
    ``out`` restored from its checkpoint (``resume``); nothing has trained yet. ``beside``:
    SAC's evaluations fly on a worker thread beside its steps (``EvalCallback``)."""
    import torch

    from tetherperch.flip.baseline import BaselineController
    from tetherperch.learn.callbacks import (
        CurriculumCallback,
        EvalCallback,
        EvalRecord,
        Evaluation,
        UpdateTimer,
        evaluate_pair,
    )
    from tetherperch.learn.policy import BEST_POLICY
    from tetherperch.learn.polish_run import SAC_POLICY
    from tetherperch.learn.weights import policy_meta

    state = read_state(out) if resume else None
    if state is not None:
        sc = _resumed_scenario(sc, state, out)
    lc = sc.learn
    total = _total_steps(timesteps, state, lc.timesteps)
    torch.set_num_threads(lc.torch_threads)
    scored = final_scenario(sc)
    tb = out / "tb" if tensorboard else None
    if state is None:
        out.mkdir(parents=True, exist_ok=True)
        # a new run's kept model is its own: never an earlier run's left in the folder
        (out / BEST_POLICY).unlink(missing_ok=True)
        (out / SAC_POLICY).unlink(missing_ok=True)
        reference = evaluate_pair(scored, BaselineController.from_scenario(sc), lc.eval_episodes)
        env = make_env(sc, seed)
        model = new_model(sc, env, seed, tb)
        history: list[EvalRecord] = []
        weights_log: list[tuple[int, float, float]] = []
    else:
        seed, reference = int(state["seed"]), Evaluation.from_dict(state["reference"])
        env = make_env(sc, seed + int(state["num_timesteps"]))
        model = new_model(sc, env, seed, tb)
        history = [EvalRecord.from_dict(r) for r in state["history"]]
        weights_log = [tuple(w) for w in state["weights_log"]]
    meta = policy_meta(sc, (lc.hidden_units, lc.hidden_units), source=train_command(sc, seed))
    curriculum = CurriculumCallback(RewardSchedule.from_scenario(sc), total)
    curriculum.log = list(weights_log)
    evaluator = EvalCallback(
        scored,
        reference,
        lc.eval_interval,
        lc.eval_episodes,
        lambda: _save_actor(model, meta, out / BEST_POLICY),
        history,
        on_eval,
        confirm_episodes=lc.confirm_episodes,
        strike_check_episodes=lc.strike_check_episodes,
        strike_screen_episodes=lc.strike_screen_episodes,
        freeze=_freezer(model, meta, out),
        beside=beside,
    )
    if state is not None:
        _resume_into(model, out, state, evaluator)
    return TrainingRun(
        out, sc, seed, total, reference, env, model, meta, evaluator, curriculum, UpdateTimer()
    )


def _save(run: TrainingRun, polish_cut: bool = False) -> None:
    """The run's checkpoint (``learn.checkpoint``): weights, optimizers, buffer, state; the
    history without the polish's records where the polish was cut (``--resume`` flies it
    again from its start, ``learn.polish_run``)."""
    from tetherperch.learn.checkpoint import save_checkpoint, scenario_state
    from tetherperch.learn.polish_run import sac_records

    ev = run.evaluator
    with ev.lock:  # an evaluation beside may be deciding: its record, screen and file together
        history = sac_records(ev.history) if polish_cut else list(ev.history)
        pending, tensors = ev.pending_state(len(history))
        due, due_tensors = ev.due_state()  # undecided: --resume flies them on these actors
    save_checkpoint(
        run.out,
        run.model,
        {
            "seed": run.seed,
            "total_timesteps": run.total,
            "wall_s": run.wall_s(),
            "history": [r.to_dict() for r in history],
            "weights_log": run.curriculum.log,
            "reference": run.reference.to_dict(),
            "scenario": scenario_state(run.sc),
            "pending": pending,
            "due": due,
        },
        {**tensors, **due_tensors},
    )


def fit(run: TrainingRun, progress: bool) -> bool:
    """Train ``run`` to its total steps (checkpoints on the way), then evaluate the final
    model if the last evaluation was not at the last step. Returns whether Ctrl-C cut it."""
    from stable_baselines3.common.callbacks import CallbackList

    from tetherperch.learn.beside import quick_turns
    from tetherperch.learn.callbacks import CheckpointCallback
    from tetherperch.learn.progress import fly_screens

    checkpoints = CheckpointCallback(run.sc.learn.checkpoint_interval, lambda: _save(run))
    # the checkpoint before the evaluation of its step: it waits for none flying beside, and
    # --resume flies that evaluation on the checkpoint's own weights (the actor it froze)
    callbacks = CallbackList([run.curriculum, checkpoints, run.evaluator, run.timer])
    model, evaluator = run.model, run.evaluator
    try:
        remaining = run.total - int(model.num_timesteps)
        if remaining > 0:
            from tetherperch.learn.polish_run import forget_polish

            forget_polish(run)  # more SAC steps: a polish of the shorter run is void
            with quick_turns() if evaluator.beside is not None else nullcontext():
                model.learn(
                    remaining,
                    callback=callbacks,
                    reset_num_timesteps=False,
                    tb_log_name="sac",
                    progress_bar=progress,
                )
        evaluator.fly_due()  # a run resumed at its last step: what its checkpoint held due
        evaluator.drain()
        if not evaluator.history or evaluator.history[-1].timesteps != model.num_timesteps:
            evaluator.evaluate(timesteps=int(model.num_timesteps))
        fly_screens(evaluator, progress)  # the SAC phase's kept model: the polish's start
    except KeyboardInterrupt:
        evaluator.stop()
        return True
    return False


def polish(run: TrainingRun, progress: bool) -> tuple[bool, PolishOutcome | None]:
    """The polish (``learn.polish_run``) where :func:`~tetherperch.learn.polish_run.needs_polish`:
    (whether Ctrl-C cut it, what it did or None)."""
    from tetherperch.learn.polish_run import needs_polish, run_polish

    if not needs_polish(run):
        return False, None
    done = run_polish(run, progress)
    return done.interrupted, done


def finish(
    run: TrainingRun, interrupted: bool, polished: PolishOutcome | None = None
) -> TrainResult:
    """Save the checkpoint and (unless interrupted) the final actor; write training.json."""
    from tetherperch.learn.policy import BEST_POLICY, FINAL_POLICY

    run.evaluator.close()
    _save(run, polish_cut=polished is not None and polished.interrupted)
    if not interrupted:
        _save_actor(run.model, run.meta, run.out / FINAL_POLICY)
    result = TrainResult(
        out=run.out,
        timesteps=int(run.model.num_timesteps),
        total_timesteps=run.total,
        seed=run.seed,
        wall_s=run.wall_s(),
        env_s=run.env.step_wall_s,
        update_s=run.timer.total_s,
        eval_s=run.evaluator.eval_s,
        interrupted=interrupted,
        best_path=run.out / BEST_POLICY if (run.out / BEST_POLICY).is_file() else None,
        history=[r.to_dict() for r in run.evaluator.history],
        weights_log=list(run.curriculum.log),
        reference=run.reference.to_dict(),
        polish_s=0.0 if polished is None else polished.wall_s,
        polish_generations=0 if polished is None else polished.generations,
        eval_beside_s=0.0 if run.evaluator.beside is None else run.evaluator.beside.busy_s,
        eval_wait_s=0.0 if run.evaluator.beside is None else run.evaluator.beside.wait_s,
    )
    _atomic_json(
        run.out / "training.json",
        {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(result).items()},
    )
    return result


def train(
    sc: Scenario,
    out: str | Path,
    timesteps: int | None = None,
    seed: int = 0,
    resume: bool = False,
    progress: bool = True,
    tensorboard: bool = True,
    on_eval=None,
    beside: bool = True,
) -> TrainResult:
    """Train (or, ``resume=True``, continue training) a flip policy into ``out``: open the
    run (:func:`open_run`), :func:`fit` it, :func:`finish` it.

    Args:
        sc: the Scenario; ``sc.learn`` holds every training parameter.
        out: output folder (see the module docstring); with ``resume`` the run's folder.
        timesteps: total environment steps (default ``learn.timesteps``; on resume the run's).
        seed: seed of SAC and of the env (ignored on resume: the run's own).
        resume: continue the checkpoint in ``out``.
        progress: show a progress bar.
        tensorboard: write TensorBoard logs to ``out/tb``.
        on_eval: called with each EvalRecord.
        beside: fly SAC's evaluations on a worker thread beside its steps (the same
            decisions and files: ``learn.callbacks.EvalCallback``); False: in turn.

    Raises:
        UserError: bad timesteps, or (resume) no readable checkpoint in ``out``.
    """
    run = open_run(sc, Path(out), timesteps, seed, resume, tensorboard, on_eval, beside)
    if fit(run, progress):
        return finish(run, True)
    interrupted, polished = polish(run, progress)
    return finish(run, interrupted, polished)
