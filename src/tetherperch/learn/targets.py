"""What a flip policy must meet against the baseline, as data (issue 4's five targets, §V-B).

One definition, read by the training's keep-the-best score (``learn.callbacks``), the
benchmark that ships a policy (``benchmarks/train_flip.py``), Fig. 6 and the reproduce report.
Every ratio is policy / baseline on the same episodes, scored with the final reward weights.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TARGETS", "Targets"]


@dataclass(frozen=True)
class Targets:
    """The five targets; each field's comment says where it comes from."""

    # §V-B: "a performance improvement of about 18 % above the baseline" (Fig. 6)
    return_ratio: float = 1.18
    # issue 4: robust where the rope, thrust and mass vary (§V-E's randomisation, Fig. 9)
    randomised_success_rate: float = 0.99
    # issue 4: the learned flip disarms sooner (§V-B), so at most 90 % of the baseline's energy
    energy_ratio: float = 0.9
    # a strike is a crash: none, nominal or randomised
    propeller_strikes: int = 0

    def met(
        self,
        *,
        return_ratio: float,
        nominal_success_rate: float,
        baseline_nominal_success_rate: float,
        randomised_success_rate: float,
        energy_ratio: float,
        propeller_strikes: int,
    ) -> dict[str, bool]:
        """Each target met or not, by its name in the model card."""
        return {
            f"return >= {self.return_ratio:g}x baseline": return_ratio >= self.return_ratio,
            "success >= baseline (nominal)": nominal_success_rate >= baseline_nominal_success_rate,
            f"success >= {self.randomised_success_rate * 100:g} % (randomised)": (
                randomised_success_rate >= self.randomised_success_rate
            ),
            f"energy <= {self.energy_ratio:g}x baseline": energy_ratio <= self.energy_ratio,
            "no propeller strike": propeller_strikes <= self.propeller_strikes,
        }


#: The targets every tetherperch policy is held to.
TARGETS = Targets()
