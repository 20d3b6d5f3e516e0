"""Every command output the docs show is what the command prints (so the numbers cannot drift).

The convention of docs/*.md (docs/results.md says it to readers):

- A ```console block holds commands and their output: a line ``$ tetherperch ARGS`` is a
  command, the lines after it up to the next ``$`` line are what it prints (stdout, then
  stderr), as a terminal 100 columns wide shows it.
- A line ``...`` (alone on its line, any indent) stands for any number of lines the page
  leaves out; ``<varies>`` inside a line for any text on that line (a wall time).
  Trailing spaces are ignored and the run's working folder, where printed, reads ``.``.
- The exit code is 2 where the output ends in ``tetherperch CMD: error: ...`` (and the
  command must then write nothing), 0 otherwise.
- Each block runs in a fresh folder that stands for the repository root: ``examples/`` and
  ``../shared`` are the checkout's. A block with ``title="NAME"`` in its fence earlier on the
  page is a file the commands read: it is written to NAME there first.
- ``<!-- not run: REASON -->`` right before a block (blank lines between allowed) leaves it
  out: commands that train, fly the twin for long or sweep. There are few of those.
- A ``$ tetherperch`` line in any other fenced block fails: outputs live in console blocks.

Commands run in this interpreter through ``tetherperch.cli.main``.
"""

from __future__ import annotations

import difflib
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SHARED = ROOT.parent / "shared"

#: The most console blocks all pages together may leave out with a not-run marker.
MAX_NOT_RUN = 4
#: The terminal width the pages' tables are shown at (rich reads COLUMNS).
COLUMNS = "100"

# A fenced block at the start of a line: ```INFO, the body, then ``` alone on its line.
_FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
_NOT_RUN = re.compile(r"<!--\s*not run:(.*?)-->\s*\Z", re.DOTALL)
_TITLE = re.compile(r'title="([^"]+)"')
_ERROR_LINE = re.compile(r"^tetherperch [\w-]+: error: ")
VARIES = "<varies>"


@dataclass(frozen=True)
class Command:
    """One ``$ tetherperch ...`` line of a console block and the output shown under it."""

    line: int  # line of the command in the page
    args: tuple[str, ...]  # after "tetherperch"
    expected: str  # the lines shown, each ending in a newline

    @property
    def expected_code(self) -> int:
        lines = self.expected.splitlines()
        return 2 if lines and _ERROR_LINE.match(lines[-1]) else 0


@dataclass(frozen=True)
class ConsoleBlock:
    """A ```console block of a page: its commands, the files before it, its marker."""

    page: str
    line: int  # line of the opening fence
    commands: tuple[Command, ...]
    files: tuple[tuple[str, str], ...]  # (name, text) of the titled blocks before it
    not_run: str | None  # the marker's reason, None: run

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def _line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def parse_commands(body: str, first_line: int, where: str) -> tuple[Command, ...]:
    """The commands of a console block's body (its first line is the page's ``first_line``)."""
    lines = body.splitlines(keepends=True)
    if not lines or not lines[0].startswith("$ "):
        raise ValueError(f"{where}: a console block starts with a '$ tetherperch' line")
    commands, start = [], 0
    for i in range(1, len(lines) + 1):
        if i < len(lines) and not lines[i].startswith("$ "):
            continue
        words = shlex.split(lines[start][2:])
        if not words or words[0] != "tetherperch":
            raise ValueError(f"{where}:{first_line + start}: only tetherperch commands run")
        commands.append(
            Command(first_line + start, tuple(words[1:]), "".join(lines[start + 1 : i]))
        )
        start = i
    return tuple(commands)


