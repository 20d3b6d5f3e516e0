"""The one progress bar of the long commands (tetherperch.progress): on stderr, never
stdout (which holds a command's table or JSON), done of total, and gone when transient."""

from __future__ import annotations

from tetherperch.progress import rich_bar


def test_the_bar_is_on_stderr_with_done_of_total(capsys) -> None:
    with rich_bar() as bar:
        task = bar.add_task("strike screens", total=5)
        bar.update(task, completed=3)
    out, err = capsys.readouterr()
    assert out == ""
    assert "strike screens" in err and "3/5" in err


def test_a_transient_bar_leaves_nothing(capsys) -> None:
    with rich_bar(transient=True) as bar:
        bar.update(bar.add_task("twin missions", total=2), completed=2)
    out, err = capsys.readouterr()
    assert out == "" and err.strip() == ""
