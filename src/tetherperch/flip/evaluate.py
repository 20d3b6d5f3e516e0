"""Run a flip controller on a seeded batch and summarise it (used by ``tetherperch flip``,
``tetherperch demo`` and, later, the learned policy).

A controller is any callable ``obs (N, 5) -> action (N, 1)`` over the batch, with an
optional ``reset(n_envs)`` called once before the batch starts (the baseline uses it; a
policy wraps ``model.predict``). All episodes start together, run without autoreset and
end at a failure or at t_max. Once every episode of the batch has disarmed or ended, the
controller is called no more: the rest is the hang to t_max, motors off, and a disarmed
drone's action is ignored (``flip.kernel.begin``), so the results are the same bits.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from tetherperch.config import Scenario
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.controllers import Controller, make_controller
from tetherperch.flip.dynamics import FlipState
from tetherperch.flip.env import FlipCore

__all__ = [
    "EpisodeBatch",
    "FlipEvaluation",
    "FlipTrajectory",
    "evaluate_controller",
    "joined_batches",
    "run_episodes",
]


@dataclass(frozen=True)
class FlipTrajectory:
    """One recorded episode, control step by control step, from t = 0 (K + 1 rows)."""

    time_s: np.ndarray  # (K+1,)
    pos_m: np.ndarray  # (K+1, 2) CoM (y, z), relative to the branch axis
    vel_mps: np.ndarray  # (K+1, 2)
    roll_rad: np.ndarray  # (K+1,)
    roll_setpoint_rad: np.ndarray  # (K+1,)
    thrust_n: np.ndarray  # (K+1,)
    tension_n: np.ndarray  # (K+1,) mean over the step that ended at this row
    free_length_m: np.ndarray  # (K+1,)
    r1: np.ndarray  # (K+1,) 0 in the first row
    r2: np.ndarray  # (K+1,)
    reward: np.ndarray  # (K+1,)
    target_m: np.ndarray  # (2,) the final point (hanging rest position)
    branch_radius_m: float
    drone_diagonal_m: float
    failure: str  # '' or the cause
    disarm_time_s: float  # nan when not disarmed

    COLUMNS = (
        "time_s",
        "y_m",
        "z_m",
        "vy_mps",
        "vz_mps",
        "roll_rad",
        "roll_setpoint_rad",
        "thrust_n",
        "tension_n",
        "free_length_m",
        "r1",
        "r2",
        "reward",
    )

    def rows(self) -> np.ndarray:
        """The table of :attr:`COLUMNS` (K+1, 13)."""
        return np.column_stack(
            [
                self.time_s,
                self.pos_m,
                self.vel_mps,
                self.roll_rad,
                self.roll_setpoint_rad,
                self.thrust_n,
                self.tension_n,
                self.free_length_m,
                self.r1,
                self.r2,
                self.reward,
            ]
        )

    def to_csv(self, path: Path) -> Path:
        """Write the trajectory as CSV with a header row (atomically)."""
        from tetherperch.io import atomic_path

        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.COLUMNS)
            for row in self.rows():
                w.writerow([f"{v:.6g}" for v in row])
        return path


@dataclass(frozen=True)
class EpisodeBatch:
    """Outcome of each episode of a batch (N,)."""

    success: np.ndarray  # (N,) bool: disarmed and never failed
    failure: np.ndarray  # (N,) int8 failure code (FAILURE_CAUSES), 0 = none
    episode_return: np.ndarray  # (N,) sum of w1 R1 + w2 R2
    return_r1: np.ndarray  # (N,) sum of R1
    return_r2: np.ndarray  # (N,) sum of R2
    disarm_time_s: np.ndarray  # (N,) nan when not disarmed
    energy_j: np.ndarray  # (N,) electrical energy over the episode
    peak_tension_n: np.ndarray  # (N,)
    length_s: np.ndarray  # (N,) episode duration
    trajectory: FlipTrajectory | None = field(default=None, repr=False)


def joined_batches(batches: Sequence[EpisodeBatch]) -> EpisodeBatch:
    """Batches flown apart as one, rows in order (none recorded a trajectory)."""
    if any(b.trajectory is not None for b in batches):
        raise ValueError("batches with a recorded trajectory are not joined")
    rows: dict[str, Any] = {
        f.name: np.concatenate([getattr(b, f.name) for b in batches])
        for f in fields(EpisodeBatch)
        if f.name != "trajectory"
    }
    return EpisodeBatch(**rows)


def run_episodes(
    sc: Scenario,
    controller: Controller,
    keys: np.ndarray,
    record: int | None = 0,
    randomize: bool = False,
    start: FlipState | None = None,
) -> EpisodeBatch:
    """Run one episode per seed in ``keys`` (N,), all in one batch.

    Args:
        sc: the Scenario.
        controller: obs (N, 5) -> action (N, 1), with an optional ``reset(n_envs)``.
        keys: the seed of each episode.
        record: index of the episode to record as a trajectory (None: none).
        randomize: draw each episode's physics from the training ranges (``sc.learn``).
        start: (N) start states instead of the drawn ones (``FlipCore.place``).
    """
    n = len(keys)
    core = FlipCore(sc, n, randomize)
    obs = core.reset(seeds=[int(k) for k in keys])
    if start is not None:
        obs = core.place(start)
    if hasattr(controller, "reset"):
        controller.reset(n)
    zeros = np.zeros(n)
    ret, ret1, ret2 = zeros.copy(), zeros.copy(), zeros.copy()
    energy, peak, length = zeros.copy(), zeros.copy(), zeros.copy()
    failure = np.zeros(n, dtype=np.int8)
    done = np.zeros(n, dtype=bool)
    rec: list[tuple] = []

    def snapshot(r1: float, r2: float, rew: float) -> None:
        s, i = core.state, record
        rec.append(
            (
                s.time_s[i],
                *s.pos_m[i],
                *s.vel_mps[i],
                s.roll_rad[i],
                s.roll_setpoint_rad[i],
                s.thrust_n[i],
                s.tension_n[i],
                s.free_length_m[i],
                r1,
                r2,
                rew,
            )
        )

    if record is not None:
        snapshot(0.0, 0.0, 0.0)
    idle = None  # the action once every flip has disarmed or ended: the kernel ignores it
    for _ in range(core.params.n_steps):
        action = controller(obs) if idle is None else idle
        obs, reward, term, trunc, info = core.step(action)
        live = ~done
        ret += np.where(live, reward, 0.0)
        ret1 += np.where(live, info["r1"], 0.0)
        ret2 += np.where(live, info["r2"], 0.0)
        if record is not None and live[record]:
            snapshot(info["r1"][record], info["r2"][record], reward[record])
        ending = live & (term | trunc)
        failure = np.where(ending & term, info["failure"], failure).astype(np.int8)
        energy = np.where(ending, info["energy_j"], energy)
        peak = np.where(ending, core.peak_tension_n, peak)
        length = np.where(ending, info["time_s"], length)
        done |= term | trunc
        if done.all():
            break
        if idle is None and np.all(done | info["disarmed"]):
            # the rest is the hang to t_max (the return's tail): motors off, no controller
            idle = np.zeros_like(np.asarray(action))
    disarm = np.where(failure == 0, core.disarm_time_s, np.nan)
    traj = None
    if record is not None:
        t = np.array(rec)
        traj = FlipTrajectory(
            time_s=t[:, 0],
            pos_m=t[:, 1:3],
            vel_mps=t[:, 3:5],
            roll_rad=t[:, 5],
            roll_setpoint_rad=t[:, 6],
            thrust_n=t[:, 7],
            tension_n=t[:, 8],
            free_length_m=t[:, 9],
            r1=t[:, 10],
            r2=t[:, 11],
            reward=t[:, 12],
            target_m=core.target[record].copy(),
            branch_radius_m=sc.branch.radius_m,
            drone_diagonal_m=sc.drone.diagonal_m,
            failure=FAILURE_CAUSES[failure[record]],
            disarm_time_s=float(disarm[record]),
        )
    return EpisodeBatch(
        success=(failure == 0) & np.isfinite(disarm),
        failure=failure,
        episode_return=ret,
        return_r1=ret1,
        return_r2=ret2,
        disarm_time_s=disarm,
        energy_j=energy,
        peak_tension_n=peak,
        length_s=length,
        trajectory=traj,
    )


@dataclass(frozen=True)
class FlipEvaluation:
    """Summary of a controller over a seeded batch; :meth:`to_dict` is the ``--json``."""

    controller: str
    episodes: int
    seed: int
    success_rate: float
    mean_return: float  # of w1 R1 + w2 R2 with the Scenario's weights
    mean_return_r1: float
    mean_return_r2: float
    mean_time_to_disarm_s: float  # over the successful episodes; nan if none
    mean_energy_j: float  # electrical energy per episode (energy module's power model)
    max_peak_tension_n: float
    capstan_limit_n: float
    failures: dict[str, int]  # cause -> count
    reward_weights: tuple[float, float]
    batch: EpisodeBatch = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (the ``--json`` keys)."""
        return {
            "controller": self.controller,
            "episodes": self.episodes,
            "seed": self.seed,
            "success_rate": self.success_rate,
            "mean_return": self.mean_return,
            "mean_return_r1": self.mean_return_r1,
            "mean_return_r2": self.mean_return_r2,
            "mean_time_to_disarm_s": self.mean_time_to_disarm_s,
            "mean_energy_j": self.mean_energy_j,
            "max_peak_tension_n": self.max_peak_tension_n,
            "capstan_limit_n": self.capstan_limit_n,
            "failures": dict(self.failures),
            "reward_weights": list(self.reward_weights),
        }


