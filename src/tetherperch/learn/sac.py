"""stable-baselines3's SAC update in fewer operations, with the same numbers (issue 19).

``LeanSAC.train`` is SB3 2.9's ``SAC.train`` (Haarnoja et al. 2018; the paper's learner,
§III-B) with three changes that leave every weight bit for bit as SB3 makes it
(``tests/test_learn_sac.py`` trains both and compares):

- the actor's loss is backpropagated with the critics' weights frozen: SB3 computes their
  gradients there too and throws them away (the critic's optimizer zeroes them before its
  next step), about a quarter of an update's arithmetic;
- the target critics' Polyak average is two ``torch._foreach`` calls instead of two calls per
  tensor (the same multiply and add, in the same order);
- Adam runs its ``foreach`` implementation (the same arithmetic per element) through
  ``learn.train.new_model``'s ``optimizer_kwargs``.

Everything else (the sampling, the entropy coefficient's update, the order of the random
draws, the logged losses) is SB3's.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812  (torch's own spelling)
from stable_baselines3 import SAC

__all__ = ["LeanSAC", "polyak_average"]


def polyak_average(params: list[torch.Tensor], targets: list[torch.Tensor], tau: float) -> None:
    """targets <- (1 - tau) targets + tau params, in place: SB3's ``polyak_update`` arithmetic."""
    with torch.no_grad():
        torch._foreach_mul_(targets, 1.0 - tau)
        torch._foreach_add_(targets, params, alpha=tau)


class LeanSAC(SAC):
    """SB3's SAC with :meth:`train` doing the same update in fewer operations."""

    def _setup_model(self) -> None:
        super()._setup_model()
        self._critic_params: list[torch.Tensor] = list(self.critic.parameters())
        self._target_params: list[torch.Tensor] = list(self.critic_target.parameters())
        # none in tetherperch's MLPs; SB3 copies them
        self._stats: list[torch.Tensor] = list(self.batch_norm_stats)
        self._target_stats: list[torch.Tensor] = list(self.batch_norm_stats_target)

    def _critic_loss(self, data, ent_coef: torch.Tensor) -> torch.Tensor:
        """SB3's soft Bellman loss, 0.5 sum over the critics of the mean squared error."""
        discounts = data.discounts if data.discounts is not None else self.gamma
        with torch.no_grad():
            next_actions, next_log_prob = self.actor.action_log_prob(data.next_observations)
            next_q = torch.cat(self.critic_target(data.next_observations, next_actions), dim=1)
            next_q, _ = torch.min(next_q, dim=1, keepdim=True)
            next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
            target_q = data.rewards + (1 - data.dones) * discounts * next_q
        current = self.critic(data.observations, data.actions)
        return 0.5 * sum(F.mse_loss(q, target_q) for q in current)  # type: ignore[return-value]

    def _actor_loss(self, data, actions_pi, log_prob, ent_coef) -> torch.Tensor:
        """SB3's actor loss; the critics' weights take no gradient from it."""
        q_pi = torch.cat(self.critic(data.observations, actions_pi), dim=1)
        min_q, _ = torch.min(q_pi, dim=1, keepdim=True)
        return (ent_coef * log_prob - min_q).mean()

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """``gradient_steps`` SAC updates on batches of ``batch_size`` (SB3's ``SAC.train``)."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)
        ent_coef_losses, ent_coefs, actor_losses, critic_losses = [], [], [], []
        for gradient_step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            actions_pi, log_prob = self.actor.action_log_prob(data.observations)
            log_prob = log_prob.reshape(-1, 1)
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = torch.exp(self.log_ent_coef.detach())
                target = float(self.target_entropy)  # SB3 resolved "auto" to a float
                loss = -(self.log_ent_coef * (log_prob + target).detach()).mean()
                ent_coef_losses.append(loss.item())
                self.ent_coef_optimizer.zero_grad()
                loss.backward()
                self.ent_coef_optimizer.step()
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())

            critic_loss = self._critic_loss(data, ent_coef)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            for p in self._critic_params:
                p.requires_grad_(False)
            try:
                actor_loss = self._actor_loss(data, actions_pi, log_prob, ent_coef)
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
            finally:
                for p in self._critic_params:
                    p.requires_grad_(True)

            if gradient_step % self.target_update_interval == 0:
                polyak_average(self._critic_params, self._target_params, self.tau)
                if self._stats:
                    polyak_average(self._stats, self._target_stats, 1.0)
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))