def console_blocks(markdown: str, page: str) -> list[ConsoleBlock]:
    """The page's console blocks in order, with the titled files above each."""
    blocks: list[ConsoleBlock] = []
    files: list[tuple[str, str]] = []
    prev_end = 0
    for m in _FENCE.finditer(markdown):
        info, body = m.group(1).strip(), m.group(2)
        line = _line_of(markdown, m.start())
        title = _TITLE.search(info)
        if title:
            files.append((title.group(1), body))
        if info.split(" ", 1)[0] == "console":
            marker = _NOT_RUN.search(markdown[prev_end : m.start()])
            reason = marker.group(1).strip() if marker else None
            cmds = parse_commands(body, line + 1, page)
            blocks.append(ConsoleBlock(page, line, cmds, tuple(files), reason))
        prev_end = m.end()
    return blocks


def stray_outputs(markdown: str, page: str) -> list[str]:
    """``page:line`` of each ``$ tetherperch`` line in a fenced block that is not console."""
    found = []
    for m in _FENCE.finditer(markdown):
        if m.group(1).strip().split(" ", 1)[0] == "console":
            continue
        for k, text in enumerate(m.group(2).splitlines()):
            if text.startswith("$ tetherperch"):
                found.append(f"{page}:{_line_of(markdown, m.start()) + 1 + k}")
    return found


def matches(expected: str, actual: str) -> bool:
    """Whether ``actual`` is ``expected`` with its ``...`` lines and ``<varies>`` filled in
    (trailing spaces ignored on both)."""
    parts = []
    for line in expected.splitlines():
        if line.strip() == "...":
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            pieces = line.rstrip().split(VARIES)
            parts.append(r"[^\n]*?".join(re.escape(p) for p in pieces) + r"\n")
    text = "".join(line.rstrip() + "\n" for line in actual.splitlines())
    return re.fullmatch("".join(parts), text) is not None


@dataclass(frozen=True)
class Ran:
    code: int
    output: str  # stdout then stderr


def run_main(args: tuple[str, ...], cwd: Path) -> Ran:
    """``tetherperch.cli.main(args)`` in ``cwd`` with a ``COLUMNS``-wide terminal, output
    captured (conftest's in-process runner); an exception that escapes ``main`` is exit
    code 1 with its traceback in the output."""
    from conftest import run_cli_in_process

    run = run_cli_in_process(*args, cwd=cwd, columns=int(COLUMNS))
    text = (run.stdout + run.stderr).replace(str(cwd.resolve()), ".")
    return Ran(run.code, text.replace(str(cwd), "."))


def _listing(folder: Path) -> set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*") if not p.is_symlink()}


def check_block(block: ConsoleBlock, tmp: Path) -> None:
    """Run the block's commands in a fresh stand-in for the repository root; a printed output
    or an exit code that differs from the page's fails naming the command's line."""
    work = tmp / "main"
    work.mkdir()
    (work / "examples").symlink_to(ROOT / "examples")
    if SHARED.is_dir():
        (tmp / "shared").symlink_to(SHARED)
    for name, text in block.files:
        (work / name).write_text(text, encoding="utf-8")
    for cmd in block.commands:
        before = _listing(work)
        ran = run_main(cmd.args, work)
        where = f"{block.page}:{cmd.line}: $ tetherperch {shlex.join(cmd.args)}"
        if not matches(cmd.expected, ran.output):
            diff = "".join(
                difflib.unified_diff(
                    cmd.expected.splitlines(keepends=True),
                    ran.output.splitlines(keepends=True),
                    "the page",
                    "printed",
                )
            )
            raise AssertionError(f"{where}\nprinted\n{ran.output}differs from the page:\n{diff}")
        assert ran.code == cmd.expected_code, f"{where}: exit code {ran.code}"
        if cmd.expected_code:
            assert _listing(work) == before, f"{where}: an error wrote files"


def all_blocks() -> list[ConsoleBlock]:
    blocks = []
    for page in sorted(DOCS.glob("*.md")):
        blocks += console_blocks(page.read_text(encoding="utf-8"), page.name)
    return blocks


BLOCKS = all_blocks()


@pytest.mark.parametrize("block", BLOCKS, ids=[b.id for b in BLOCKS])
def test_the_docs_show_what_each_command_prints(block, tmp_path, monkeypatch):
    if block.not_run is not None:
        pytest.skip(f"not run: {block.not_run}")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    check_block(block, tmp_path)


