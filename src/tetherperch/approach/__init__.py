"""The approach and swing that wrap the tether: time-stamped set-points (paper §III-A, §V-C).

numpy, and the wind-up search's swings compiled by numba (``windup_swing``); see
:func:`tetherperch.approach.trajectory.plan_approach` and docs/control_approach.md.
"""

from __future__ import annotations

from tetherperch.approach.trajectory import SWINGS, ApproachPlan, Quintic, plan_approach

__all__ = ["SWINGS", "ApproachPlan", "Quintic", "plan_approach"]
