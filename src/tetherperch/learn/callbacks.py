"""stable-baselines3 callbacks of a training run: curriculum, evaluation, checkpoints.

- :class:`CurriculumCallback` sets the schedule's weights (Fig. 4) on the env and the buffer.
- :class:`EvalCallback` evaluates the deterministic policy on fixed seeds, nominal and
  randomised, with the final weights; keeps the best model (SAC's evaluations swing), after a
  larger confirming evaluation when it meets all five targets, and after a strike check;
  defers the strike screens of would-be bests that miss a target (:class:`Pending`,
  ``EvalCallback.fly_pending_screens``); records the history of Fig. 6.
- :class:`CheckpointCallback` saves a checkpoint (``learn.checkpoint``) at a fixed interval.
- :class:`UpdateTimer` times SAC's updates (between a rollout's end and the next's start).
- :class:`Evaluation` (a controller's nominal and randomised batches) and :class:`EvalRecord`
  (one evaluation during training) are frozen; ``to_dict``/``from_dict`` give the keys
  ``training.json`` stores; :func:`score` ranks an Evaluation against the baseline's.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from tetherperch.config import Scenario
from tetherperch.learn.beside import Beside
from tetherperch.learn.schedule import RewardSchedule
from tetherperch.learn.targets import TARGETS

__all__ = [
    "Candidate",
    "CheckpointCallback",
    "CurriculumCallback",
    "Due",
    "EvalCallback",
    "EvalRecord",
    "Evaluation",
    "Pending",
    "UpdateTimer",
    "best_kept_score",
    "evaluate_pair",
    "kept_record",
    "meets_all",
    "score",
    "shortfalls",
    "summarise",
]

EVAL_SEED = 100_000  # evaluation seeds during training; the final 500 use 0..499
CONFIRM_SEED = 200_000  # confirming evaluations: apart from both, so no batch is reused
STRIKE_SEED = 300_000  # the strike check's randomised episodes: apart from all three
DUE_PREFIX = "due/"  # a checkpoint's weights of the evaluations not decided (EvalCallback)
STRIKE_PENALTY = 1000.0  # score(): more than any other miss can cost (at most 510)


class CurriculumCallback(BaseCallback):
    """Sets (w1, w2) of the schedule on the env (and the relabelling buffer) as training runs.

    Args:
        schedule: the curriculum.
        total_timesteps: the run's length; progress = num_timesteps / total.
        resolution: the weights are re-applied when they move by more than this.
    """

    def __init__(
        self, schedule: RewardSchedule, total_timesteps: int, resolution: float = 0.01
    ) -> None:
        super().__init__()
        self.schedule, self.total, self.resolution = schedule, total_timesteps, resolution
        self.applied: tuple[float, float] | None = None
        self.log: list[tuple[int, float, float]] = []  # (timesteps, w1, w2) as applied

    def _apply(self) -> None:
        w1, w2 = (float(w) for w in self.schedule.weights(self.num_timesteps / self.total))
        if (
            self.applied is not None
            and max(abs(w1 - self.applied[0]), abs(w2 - self.applied[1])) < self.resolution
            and (w1, w2) != self.schedule.final
        ):
            return
        if self.applied == (w1, w2):
            return
        self.training_env.env_method("set_reward_weights", w1, w2)
        buf = getattr(self.model, "replay_buffer", None)
        set_weights = getattr(buf, "set_weights", None)
        if set_weights is not None:
            set_weights(w1, w2)
        self.applied = (w1, w2)
        self.log.append((int(self.num_timesteps), w1, w2))

    def _on_training_start(self) -> None:
        self.applied = None
        self._apply()

    def _on_step(self) -> bool:
        self._apply()
        if self.applied is not None:
            self.logger.record("curriculum/w1", self.applied[0])
            self.logger.record("curriculum/w2", self.applied[1])
        return True


def _number(d: Mapping[str, Any], key: str) -> Any:
    """``d[key]`` as stored (no conversion: a resumed run writes back the same bytes)."""
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise TypeError(f"{key} = {v!r}, expected a number")
    return v


@dataclass(frozen=True)
class Evaluation:
    """A nominal and a randomised batch of one controller, scored with the final weights:
    what :func:`score` reads, and the baseline's reference (``training.json``'s "reference").

    Stored flat under the keys of :data:`_KEYS` (``to_dict``/``from_dict``): the field
    ``mean_return`` is the key "return" (a Python keyword).
    """

    mean_return: float  # nominal, mean per episode
    return_r1: float  # nominal, mean per episode
    return_r2: float
    return_std: float  # of the per-episode return
    success_rate: float
    energy_j: float
    time_to_disarm_s: float
    propeller_strikes: int
    rand_return: float
    rand_success_rate: float
    rand_propeller_strikes: int
    # the strike check of a confirmed model (EvalCallback): randomised episodes flown (0:
    # none) and the propeller strikes among them; stored only when it flew
    strike_check_episodes: int = 0
    strike_check_strikes: int = 0

    @property
    def strikes(self) -> int:
        """Every propeller strike seen: nominal, randomised and in the strike check."""
        return self.propeller_strikes + self.rand_propeller_strikes + self.strike_check_strikes

    def return_ratio(self, ref: Evaluation) -> float:
        """Nominal mean return relative to ``ref``'s (Fig. 6's y axis)."""
        return self.mean_return / ref.mean_return

    def to_dict(self) -> dict[str, Any]:
        """The stored form, keys in the order ``training.json`` has them."""
        d = {key: getattr(self, name) for key, name in _KEYS.items()}
        if self.strike_check_episodes or self.strike_check_strikes:
            d |= {
                "strike_check_episodes": self.strike_check_episodes,
                "strike_check_strikes": self.strike_check_strikes,
            }
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Evaluation:
        """From :meth:`to_dict`'s form. Raises KeyError or TypeError on a missing key or a
        value that is not a number."""
        return cls(
            **{name: _number(d, key) for key, name in _KEYS.items()},
            strike_check_episodes=d.get("strike_check_episodes", 0),
            strike_check_strikes=d.get("strike_check_strikes", 0),
        )


#: stored key -> field of Evaluation, in the stored order (summarise's, before issue 21)
_KEYS = {
    "return": "mean_return",
    **{
        f.name: f.name
        for f in fields(Evaluation)
        if f.name not in ("mean_return", "strike_check_episodes", "strike_check_strikes")
    },
}


@dataclass(frozen=True)
class EvalRecord:
    """One evaluation during training (nominal and randomised batches, final weights)."""

    timesteps: int
    wall_s: float
    mean_return: float  # nominal, final weights, mean per episode
    return_r1: float  # nominal, mean per episode
    return_r2: float
    return_std: float  # of the per-episode return at the final weights
    success_rate: float
    energy_j: float
    time_to_disarm_s: float
    propeller_strikes: int
    rand_return: float
    rand_success_rate: float
    rand_propeller_strikes: int
    score: float
    # episodes per batch behind these numbers: eval_episodes, or confirm_episodes when the
    # model met all five targets on the small batches (then on CONFIRM_SEED's episodes)
    episodes: int | None = None
    # the strike check of a confirmed model: randomised episodes flown (0: none) and the
    # propeller strikes among them (STRIKE_SEED's episodes, learn.strike_check_episodes)
    strike_check_episodes: int = 0
    strike_check_strikes: int = 0
    # 0: an evaluation of SAC's actor; g >= 1: of the polish's centre after generation g
    # (learn.polish), at the SAC phase's last step; stored only when not 0
    polish_generation: int = 0
    # a would-be best whose strike screen waits (EvalCallback.fly_pending_screens): never
    # kept until it has flown; stored only when true (an interrupted run's records)
    screen_pending: bool = False

    @classmethod
    def of(
        cls,
        timesteps: int,
        wall_s: float,
        ev: Evaluation,
        score: float,
        episodes: int,
        polish_generation: int = 0,
        screen_pending: bool = False,
    ) -> EvalRecord:
        """The record of evaluation ``ev`` (its numbers, as :func:`score` saw them): every
        field the two share, by name, and the record's own."""
        own: dict[str, Any] = {
            "timesteps": timesteps,
            "wall_s": wall_s,
            "score": score,
            "episodes": episodes,
            "polish_generation": polish_generation,
            "screen_pending": screen_pending,
        }
        shared = {f.name: getattr(ev, f.name) for f in fields(cls) if f.name not in own}
        return cls(**own, **shared)

    def evaluation(self) -> Evaluation:
        """The Evaluation behind this record (every field the two share)."""
        return Evaluation(**{f.name: getattr(self, f.name) for f in fields(Evaluation)})

    @property
    def strikes(self) -> int:
        """Every propeller strike seen: nominal, randomised and in the strike check."""
        return self.propeller_strikes + self.rand_propeller_strikes + self.strike_check_strikes

    def to_dict(self) -> dict[str, Any]:
        """The stored form (``training.json``'s "history"): the field names, in order; the
        polish generation only where it is not 0 and the pending screen only where it is
        (a finished run's records read as before)."""
        d = asdict(self)
        if not self.polish_generation:
            del d["polish_generation"]
        if not self.screen_pending:
            del d["screen_pending"]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EvalRecord:
        """From :meth:`to_dict`'s form. Raises TypeError on an unknown or missing key."""
        return cls(**d)


