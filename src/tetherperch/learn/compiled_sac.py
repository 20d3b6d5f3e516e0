"""SAC with its update compiled (``learn.backend = "numba"``, issue 19): stable-baselines3's
learner, whose ``train`` runs ``learn.sac_kernel`` instead of torch's autograd.

Everything but the update is SB3's, as ``LeanSAC`` has it: the policy's modules, the
collection of transitions, the replay buffer, the learning-rate schedule, the logger, the
checkpoints. The update is the same arithmetic in float32 (the same losses, gradients, Adam
and Polyak average; ``tests/test_sac_kernel.py`` compares one step with LeanSAC's to float32
rounding), in one compiled call instead of about 300 torch operations, about a fifth of
LeanSAC's time an update here (``benchmarks/sac_update.py``, BENCHMARKS.md). Its bits are its
own, not torch's: the same seed gives the same weights, not LeanSAC's.

The weights stay where torch has them: each network's parameters are made views of one flat
float32 vector (and Adam's moments of two more, in the optimizers' state), which the kernel
updates in place; so the policy that flies, is saved, checkpointed and exported is always
the one just trained. The noise of the squashed Gaussian comes from torch's generator, two
draws an update in SB3's order (the actions at o, then at o'), and one a collection step
(the exploration action, from the compiled forward pass). BLAS runs on one thread here.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from tetherperch import jit
from tetherperch.learn import sac_kernel
from tetherperch.learn.draws import global_lock as draws_lock
from tetherperch.learn.sac import LeanSAC

__all__ = ["LOGGED", "CompiledSAC", "flat_views"]

#: what the kernel's ``out`` holds, logged as SB3 logs them (``train/<name>``, means)
LOGGED = ("ent_coef", "actor_loss", "critic_loss", "ent_coef_loss")


def flat_views(tensors: Sequence[torch.Tensor]) -> torch.Tensor:
    """One flat float32 vector holding ``tensors`` in order; each tensor's ``data`` becomes
    a view of its piece (the same values, the same ``nn.Parameter`` objects)."""
    flat = torch.empty(sum(t.numel() for t in tensors), dtype=torch.float32)
    o = 0
    for t in tensors:
        n = t.numel()
        piece = flat[o : o + n].view_as(t)
        piece.copy_(t.detach())
        t.data = piece
        o += n
    return flat


class _Bound:
    """A network's flat weights, Adam moments and Adam step counts, bound to its
    optimizer's state."""

    def __init__(self, params: list[torch.Tensor], optimizer: torch.optim.Optimizer) -> None:
        state = optimizer.state
        moments = [
            [state[p][k] if k in state[p] else torch.zeros_like(p) for p in params]
            for k in ("exp_avg", "exp_avg_sq")
        ]
        self.params = params
        self.flat = flat_views(params)
        self.m, self.v = flat_views(moments[0]), flat_views(moments[1])
        steps = {float(state[p]["step"]) for p in params if "step" in state[p]}
        if len(steps) > 1:
            raise ValueError(f"Adam's step counts differ between parameters: {sorted(steps)}")
        self.step = steps.pop() if steps else 0.0
        counts = [torch.tensor(self.step) for _ in params]
        self.steps = flat_views(counts)  # one fill sets them all
        for p, m, v, n in zip(params, moments[0], moments[1], counts, strict=True):
            state[p] = {"step": n, "exp_avg": m, "exp_avg_sq": v}
        self.optimizer = optimizer
        self.arrays = (self.flat.numpy(), self.m.numpy(), self.v.numpy())
        self.where = self._where()

    def _where(self) -> list[int]:
        """Where each parameter, moment and step count lives now (raises KeyError where the
        optimizer's state lost one)."""
        state = self.optimizer.state
        out = [p.data_ptr() for p in self.params]
        for key in ("exp_avg", "exp_avg_sq", "step"):
            out += [state[p][key].data_ptr() for p in self.params]
        return out

    def weights_current(self) -> bool:
        """Whether the parameters are still these views (what a forward pass reads)."""
        return [p.data_ptr() for p in self.params] == self.where[: len(self.params)]

    def current(self) -> bool:
        """Whether the parameters and the optimizer's moments and step counts are still
        these views (a checkpoint's load replaces the moments; a user may replace a
        parameter's data): each still at the address it was bound at."""
        try:
            return self._where() == self.where
        except KeyError:
            return False

    def set_step(self, step: float) -> None:
        """Adam's step count, as torch keeps it, after the kernel's updates."""
        self.step = step
        self.steps.fill_(step)


