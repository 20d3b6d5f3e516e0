"""Flip controllers by name (flip.controllers): the registry the flip layer keeps, learn's
policy registered into it from above (the flip layer imports no learning: make test's
lint-imports checks the layers)."""

from __future__ import annotations

import numpy as np
import pytest

from tetherperch.config import Scenario
from tetherperch.flip import controllers
from tetherperch.flip.baseline import BaselineController


def test_the_baseline_and_the_policy_are_known_by_name(paper: Scenario) -> None:
    assert controllers.controller_names()[:2] == ("baseline", "policy")
    assert isinstance(controllers.make_controller("baseline", paper), BaselineController)
    from tetherperch.learn.policy import PolicyController, shipped_policy_path

    policy = controllers.make_controller("policy", paper)
    assert isinstance(policy, PolicyController)
    assert policy.path == str(shipped_policy_path())
    named = controllers.make_controller(f"policy:{shipped_policy_path()}", paper)
    obs = np.zeros((3, 5), dtype=np.float32)
    assert np.array_equal(named(obs), policy(obs))


@pytest.mark.parametrize("name", ["pid", "", "baseline:file.toml", ":x"])
def test_an_unknown_controller_names_the_known_ones(paper: Scenario, name: str) -> None:
    with pytest.raises(ValueError, match="baseline") as err:
        controllers.make_controller(name, paper)
    assert "\n" not in str(err.value)


def test_registering_twice_or_a_name_with_a_colon_is_refused(monkeypatch) -> None:
    monkeypatch.setattr(controllers, "_REGISTRY", dict(controllers._REGISTRY))
    base = controllers._REGISTRY["baseline"]
    controllers.register_controller("baseline", base)  # the same factory again: no change
    with pytest.raises(ValueError, match="already registered"):
        controllers.register_controller("baseline", lambda sc, arg: None)
    with pytest.raises(ValueError, match="without ':'"):
        controllers.register_controller("a:b", base)
    controllers.register_controller("mine", lambda sc, arg: ("mine", arg))
    assert controllers.make_controller("mine:3", None) == ("mine", "3")
    assert controllers.controller_names()[-1] == "mine"
