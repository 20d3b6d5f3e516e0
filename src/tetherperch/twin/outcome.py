"""How a run in the twin ends: one :class:`Outcome` for missions, perch runs, reports, sweeps.

A mission (twin/mission.py) can end in any of them; the perch phases alone (twin/perch.py,
from the wrapped start) in :data:`PERCH_OUTCOMES`. The values are the strings the CSV, the
JSON and the sweep's ``outcome_<name>`` columns carry.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from enum import StrEnum

import numpy as np

__all__ = ["MISSION_OUTCOMES", "PERCH_OUTCOMES", "Outcome", "mean_of_reached"]


class Outcome(StrEnum):
    """The end of a run in the twin (docs/twin.md)."""

    PERCHED = "perched"  # disarmed and the wrap held through the hang
    NO_WRAP = "no_wrap"  # fewer turns wound than the capstan needs to hold the drone
    SELF_STRIKE = "self_strike"  # as no_wrap, after the tether struck itself (§V-C)
    SLIP = "slip"  # the wound rope slid round the branch
    BRANCH_STRIKE = "branch_strike"  # the hub or a rotor disc touched the branch while armed
    PROPELLER_STRIKE = "propeller_strike"  # a rotor disc touched the rope while armed
    NO_DISARM = "no_disarm"  # the disarm test was not met before flip.t_max_s
    UNSTABLE = "unstable"  # MuJoCo's bad-acceleration warning: numerical, never a perch


#: Every outcome, in the order the tables list them.
MISSION_OUTCOMES: tuple[str, ...] = tuple(o.value for o in Outcome)

#: The outcomes of the flip and the hang alone.
PERCH_OUTCOMES: tuple[str, ...] = tuple(
    o.value
    for o in (
        Outcome.PERCHED,
        Outcome.PROPELLER_STRIKE,
        Outcome.BRANCH_STRIKE,
        Outcome.SLIP,
        Outcome.NO_DISARM,
        Outcome.UNSTABLE,
    )
)


def mean_of_reached(values: Iterable[float]) -> float:
    """The mean over the runs that reached a quantity (nan marks a run that did not: no full
    turn for a wrap time, no disarm for a disarm time); nan when none did."""
    reached = [float(v) for v in values if math.isfinite(v)]
    return float(np.mean(reached)) if reached else math.nan