def _adam_numbers(optimizers: Sequence[torch.optim.Optimizer]) -> tuple[float, ...]:
    """(learning rate, beta1, beta2, eps) of plain Adams with the same numbers (what the
    kernel computes: SB3 builds the actor's, the critics' and the entropy's alike)."""
    numbers = set()
    for opt in optimizers:
        group = opt.param_groups[0]
        plain = (
            isinstance(opt, torch.optim.Adam)
            and len(opt.param_groups) == 1
            and group.get("weight_decay", 0.0) == 0.0
            and not group.get("amsgrad", False)
            and not group.get("maximize", False)
        )
        if not plain:
            raise ValueError("the compiled update runs plain Adam (no weight decay, no amsgrad)")
        beta1, beta2 = group["betas"]
        numbers.add((float(group["lr"]), float(beta1), float(beta2), float(group["eps"])))
    if len(numbers) != 1:
        raise ValueError(f"the compiled update runs one Adam setting, not {sorted(numbers)}")
    return numbers.pop()


@functools.lru_cache(maxsize=1)
def _blas() -> Any:
    """The BLAS libraries this process has loaded (numba's products call scipy's)."""
    import scipy.linalg.cython_blas  # noqa: F401  (loaded, so that it is found)
    from threadpoolctl import ThreadpoolController

    with jit.signals_held("the BLAS lookup"):  # it lists libraries in a ctypes callback
        return ThreadpoolController().select(user_api="blas")


def _two_hidden_layers(policy) -> bool:
    """Whether the actor and both critics are the kernel's MLPs (two ReLU hidden layers)."""
    linear, relu = torch.nn.Linear, torch.nn.ReLU
    ok = [type(m) for m in policy.actor.latent_pi] == [linear, relu, linear, relu]
    for q in policy.critic.q_networks:
        ok &= [type(m) for m in q] == [linear, relu, linear, relu, linear]
    return ok and policy.critic.n_critics == 2


def _no_dynamo_import() -> None:
    """Keep torch's compiler unimported: ``torch.optim.Optimizer``'s methods are wrapped so
    that ``torch.compile`` never traces them, and each wrapper imports ``torch._dynamo``
    (1.5 s, sympy with it) on its first call to make the marker it then keeps on the method
    (``__dynamo_disable``). Nothing the compiled learner runs is compiled by torch, and its
    Adam steps are the kernel's, so the marker is the method itself: the same call, no
    import."""
    probe = getattr(getattr(torch, "_compile", None), "_disable_dynamo", None)
    if probe is None:
        return
    wrapper = probe(lambda: None).__code__  # the code of every such wrapper
    for attr in vars(torch.optim.Optimizer).values():
        fn = getattr(attr, "__wrapped__", None)
        if getattr(attr, "__code__", None) is wrapper and not hasattr(fn, "__dynamo_disable"):
            fn.__dynamo_disable = fn  # type: ignore[union-attr]


