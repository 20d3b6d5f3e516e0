"""A replay buffer for the flip: R1 and R2 kept apart and re-weighted with the schedule, an
optional training cost on the electrical energy, and the disarmed tail of an episode folded
into the disarm transition.

Re-weighting: the curriculum changes the weights while the buffer still holds transitions
collected under older weights; this buffer re-weights every stored transition when they
change, so the critic always learns the current objective (the imitation phase's data stay
useful as demonstrations).

Energy cost (``learn.energy_weight``, 0 = the paper's rewards alone): the stored reward is
lowered by the weight times the step's electrical energy while armed (J), in training only;
every controller is still scored on w1 R1 + w2 R2. The paper's rewards pay nothing for
disarming (hovering beside the final point scores about as much, docs/learning.md), while
its claim and issue 4's targets are about the energy to disarm and the share of flips that
disarm; the cost is what asks for them (docs/assumptions.md).

Disarmed tail: once the drone has disarmed it hangs to t_max and ignores every action
(``flip.env``), so the value of the disarm transition's next state is the discounted sum of
the rewards that follow, which the episode itself supplies: the buffer stores that sum on the
disarm transition as a terminal reward, and never samples the hanging transitions (about 85 %
of the steps of a successful episode). This is exact, not an approximation: the tail does not
depend on the policy. The tail's discount is ``learn.tail_discount``: at SAC's gamma the
folded sum equals what the critic would learn from the hanging transitions; at 1 (the
default) it is the tail as the score counts it, so that a disarm's value is its share of the
scored return (~440 steps of hanging rewards) and not the ~1 / (1 - gamma) = 50 steps of it
that SAC's horizon sees (docs/assumptions.md).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples

__all__ = ["ArrayBatch", "KernelDraws", "RelabelReplayBuffer"]


class RelabelReplayBuffer(ReplayBuffer):
    """ReplayBuffer with rewards ``scale (w1 (R1 + tail1) + w2 (R2 + tail2) - w3 E)``.

    Needs ``infos[i]["r1"]``, ``["r2"]``, ``["step_energy_j"]`` and ``["disarmed"]`` from
    ``FlipSB3VecEnv``. Extra kwargs: ``reward_scale`` (default 1), ``gamma`` (discount of the
    folded tail, ``learn.tail_discount``; 1: summed as the score sums it; None: do not fold,
    sample every transition), ``energy_weight`` (w3, per J; the energy after the disarm is 0,
    so a folded tail has none).
    """

    def __init__(
        self,
        *args: Any,
        reward_scale: float = 1.0,
        gamma: float | None = None,
        energy_weight: float = 0.0,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        shape = (self.buffer_size, self.n_envs)
        self.r1 = np.zeros(shape, dtype=np.float32)
        self.r2 = np.zeros(shape, dtype=np.float32)
        self.energy = np.zeros(shape, dtype=np.float32)  # J of the step
        self.energy_weight = float(energy_weight)
        self.tail1 = np.zeros(shape, dtype=np.float32)  # discounted R1 after the disarm
        self.tail2 = np.zeros(shape, dtype=np.float32)
        self.valid = np.zeros(shape, dtype=bool)  # may be sampled
        self.reward_scale = float(reward_scale)
        self.gamma = gamma
        self.weights = (1.0, 0.0)
        self._pending = np.full(self.n_envs, -1, dtype=np.int64)  # row of the disarm step
        self._discount = np.ones(self.n_envs)

    def _mix(self, r1: np.ndarray, r2: np.ndarray, energy_j: np.ndarray) -> np.ndarray:
        """The stored reward: ``scale (w1 R1 + w2 R2 - w3 E)`` with the current weights."""
        w1, w2 = self.weights
        return self.reward_scale * (w1 * r1 + w2 * r2 - self.energy_weight * energy_j)

    def _reward(self, rows, envs) -> np.ndarray:
        return self._mix(
            self.r1[rows, envs] + self.tail1[rows, envs],
            self.r2[rows, envs] + self.tail2[rows, envs],
            self.energy[rows, envs],
        )

    def set_weights(self, w1: float, w2: float) -> None:
        """Re-weight every stored transition and those to come."""
        self.weights = (float(w1), float(w2))
        end = self.buffer_size if self.full else self.pos
        self.rewards[:end] = self._mix(
            self.r1[:end] + self.tail1[:end], self.r2[:end] + self.tail2[:end], self.energy[:end]
        )

    def add(self, obs, next_obs, action, reward, done, infos: list[dict[str, Any]]) -> None:
        """Store a vector step; rewards from the infos' R1 and R2; fold disarmed tails."""
        row, envs = self.pos, np.arange(self.n_envs)
        r1 = np.array([i["r1"] for i in infos], dtype=np.float32)
        r2 = np.array([i["r2"] for i in infos], dtype=np.float32)
        energy = np.array([i.get("step_energy_j", 0.0) for i in infos], dtype=np.float32)
        self.r1[row], self.r2[row], self.energy[row] = r1, r2, energy
        self.tail1[row] = self.tail2[row] = 0.0
        hanging = self._pending >= 0
        first = np.zeros(self.n_envs, dtype=bool)
        if self.gamma is not None:
            disarmed = np.array([i["disarmed"] for i in infos], dtype=bool)
            first = disarmed & ~hanging
            e, p = envs[hanging], self._pending[hanging]
            self._discount[hanging] *= self.gamma
            self.tail1[p, e] += self._discount[hanging] * r1[hanging]
            self.tail2[p, e] += self._discount[hanging] * r2[hanging]
        self.valid[row] = ~hanging & ~first
        super().add(obs, next_obs, action, self._mix(r1, r2, energy), done, infos)
        if self.gamma is None:
            return
        self.dones[row, first] = 1.0  # the tail's value is in the reward: no bootstrap
        self.timeouts[row, first] = 0.0
        self._pending[first] = row
        self._discount[first] = 1.0
        finish = np.asarray(done, dtype=bool) & (self._pending >= 0)
        if finish.any():
            e, p = envs[finish], self._pending[finish]
            self.rewards[p, e] = self._reward(p, e)
            self.valid[p, e] = True
            self._pending[finish] = -1

    _ARRAYS = (
        "observations", "next_observations", "actions", "rewards", "dones", "timeouts",
        "r1", "r2", "energy", "tail1", "tail2", "valid", "_pending", "_discount",
    )  # fmt: skip

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything the buffer holds, as plain arrays (a checkpoint's ``.npz``, no pickle)."""
        out = {k: getattr(self, k) for k in self._ARRAYS}
        out["pos"], out["full"] = np.array(self.pos), np.array(self.full)
        out["weights"] = np.array(self.weights)
        return out

    def restore(self, arrays) -> None:
        """Load :meth:`arrays` back; each array must have this buffer's shape and dtype.

        Raises:
            ValueError: a missing, extra, reshaped or retyped array (another run's buffer).
        """
        want = self.arrays()
        if set(arrays.keys()) != set(want):
            raise ValueError(f"arrays {sorted(arrays.keys())}, expected {sorted(want)}")
        for k, ref in want.items():
            a = arrays[k]
            if a.shape != ref.shape or a.dtype != ref.dtype:
                raise ValueError(f"{k} is {a.dtype} {a.shape}, expected {ref.dtype} {ref.shape}")
            if a.dtype.kind == "f" and not np.isfinite(a).all():
                raise ValueError(f"{k} holds NaN or inf")
        pos = int(arrays["pos"])
        if not 0 <= pos < self.buffer_size:
            raise ValueError(f"pos {pos} outside the buffer's {self.buffer_size} rows")
        for k in self._ARRAYS:
            getattr(self, k)[...] = arrays[k]
        self.pos, self.full = pos, bool(arrays["full"])
        w1, w2 = arrays["weights"]
        self.weights = (float(w1), float(w2))

    def forget_pending(self) -> None:
        """Drop the unfinished tails (after a resume, the envs start new episodes)."""
        self._pending[:] = -1

    def _draws(self, batch_size: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Rows and envs drawn uniformly (numpy's global generator, which SB3 seeds), four
        batches' worth at a time, at most 100 times: the valid ones among them are the batch."""
        end = self.buffer_size if self.full else self.pos
        for _ in range(100):
            r = np.random.randint(0, end, size=4 * batch_size)
            yield r, np.random.randint(0, self.n_envs, size=4 * batch_size)

    def _sampled(self, batch_size: int, env=None) -> tuple[Any, ...] | None:
        """(obs, actions, next obs, dones, rewards) of a batch uniform over the valid
        transitions, as numpy arrays; None while none is valid."""
        rows, envs = np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
        for r, e in self._draws(batch_size):
            ok = self.valid[r, e]
            if self.full:
                ok &= r != (self.pos - 1) % self.buffer_size  # being written next
            rows, envs = np.append(rows, r[ok]), np.append(envs, e[ok])
            if rows.size >= batch_size:
                break
        if rows.size == 0:
            return None
        rows, envs = rows[:batch_size], envs[:batch_size]
        return (
            self._normalize_obs(self.observations[rows, envs, :], env),
            self.actions[rows, envs, :],
            self._normalize_obs(self.next_observations[rows, envs, :], env),
            (self.dones[rows, envs] * (1 - self.timeouts[rows, envs])).reshape(-1, 1),
            self._normalize_reward(self.rewards[rows, envs].reshape(-1, 1), env),
        )

    def sample(self, batch_size: int, env=None) -> ReplayBufferSamples:
        """A batch of valid transitions, uniform over them."""
        data = self._sampled(batch_size, env)
        if data is None:  # nothing valid yet: fall back to SB3's uniform sampling
            return super().sample(batch_size, env)
        return ReplayBufferSamples(*tuple(map(self.to_torch, data)))

    def sample_arrays(self, batch_size: int, env=None) -> ArrayBatch:
        """:meth:`sample`'s batch (the same draws, the same rows) as float32 arrays,
        gathered by the compiled learner's kernel (``learn.sac_kernel``); ``env`` must be
        None (SB3's ``VecNormalize`` is not used here)."""
        if env is not None:
            raise ValueError("the compiled learner's batches are not normalised")
        batch = self._scratch(batch_size)
        taken = self.fill_drawn(batch)
        return ArrayBatch(*(a[:taken] for a in batch))

    def fill_drawn(self, batch: tuple[np.ndarray, ...]) -> int:
        """Fill ``batch`` (:meth:`_scratch`'s arrays) with :meth:`sample`'s draws, gathered
        by the compiled ``gather``; the rows it holds: fewer than its size if 100 draws
        fell short, all of them from SB3's uniform sampling when none was valid."""
        from tetherperch.learn import sac_kernel

        gather = sac_kernel.compiled().gather
        n, taken = batch[0].shape[0], 0
        for r, e in self._draws(n):
            taken = gather(self.valid, r, e, self._skip(), taken, *self._stored(), batch)
            if taken == n:
                break
        return taken if taken > 0 else self.fill_uniform(batch)

    def fill_uniform(self, batch: tuple[np.ndarray, ...]) -> int:
        """Fill ``batch`` with SB3's uniform sampling (what :meth:`sample` falls back to
        while no transition is valid); its size."""
        obs, act, nxt, done, rew = (t.numpy() for t in ReplayBuffer.sample(self, len(batch[0]))[:5])
        for dst, src in zip(batch, (obs, act, nxt, rew[:, 0], done[:, 0]), strict=True):
            dst[...] = src
        return len(batch[0])

    def kernel_draws(self, batch_size: int) -> KernelDraws:
        """What the compiled learner's ``batches`` needs to draw and gather
        :meth:`sample_arrays`'s batches itself (``inside``), until the buffer next changes;
        where numpy's global generator cannot be drawn there (``learn.draws``), the same
        arguments with each batch filled from Python (:meth:`fill_drawn`)."""
        from tetherperch.learn import draws, sac_kernel

        state = draws.global_state()
        end = self.buffer_size if self.full else self.pos
        inside = state is not None and max(end, self.n_envs) <= draws.MAX_HIGH
        source = (state, end, self.n_envs) if inside else sac_kernel.idle_source()
        rows, envs = sac_kernel.round_buffers(batch_size)
        return KernelDraws(
            inside=inside,
            source=source,  # type: ignore[arg-type]
            stored=(self.valid, self._skip(), *self._stored()),
            batch=self._scratch(batch_size),
            rows=rows,
            envs=envs,
            buffer=self,
        )

    def _skip(self) -> int:
        """The row never sampled: the one written next, once the buffer is full (-1: none)."""
        return (self.pos - 1) % self.buffer_size if self.full else -1

    def _scratch(self, batch_size: int) -> tuple[np.ndarray, ...]:
        """Empty float32 batch arrays the gather fills: obs, actions, next obs, rewards
        (n,), dones (n,)."""
        obs_dim, act_dim = self.observations.shape[2], self.actions.shape[2]
        shapes = ((obs_dim,), (act_dim,), (obs_dim,), (), ())
        return tuple(np.empty((batch_size, *s), dtype=np.float32) for s in shapes)

    def _stored(self) -> tuple[np.ndarray, ...]:
        """The stored arrays the gather reads, in its order."""
        return (
            self.observations,
            self.actions,
            self.next_observations,
            self.rewards,
            self.dones,
            self.timeouts,
        )


@dataclass(frozen=True)
class KernelDraws:
    """The buffer's arguments of ``sac_kernel``'s ``batches`` for one ``train`` call (valid
    while the buffer does not change): it draws and gathers each batch itself where
    ``inside``, else each batch is filled from Python first (:meth:`fill`)."""

    inside: bool  # the kernel draws from numpy's global generator
    source: tuple[np.ndarray, int, int]  # that generator's state, rows' and envs' highs
    stored: tuple[Any, ...]  # valid, the row skipped, then the arrays gathered from
    batch: tuple[np.ndarray, ...]  # the scratch batch: obs, actions, next obs, rewards, dones
    rows: np.ndarray  # (4 n,) int64: a round's row draws
    envs: np.ndarray  # (4 n,) int64: a round's env draws
    buffer: RelabelReplayBuffer

    def fill(self) -> int:
        """The next batch into :attr:`batch`, drawn from Python; its rows."""
        return self.buffer.fill_drawn(self.batch)

    def fill_uniform(self) -> int:
        """SB3's uniform sampling into :attr:`batch`, where the kernel found no valid
        transition in 100 rounds; its rows."""
        return self.buffer.fill_uniform(self.batch)


@dataclass(frozen=True)
class ArrayBatch:
    """A replay batch for the compiled update (``learn.sac_kernel``): float32, C order."""

    observations: np.ndarray  # (n, obs)
    actions: np.ndarray  # (n, act)
    next_observations: np.ndarray  # (n, obs)
    rewards: np.ndarray  # (n,): scaled and relabelled
    dones: np.ndarray  # (n,): 1 where the episode ended there (not a time limit)
