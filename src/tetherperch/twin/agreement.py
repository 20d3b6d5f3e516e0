"""The planar flip MDP against the twin's flip, seed by seed (issue 17, §III-B).

Each seed flies one whole mission in the twin (its perturbed approach, wrap and way round,
then the flip of the controller under test, the disarm and the hang). The MDP then flies the
same controller from the state the twin's drone had when its flip began (position, velocity,
roll, and the slack of its rope), with the MDP's observation noise of the same seed and the nominal
physics (the twin's mission is not randomised either). Seeds whose approach ended before the
flip have no flip to compare and are counted apart.

The two end classes compared: ``perched``, ``slip`` (the MDP's ``capstan_slip``),
``branch_strike`` (``branch_collision``), ``tether_strike`` (a rotor or the body on the rope:
the MDP's ``propeller_tether`` and ``body_tether``, the twin's ``propeller_strike``),
``no_disarm`` and, twin only, ``unstable``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario

__all__ = ["Agreement", "SeedPair", "flip_agreement", "mdp_class", "twin_class"]

_MDP_CLASSES = {
    "capstan_slip": "slip",
    "branch_collision": "branch_strike",
    "propeller_tether": "tether_strike",
    "body_tether": "tether_strike",
}
_TWIN_CLASSES = {"propeller_strike": "tether_strike"}


def mdp_class(failure: str, disarmed: bool) -> str:
    """The end class of an MDP episode (its failure cause, or perched / no_disarm)."""
    if failure:
        return _MDP_CLASSES[failure]
    return "perched" if disarmed else "no_disarm"


def twin_class(outcome: str) -> str:
    """The end class of a twin mission's flip and hang."""
    return _TWIN_CLASSES.get(outcome, outcome)


@dataclass(frozen=True)
class SeedPair:
    """One seed's flip in both models."""

    seed: int
    twin: str  # end class
    mdp: str
    twin_disarm_s: float  # since the flip started; nan: never
    mdp_disarm_s: float

    @property
    def agrees(self) -> bool:
        return self.twin == self.mdp


@dataclass(frozen=True)
class Agreement:
    """The MDP against the twin over seeds (module docstring)."""

    controller: str
    swing: str
    pairs: tuple[SeedPair, ...]
    no_flip: tuple[int, ...]  # seeds whose approach ended before the flip
    no_flip_outcomes: tuple[str, ...] = ()  # how each of those ended

    @property
    def flips(self) -> int:
        return len(self.pairs)

    @property
    def missions(self) -> int:
        return len(self.pairs) + len(self.no_flip)

    @property
    def perched_rate(self) -> float:
        """The twin's whole missions that perched, over all of them."""
        n = self.missions
        return sum(p.twin == "perched" for p in self.pairs) / n if n else math.nan

    @property
    def agreement(self) -> float:
        """Share of the flips whose end class is the same in both."""
        return sum(p.agrees for p in self.pairs) / self.flips if self.pairs else math.nan

    def mean_disarm_s(self, model: str) -> float:
        """Mean time to disarm of ``"twin"`` or ``"mdp"`` over the flips both disarmed."""
        both = [p for p in self.pairs if p.twin == p.mdp == "perched"]
        if not both:
            return math.nan
        key = "twin_disarm_s" if model == "twin" else "mdp_disarm_s"
        return float(np.mean([getattr(p, key) for p in both]))

    @property
    def disarm_ratio(self) -> float:
        """MDP over twin mean time to disarm (1: the same)."""
        return self.mean_disarm_s("mdp") / self.mean_disarm_s("twin")

    def counts(self) -> dict[str, dict[str, int]]:
        """{twin class: {mdp class: seeds}}."""
        out: dict[str, dict[str, int]] = {}
        for p in self.pairs:
            row = out.setdefault(p.twin, {})
            row[p.mdp] = row.get(p.mdp, 0) + 1
        return out

    def to_dict(self) -> dict:
        return {
            "controller": self.controller,
            "swing": self.swing,
            "missions": self.missions,
            "flips": self.flips,
            "no_flip": len(self.no_flip),
            "no_flip_outcomes": {
                o: self.no_flip_outcomes.count(o) for o in set(self.no_flip_outcomes)
            },
            "twin_perched_rate": self.perched_rate,
            "agreement": self.agreement,
            "twin_mean_disarm_s": self.mean_disarm_s("twin"),
            "mdp_mean_disarm_s": self.mean_disarm_s("mdp"),
            "disarm_ratio": self.disarm_ratio,
            "classes": self.counts(),
            "disagreeing_seeds": [p.seed for p in self.pairs if not p.agrees],
        }


def flip_agreement(
    sc: Scenario,
    seeds,
    *,
    controller: str = "baseline",
    swing: str = "figure8",
    jobs: int = 1,
    progress=None,
) -> Agreement:
    """Fly ``seeds`` as twin missions and their flips again in the MDP (module docstring).

    ``controller`` by name, as :func:`~tetherperch.flip.controllers.make_controller` takes it.
    """
    from tetherperch.flip.controllers import make_controller
    from tetherperch.flip.dynamics import FlipParams, make_state
    from tetherperch.flip.env import failure_names
    from tetherperch.flip.evaluate import run_episodes
    from tetherperch.twin.mission import mission_batch

    rows, _ = mission_batch(
        sc, seeds, controller=controller, swing=swing, jobs=jobs, progress=progress
    )
    flown = [r for r in rows if np.isfinite(r["start_y_m"])]  # the flip began
    early = [r for r in rows if not np.isfinite(r["start_y_m"])]
    no_flip = tuple(int(r["seed"]) for r in early)
    ends = tuple(str(r["outcome"]) for r in early)
    if not flown:
        return Agreement(controller, swing, (), no_flip, ends)
    params = FlipParams.from_scenario(sc)
    pos = np.array([[r["start_y_m"], r["start_z_m"]] for r in flown])
    vel = np.array([[r["start_vy_mps"], r["start_vz_mps"]] for r in flown])
    roll = np.array([r["start_roll_rad"] for r in flown])
    slack = np.nan_to_num(np.array([r["start_slack_m"] for r in flown]))
    start = make_state(params, pos, vel, roll, slack_m=np.maximum(slack, 0.0))
    keys = np.array([r["seed"] for r in flown])
    batch = run_episodes(sc, make_controller(controller, sc), keys, record=None, start=start)
    causes = failure_names(batch.failure)
    pairs = tuple(
        SeedPair(
            seed=int(r["seed"]),
            twin=twin_class(r["outcome"]),
            mdp=mdp_class(str(causes[i]), bool(np.isfinite(batch.disarm_time_s[i]))),
            twin_disarm_s=float(r["flip_disarm_s"]),
            mdp_disarm_s=float(batch.disarm_time_s[i]),
        )
        for i, r in enumerate(flown)
    )
    return Agreement(controller, swing, pairs, no_flip, ends)
