"""A trained SAC actor as a flip controller, and the policy shipped in the package.

A controller is a callable ``obs (N, 5) -> action (N, 1)`` (``flip.evaluate``); this one runs
the actor's deterministic action (the mean, squashed by tanh) on the batch in one forward pass.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from tetherperch.errors import UserError
from tetherperch.flip.env import CRITIC_NAMES, OBS_DIM

__all__ = ["SHIPPED_POLICY", "PolicyController", "load_sac", "shipped_policy_path"]

SHIPPED_POLICY = "flip_sac.zip"  # in tetherperch/policies/, with flip_sac.md (model card)


def shipped_policy_path() -> Path:
    """Path of the policy shipped in ``tetherperch/policies``."""
    return Path(str(resources.files("tetherperch") / "policies" / SHIPPED_POLICY))


def load_sac(path: str | Path | None, option: str = "--controller policy:PATH", env=None):
    """Load a stable-baselines3 SAC model (CPU) from a .zip; None: the shipped policy.

    Raises:
        UserError: the file is missing or not a SAC model saved by ``tetherperch train``.
    """
    from stable_baselines3 import SAC

    p = shipped_policy_path() if path is None else Path(path)
    if p.is_dir():
        for cand in (p / "best_model.zip", p / "final_model.zip", p / SHIPPED_POLICY):
            if cand.is_file():
                p = cand
                break
    if not p.is_file():
        raise UserError(f"{option} {str(p)!r}: no such file; expected a policy .zip from train")
    try:
        if not zipfile.is_zipfile(p):
            raise ValueError("not a zip")
        model = SAC.load(p, env=env, device="cpu")
    except Exception as exc:  # corrupt or foreign files fail in many ways inside SB3
        raise UserError(
            f"{option} {str(p)!r}: cannot load ({exc.__class__.__name__}); "
            f"expected a SAC policy .zip saved by tetherperch train"
        ) from None
    # (5,): the actor reads the observation; (5 + 13,): learn.critic_state, the actor reads
    # the first 5 of it (learn/critic.py)
    shapes = {(OBS_DIM,), (OBS_DIM + len(CRITIC_NAMES),)}
    if tuple(model.observation_space.shape) not in shapes or model.action_space.shape != (1,):
        raise UserError(
            f"{option} {str(p)!r}: observation/action shapes {model.observation_space.shape}/"
            f"{model.action_space.shape}; expected ({OBS_DIM},) or "
            f"({OBS_DIM + len(CRITIC_NAMES)},) / (1,) of the flip MDP"
        )
    return model


@dataclass
class PolicyController:
    """The deterministic action of a SAC actor, batched (a flip controller).

    Args:
        actor: the stable-baselines3 SAC actor (``model.policy.actor``).
        path: where it was loaded from ('' when live).
    """

    actor: Any
    path: str = ""

    @classmethod
    def load(cls, path: str | Path | None = None) -> PolicyController:
        """From a SAC .zip (or a train output folder); None: the shipped policy."""
        model = load_sac(path)
        return cls(model.policy.actor, str(shipped_policy_path() if path is None else path))

    @classmethod
    def from_model(cls, model) -> PolicyController:
        """Around a live model (evaluation during training)."""
        return cls(model.policy.actor)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action (N, 1) in [-1, 1] for observations (N, 5)."""
        import torch

        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
            a = self.actor(x, deterministic=True)
        return a.numpy().astype(float)
