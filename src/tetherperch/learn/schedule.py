"""The reward-weight curriculum of the paper (§III-B, Fig. 4), as a pure function.

"In the first part of the training, the reinforcement learning algorithm is only rewarded by
R1 ... In the middle part, the algorithm transitions to approximately 20 % R1 and 80 % R2 ...
In the last part, the algorithm explores the solution space." Read here as three phases over
the fraction f of the run's timesteps: (1, 0) up to ``imitation_end``, a linear move to the
final weights up to ``transition_end``, then the final weights (docs/assumptions.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario

__all__ = ["RewardSchedule", "learning_rate_at"]


@dataclass(frozen=True)
class RewardSchedule:
    """Weights (w1, w2) of R1 and R2 as a function of training progress (Fig. 4)."""

    imitation_end: float  # fraction of the run on R1 alone
    transition_end: float  # fraction at which the final weights are reached
    final_w1: float
    final_w2: float

    @classmethod
    def from_scenario(cls, sc: Scenario) -> RewardSchedule:
        """The schedule of ``sc.learn``."""
        lc = sc.learn
        return cls(
            lc.imitation_end_fraction,
            lc.transition_end_fraction,
            lc.final_weight_r1,
            lc.final_weight_r2,
        )

    @property
    def final(self) -> tuple[float, float]:
        """The last phase's weights: every controller is scored with these."""
        return (self.final_w1, self.final_w2)

    def weights(self, fraction) -> tuple[np.ndarray, np.ndarray]:
        """(w1, w2) at training progress ``fraction`` (scalar or array, clipped to [0, 1])."""
        f = np.clip(np.asarray(fraction, dtype=float), 0.0, 1.0)
        span = self.transition_end - self.imitation_end
        if span > 0:
            x = np.clip((f - self.imitation_end) / span, 0.0, 1.0)
        else:
            x = (f >= self.imitation_end).astype(float)
        return 1.0 + x * (self.final_w1 - 1.0), x * self.final_w2

    def phase(self, fraction: float) -> str:
        """'imitation', 'transition' or 'exploration'."""
        if fraction < self.imitation_end:
            return "imitation"
        return "transition" if fraction < self.transition_end else "exploration"


def learning_rate_at(fraction: float, start: float, final: float, decay_from: float) -> float:
    """SAC's learning rate at training progress ``fraction``: ``start`` up to ``decay_from``,
    then linear to ``final`` at the end of the run (``learn.learning_rate_final``).

    Late in the exploration phase runs drift from disarming to hovering beside the final
    point (docs/learning.md); a learning rate that falls through the phase settles the
    policy the schedule reached instead of moving it on.
    """
    f = min(max(float(fraction), 0.0), 1.0)
    if f <= decay_from or decay_from >= 1.0:
        return float(start)
    return float(start + (final - start) * (f - decay_from) / (1.0 - decay_from))
