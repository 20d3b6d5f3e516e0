"""Errors a user can cause outside the Scenario (bad file, bad option value)."""

from __future__ import annotations


class UserError(ValueError):
    """A user-caused error; its message is one line for stderr (field, value, expected)."""


class DegenerateInputError(ValueError):
    """A core function's input outside its domain (``hold_n = 0: expected > 0``).

    From a Scenario that passed its bounds it means degenerate derived numbers (a 5e-324
    m/s^2 gravity times a 0.15 kg weight underflows to 0 N): the commands turn it into one
    line naming the Scenario's changed values (``guards.numerics_checked_after``).
    """
