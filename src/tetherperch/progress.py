"""The one progress bar of every long command: a rich bar on stderr (label, bar, done of
total, elapsed time), so stdout stays the command's table or JSON."""

from __future__ import annotations

from typing import Any

__all__ = ["rich_bar"]


def rich_bar(transient: bool = False) -> Any:
    """A new, unstarted ``rich.progress.Progress`` on stderr; add a task per bar.

    ``transient``: gone when it stops (a check that fails after the work is then the only
    line left)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    return Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=transient,
    )
