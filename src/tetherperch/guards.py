"""Checks that keep physically impossible results from being printed (issue 18).

Two kinds of result are never an output, only an error (:class:`~tetherperch.errors.UserError`,
one line, exit 2):

- a drone that cannot hover: full collective thrust at or below the weight it carries
  (§III-C's hover power, §III-B's flip from a hover, §V-C's approach all fly it);
- NaN or infinity in a result (degenerate dynamics: ``drone.mass_kg = 1e-9`` made the flip
  model divide by ~0). Fields where infinity is the answer ("the wraps never complete")
  are named by the caller.

Each command calls these on its Scenario and its result before it prints or writes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from tetherperch.config import Scenario, available_presets, load_scenario
from tetherperch.errors import DegenerateInputError, UserError

__all__ = [
    "carried_mass_kg",
    "numerics_checked_after",
    "require_finite",
    "require_hover",
    "scenario_changes",
]

#: How many changed Scenario fields an error message names at most.
_MAX_NAMED = 4


def carried_mass_kg(sc: Scenario) -> float:
    """What the drone lifts with the kit on: its mass plus rope plus sensor weight [kg]."""
    return sc.drone.mass_kg + sc.tether.kit_mass_kg


def require_hover(
    sc: Scenario, mass_kg: float | None = None, added: tuple[str, float] | None = None
) -> None:
    """Refuse a drone whose full thrust cannot hold ``mass_kg`` (default: drone plus kit).

    Hover needs T = m g (§III-C); a drone with rotor_count x max_thrust_per_rotor_n at or
    below m g never leaves the ground, so no flight time, plan or flip of it exists.

    Args:
        added: (name, f) where ``mass_kg`` is the drone's mass times 1 + f and f is what the
            user set as ``name`` (``--added-mass-fraction``): the refusal names it, and the
            largest f the thrust lifts, T / (m g) - 1.

    Raises:
        UserError: naming drone.max_thrust_per_rotor_n (or ``added``'s name), the full
            thrust and the weight.
    """
    m = carried_mass_kg(sc) if mass_kg is None else float(mass_kg)
    weight = m * sc.world.gravity_mps2
    thrust = sc.drone.max_thrust_n
    if math.isfinite(weight) and thrust > weight:
        return
    if added is not None:
        own_n = sc.drone.mass_kg * sc.world.gravity_mps2
        f_max = thrust / own_n - 1.0
        raise UserError(
            f"{added[0]} = {added[1]:g}: the drone's full thrust {thrust:.3g} N lifts its own "
            f"weight {own_n:.3g} N and at most {f_max:.3g} of its mass more; expected less "
            f"than {f_max:.3g} (or more drone.max_thrust_per_rotor_n)"
        )
    raise UserError(
        f"drone.max_thrust_per_rotor_n = {sc.drone.max_thrust_per_rotor_n:g}: full thrust "
        f"{thrust:.3g} N cannot lift the weight {weight:.3g} N ({m:.3g} kg flown); "
        f"expected more than {weight / sc.drone.rotor_count:.3g} N per rotor"
    )


@contextmanager
def numerics_checked_after(what: str, sc: Scenario) -> Iterator[None]:
    """Around a computation whose result :func:`require_finite` checks next: numpy's
    floating-point warnings off (the NaN is reported as one error line, not as
    RuntimeWarnings followed by a number), and Python's own float errors that degenerate
    inputs raise in the core (ZeroDivisionError, OverflowError: a 1e-308 m propeller has no
    disc area) and the core's own domain checks (DegenerateInputError: a 5e-324 m/s^2 gravity
    gives a 0 N holding force) turned into the same one line, naming the Scenario's changed
    values.

    Raises:
        UserError: the computation divided by zero or overflowed.
    """
    with np.errstate(all="ignore"):
        try:
            yield
        except (ZeroDivisionError, OverflowError, FloatingPointError, DegenerateInputError) as exc:
            raise UserError(
                f"{what}: {type(exc).__name__} ({exc}) with {scenario_changes(sc)}: "
                "degenerate inputs; expected values that give finite results"
            ) from None


def scenario_changes(sc: Scenario) -> str:
    """The Scenario's values that differ from its preset (or ``paper``), ``a.b=v`` joined."""
    base = load_scenario(sc.name if sc.name in available_presets() else "paper").to_dict()
    changed = [
        f"{s}.{k}={v!r}"
        for s, values in sc.to_dict().items()
        for k, v in values.items()
        if base.get(s, {}).get(k) != v
    ]
    if not changed:
        return f"the {sc.name} preset"
    more = f" (+{len(changed) - _MAX_NAMED} more)" if len(changed) > _MAX_NAMED else ""
    return ", ".join(changed[:_MAX_NAMED]) + more


def _leaves(value: Any, path: str) -> Iterator[tuple[str, float]]:
    """(path, float) for every number inside dataclasses, dicts, sequences and arrays."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from _leaves(getattr(value, f.name), f"{path}.{f.name}" if path else f.name)
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}" if path else str(k))
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            bad = ~np.isfinite(value)
            if bad.any():
                yield path, float(np.real(value[bad].flat[0]))
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]")
    elif isinstance(value, float | np.floating):
        yield path, float(value)


def require_finite(
    result: Any,
    what: str,
    sc: Scenario,
    allow_inf: Iterable[str] = (),
    allow_nan: Iterable[str] = (),
) -> None:
    """Refuse a result with NaN or infinity in it: degenerate inputs, not an answer.

    Args:
        result: a dataclass, dict, sequence, array or number (walked recursively).
        what: the command or result named in the message (``"flip"``).
        sc: the Scenario, whose changed values the message names.
        allow_inf: field names (last path component) where +-inf is a meaningful answer
            ("never": a wrap that does not complete).
        allow_nan: field names where NaN is one ("none": the mean disarm time of a batch
            in which no episode disarms). Everywhere else both are refused.

    Raises:
        UserError: one line naming the first non-finite field and the Scenario's inputs.
    """
    inf_ok, nan_ok = frozenset(allow_inf), frozenset(allow_nan)
    for path, x in _leaves(result, ""):
        if math.isfinite(x):
            continue
        leaf = path.rsplit(".", 1)[-1].split("[", 1)[0]
        if leaf in (inf_ok if math.isinf(x) else nan_ok):
            continue
        raise UserError(
            f"{what}: {path or 'result'} = {x} with {scenario_changes(sc)}: degenerate "
            "inputs; expected values that give finite results"
        )