def test_outputs_are_shown_only_in_console_blocks():
    stray = []
    for page in sorted(DOCS.glob("*.md")):
        stray += stray_outputs(page.read_text(encoding="utf-8"), page.name)
    assert not stray, f"'$ tetherperch' outside a ```console block: {stray}"


def test_few_blocks_are_left_out_and_each_says_why():
    left_out = [b for b in BLOCKS if b.not_run is not None]
    assert len(left_out) <= MAX_NOT_RUN, [b.id for b in left_out]
    assert all(b.not_run for b in left_out), [b.id for b in left_out if not b.not_run]
    run = [b for b in BLOCKS if b.not_run is None]
    assert sum(len(b.commands) for b in run) >= 15
    pages = {b.page for b in run}
    for page in ("results.md", "sweep.md", "flip.md", "config.md", "learning.md", "geometry.md"):
        assert page in pages, page


# ------------------------------------------------------------------------ the checker itself

PAGE = """intro
```toml title="mine.toml"
[tether]
length_m = 2.0
```

```console
$ tetherperch config show --config mine.toml --json
{
  "name": "paper",
  ...
  "tether": {
    "length_m": 2.0,
    ...
}
$ tetherperch energy --set drone.mass_kg=-1
tetherperch energy: error: drone.mass_kg = -1.0: expected >= 0.02 kg
```

<!-- not run: about an hour -->

```console
$ tetherperch train
```
"""


def test_the_checker_reads_commands_files_and_markers():
    blocks = console_blocks(PAGE, "page.md")
    assert [(b.line, b.not_run) for b in blocks] == [(7, None), (22, "about an hour")]
    first = blocks[0]
    assert first.files == (("mine.toml", "[tether]\nlength_m = 2.0\n"),)
    assert [(c.line, c.args[0], c.expected_code) for c in first.commands] == [
        (8, "config", 0),
        (16, "energy", 2),
    ]
    assert blocks[1].commands[0].expected == ""


def test_the_checker_passes_a_true_page(tmp_path):
    check_block(console_blocks(PAGE, "page.md")[0], tmp_path)


def test_the_checker_fails_on_one_changed_digit(tmp_path):
    block = console_blocks(PAGE.replace('"length_m": 2.0', '"length_m": 2.5'), "page.md")[0]
    with pytest.raises(AssertionError, match=r'page.md:8: .*\n(.*\n)*-    "length_m": 2.5,'):
        check_block(block, tmp_path)


def test_the_checker_fails_on_a_wrong_exit_code(tmp_path):
    # "..." takes any text, so only the exit code tells this failure from a success
    page = "```console\n$ tetherperch design --set tether.length_m=1.0\n...\n```\n"
    with pytest.raises(AssertionError, match=r"p.md:2: .*: exit code 2"):
        check_block(console_blocks(page, "p.md")[0], tmp_path)
    assert Command(1, (), "ok\ntetherperch flip: error: x\n").expected_code == 2
    assert Command(1, (), "tetherperch flip: error: x\nmore\n").expected_code == 0


def test_ellipsis_and_varies():
    assert matches("a\n...\nd\n", "a\nb\nc\nd\n")
    assert matches("a\n  ...\nd\n", "a\nd\n")
    assert not matches("a\n...\nd\n", "a\nb\nc\n")
    assert matches("wall time   <varies> on local\n", "wall time   12.3 s on local  \n")
    assert not matches("wall 1.0 s\n", "wall 1.5 s\n")
    assert not matches("a\n", "a\nb\n")


def test_only_tetherperch_commands_and_no_stray_outputs():
    with pytest.raises(ValueError, match="only tetherperch commands"):
        console_blocks("```console\n$ rm -rf x\n```\n", "p.md")
    with pytest.raises(ValueError, match="starts with"):
        console_blocks("```console\nhello\n```\n", "p.md")
    assert stray_outputs("```\n$ tetherperch design\nx\n```\n", "p.md") == ["p.md:2"]
