"""Progress bars of a training run's own work beside SB3's: the polish's generations and the
strike screens that wait for a phase's end (on stderr, as SB3's bar)."""

from __future__ import annotations

from typing import Any

from tetherperch.progress import rich_bar

__all__ = ["Bar", "fly_screens"]


class Bar:
    """A started rich progress bar: ``label``, done of ``total``, elapsed time."""

    def __init__(self, label: str, total: int) -> None:
        self.progress = rich_bar()
        self.task = self.progress.add_task(label, total=total)
        self.progress.start()

    def update(self, n: int) -> None:
        self.progress.advance(self.task, n)

    def close(self) -> None:
        self.progress.stop()


def fly_screens(evaluator: Any, progress: bool) -> None:
    """``evaluator.fly_pending_screens()`` (``learn.callbacks.EvalCallback``), with a bar of
    the screens flown when ``progress`` and some wait (each is 10 000 flips: seconds)."""
    waiting = len(evaluator.pending)
    bar = Bar("strike screens", waiting) if progress and waiting else None
    try:
        evaluator.fly_pending_screens(None if bar is None else lambda: bar.update(1))
    finally:
        if bar is not None:
            bar.close()
