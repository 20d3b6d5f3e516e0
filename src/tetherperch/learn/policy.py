"""A trained SAC actor as a flip controller, and the policy shipped in the package.

A controller is a callable ``obs (N, 5) -> action (N, 1)`` (``flip.evaluate``); this one runs
the actor's deterministic action (the mean, squashed by tanh) on the batch in one forward pass.

Policies are read from files that run no code (docs/security.md): the weights-only
``.safetensors`` format of ``learn.weights`` or an ONNX graph (``learn.export``). A
stable-baselines3 ``.zip`` is refused with the command that converts one's own.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from tetherperch.errors import UserError
from tetherperch.io import not_a_file_reason

__all__ = [
    "BEST_POLICY",
    "FINAL_POLICY",
    "SHIPPED_POLICY",
    "PolicyController",
    "load_actor",
    "resolve_policy_path",
    "shipped_policy_path",
]

SHIPPED_POLICY = "flip_sac.safetensors"  # in tetherperch/policies/, with flip_sac.md (card)
BEST_POLICY = "best_policy.safetensors"  # what tetherperch train keeps (learn.train)
FINAL_POLICY = "final_policy.safetensors"
_IN_A_RUN_FOLDER = (BEST_POLICY, SHIPPED_POLICY)  # never the final one in their place


def shipped_policy_path() -> Path:
    """Path of the policy shipped in ``tetherperch/policies``."""
    return Path(str(resources.files("tetherperch") / "policies" / SHIPPED_POLICY))


def _zip_refusal(option: str, p: Path) -> UserError:
    out = p.with_suffix(".safetensors")
    return UserError(
        f"{option} {str(p)!r}: a stable-baselines3 .zip unpickles code when opened, so it is "
        f"not read; convert a zip you made yourself with: tetherperch convert-policy "
        f"--zip {str(p)!r} --out {str(out)!r} --trust-this-file"
    )


def resolve_policy_path(path: str | Path | None, option: str) -> Path:
    """The policy file ``path`` names: None, the shipped one; a folder, the run's best.

    Raises:
        UserError: nothing there, or an SB3 .zip (never opened).
    """
    p = shipped_policy_path() if path is None else Path(path)
    if p.is_dir():
        found = [p / n for n in _IN_A_RUN_FOLDER if (p / n).is_file()]
        if not found and (p / "best_model.zip").is_file():
            raise _zip_refusal(option, p / "best_model.zip")
        if not found and (p / FINAL_POLICY).is_file():
            raise UserError(
                f"{option} {str(p)!r}: the run there kept no model (every model it evaluated "
                f"struck a propeller, none was evaluated, or it was cut before the strike "
                f"screens of its would-be bests flew: --resume flies them); expected a folder with "
                f"{BEST_POLICY}, or name its {FINAL_POLICY} to fly the last actor anyway"
            )
        if not found:
            raise UserError(
                f"{option} {str(p)!r}: no policy in this folder; expected "
                f"{' or '.join(_IN_A_RUN_FOLDER)}"
            )
        p = found[0]
    if p.suffix == ".zip" and p.is_file():
        raise _zip_refusal(option, p)
    if not p.is_file():
        raise UserError(
            f"{option} {str(p)!r}: {not_a_file_reason(p)}; expected a .safetensors policy "
            f"(or .onnx)"
        )
    return p


def load_actor(path: str | Path | None, option: str = "--controller policy:PATH"):
    """The actor a policy file holds: a torch ``SafeActor`` or, for ``.onnx``, an
    ``OnnxActor``; both map observations (N, 5) to actions (N, 1).

    Raises:
        UserError: missing, refused or malformed files (one line each).
    """
    p = resolve_policy_path(path, option)
    if p.suffix == ".onnx":
        from tetherperch.learn.export import OnnxActor

        return OnnxActor.load(p, option)
    from tetherperch.learn.weights import load_policy

    return load_policy(p, option)


@dataclass
class PolicyController:
    """The deterministic action of a SAC actor, batched (a flip controller).

    Args:
        actor: a torch actor called ``actor(obs, deterministic=True)`` (SB3's live actor or
            a ``SafeActor``), or an ``OnnxActor``.
        path: where it was loaded from ('' when live).
    """

    actor: Any
    path: str = ""

    @classmethod
    def load(cls, path: str | Path | None = None, option: str = "--controller policy:PATH"):
        """From a policy file (or a train output folder); None: the shipped policy."""
        return cls(load_actor(path, option), str(resolve_policy_path(path, option)))

    @classmethod
    def from_model(cls, model) -> PolicyController:
        """Around a live SB3 model (evaluation during training)."""
        return cls(model.policy.actor)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action (N, 1) in [-1, 1] for observations (N, 5)."""
        import torch

        if not isinstance(self.actor, torch.nn.Module):  # ONNX: numpy in, numpy out
            return np.asarray(self.actor(obs), dtype=float)
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
            a = self.actor(x, deterministic=True)
        return a.numpy().astype(float)
