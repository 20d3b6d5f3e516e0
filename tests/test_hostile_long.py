"""The property test of issue 18 on the commands that fly for minutes once their Scenario is
accepted: simulate (a whole twin mission, about 45 s), reproduce and demo (every figure,
about 10 s). Not in ``make test`` (marker ``long``: its budget is 5 minutes); run with
``make test-long`` (about 3 minutes on two cores). tests/test_hostile_inputs.py runs design, energy,
flip, plan and train to the end on drawn Scenarios, and these four commands on every
Scenario the checks refuse."""

from __future__ import annotations

import pytest
from hypothesis import Phase, assume, example, given, settings
from hypothesis import strategies as st

from conftest import SHORT_MISSION
from helpers_hostile import EXTREMES, FIELDS, SETTINGS, cheap, check_run, in_range

pytestmark = pytest.mark.long

#: No shrinking: a failing whole mission or report is printed as drawn (shrinking one took
#: Hypothesis past five minutes).
_NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)

_WHOLE = {
    "simulate": ["simulate", "--no-progress"],
    "reproduce": ["reproduce", "--episodes", "2", "--missions", "0"],
    "demo": ["demo", "--episodes", "2", "--missions", "0"],
}


@st.composite
def _mostly_plausible(draw) -> list[str]:
    """One or two fields; 7 in 10 values inside the field's bounds (where the physics, not
    the validation, decides: these commands are run here for what they do when accepted),
    the rest extreme."""
    items = []
    for _ in range(draw(st.integers(1, 2))):
        section, f = draw(st.sampled_from(FIELDS))
        inside = draw(st.integers(0, 9)) < 7
        value = draw(in_range(f) if inside else st.sampled_from(EXTREMES))
        items.append(f"{section}.{f.name}={value}")
    return items


@pytest.mark.parametrize("command", sorted(_WHOLE))
def test_costly_commands_on_hostile_scenarios(command) -> None:
    codes: list[int] = []

    @settings(max_examples=15, phases=_NO_SHRINK, **SETTINGS)
    @given(_mostly_plausible())
    @example(["energy.perched_power_w=9466.886776727035"])  # a perch that never pays: "none"
    def check(sets) -> None:
        assume(cheap(sets))
        # the short mission's holds first, so that a drawn value of the same field wins
        short = list(SHORT_MISSION) if command == "simulate" else []
        codes.append(check_run(_WHOLE[command], [*short, *sets]))

    check()
    assert 0 in codes, codes  # some drawn Scenarios were flown to the end, not only refused
