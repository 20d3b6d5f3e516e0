"""An asymmetric actor-critic for SAC: the actor reads the paper's observation, the critics
also the state the observation leaves out (``learn.critic_state``).

The paper's actor observes position (with noise), roll and velocity (§III-B). The flip's
reward depends on more: R1 on the time (the baseline's roll at t, and M(t) after t_I), R2 on
its own running level R_L, the sum of every earlier step's progress (DESIGN.md). A critic
that sees only the observation cannot tell two states that differ in R_L, so the value of
entering R2's near case close to the branch (a higher level for every later step) reaches
the step that earned it through one reward only and is averaged away after. With the state
appended (``FlipCore.critic_state``: true position, roll rate and set-point, time, R_L and
the latch, disarmed, the episode's physical draws) the critics learn the value of the
Markov state, while the actor, which flies, still reads the first five numbers only: the
flight computer's observation, the ONNX export's input (Pinto et al. 2018, "Asymmetric
Actor Critic for Image-Based Robot Learning"; docs/assumptions.md).
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import SACPolicy

from tetherperch.flip.env import OBS_DIM

__all__ = ["ActorObservation", "AsymmetricSACPolicy"]


class ActorObservation(BaseFeaturesExtractor):
    """The first ``OBS_DIM`` (5) numbers of the observation: what the flight computer has.

    Takes the critic's longer vector in training and the bare observation (N, 5) in flight.
    """

    def __init__(self, observation_space: gym.spaces.Box) -> None:
        super().__init__(observation_space, OBS_DIM)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return observations[..., :OBS_DIM]


class AsymmetricSACPolicy(SACPolicy):
    """SB3's SAC policy with the actor on :class:`ActorObservation`, the critics on all."""

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None):
        space = self.observation_space
        assert isinstance(space, gym.spaces.Box)  # SB3 built it from the env's Box
        return super().make_actor(ActorObservation(space))

    def set_training_mode(self, mode: bool) -> None:
        """SB3's, which SB3 calls at every collection step: a no-op where every module is
        already in ``mode``. The modules are listed once, at the first call (SB3 builds
        the tree in ``_build``; listing it costs twice what setting the flags does)."""
        if not hasattr(self, "_tree"):
            self._tree = list(self.modules())
        if any(m.training != mode for m in self._tree):
            super().set_training_mode(mode)