def evaluate_controller(
    sc: Scenario,
    controller: Controller | str,
    episodes: int,
    seed: int = 0,
    record: int | None = 0,
    randomize: bool = False,
    name: str | None = None,
) -> FlipEvaluation:
    """Run ``episodes`` flips with seeds ``seed .. seed + episodes - 1`` and summarise them.

    Args:
        sc: the Scenario.
        controller: a controller, or a name ``flip.controllers.make_controller`` knows.
        episodes: batch size (>= 1).
        seed: seed of the first episode.
        record: episode to keep as a trajectory (None: none).
        randomize: under the training randomisation (``sc.learn``) instead of nominal.
        name: the controller's name in the summary (default: its name or class name).
    """
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: expected >= 1")
    if name is None:
        name = controller if isinstance(controller, str) else type(controller).__name__
    ctrl = make_controller(controller, sc) if isinstance(controller, str) else controller
    b = run_episodes(sc, ctrl, seed + np.arange(episodes), record, randomize)
    from tetherperch.flip.dynamics import FlipParams

    causes = [c for c in FAILURE_CAUSES if c]
    counts = {c: int(np.sum(b.failure == i + 1)) for i, c in enumerate(causes)}
    ok = b.disarm_time_s[b.success]
    return FlipEvaluation(
        controller=name,
        episodes=episodes,
        seed=seed,
        success_rate=float(b.success.mean()),
        mean_return=float(b.episode_return.mean()),
        mean_return_r1=float(b.return_r1.mean()),
        mean_return_r2=float(b.return_r2.mean()),
        mean_time_to_disarm_s=float(ok.mean()) if ok.size else float("nan"),
        mean_energy_j=float(b.energy_j.mean()),
        max_peak_tension_n=float(b.peak_tension_n.max()),
        capstan_limit_n=FlipParams.from_scenario(sc).capstan_limit_n,
        failures=counts,
        reward_weights=(sc.flip.reward_weight_r1, sc.flip.reward_weight_r2),
        batch=b,
    )
