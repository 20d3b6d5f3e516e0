"""Flip controllers by name: the interface every controller meets, and the registry of names.

A controller maps observations (N, 5) to actions (N, 1) in [-1, 1] (``flip.env``'s
observation and action). The flip layer registers its baseline; the learning layer, which
sits above it, registers its trained policy when ``tetherperch.learn`` is imported (so the
flip layer never imports learning, ../shared/DESIGN.md). ``name:ARG`` passes ``ARG`` to the
factory (``policy:PATH`` loads a trained policy from a file).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from tetherperch.config import Scenario

__all__ = [
    "Controller",
    "ControllerFactory",
    "controller_names",
    "make_controller",
    "register_controller",
]


class Controller(Protocol):
    """A flip controller: observations (N, 5) -> actions (N, 1) in [-1, 1]."""

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


#: Makes a controller for a Scenario; its second argument is the text after ``name:`` (or None).
ControllerFactory = Callable[[Scenario, "str | None"], Controller]

_REGISTRY: dict[str, ControllerFactory] = {}


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Make ``name`` (and ``name:ARG``) a controller ``make_controller`` knows.

    Raises:
        ValueError: a name with ``:`` in it, or one already registered to another factory.
    """
    if ":" in name or not name:
        raise ValueError(f"controller name {name!r}: expected a non-empty name without ':'")
    if _REGISTRY.get(name, factory) is not factory:
        raise ValueError(f"controller {name!r}: already registered")
    _REGISTRY[name] = factory


def controller_names() -> tuple[str, ...]:
    """The registered names, in the order they were registered ("baseline" first)."""
    return tuple(_REGISTRY)


def make_controller(name: str, sc: Scenario) -> Controller:
    """The controller called ``name`` (or ``name:ARG``) for ``sc``.

    Raises:
        ValueError: an unknown name (the registered ones are listed).
    """
    head, sep, arg = name.partition(":")
    factory = _REGISTRY.get(head)
    if factory is None:
        raise ValueError(f"controller {name!r}: expected one of {', '.join(controller_names())}")
    return factory(sc, arg if sep else None)


def _baseline(sc: Scenario, arg: str | None) -> Controller:
    from tetherperch.flip.baseline import BaselineController

    if arg is not None:
        raise ValueError(f"controller 'baseline:{arg}': expected 'baseline' (it takes no file)")
    return BaselineController.from_scenario(sc)


register_controller("baseline", _baseline)
