"""Training figures: the reward weights (paper Fig. 4) and the reward relative to the
baseline during training (Fig. 6), from a :class:`~tetherperch.learn.train.TrainResult`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from tetherperch.io import save_figure
from tetherperch.learn.targets import TARGETS

__all__ = ["TrainingHistory", "plot_relative_reward", "plot_reward_weights", "training_figures"]


@dataclass(frozen=True)
class TrainingHistory:
    """What Fig. 4 and Fig. 6 read of a run: a ``learn.train.TrainResult`` has the same
    fields, and a run's ``training.json`` holds them (:meth:`from_json`)."""

    timesteps: int  # reached
    total_timesteps: int  # asked for
    history: list[dict[str, Any]]  # the evaluations during training (EvalRecord fields)
    weights_log: list[tuple[int, float, float]]  # (steps, w1, w2) as applied
    reference: dict[str, Any]  # the baseline's evaluation

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TrainingHistory:
        """From a ``training.json`` object."""
        return cls(
            int(d["timesteps"]),
            int(d["total_timesteps"]),
            list(d["history"]),
            [(int(w[0]), float(w[1]), float(w[2])) for w in d["weights_log"]],
            dict(d["reference"]),
        )


def plot_reward_weights(schedule, result, path: Path) -> Path:
    """Fig. 4: w1 (R1, imitation) and w2 (R2, exploration) over training.

    The schedule as a line, the weights the callback applied to the env as steps.
    """
    total = result.total_timesteps
    f = np.linspace(0.0, 1.0, 401)
    w1, w2 = schedule.weights(f)
    fig = Figure(figsize=(6.4, 3.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(f * total, w1, color="C0", label="w1: R1 (imitate the baseline)")
    ax.plot(f * total, w2, color="C1", label="w2: R2 (explore)")
    if result.weights_log:
        log = np.array(result.weights_log, dtype=float)
        t = np.append(log[:, 0], result.timesteps)
        ax.step(
            t,
            np.append(log[:, 1], log[-1, 1]),
            where="post",
            color="C0",
            ls=":",
            lw=2,
            label="applied to the env",
        )
        ax.step(t, np.append(log[:, 2], log[-1, 2]), where="post", color="C1", ls=":", lw=2)
    for x in (schedule.imitation_end, schedule.transition_end):
        ax.axvline(x * total, color="0.6", lw=0.8)
    ax.text(0.5 * schedule.imitation_end * total, 0.1, "imitation", ha="center", fontsize=8)
    ax.text(
        0.5 * (schedule.imitation_end + schedule.transition_end) * total,
        0.1,
        "transition",
        ha="center",
        fontsize=8,
    )
    ax.text(
        0.5 * (1.0 + schedule.transition_end) * total, 0.1, "exploration", ha="center", fontsize=8
    )
    ax.set_xlabel("environment steps")
    ax.set_ylabel("reward weight")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("Reward weights during training (cf. paper Fig. 4)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center right")
    save_figure(fig, path, dpi=120)
    return path


def plot_relative_reward(result, path: Path) -> Path:
    """Fig. 6: the policy's mean return / the baseline's, nominal scenario, at each evaluation.

    Two curves: scored with the weights the env had at that time (what training saw) and with
    the final weights (what the evaluation reports); the band is +- one standard deviation of
    the per-episode return at the final weights, relative to the baseline. A run that was
    polished (``learn.polish``) gets a second panel: its centre's return per generation.
    """
    sac = [r for r in result.history if not r.get("polish_generation", 0)]
    polished = [r for r in result.history if r.get("polish_generation", 0)]
    ref = result.reference
    t = np.array([r["timesteps"] for r in sac], dtype=float)
    r1 = np.array([r["return_r1"] for r in sac])
    r2 = np.array([r["return_r2"] for r in sac])
    std = np.array([r["return_std"] for r in sac])
    log = np.array(result.weights_log, dtype=float) if result.weights_log else None
    if log is not None:
        k = np.clip(np.searchsorted(log[:, 0], t, side="right") - 1, 0, len(log) - 1)
        w1, w2 = log[k, 1], log[k, 2]
    else:
        w1, w2 = np.full_like(t, np.nan), np.full_like(t, np.nan)
    now = (w1 * r1 + w2 * r2) / (w1 * ref["return_r1"] + w2 * ref["return_r2"])
    final = ref["return"]
    fin = np.array([r["mean_return"] for r in sac]) / final
    fig = Figure(figsize=(6.4 if not polished else 9.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 2, width_ratios=(2, 1), sharey=True) if polished else [fig.add_subplot()]
    ax = axes[0]
    ax.fill_between(t, fin - std / final, fin + std / final, color="C1", alpha=0.2, lw=0)
    ax.plot(t, fin, "o-", color="C1", ms=3, label="final weights (scored)")
    ax.plot(t, now, "s--", color="C0", ms=3, label="weights at that time (trained on)")
    goal = TARGETS.return_ratio
    for a in axes:
        a.axhline(1.0, color="k", lw=0.8, label="baseline")
        a.axhline(goal, color="C3", lw=0.8, ls=":", label=f"paper: +{goal - 1:.0%}")
        a.grid(alpha=0.3)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean return / baseline's")
    ax.set_title("Reward relative to the baseline during training (cf. paper Fig. 6)")
    ax.legend(fontsize=8)
    if polished:
        g = [r["polish_generation"] for r in polished]
        ret = [r["mean_return"] / final for r in polished]
        axes[1].plot(g, ret, "o-", color="C2", ms=3, label="polished centre (scored)")
        axes[1].set_xlabel("polish generation")
        axes[1].set_title("The polish (learn.polish)")
        axes[1].legend(fontsize=8)
    save_figure(fig, path, dpi=120)
    return path


def training_figures(sc, result, out: Path, fmt: str = "png") -> tuple[Path, ...]:
    """Fig. 4 and Fig. 6 of a training run in ``out`` (``fmt``: png, pdf or svg); none when
    the run has no evaluation yet. ``sc``: the run's Scenario (its reward schedule)."""
    from tetherperch.learn.schedule import RewardSchedule

    if not result.history:
        return ()
    out = Path(out)
    return (
        plot_reward_weights(
            RewardSchedule.from_scenario(sc), result, out / f"fig4_reward_weights.{fmt}"
        ),
        plot_relative_reward(result, out / f"fig6_reward_vs_baseline.{fmt}"),
    )
