"""The perching kit of one Scenario: its energy budget and its design summary (§III-A, §III-C).

This layer sits just above :mod:`tetherperch.config`: it reads a
:class:`~tetherperch.config.Scenario`, passes its numbers to the pure functions of
:mod:`tetherperch.physics` (Eq. 1-2, the capstan, the wrap dynamics, the §III-C energy
formulas) and returns frozen result dataclasses (:class:`~tetherperch.kit.energy.EnergyBudget`,
:class:`~tetherperch.kit.design.DesignSummary`), refusing a drone that cannot hover
(:mod:`tetherperch.guards`). `tetherperch energy` and `tetherperch design` print these results.
"""
