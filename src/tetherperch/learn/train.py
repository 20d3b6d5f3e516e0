"""Train the flip with stable-baselines3 SAC: curriculum, randomisation, checkpoints, resume.

``train(sc, out)`` runs SAC on the batched ``FlipSB3VecEnv`` (randomised per episode unless
``learn.randomize = 0``) with the curriculum of Fig. 4, evaluates every
``learn.eval_interval`` steps (keeping the best model), checkpoints every
``learn.checkpoint_interval`` steps and on Ctrl-C, and writes TensorBoard logs, Fig. 4 and
Fig. 6. ``train(sc, out, resume=True)`` continues the run in ``out`` where it stopped.

Output folder::

    best_model.zip      the best evaluation so far (what ``tetherperch flip`` should use)
    final_model.zip     the model at the end of the run
    checkpoint/         model.zip, replay_buffer.pkl, state.json: what --resume reads
    training.json       evaluation history, applied weights, baseline reference, timings
    tb/                 TensorBoard logs
    fig4_reward_weights.png, fig6_reward_vs_baseline.png
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.learn.schedule import RewardSchedule, learning_rate_at

__all__ = ["TrainResult", "final_scenario", "read_state", "sac_numbers", "train"]

STATE = "state.json"
CHECKPOINT = "checkpoint"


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
    eval_s: float  # evaluations during training (this session)
    interrupted: bool
    best_path: Path
    history: list[dict[str, Any]] = field(repr=False)
    weights_log: list[tuple[int, float, float]] = field(repr=False)
    reference: dict[str, Any] = field(repr=False)


def final_scenario(sc: Scenario) -> Scenario:
    """``sc`` with the schedule's final weights as the env weights: how controllers are scored."""
    w1, w2 = RewardSchedule.from_scenario(sc).final
    return sc.with_values(flip={"reward_weight_r1": w1, "reward_weight_r2": w2})