def _kept_so_far(r: EvalRecord) -> bool:
    """Whether a record's model could be the kept one: no strike seen, no screen pending."""
    return r.strikes == 0 and not r.screen_pending


def best_kept_score(history: Sequence[EvalRecord]) -> float:
    """The score of the model the history keeps (-inf: none yet)."""
    return max((r.score for r in history if _kept_so_far(r)), default=-np.inf)


def kept_record(history: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The stored record (``training.json``'s "history") of the model a run kept as its best:
    the first of the highest score among those that saw no propeller strike and whose strike
    screen is not pending; None when every evaluated model struck (a strike is a crash: such
    a model is never kept, issue 19)."""
    clean = [r for r in history if _kept_so_far(EvalRecord.from_dict(r))]
    return max(clean, key=lambda r: r["score"]) if clean else None


def shortfalls(ev: Evaluation, ref: Evaluation) -> dict[str, float]:
    """How far an evaluation is from each of the five targets (``learn.targets``): 0 where met, else
    the relative gap, capped at 1 (so that 0 % success counts as far off as it can be)."""
    t = TARGETS
    base_success = max(ref.success_rate, 1e-9)
    energy_goal = t.energy_ratio * ref.energy_j
    return_goal = t.return_ratio * ref.mean_return
    strikes = ev.strikes

    def gap(x: float) -> float:
        return float(min(1.0, max(0.0, x))) if np.isfinite(x) else 1.0

    return {
        "success": gap((ref.success_rate - ev.success_rate) / base_success),
        "rand_success": gap(
            (t.randomised_success_rate - ev.rand_success_rate) / t.randomised_success_rate
        ),
        "energy": gap(ev.energy_j / energy_goal - 1.0),
        "propeller": gap((strikes - t.propeller_strikes) / 10.0),
        "return": gap((return_goal - ev.mean_return) / abs(return_goal)),
    }


def meets_all(ev: Evaluation, ref: Evaluation) -> bool:
    """Whether an evaluation meets all five targets (:func:`shortfalls` all zero)."""
    return not any(g > 0 for g in shortfalls(ev, ref).values())


def score(ev: Evaluation, ref: Evaluation) -> float:
    """Return ratio to the baseline (clipped to +-5), minus 100 for each target the
    evaluation misses, minus twice the summed relative gaps to the missed targets
    (:func:`shortfalls`, at most 5 in all).

    A model that strikes a propeller loses to every model that does not (minus 1000 more: a
    strike is a crash, issue 19, so no return or success rate buys it back). Otherwise a
    model that meets more targets always wins (100 outweighs the rest); among those that
    miss the same number, the one closer to its missed targets wins, so a hovering policy
    (0 % success: gaps of 1 on both success targets and on the energy) never beats one that
    disarms but misses, say, the randomised success by a few episodes. The return alone is
    no success measure. Among models that meet all five (score >= 1.18), the return decides;
    a score >= 0 means all five are met (:func:`meets_all`), a miss costs at least 95.
    """
    gaps = shortfalls(ev, ref)
    missed = sum(g > 0 for g in gaps.values())
    ratio = ev.return_ratio(ref)
    ratio = float(np.clip(ratio, -5.0, 5.0)) if np.isfinite(ratio) else -5.0
    struck = STRIKE_PENALTY if gaps["propeller"] > 0 else 0.0
    return ratio - 100.0 * missed - 2.0 * sum(gaps.values()) - struck


def summarise(evn, evr) -> Evaluation:
    """The numbers :func:`score` needs from a nominal and a randomised FlipEvaluation."""
    return Evaluation(
        mean_return=evn.mean_return,
        return_r1=evn.mean_return_r1,
        return_r2=evn.mean_return_r2,
        return_std=float(np.std(evn.batch.episode_return)),
        success_rate=evn.success_rate,
        energy_j=evn.mean_energy_j,
        time_to_disarm_s=evn.mean_time_to_disarm_s,
        propeller_strikes=evn.failures["propeller_tether"],
        rand_return=evr.mean_return,
        rand_success_rate=evr.success_rate,
        rand_propeller_strikes=evr.failures["propeller_tether"],
    )


def evaluate_pair(sc: Scenario, controller, episodes: int, seed: int = EVAL_SEED) -> Evaluation:
    """Nominal and randomised evaluations of ``controller`` (final weights)."""
    from tetherperch.flip.evaluate import evaluate_controller

    evn = evaluate_controller(sc, controller, episodes, seed, record=None)
    evr = evaluate_controller(sc, controller, episodes, seed, record=None, randomize=True)
    return summarise(evn, evr)


@dataclass(frozen=True, eq=False)  # eq=False: the same one by identity, not by its tensors
class Candidate:
    """A model's actor, frozen: its weights, the controller that flies them, and what keeping
    it writes (``learn.train``: the kept policy file)."""

    tensors: Mapping[str, Any]  # torch tensors by name (learn.weights.actor_tensors)
    controller: Callable[[np.ndarray], np.ndarray]
    save: Callable[[], None]


@dataclass(frozen=True, eq=False)
class Pending:
    """A would-be best that misses a target, its strike screen not flown yet."""

    index: int  # its record in the history
    candidate: Candidate
    confirmed: bool  # scored against the baseline on the confirming seeds


@dataclass(eq=False)
class Due:
    """An evaluation asked for and not decided yet: its step and the actor frozen there."""

    timesteps: int
    candidate: Candidate
    asked: bool = True  # handed to the worker (False: restored from a checkpoint, or cut)


class EvalCallback(BaseCallback):
    """Evaluate every ``interval`` steps; save the best model that struck no propeller.

    A model whose evaluation saw a strike (nominal, randomised or in the strike check) is
    recorded but never saved, however high its score: a strike is a crash (issue 19). A run
    in which every evaluated model struck keeps none (:func:`kept_record` is then None).

    A would-be best that misses a target is kept only if no better model comes, so its
    strike screen waits (``freeze`` given): it is :class:`Pending` until
    :meth:`fly_pending_screens` flies the screens, best score first, and keeps the first
    clean one. That is the model a screen flown at once for every would-be best keeps (the
    highest score of those that pass it), and a run that keeps a model meeting all five
    never flies them.

    Args:
        sc: Scenario with the final weights set (``flip.reward_weight_r1/r2``).
        reference: :func:`evaluate_pair` of the baseline on the same seeds.
        interval: timesteps between evaluations.
        episodes: episodes per batch.
        save_best: writes the live model as the best so far (``learn.train``: a policy file).
        history: earlier records (resume).
        on_eval: called with each record (progress messages).
        confirm_episodes: a model that would be the new best and meets all five targets is
            evaluated again on this many episodes per batch (seeds from ``CONFIRM_SEED``,
            against the baseline on the same seeds) and kept only on those numbers; 0: never.
            64 of 64 randomised flips is no proof of 99 %: the winner of many small batches
            is often lucky on them.
        strike_check_episodes: a model that would be the new best and meets all five (on
            the confirming batches) flies this many randomised episodes more before it is
            kept (seeds from ``STRIKE_SEED``); one propeller strike among them misses the
            no-strike target and it is not kept (a strike is a crash; 500 episodes cannot
            see a rate of 1 in 10 000). 0: no check.
        strike_screen_episodes: a would-be best that misses another target flies the first
            this many of those episodes (at most ``strike_check_episodes``): it is kept only
            until a better one comes, and never as one meeting every target.
        freeze: a :class:`Candidate` of the given actor tensors, or of the live actor's
            now (None); None: screens fly at once, in :meth:`evaluate`.
        beside: with ``freeze``, the evaluations during SAC's steps fly on a worker thread
            beside the training (:class:`~tetherperch.learn.beside.Beside`), one at a time
            in order, each on the actor frozen at its step: the same decisions, records and
            kept file as flown in turn, the training's core not waiting for them (but at
            the run's last step, a checkpoint, :meth:`drain` and :meth:`stop`). A record's
            ``wall_s`` is when its evaluation ended.
    """

    def __init__(
        self,
        sc: Scenario,
        reference: Evaluation,
        interval: int,
        episodes: int,
        save_best: Callable[[], None],
        history: list[EvalRecord] | None = None,
        on_eval: Callable[[EvalRecord], None] | None = None,
        confirm_episodes: int = 0,
        strike_check_episodes: int = 0,
        strike_screen_episodes: int | None = None,
        freeze: Callable[[Mapping[str, Any] | None], Candidate] | None = None,
        beside: bool = False,
    ) -> None:
        super().__init__()
        self.sc, self.ref, self.interval, self.episodes = sc, reference, interval, episodes
        self.confirm_episodes = int(confirm_episodes)
        self.strike_check_episodes = int(strike_check_episodes)
        screen = (
            self.strike_check_episodes if strike_screen_episodes is None else strike_screen_episodes
        )
        self.strike_screen_episodes = min(int(screen), self.strike_check_episodes)
        self._confirm_ref: Evaluation | None = None  # the baseline on CONFIRM_SEED
        self.save_best, self.on_eval, self.freeze = save_best, on_eval, freeze
        self.history: list[EvalRecord] = list(history or [])
        self.pending: list[Pending] = []
        # the best strike-free score so far: a model that struck is never kept (issue 19)
        self.best = best_kept_score(self.history)
        self._next = (self.history[-1].timesteps if self.history else 0) + interval
        self.lock = threading.Lock()
        self.due: list[Due] = []  # asked for, not decided yet (beside the training)
        self._t0 = time.perf_counter()
        self.wall_offset_s = self.history[-1].wall_s if self.history else 0.0
        self.eval_s = 0.0
        self.beside = Beside("tetherperch-eval") if beside and freeze is not None else None

    def _last_step(self) -> int | None:
        """The step of the last evaluation asked for: due (:attr:`due`) or recorded."""
        if self.due:
            return self.due[-1].timesteps
        return self.history[-1].timesteps if self.history else None

    def _on_training_start(self) -> None:
        self.fly_due()  # what a checkpoint held undecided, each on the actor it froze
        # a resumed run whose checkpoint came before its step's evaluation (learn.train.fit)
        # flies it first, on the checkpoint's weights: the actor that evaluation would freeze
        last = self._last_step()
        if last is not None and last < self.num_timesteps and self._next <= self.num_timesteps:
            self._next += self.interval
            self._ask(self.freeze(None) if self.freeze is not None else None, self.num_timesteps)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.interval
            if self.num_timesteps < self.model._total_timesteps:
                self._ask(None if self.freeze is None else self.freeze(None), self.num_timesteps)
            else:  # the run's last step: nothing left to overlap, and both cores are free
                self.drain()
                self.evaluate()
        if self.beside is not None:
            for rec, ratio in self.beside.landed():
                self._report(rec, ratio)
        return True

    def _ask(self, candidate: Candidate | None, timesteps: int) -> None:
        """Evaluate ``candidate`` (None: the live actor) at ``timesteps``: beside the
        training where there is a worker (due until it is decided), else now."""
        if self.beside is None or candidate is None:
            self.evaluate(candidate, int(timesteps))
            return
        due = Due(int(timesteps), candidate)
        with self.lock:
            self.due.append(due)
        self.beside.submit(self._judge, candidate, due.timesteps, 0)

    def fly_due(self) -> None:
        """Fly the evaluations a checkpoint held due (:meth:`restore_due`) that no worker
        has taken yet: beside the training where there is a worker, else now."""
        queued = [d for d in self.due if not d.asked]
        for d in queued:
            d.asked = True
            if self.beside is None:
                self.evaluate(d.candidate, d.timesteps)
            else:
                self.beside.submit(self._judge, d.candidate, d.timesteps, 0)

    def drain(self) -> None:
        """Wait for the evaluations flying beside the training and report them (in order):
        the history, the kept file and the pending screens are then whole."""
        if self.beside is not None:
            for rec, ratio in self.beside.drain():
                self._report(rec, ratio)

    def stop(self) -> None:
        """Ctrl-C: the evaluations beside not started stay due (a checkpoint holds them,
        :meth:`due_state`); report those that end."""
        if self.beside is not None:
            if self.beside.cancel_queued():  # a strike check on one core: up to ~20 s
                sys.stderr.write("tetherperch: stopping once the evaluation in flight ends\n")
            for rec, ratio in self.beside.drain():
                self._report(rec, ratio)
            with self.lock:
                for d in self.due:
                    d.asked = False

    def close(self) -> None:
        """End the worker beside (after :meth:`stop`); a later evaluation starts another."""
        self.stop()
        if self.beside is not None:
            self.beside.close()

    def evaluate(
        self,
        candidate: Candidate | None = None,
        timesteps: int | None = None,
        polish_generation: int = 0,
    ) -> EvalRecord:
        """Evaluate now, record, keep the model if it is the best so far (or defer its
        strike screen: :meth:`fly_pending_screens`).

        Args:
            candidate: what to evaluate; None: SAC's live actor, kept with ``save_best``,
                flown as a copy from ``freeze`` where given (the arithmetic of the file it
                would be kept in), else as it is (``PolicyController.from_model``).
            timesteps: the record's step count; None: the model's.
            polish_generation: the polish's generation (``learn.polish``), 0 for SAC.
        """
        from tetherperch.learn.policy import PolicyController

        if candidate is None:  # the live actor, as the file it would be kept in flies it
            live = None if self.freeze is None else self.freeze(None)
            flown = PolicyController.from_model(self.model) if live is None else live.controller
            candidate = Candidate({}, flown, self.save_best) if live is None else live
        steps = int(self.num_timesteps if timesteps is None else timesteps)
        rec, ratio = self._judge(candidate, steps, polish_generation)
        self._report(rec, ratio)
        return rec

    def _judge(
        self, candidate: Candidate, timesteps: int, polish_generation: int
    ) -> tuple[EvalRecord, float]:
        """Fly ``candidate``'s evaluations, record them, keep it or defer its screen: every
        decision of :meth:`evaluate` (on the worker beside, or the caller's thread); its
        record and return ratio for :meth:`_report`."""
        t = time.perf_counter()
        controller = candidate.controller
        s = evaluate_pair(self.sc, controller, self.episodes)
        ref, episodes = self.ref, self.episodes
        if self.confirm_episodes and self._would_keep(s, ref) and meets_all(s, ref):
            s, episodes = self._confirm(controller), self.confirm_episodes
            ref = self._confirm_ref if self._confirm_ref is not None else ref
        defer = False
        if self.confirm_episodes and self.strike_check_episodes and self._would_keep(s, ref):
            # every model kept has flown the check; one meeting all five, the whole of it
            if meets_all(s, ref):
                s = self._strike_check(controller, s, self.strike_check_episodes)
            elif self.freeze is None:
                s = self._strike_check(controller, s, self.strike_screen_episodes)
            else:
                defer = self.strike_screen_episodes >= 1
        self.eval_s += time.perf_counter() - t
        rec = EvalRecord.of(
            timesteps,
            self.wall_offset_s + time.perf_counter() - self._t0,
            s,
            score(s, ref),
            episodes,
            polish_generation,
            defer,
        )
        with self.lock:  # a checkpoint reads the three together (learn.train)
            self.history.append(rec)
            if defer:
                self.pending.append(Pending(len(self.history) - 1, candidate, ref is not self.ref))
            elif _kept_so_far(rec) and rec.score > self.best:
                self._keep(rec.score, candidate.save)
            self.due = [d for d in self.due if d.candidate is not candidate]
        return rec, s.return_ratio(ref)

    def _report(self, rec: EvalRecord, return_ratio: float) -> None:
        """A record to SB3's logger (once SB3 gave the callback its model) and ``on_eval``,
        on the caller's thread."""
        if getattr(self, "model", None) is not None:  # SB3 sets it in init_callback
            for k, v in rec.to_dict().items():
                if k not in ("timesteps", "screen_pending"):
                    self.logger.record(f"eval/{k}", v)
            self.logger.record("eval/return_ratio", return_ratio)
        if self.on_eval is not None:
            self.on_eval(rec)

    def _would_keep(self, ev: Evaluation, ref: Evaluation) -> bool:
        """Whether ``ev`` would be the new best: a higher score and no strike seen."""
        return score(ev, ref) > self.best and ev.strikes == 0

    def _keep(self, best: float, save: Callable[[], None]) -> None:
        """Keep a model of score ``best``; the pending ones it beats can no longer be kept."""
        self.best = best
        save()
        beaten = [p for p in self.pending if self.history[p.index].score <= best]
        for p in beaten:
            self.history[p.index] = replace(self.history[p.index], screen_pending=False)
        self.pending = [p for p in self.pending if p not in beaten]

    def fly_pending_screens(self, flown: Callable[[], None] | None = None) -> None:
        """Fly the pending strike screens, highest score first (the first of equal ones),
        until one is clean, and keep that model; the rest can no longer be kept. Each
        screen's record gets its strikes and score as :meth:`evaluate` would have given;
        ``flown`` is called after each (progress)."""
        self.drain()
        t = time.perf_counter()
        try:
            for p in sorted(self.pending, key=lambda p: (-self.history[p.index].score, p.index)):
                rec = self.history[p.index]
                ref = self._confirm_reference() if p.confirmed else self.ref
                s = self._strike_check(
                    p.candidate.controller, rec.evaluation(), self.strike_screen_episodes
                )
                rec = replace(
                    rec,
                    score=score(s, ref),
                    strike_check_episodes=s.strike_check_episodes,
                    strike_check_strikes=s.strike_check_strikes,
                    screen_pending=False,
                )
                self.history[p.index] = rec
                self.pending.remove(p)
                if flown is not None:
                    flown()
                if rec.strikes == 0:
                    self._keep(rec.score, p.candidate.save)
                    break
        finally:
            self.eval_s += time.perf_counter() - t
        for p in self.pending:  # below the one kept: never the best
            self.history[p.index] = replace(self.history[p.index], screen_pending=False)
        self.pending = []

    def due_state(self) -> tuple[list[dict[str, Any]], dict[str, Any]]:
        """What a checkpoint holds of the evaluations not decided yet (:attr:`due`):
        ``[{"timesteps"}]`` in order and their weights by ``"due/{k}/{name}"``."""
        entries = [{"timesteps": d.timesteps} for d in self.due]
        tensors = {
            f"{DUE_PREFIX}{k}/{name}": v
            for k, d in enumerate(self.due)
            for name, v in d.candidate.tensors.items()
        }
        return entries, tensors

    def restore_due(self, entries: Sequence[Mapping[str, Any]], tensors: Mapping[str, Any]):
        """The evaluations a checkpoint held due (:meth:`due_state`), flown before the
        resumed run's first step (:meth:`fly_due`).

        Raises:
            ValueError: the steps are not after the history's and rising, or the weights
                do not match the entries.
        """
        if entries and self.freeze is None:
            raise ValueError("due evaluations need a freeze to fly them")
        last = self.history[-1].timesteps if self.history else -1
        due = []
        for k, e in enumerate(entries):
            t = e["timesteps"]
            if type(t) is not int or t <= last:
                raise ValueError(f"due evaluation {k} at step {t!r}, expected after {last}")
            own = {n[len(f"{DUE_PREFIX}{k}/") :]: v for n, v in tensors.items()
                   if n.startswith(f"{DUE_PREFIX}{k}/")}  # fmt: skip
            due.append(Due(t, self.freeze(own), asked=False))  # type: ignore[misc]
            last = t
        if any(not n.startswith(DUE_PREFIX) for n in tensors) or (
            {n.split("/")[1] for n in tensors} - {str(k) for k in range(len(entries))}
        ):
            raise ValueError("weights of no due evaluation")
        self.due = due
        if due:
            self._next = max(self._next, due[-1].timesteps + self.interval)

    def pending_state(self, records: int) -> tuple[list[dict[str, Any]], dict[str, Any]]:
        """What a checkpoint of the first ``records`` records holds of the pending screens:
        ``[{"index", "confirmed"}]`` and their weights by ``"{index}/{name}"``."""
        kept = [p for p in self.pending if p.index < records]
        entries = [{"index": p.index, "confirmed": p.confirmed} for p in kept]
        tensors = {f"{p.index}/{k}": v for p in kept for k, v in p.candidate.tensors.items()}
        return entries, tensors

    def restore_pending(self, entries: Sequence[Mapping[str, Any]], tensors: Mapping[str, Any]):
        """The pending screens of a checkpoint (:meth:`pending_state`), on its history.

        Raises:
            ValueError: an entry names no pending record, or its weights are not there.
        """
        if self.freeze is None:
            raise ValueError("pending strike screens need a freeze to fly them")
        pending = []
        for e in entries:
            i = int(e["index"])
            if not (0 <= i < len(self.history) and self.history[i].screen_pending):
                raise ValueError(f"pending screen {i} names no pending record")
            own = {k.split("/", 1)[1]: v for k, v in tensors.items() if k.split("/")[0] == str(i)}
            pending.append(Pending(i, self.freeze(own), bool(e["confirmed"])))
        indices = [p.index for p in pending]
        waiting = [i for i, r in enumerate(self.history) if r.screen_pending]
        if sorted(indices) != waiting:
            raise ValueError("the pending records and the pending screens differ")
        if {k.split("/")[0] for k in tensors} - {str(p.index) for p in pending}:
            raise ValueError("weights of no pending screen")
        self.pending = pending

    def _confirm_reference(self) -> Evaluation:
        """The baseline on ``confirm_episodes`` episodes of the confirming seeds (once)."""
        if self._confirm_ref is None:
            from tetherperch.flip.baseline import BaselineController

            base = BaselineController.from_scenario(self.sc)
            self._confirm_ref = evaluate_pair(self.sc, base, self.confirm_episodes, CONFIRM_SEED)
        return self._confirm_ref

    def _confirm(self, controller) -> Evaluation:
        """``controller`` and (once) the baseline on ``confirm_episodes`` fresh episodes."""
        self._confirm_reference()
        return evaluate_pair(self.sc, controller, self.confirm_episodes, CONFIRM_SEED)

    def _strike_check(self, controller, ev: Evaluation, n: int) -> Evaluation:
        """``ev`` with the propeller strikes of ``controller`` in up to ``n`` randomised
        flips from ``STRIKE_SEED`` (each flown until it disarms or ends: the same count as a
        whole evaluation's, ``flip.strikes``). One strike rejects the model, so the flips
        stop after the chunk that saw the first: the record holds those flown."""
        from tetherperch.flip.strikes import count_propeller_strikes

        if n < 1:
            return ev
        # on the training's own thread both cores are free (the worker beside is idle then)
        spread = threading.current_thread() is threading.main_thread()
        flown = count_propeller_strikes(
            self.sc, controller, n, STRIKE_SEED, randomize=True, stop_at_strike=True, spread=spread
        )
        return replace(ev, strike_check_episodes=flown.episodes, strike_check_strikes=flown.strikes)


class UpdateTimer(BaseCallback):
    """Wall time of SAC's updates: from the end of each rollout (SB3 then trains) to the
    start of the next, or to the end of training."""

    def __init__(self) -> None:
        super().__init__()
        self.total_s = 0.0
        self._since: float | None = None

    def _close(self) -> None:
        if self._since is not None:
            self.total_s += time.perf_counter() - self._since
            self._since = None

    def _on_rollout_end(self) -> None:
        self._since = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self._close()

    def _on_training_end(self) -> None:
        self._close()

    def _on_step(self) -> bool:
        return True


class CheckpointCallback(BaseCallback):
    """Call ``save()`` every ``interval`` timesteps (model, buffer and state, see train)."""

    def __init__(self, interval: int, save: Callable[[], None]) -> None:
        super().__init__()
        self.interval, self.save = interval, save
        self._next: int | None = None

    def _on_training_start(self) -> None:
        self._next = (self.num_timesteps // self.interval + 1) * self.interval

    def _on_step(self) -> bool:
        if self._next is not None and self.num_timesteps >= self._next:
            self._next += self.interval
            self.save()
        return True
