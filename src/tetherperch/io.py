"""Files written whole or not at all: a temporary name beside the target, fsync, os.replace.

Also the small helpers every writer of results shares: figure file names, JSON-safe values,
the seed bound.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tetherperch.errors import UserError

__all__ = [
    "FIGURE_FORMATS",
    "LOCK_NAME",
    "MAX_SEED",
    "atomic_path",
    "check_seed",
    "figure_file",
    "fsync_dir",
    "json_safe",
    "make_folder",
    "not_a_file_reason",
    "out_lock",
    "read_small_text",
    "removed_if_failed",
    "save_figure",
    "write_bytes_atomic",
    "write_text_atomic",
]


def fsync_dir(folder: Path | str) -> None:
    """Make a rename in ``folder`` durable (the directory entry itself is synced)."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """A temporary name beside ``path`` to write by name (savefig, np.savez, an exporter);
    on a clean exit it is fsynced and renamed onto ``path``, on an error removed.

    A kill at any moment leaves the old file or the new one whole, never a part.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        fsync_dir(path.parent)
    finally:
        tmp.unlink(missing_ok=True)


#: The file formats of figures (every command's ``--format``); the first is the default.
FIGURE_FORMATS: tuple[str, ...] = ("png", "pdf", "svg")
# No creation date in the file and fixed SVG ids: the same figure, the same bytes.
_NO_DATE = {"png": None, "pdf": {"CreationDate": None}, "svg": {"Date": None}}


def figure_file(name: str, fmt: str = "png") -> str:
    """A figure's file name (``NAME.png``, as the command names it) with the suffix of
    ``--format`` (png, pdf or svg: :data:`FIGURE_FORMATS`)."""
    return str(Path(name).with_suffix(f".{fmt}"))


def json_safe(value: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", 1) == 0:
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


#: Seeds: numpy's int64. A command seeds episode, run or env i with ``seed + i`` and every
#: count is bounded far below 2**62, so ``seed + i`` stays within int64.
MAX_SEED = 2**62


def check_seed(seed: int, option: str = "--seed") -> None:
    """UserError unless ``0 <= seed <= MAX_SEED``."""
    if not 0 <= seed <= MAX_SEED:
        raise UserError(f"{option} = {seed}: expected an integer in [0, 2**62]")


def save_figure(fig, path: Path | str, dpi: int = 120, fmt: str | None = None) -> Path:
    """Save a matplotlib figure atomically (:func:`atomic_path`).

    Args:
        fig: a :class:`matplotlib.figure.Figure`.
        path: the file; its suffix gives the format when ``fmt`` is None.
        dpi: raster resolution (PNG; the raster parts of a PDF or SVG).
        fmt: one of :data:`FIGURE_FORMATS`.

    Raises:
        ValueError: a format outside :data:`FIGURE_FORMATS` (a caller's bug: the CLI's
            ``--format`` takes only those).
    """
    path = Path(path)
    fmt = fmt or path.suffix.lstrip(".").lower() or FIGURE_FORMATS[0]
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"figure format {fmt!r} of {path}: expected one of {FIGURE_FORMATS}")
    from matplotlib import rc_context

    with atomic_path(path) as tmp, rc_context({"svg.hashsalt": "tetherperch"}):
        fig.savefig(tmp, dpi=dpi, format=fmt, metadata=_NO_DATE[fmt])
    return path


def not_a_file_reason(path: Path | str) -> str:
    """Why ``path`` is not a regular file, in the words of an error: "no such file", "a
    folder" or "not a regular file" (a device, a FIFO, a socket)."""
    path = Path(path)
    if not path.exists():
        return "no such file"
    return "a folder" if path.is_dir() else "not a regular file"


def read_small_text(
    path: Path | str, option: str, max_bytes: int, expected: str, error: type = ValueError
) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``, or ``error`` in one line;
    a leading byte-order mark (what some Windows editors write) is not part of the text.

    Every small file a user hands in (a TOML, a plan, a state) goes through here: a device,
    a FIFO or a folder is refused before it is opened (reading one could block or never
    end), and at most ``max_bytes + 1`` bytes are read, so ``/dev/zero`` or a 20 GB sparse
    file costs nothing.
    """
    path = Path(path)
    shown = f"{option} {str(path)!r}"
    try:
        if not path.is_file():
            raise error(f"{shown}: cannot read ({not_a_file_reason(path)}); expected {expected}")
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(
            f"{shown}: cannot read ({exc.__class__.__name__}); expected {expected}"
        ) from None
    if len(data) > max_bytes:
        raise error(f"{shown}: cannot read (larger than {max_bytes} bytes); expected {expected}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        # Windows PowerShell's `>` writes UTF-16 with its byte-order mark
        utf16 = data.startswith((b"\xff\xfe", b"\xfe\xff"))
        what = "UTF-16 text: save it as UTF-8" if utf16 else "not UTF-8 text"
        raise error(f"{shown}: cannot read ({what}); expected {expected}") from None


def write_bytes_atomic(path: Path | str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)


def write_text_atomic(path: Path | str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: a kill leaves the old file or the new."""
    write_bytes_atomic(path, text.encode("utf-8"))


