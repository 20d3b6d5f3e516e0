"""Learning the flip with Soft Actor-Critic (paper §III-B, §V-B, Fig. 4, 6, 7; §V-E).

- ``schedule``: the reward-weight curriculum of Fig. 4 (pure, no torch).
- ``buffer``: a replay buffer that keeps R1 and R2 apart and re-weights them with the schedule.
- ``callbacks``: the curriculum, evaluation (keep the best) and checkpoint callbacks.
- ``train``: ``train(...)``, the run behind ``tetherperch train`` (checkpoints, resume).
- ``policy``: a trained actor as a flip controller; the shipped policy.
- ``export``: the actor as ONNX.

Everything but ``schedule`` imports torch / stable-baselines3: import the modules on demand.
Importing the package registers the ``policy`` controller (``policy:PATH``) with
``flip.controllers`` (torch loads when one is made).
"""

from __future__ import annotations

from tetherperch.config import Scenario
from tetherperch.flip.controllers import Controller, register_controller


def _policy(sc: Scenario, path: str | None) -> Controller:
    """The shipped policy (``path`` None) or a trained one from a file or run folder."""
    from tetherperch.learn.policy import PolicyController

    return PolicyController.load(path or None)


register_controller("policy", _policy)
