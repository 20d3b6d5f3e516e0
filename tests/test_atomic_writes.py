"""Every file a command writes goes to a temporary name, is fsynced and renamed into place
(issue 18, docs/security.md): read off Python's audit hooks of ``open`` and ``os.replace``
while the command runs (``conftest.WriteAudit``). demo, simulate and train are checked the
same way in their own end-to-end tests; here the rest, and the helpers themselves."""

from __future__ import annotations

import os

import pytest

from conftest import SHARED
from tetherperch.io import atomic_path, write_text_atomic

SMALL_SWEEP = """
[sweep]
name = "atomic"
seeds = [0]
[base.set]
flip.t_max_s = 2.0
[grid]
tether.length_m = [1.2, 1.6]
[stages.design]
[stages.energy]
[stages.flip]
episodes = 2
"""


@pytest.mark.parametrize(
    "args",
    [
        ["energy"],
        ["flip", "--episodes", "2", "--controller", "both"],
        ["plan"],
        ["compare-log", str(SHARED / "data" / "px4" / "sample_log_small.ulg")],
    ],
    ids=lambda a: a[0],
)
def test_every_file_of_a_command_is_renamed_into_place(cli, tmp_path, write_audit, args):
    out = tmp_path / "out"
    run = cli(*args, "--out", str(out))
    assert run.code == 0, run.stderr
    files = write_audit.check(out)
    assert files  # the audit saw real files


def test_an_exported_onnx_is_renamed_into_place(cli, tmp_path, write_audit) -> None:
    out = tmp_path / "out"
    out.mkdir()
    assert cli("export-policy", "--onnx", str(out / "flip.onnx")).code == 0
    assert [p.name for p in write_audit.check(out)] == ["flip.onnx"]


def test_a_sweep_writes_its_table_as_an_append_log_and_the_rest_whole(
    cli, tmp_path, write_audit
) -> None:
    spec = tmp_path / "sweep.toml"
    spec.write_text(SMALL_SWEEP)
    out = tmp_path / "out"
    run = cli("sweep", str(spec), "--out", str(out), "--jobs", "1", "--no-progress")
    assert run.code == 0, run.stderr
    names = {p.name for p in write_audit.check(out)}
    assert "results.csv" in names and len(names) >= 3


def test_the_audit_catches_a_write_in_place(tmp_path, write_audit) -> None:
    """The check can fail: a file written straight to its name is caught."""
    (tmp_path / "direct.txt").write_text("not atomic")
    with pytest.raises(AssertionError, match="opened for writing in place"):
        write_audit.check(tmp_path)


def test_atomic_path_keeps_the_old_file_when_the_write_fails(tmp_path) -> None:
    target = tmp_path / "table.csv"
    write_text_atomic(target, "old\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half of the ne")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "old\n"
    assert sorted(os.listdir(tmp_path)) == ["table.csv"]  # no temporary left
    write_text_atomic(target, "new\n")
    assert target.read_text() == "new\n"
