"""docs/tutorial.md runs as written: its ```python blocks in order in one namespace, each
printing exactly the ```text block that follows it (so the numbers it shows cannot drift)."""

from __future__ import annotations

import contextlib
import io
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"

# A fenced block at the start of a line: ```lang, the body, then ``` alone on its line.
_FENCE = re.compile(r"^```(\w*)[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


@dataclass(frozen=True)
class Block:
    """A ```python block and the ```text block right after it (None: no output shown)."""

    line: int  # line of the opening fence in the page
    code: str
    expected: str | None


def python_blocks(markdown: str) -> list[Block]:
    """The page's python blocks in order, each with the output block that follows it
    (only blank lines between the two)."""
    fences = list(_FENCE.finditer(markdown))
    blocks = []
    for i, m in enumerate(fences):
        if m.group(1) != "python":
            continue
        expected = None
        nxt = fences[i + 1] if i + 1 < len(fences) else None
        if nxt and nxt.group(1) == "text" and not markdown[m.end() : nxt.start()].strip():
            expected = nxt.group(2)
        blocks.append(Block(markdown.count("\n", 0, m.start()) + 1, m.group(2), expected))
    return blocks


def run_blocks(blocks: list[Block], page: str = "tutorial") -> dict:
    """Run the blocks in one namespace; an error or a printed output that differs from the
    page's fails naming the block's line."""
    namespace: dict = {"__name__": "__tutorial__"}
    for b in blocks:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(b.code, f"{page}:{b.line}", "exec"), namespace)
        if b.expected is not None and out.getvalue() != b.expected:
            raise AssertionError(
                f"{page}:{b.line}: printed\n{out.getvalue()}expected (the page's text block)\n"
                f"{b.expected}"
            )
    return namespace


def test_tutorial_runs_and_prints_what_it_shows():
    blocks = python_blocks(TUTORIAL.read_text(encoding="utf-8"))
    assert len(blocks) >= 6
    # every block shows its output, so every number on the page is checked here
    assert all(b.expected is not None for b in blocks), [b.line for b in blocks if not b.expected]
    ns = run_blocks(blocks)
    # the page's four steps left their results: a Scenario, a design, a budget, a flip
    from tetherperch import Scenario
    from tetherperch.flip.evaluate import FlipEvaluation
    from tetherperch.kit.design import DesignSummary
    from tetherperch.kit.energy import EnergyBudget

    assert isinstance(ns["sc"], Scenario) and ns["sc"].tether.length_m == 2.0
    assert isinstance(ns["kit"], DesignSummary) and ns["kit"].length_ok
    assert isinstance(ns["budget"], EnergyBudget)
    assert isinstance(ns["ev"], FlipEvaluation) and ns["ev"].episodes == 20


def test_tutorial_shows_the_core_calls():
    text = TUTORIAL.read_text(encoding="utf-8")
    code = "\n".join(b.code for b in python_blocks(text))
    for call in (
        "load_scenario(",
        "with_values(",
        "min_tether_length(",
        "design_summary(",
        "energy_budget(",
        "evaluate_controller(",
    ):
        assert call in code, call


PAGE = """intro
```python
x = 2
print(x * 3)
```

```text
6
```
```python
print("no output block")
```
```sh
not run
```
"""


def test_the_checker_reads_blocks_and_their_outputs():
    blocks = python_blocks(PAGE)
    assert [(b.line, b.expected) for b in blocks] == [(2, "6\n"), (10, None)]
    assert run_blocks(blocks)["x"] == 2


def test_the_checker_fails_on_a_changed_output():
    blocks = python_blocks(PAGE.replace("6\n```", "7\n```"))
    with pytest.raises(AssertionError, match=r"tutorial:2: printed\n6\n"):
        run_blocks(blocks)


def test_the_checker_fails_on_an_error_in_a_block():
    blocks = python_blocks(PAGE.replace("print(x * 3)", "print(y)"))
    with pytest.raises(NameError):
        run_blocks(blocks)


def test_a_block_sees_the_names_of_the_blocks_before_it():
    page = "```python\na = 1\n```\n\n```python\nprint(a + 1)\n```\n\n```text\n2\n```\n"
    assert run_blocks(python_blocks(page))["a"] == 1