#: The advisory lock file of an output folder (:func:`out_lock`); it stays in the folder.
LOCK_NAME = ".tetherperch.lock"


def _missing_parents(folder: Path) -> list[Path]:
    """``folder`` and its ancestors that do not exist yet, deepest first."""
    missing = []
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing


def make_folder(folder: Path | str, option: str = "--out") -> Path:
    """Create an output folder (and its parents) and check that it takes a file.

    Raises:
        UserError: one line naming ``option`` and the folder: it is a file, it cannot be
            created, or it exists but takes no file (``/proc/self``, a read-only mount).
    """
    folder = Path(folder)
    shown = f"{option} {str(folder)!r}"
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{shown}: is a file; expected a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        what = "cannot create" if not folder.is_dir() else "cannot write there"
        raise UserError(f"{shown}: {what} ({exc.strerror}); expected a writable folder") from None
    return folder


def check_out_file(path: Path | str, suffix: str, option: str = "--out") -> Path:
    """The path of an output file, checked before any work is done.

    Raises:
        UserError: one line naming ``option`` and the path: not ending in ``suffix``, a
            folder, its folder missing, or a folder that takes no file.
    """
    p = Path(path)
    shown = f"{option} {str(path)!r}"
    if p.is_dir():
        raise UserError(f"{shown}: is a folder; expected a file name ending in {suffix}")
    if p.suffix != suffix:
        raise UserError(f"{shown}: expected a file name ending in {suffix}")
    if not p.parent.is_dir():
        raise UserError(f"{shown}: its folder does not exist; expected an existing folder")
    if not os.access(p.parent, os.W_OK | os.X_OK):
        raise UserError(f"{shown}: cannot write in its folder; expected a writable folder")
    return p


def _lock_fd(folder: Path, shown: str) -> int:
    """An open, exclusively flocked ``folder/LOCK_NAME`` (UserError when taken)."""
    import fcntl

    path = folder / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise UserError(
            f"{shown}: cannot write there ({exc.strerror}); expected a writable folder"
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        if os.fstat(fd).st_ino != os.stat(path).st_ino:  # unlinked by a run that just ended
            raise BlockingIOError
    except OSError:
        os.close(fd)
        raise UserError(
            f"{shown}: another tetherperch process is writing there (it holds {LOCK_NAME}); "
            "expected a folder no other run is using (wait for it, or choose another)"
        ) from None
    return fd


@contextmanager
def out_lock(folder: Path | str, option: str = "--out") -> Iterator[Path]:
    """Hold the advisory lock of an output folder: one tetherperch process per folder.

    Creates ``folder`` (and its parents) when missing and takes a non-blocking
    ``flock(LOCK_EX)`` on ``folder/LOCK_NAME``; the kernel drops it when the process ends,
    kill -9 included. If the body fails and the folder was created here and holds nothing
    but the lock file, the folder is removed again: a refused run leaves nothing behind.

    Raises:
        UserError: one line naming ``option`` and the folder: it is a file, it cannot be
            created or written, or another process holds its lock.
    """
    folder = Path(folder)
    with removed_if_failed(folder):
        make_folder(folder, option)  # a file, or a folder that takes none: refused here
        fd = _lock_fd(folder, f"{option} {str(folder)!r}")
        try:
            yield folder
        finally:
            os.close(fd)  # releases the lock (after removed_if_failed unlinked the file)


@contextmanager
def removed_if_failed(folder: Path | str | None) -> Iterator[None]:
    """Run the body; if it fails, remove ``folder`` and the parents it made when they were
    made inside the body and hold nothing but a lock file: a refused run leaves nothing.

    Best effort: a folder another process wrote into meanwhile stays.
    """
    created = _missing_parents(Path(folder)) if folder is not None else []
    try:
        yield
    except BaseException:
        _remove_created(created)
        raise


def _remove_created(created: list[Path]) -> None:
    """Remove the folders in ``created`` (deepest first) that are empty but for the lock."""
    try:
        for d in created:
            if d.is_dir() and {p.name for p in d.iterdir()} <= {LOCK_NAME}:
                (d / LOCK_NAME).unlink(missing_ok=True)
            d.rmdir()
    except OSError:
        pass