class CompiledSAC(LeanSAC):
    """SB3's SAC whose :meth:`train` is ``learn.sac_kernel``'s compiled update."""

    def _setup_model(self) -> None:
        _no_dynamo_import()
        super()._setup_model()
        if self.ent_coef_optimizer is None or self.log_ent_coef is None:
            raise ValueError("the compiled update learns the entropy coefficient ('auto')")
        if not _two_hidden_layers(self.policy) or self.use_sde:
            raise ValueError("the compiled update runs two hidden ReLU layers and two critics")
        self._bound: tuple[_Bound, _Bound, _Bound] | None = None
        self._bound_nets: tuple[Any, ...] = ()
        self._targets: list[torch.Tensor] = []
        self._target_where: list[int] = []
        self._target = torch.empty(0)
        self._one_blas_thread = False  # inside learn(), which holds BLAS to one thread

    def _bind(self) -> tuple[_Bound, _Bound, _Bound]:
        """The actor's, the critics' and the entropy coefficient's flat views, and the
        target critics' (made anew when a load or a new network replaced them)."""
        nets = (self.actor, self.critic, self.critic_target, self.log_ent_coef)
        bound = self._bound
        fresh = (
            bound is not None
            and all(a is b for a, b in zip(nets, self._bound_nets, strict=True))
            and all(b.current() for b in bound)
            and [p.data_ptr() for p in self._targets] == self._target_where
        )
        if bound is None or not fresh:
            alpha_opt: Any = self.ent_coef_optimizer  # not None: _setup_model checked it
            bound = (
                _Bound(list(self.actor.parameters()), self.actor.optimizer),
                _Bound(list(self.critic.parameters()), self.critic.optimizer),
                _Bound([self.log_ent_coef], alpha_opt),  # type: ignore[list-item]
            )
            self._targets = list(self.critic_target.parameters())
            self._target = flat_views(self._targets)
            self._target_where = [p.data_ptr() for p in self._targets]
            self._bound, self._bound_nets = bound, nets
        return bound

    def learn(self, *args: Any, **kwargs: Any) -> Any:
        """SB3's ``learn``, with BLAS on one thread throughout (as :meth:`train` has it)."""
        with _blas().limit(limits=1):
            self._one_blas_thread = True
            try:
                return super().learn(*args, **kwargs)
            finally:
                self._one_blas_thread = False

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """``gradient_steps`` SAC updates on batches of ``batch_size``, compiled."""
        if self.target_update_interval != 1 or self._stats:
            raise ValueError("the compiled update averages the targets every step, no norms")
        optimizers = [self.actor.optimizer, self.critic.optimizer, self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)  # type: ignore[arg-type]
        actor, critic, alpha = self._bind()
        lr, beta1, beta2, eps = _adam_numbers(optimizers)  # type: ignore[arg-type]
        hyper = np.array([lr, self.gamma, self.tau, float(self.target_entropy), beta1, beta2, eps])
        steps = np.array([actor.step, critic.step, alpha.step])
        logged = np.zeros((gradient_steps, 4))
        one = contextlib.nullcontext() if self._one_blas_thread else _blas().limit(limits=1)
        with one:  # 64-wide products: a second thread only waits
            self._updates(gradient_steps, batch_size, hyper, steps, logged)
        for bound, step in zip((actor, critic, alpha), steps, strict=True):
            bound.set_step(float(step))
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        means = logged.mean(axis=0)
        for key, value in zip(LOGGED, means, strict=True):
            self.logger.record(f"train/{key}", float(value))

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1):
        """SB3's exploration action (its warm-up's uniform draws as SB3 makes them), the
        actor's squashed Gaussian from the compiled forward pass: (env action, buffer action)."""
        if self.num_timesteps < learning_starts or action_noise is not None:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        bound = self._bound
        fresh = bound is not None and self._bound_nets[0] is self.actor
        actor = bound[0] if fresh and bound[0].weights_current() else self._bind()[0]  # type: ignore[index]
        obs = np.ascontiguousarray(self._last_obs, dtype=np.float32)  # type: ignore[arg-type]
        obs_in, hidden, n_act = self._sizes()
        eps = torch.empty((obs.shape[0], n_act)).normal_().numpy()
        scaled = np.empty((obs.shape[0], n_act), dtype=np.float32)
        sac_kernel.compiled().act(actor.arrays[0], obs, eps, obs_in, hidden, scaled)
        return self.policy.unscale_action(scaled), scaled

    def _sizes(self) -> tuple[int, int, int]:
        """The actor's input width, the hidden layers' width, the action's size."""
        first: Any = self.actor.latent_pi[0]  # a Linear (_setup_model checked it)
        n_act = int(np.prod(self.action_space.shape))  # type: ignore[arg-type]
        return int(first.in_features), int(first.out_features), n_act

    def _updates(self, gradient_steps, batch_size, hyper, steps, logged) -> None:
        """The kernel's updates, each on a fresh batch and two fresh noise draws: drawn,
        gathered and run in one compiled loop (``sac_kernel``'s ``batches``) where the
        buffer allows, else each batch drawn from Python and handed to that loop."""
        actor, critic, alpha = self._bound  # type: ignore[misc]
        nets = (actor.arrays[0], critic.arrays[0], self._target.numpy(), alpha.arrays[0])
        moments = (*actor.arrays[1:], *critic.arrays[1:], *alpha.arrays[1:])
        obs_in, hidden, n_act = self._sizes()
        eps = _noise(gradient_steps, batch_size, n_act)
        if self._vec_normalize_env is not None:
            raise ValueError("the compiled learner's batches are not normalised")
        d = self.replay_buffer.kernel_draws(batch_size)  # type: ignore[union-attr]
        args = (d.source, d.stored, d.batch, d.rows, d.envs, nets, moments, steps, eps)
        run = (hyper, obs_in, hidden, logged)
        batches = sac_kernel.compiled().batches
        k = 0
        while k < gradient_steps:
            if d.inside:
                with draws_lock():
                    k = batches(k, gradient_steps, 0, *args, run)
                if k == gradient_steps:
                    break
                given = d.fill_uniform()  # no valid transition in 100 rounds
            else:
                given = d.fill()
            k = batches(k, k + 1, given, *args, run)


def _noise(gradient_steps: int, batch_size: int, n_act: int) -> np.ndarray:
    """The updates' Gaussian noise from torch's generator, (steps, 2, batch, act): per
    update the actions at o, then at o' (SB3's order). One draw for all where each piece
    is a whole number of torch's 16-number blocks (which makes it the same numbers as a
    draw a piece, ``tests/test_sac_kernel.py``), else a draw a piece."""
    shape = (gradient_steps, 2, batch_size, n_act)
    piece = batch_size * n_act
    if piece >= 16 and piece % 16 == 0:
        return torch.empty(shape).normal_().numpy()
    eps = np.empty(shape, dtype=np.float32)
    for k in range(gradient_steps):
        for j in range(2):
            eps[k, j] = torch.empty((batch_size, n_act)).normal_().numpy()
    return eps
