"""tetherperch sweep --backend ray: the same table as local, on a local Ray and on a one-node
cluster joined with --address; a crashed Ray worker is one error row.

Ray binds to 127.0.0.1 here (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0: Ray's single-node mode):
nothing leaves the loopback interface. One local Ray serves the whole module.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from conftest import run_cli
from test_sweep import SMALL, flaky_trial, spec_of
from tetherperch.sweep import run_sweep
from tetherperch.sweep.results import read_table

LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
VARYING = ("wall_s", "host")
ONE_SEED = SMALL.replace(
    "seeds = [0, 1]", "seeds = [0]"
)  # the only columns that may differ between backends


def _comparable(path: Path) -> tuple[list[str], list[dict]]:
    """The table without the columns that may vary; nan as text, so that nan == nan."""
    header, rows = read_table(path)
    same = [
        {k: "nan" if isinstance(v, float) and math.isnan(v) else v for k, v in r.items()}
        for r in rows
    ]
    return header, [{k: v for k, v in r.items() if k not in VARYING} for r in same]


def _remove(folder: str) -> None:
    """Remove a Ray temp folder; Ray's processes may still write logs as they stop."""
    for _ in range(20):
        shutil.rmtree(folder, ignore_errors=True)
        if not os.path.exists(folder):
            return
        time.sleep(0.25)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_bin() -> str:
    exe = Path(sys.executable).with_name("ray")
    assert exe.exists(), f"{exe}: the cluster extra's ray command is missing"
    return str(exe)


@dataclass
class Head:
    """A one-node cluster from `ray start --head --block` (SIGTERM stops it and its processes)."""

    proc: subprocess.Popen
    address: str
    log: Path

    def wait_up(self, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while "Ray runtime started" not in self.log.read_text():
            assert self.proc.poll() is None, self.log.read_text()
            assert time.monotonic() < deadline, "ray start --head did not come up"
            time.sleep(0.2)


@pytest.fixture(scope="module")
def ray_head(tmp_path_factory):
    """`ray start --head` on 127.0.0.1, started first so that it boots while the rest of the
    module runs; stopped (SIGTERM, then SIGKILL) when the module ends."""
    port, temp = _free_port(), tempfile.mkdtemp(prefix="tpray")
    log = tmp_path_factory.mktemp("head") / "head.log"
    with open(log, "w") as fh:
        head = ["start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}"]
        opts = ["--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"]
        proc = subprocess.Popen(
            [_ray_bin(), *head, *opts, f"--temp-dir={temp}"],
            env={**os.environ, **LOOPBACK_ENV},
            stdout=fh,
            stderr=subprocess.STDOUT,
        )
    yield Head(proc, f"127.0.0.1:{port}", log)
    proc.terminate()
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=30)
    _remove(temp)


@pytest.fixture(scope="module")
def ray_local(ray_head):
    """One local Ray with 2 CPUs for the module, on 127.0.0.1, in its own temp folder (the
    head is only started first, to overlap the two start-ups)."""
    saved = {k: os.environ.get(k) for k in LOOPBACK_ENV}
    os.environ.update(LOOPBACK_ENV)
    import ray

    temp = tempfile.mkdtemp(prefix="tpray")  # short: Ray's socket paths must stay < 108 chars
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        _temp_dir=temp,
    )
    # The test module's trial function travels by value: Ray workers cannot import tests/.
    ray.cloudpickle.register_pickle_by_value(sys.modules[flaky_trial.__module__])
    yield ray
    ray.shutdown()
    _remove(temp)
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="module")
def local_table(tmp_path_factory) -> tuple[Path, tuple[list[str], list[dict]]]:
    """The small sweep on the local backend (its file, and its table without wall/host)."""
    d = tmp_path_factory.mktemp("local")
    spec = spec_of(d, ONE_SEED)
    res = run_sweep(spec, d / "out", backend="local", jobs=2, figures=False)
    assert res.status == {"ok": 2, "invalid": 2}
    return spec.path, _comparable(res.table)


def test_ray_gives_the_local_table(ray_local, local_table, tmp_path) -> None:
    path, expected = local_table
    spec = spec_of(tmp_path, path.read_text())
    res = run_sweep(spec, tmp_path / "out", backend="ray", jobs=2, figures=False)
    assert res.backend == "ray" and res.ran == 4
    assert _comparable(res.table) == expected
    assert ray_local.is_initialized()  # a Ray the caller started is left running


def test_ray_records_a_raising_and_a_crashed_trial(ray_local, tmp_path) -> None:
    spec = spec_of(tmp_path, ONE_SEED)
    res = run_sweep(spec, tmp_path / "out", backend="ray", jobs=2, figures=False, fn=flaky_trial)
    rows = {r["trial"]: r for r in read_table(res.table)[1]}
    assert sorted(rows) == [0, 1, 2, 3]
    assert rows[1]["status"] == "error" and rows[1]["reason"] == "ValueError: bad luck in trial 1"
    assert rows[2]["status"] == "error" and "WorkerCrashedError" in rows[2]["reason"]
    assert rows[0]["status"] == "ok" and rows[3]["status"] == "invalid"


def test_ray_tasks_run_one_numba_thread_each(ray_local, tmp_path) -> None:
    """As the local backend's workers (test_sweep.py): Ray sets OMP_NUM_THREADS for a
    num_cpus=1 task, and the backend sets numba's, before and after numba is imported."""
    from test_sweep import _thread_counts
    from tetherperch.sweep.backends import RayConnection, run_ray
    from tetherperch.sweep.runner import make_trials

    rows: list[dict] = []
    trials = make_trials(spec_of(tmp_path), tmp_path)[:4]
    run_ray(trials, 2, rows.append, RayConnection(ray_local, started=False), fn=_thread_counts)
    assert sorted(r["numba_threads"] for r in rows) == [1, 1, 1, 1]


def test_one_node_cluster_joined_with_address(ray_head, local_table, tmp_path) -> None:
    path, expected = local_table
    ray_head.wait_up()
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "--backend", "ray"]
    flags = ["--address", ray_head.address, "--no-progress", "--no-figures"]
    run = subprocess.run(
        [sys.executable, "-m", "tetherperch.cli", *args, *flags],
        env={**os.environ, **LOOPBACK_ENV, "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert _comparable(out / "results.csv") == expected


def test_address_where_no_ray_listens_writes_nothing(tmp_path) -> None:
    """In a process of its own: this interpreter's Ray (the fixtures') would be used as is."""
    out, address = tmp_path / "out", f"127.0.0.1:{_free_port()}"
    sweep = tmp_path / "s.toml"
    sweep.write_text(SMALL)
    run = run_cli("sweep", str(sweep), "--out", str(out), "--backend", "ray", "--address", address)
    assert run.code == 2 and "Traceback" not in run.stderr and run.stdout == ""
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith(f"tetherperch sweep: error: --address '{address}': cannot reach it")
    assert not out.exists()