def read_state(folder: str | Path, option: str = "--resume") -> dict[str, Any]:
    """The run state of a training folder's checkpoint.

    Raises:
        UserError: no checkpoint, or an unreadable one.
    """
    d = Path(folder)
    path = d / CHECKPOINT / STATE
    if not d.is_dir() or not path.is_file() or not (d / CHECKPOINT / "model.zip").is_file():
        raise UserError(
            f"{option} {str(folder)!r}: no checkpoint there; expected a folder written by "
            f"tetherperch train (with {CHECKPOINT}/{STATE} and {CHECKPOINT}/model.zip)"
        )
    try:
        state = json.loads(path.read_text())
        int(state["num_timesteps"]), int(state["total_timesteps"]), int(state["seed"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(
            f"{option} {str(folder)!r}: corrupt {CHECKPOINT}/{STATE} ({exc.__class__.__name__}); "
            f"expected the state a tetherperch train checkpoint writes"
        ) from None
    return state


def _atomic_json(path: Path, obj: Any) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, path)


class _Timer:
    """Accumulates the wall time of the calls of a wrapped function."""

    def __init__(self, fn) -> None:
        self.fn, self.total = fn, 0.0

    def __call__(self, *args, **kwargs):
        t = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - t


def _make_env(sc: Scenario, seed: int):
    from tetherperch.flip.sb3 import FlipSB3VecEnv

    lc = sc.learn
    env = FlipSB3VecEnv(
        lc.n_envs,
        sc,
        seed=seed,
        randomize=bool(lc.randomize),
        critic_state=bool(lc.critic_state),
    )
    env.step_wait = _Timer(env.step_wait)  # env time of the benchmark
    return env


@dataclass(frozen=True)
class LearningRate:
    """SB3's learning-rate schedule (of progress remaining, 1 -> 0): ``learning_rate_at``.

    A class, not a closure, so that a saved model unpickles it without this module's locals.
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


def _new_model(sc: Scenario, env, seed: int, tb: Path | None):
    from stable_baselines3 import SAC

    from tetherperch.learn.buffer import RelabelReplayBuffer

    lc = sc.learn
    from tetherperch.learn.critic import AsymmetricSACPolicy

    return SAC(
        AsymmetricSACPolicy if lc.critic_state else "MlpPolicy",
        env,
        learning_rate=LearningRate(
            lc.learning_rate, lc.learning_rate_final, lc.transition_end_fraction
        ),
        **sac_numbers(sc),
        replay_buffer_class=RelabelReplayBuffer,
        replay_buffer_kwargs={
            "reward_scale": lc.reward_scale,
            "energy_weight": lc.energy_weight,
            "gamma": lc.tail_discount if lc.fold_disarmed_tail else None,
        },
        tensorboard_log=None if tb is None else str(tb),
        seed=seed,
        device="cpu",
        verbose=0,
    )


def train(
    sc: Scenario,
    out: str | Path,
    timesteps: int | None = None,
    seed: int = 0,
    resume: bool = False,
    progress: bool = True,
    tensorboard: bool = True,
    figures: bool = True,
    on_eval=None,
) -> TrainResult:
    """Train (or, ``resume=True``, continue training) a flip policy into ``out``.

    Args:
        sc: the Scenario; ``sc.learn`` holds every training parameter.
        out: output folder (see the module docstring); with ``resume`` the run's folder.
        timesteps: total environment steps (default ``learn.timesteps``; on resume the run's).
        seed: seed of SAC and of the env (ignored on resume: the run's own).
        resume: continue the checkpoint in ``out``.
        progress: show a progress bar.
        tensorboard: write TensorBoard logs to ``out/tb``.
        figures: write Fig. 4 and Fig. 6 at the end.
        on_eval: called with each EvalRecord.

    Raises:
        UserError: bad timesteps, or (resume) no readable checkpoint in ``out``.
    """
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import CallbackList

    from tetherperch.flip.baseline import BaselineController
    from tetherperch.learn.callbacks import (
        CheckpointCallback,
        CurriculumCallback,
        EvalCallback,
        EvalRecord,
        evaluate_pair,
    )

    lc = sc.learn
    out = Path(out)
    ck = out / CHECKPOINT
    state = read_state(out) if resume else None
    total = int(timesteps if timesteps is not None else (state or {}).get("total_timesteps", 0))
    total = total or lc.timesteps
    if total < 1:
        raise UserError(f"--timesteps {total}: expected a positive integer")
    torch.set_num_threads(lc.torch_threads)
    scored = final_scenario(sc)
    tb = out / "tb" if tensorboard else None
    if state is None:
        out.mkdir(parents=True, exist_ok=True)
        reference = evaluate_pair(scored, BaselineController.from_scenario(sc), lc.eval_episodes)
        env = _make_env(sc, seed)
        model = _new_model(sc, env, seed, tb)
        history: list[EvalRecord] = []
        weights_log: list[tuple[int, float, float]] = []
    else:
        seed, reference = int(state["seed"]), state["reference"]
        env = _make_env(sc, seed + int(state["num_timesteps"]))
        try:
            model = SAC.load(ck / "model.zip", env=env, device="cpu", tensorboard_log=tb)
            model.load_replay_buffer(ck / "replay_buffer.pkl")
            if hasattr(model.replay_buffer, "forget_pending"):
                model.replay_buffer.forget_pending()
        except Exception as exc:
            raise UserError(
                f"--resume {str(out)!r}: cannot load the checkpoint ({exc.__class__.__name__}); "
                f"expected model.zip and replay_buffer.pkl from tetherperch train"
            ) from None
        history = [EvalRecord(**r) for r in state["history"]]
        weights_log = [tuple(w) for w in state["weights_log"]]
    model.train = _Timer(model.train)  # update time of the benchmark
    curriculum = CurriculumCallback(RewardSchedule.from_scenario(sc), total)
    curriculum.log = list(weights_log)
    evaluator = EvalCallback(
        scored,
        reference,
        lc.eval_interval,
        lc.eval_episodes,
        out / "best_model.zip",
        history,
        on_eval,
        confirm_episodes=lc.confirm_episodes,
    )

    def save() -> None:
        ck.mkdir(parents=True, exist_ok=True)
        model.save(ck / "model.zip", exclude=["train"])
        model.save_replay_buffer(ck / "replay_buffer.pkl")
        _atomic_json(
            ck / STATE,
            {
                "seed": seed,
                "total_timesteps": total,
                "num_timesteps": int(model.num_timesteps),
                "wall_s": evaluator.wall_offset_s + time.perf_counter() - evaluator._t0,
                "history": [asdict(r) for r in evaluator.history],
                "weights_log": curriculum.log,
                "reference": reference,
            },
        )

    callbacks = CallbackList(
        [curriculum, evaluator, CheckpointCallback(lc.checkpoint_interval, save)]
    )
    interrupted = False
    try:
        remaining = total - int(model.num_timesteps)
        if remaining > 0:
            model.learn(
                remaining,
                callback=callbacks,
                reset_num_timesteps=False,
                tb_log_name="sac",
                progress_bar=progress,
            )
        if not evaluator.history or evaluator.history[-1].timesteps != model.num_timesteps:
            evaluator.evaluate()
    except KeyboardInterrupt:
        interrupted = True
    save()
    if not interrupted:
        model.save(out / "final_model.zip", exclude=["train"])
    result = TrainResult(
        out=out,
        timesteps=int(model.num_timesteps),
        total_timesteps=total,
        seed=seed,
        wall_s=evaluator.wall_offset_s + time.perf_counter() - evaluator._t0,
        env_s=env.step_wait.total,
        update_s=model.train.total,
        eval_s=evaluator.eval_s,
        interrupted=interrupted,
        best_path=out / "best_model.zip",
        history=[asdict(r) for r in evaluator.history],
        weights_log=list(curriculum.log),
        reference=reference,
    )
    _atomic_json(
        out / "training.json",
        {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(result).items()},
    )
    if figures and result.history:
        from tetherperch.report.learn_figures import plot_relative_reward, plot_reward_weights

        plot_reward_weights(
            RewardSchedule.from_scenario(sc), result, out / "fig4_reward_weights.png"
        )
        plot_relative_reward(result, out / "fig6_reward_vs_baseline.png")
    return result
