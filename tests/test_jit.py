"""numba's compiled kernels and their on-disk cache (tetherperch.jit; docs/security.md)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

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


def _poke() -> None:
    """Stands for any moment of numba's compile: its overload, typed below, sends SIGINT."""


def _plus_one(x):
    _poke()
    return x + 1.0


def test_ctrl_c_during_a_compile_lands_after_the_kernel_is_whole(monkeypatch, ctrl_c) -> None:
    """A stop that arrives while numba compiles (or loads its cache inside LLVM's ctypes
    callbacks, where a KeyboardInterrupt is ignored and the process later dies of a
    segfault) is held until the compile is done, then raised: the kernel is usable."""
    from numba.extending import overload

    monkeypatch.setenv("TETHERPERCH_JIT_CACHE", "0")
    sent = []

    @overload(_poke)
    def _poke_typed():
        sent.append(True)
        os.kill(os.getpid(), signal.SIGINT)  # while numba types _plus_one
        return lambda: None

    k = jit.njit_entries([__file__], {"plus_one": (_plus_one, False)})
    with pytest.raises(KeyboardInterrupt):
        k.plus_one(1.0)
    assert sent and len(k.plus_one.signatures) == 1  # compiled whole before the interrupt
    assert k.plus_one(2.0) == 3.0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_held_signals_reach_their_own_handlers_once_each_after_the_block(capsys) -> None:
    got: list[int] = []
    before = signal.signal(signal.SIGTERM, lambda s, _f: got.append(s))
    try:
        with jit.signals_held("the test's block"):
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGTERM)
            assert got == []  # held
        assert got == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, before)
    # one line for the stop held, whatever the number of signals
    assert (
        capsys.readouterr().err == "tetherperch: stopping once the test's block in progress ends\n"
    )


def test_outside_the_main_thread_the_block_runs_as_it_is(ctrl_c) -> None:
    ran: list[object] = []

    def body() -> None:
        with jit.signals_held():  # signal.signal would raise ValueError here
            ran.append(signal.getsignal(signal.SIGINT))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert ran == [signal.default_int_handler]


def _calls_left(inline_threshold: int | None) -> int:
    """How often a freshly compiled caller calls its callee (LLVM left it a call) rather
    than inlining it, compiled under ``jit.llvm_inlining(inline_threshold)``."""
    import numba

    @numba.njit(**jit.OPTIONS)
    def callee(a, b, c, d, e, i):  # five arrays and a long body: past LLVM's default
        x = a[i] * b[i] + c[i]
        for _ in range(3):
            if x > d[i]:
                x = x * 0.5 - e[i] * b[i] / (1.0 + a[i] * a[i])
            else:
                x = x * 1.5 + d[i] * c[i] / (2.0 + e[i] * e[i])
            x = np.sqrt(abs(x)) + np.sqrt(abs(a[i] - x)) * c[i]
            y = np.arctan2(x, a[i] + 1.0) * np.log1p(abs(b[i]))
            x = x - y / (3.0 + x * x) if y > 0.0 else x + y / (4.0 + x * x)
        a[i], b[i], c[i] = x, x * 2.0, x * 3.0
        d[i] = a[i] + b[i] * c[i] - e[i]
        e[i] = np.sqrt(abs(d[i] - a[i])) + np.exp(-abs(c[i]))
        return x

    @numba.njit(**jit.OPTIONS)
    def caller(a, b, c, d, e):
        s = 0.0
        for i in range(a.shape[0]):
            s += callee(a, b, c, d, e, i)
        return s

    args = [np.linspace(0.5, 2.0, 4) + k for k in range(5)]
    with jit.llvm_inlining(inline_threshold):
        caller(*args)
    (asm,) = caller.inspect_asm().values()
    # a call is an absolute address loaded into a register: numba's mangled "6callee"
    return sum(1 for line in asm.splitlines() if "movabsq" in line and "6callee" in line)


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="no compiled code")
def test_llvm_inlining_inlines_inside_the_block_and_leaves_the_default_after_it() -> None:
    """The flip kernel's entries compile with every callee inlined (flip.kernel.
    INLINE_THRESHOLD); the threshold is LLVM's process-wide option, so it must be back at
    the default once the block ends, and held under numba's compiler lock meanwhile."""
    from numba.core.compiler_lock import global_compiler_lock

    assert _calls_left(None) >= 1  # LLVM's default leaves the callee a call
    assert _calls_left(10_000) == 0
    assert _calls_left(None) >= 1  # and so again after the block
    assert not global_compiler_lock.is_locked()
    with jit.llvm_inlining(10_000):
        assert global_compiler_lock.is_locked()
    assert not global_compiler_lock.is_locked()
