"""numba's compiled kernels and their on-disk cache (tetherperch.jit; docs/security.md)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from tetherperch import jit


def test_the_compiled_code_is_cached_only_in_a_folder_no_one_else_can_write(
    tmp_path, monkeypatch
) -> None:
    """numba's cache is a pickle: read only from a folder this user owns and alone may
    write, and never when TETHERPERCH_JIT_CACHE=0."""
    mine = tmp_path / "made" / "here"
    assert jit.is_private_folder(mine) and mine.stat().st_mode & 0o777 == 0o700
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    assert not jit.is_private_folder(shared)
    shared.chmod(0o755)
    assert jit.is_private_folder(shared)
    monkeypatch.setenv("TETHERPERCH_JIT_CACHE", "0")
    assert not jit.cache_enabled()
    monkeypatch.setenv("TETHERPERCH_JIT_CACHE", "1")
    assert jit.cache_enabled() == (os.environ.get("NUMBA_DISABLE_JIT", "0") == "0")


def test_the_cache_folder_is_named_by_every_source_compiled_in(tmp_path, monkeypatch) -> None:
    """An edit of any source of a kernel (not only of the file numba checks) gives it a new
    folder; the order the sources are named in does not."""
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    first = jit.cache_dir([str(a), str(b)])
    assert first.parent == tmp_path / "cache" / "tetherperch"
    assert first.name.startswith("numba-") and jit.cache_dir([str(b), str(a)]) == first
    b.write_text("y = 3\n")
    assert jit.cache_dir([str(a), str(b)]) != first
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    assert jit.cache_dir([str(a)]).parent == tmp_path / "numba"
    assert jit.cache_dir([str(a)]).name.startswith("tetherperch-")


def _double_all(x, out):
    for i in prange(x.size):  # noqa: F821 (the builder's global: range or numba.prange)
        out[i] = 2.0 * x[i]


def test_an_entry_is_compiled_from_a_clone_with_its_own_prange(tmp_path, monkeypatch) -> None:
    """(A parallel build is replayed against the golden bits in test_flip_kernel, n = 4096.)"""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    k = jit.njit_entries([__file__], {"double": (_double_all, False)})
    out = np.zeros(5)
    k.double(np.arange(5.0), out)
    assert out.tolist() == [0.0, 2.0, 4.0, 6.0, 8.0]
    assert "prange" not in _double_all.__globals__  # the source's own globals are untouched
    assert any(p.suffix == ".nbi" for p in tmp_path.rglob("*"))  # cached where it was told


def test_importing_the_kernels_imports_no_numba() -> None:
    code = (
        "import sys; import tetherperch.jit, tetherperch.approach.windup_swing, "
        "tetherperch.flip.kernel, tetherperch.learn.sac_kernel; "
        "assert 'numba' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
