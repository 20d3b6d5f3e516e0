"""A training survives being killed (issue 18): a checkpoint cut at any file operation of its
save leaves the previous one or the new one, whole; real trainings killed with SIGKILL at
drawn moments resume to the step count they had saved, and finish."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_learn_train import TINY
from tetherperch.config import load_scenario
from tetherperch.learn import checkpoint as ck


class _Killed(BaseException):
    """Stands for SIGKILL: nothing after it runs (not even ``except Exception``)."""


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper", sets=TINY)


def _model(sc, seed: int = 0):
    from tetherperch.learn.train import make_env, new_model

    return new_model(sc, make_env(sc, seed), seed, None)


def _run_state(sc) -> dict:
    return {"seed": 0, "total_timesteps": 1000, "wall_s": 0.0, "history": [],
            "weights_log": [], "reference": {"return": 1.0, "success_rate": 1.0,
            "energy_j": 1.0}, "scenario": ck.scenario_state(sc)}  # fmt: skip


def _cut_at(monkeypatch, k: int) -> list[str]:
    """Raise _Killed at the k-th file operation (rename, fsync, removal) from now on."""
    seen: list[str] = []
    for mod, name in ((os, "replace"), (os, "fsync"), (shutil, "rmtree"), (os, "mkdir")):
        real = getattr(mod, name)

        def op(*a, _real=real, _name=name, **kw):
            seen.append(_name)
            if len(seen) == k:
                raise _Killed
            return _real(*a, **kw)

        monkeypatch.setattr(mod, name, op)
    return seen


def test_a_save_cut_at_any_file_operation_leaves_a_whole_checkpoint(sc, tmp_path) -> None:
    model = _model(sc)
    first = tmp_path / "first"
    first.mkdir()
    model.num_timesteps = 100
    ck.save_checkpoint(first, model, _run_state(sc))
    model.num_timesteps = 200  # the save that gets cut
    outcomes, k = [], 0
    while True:
        k += 1
        out = tmp_path / f"cut{k}"
        shutil.copytree(first, out)
        with pytest.MonkeyPatch.context() as mp:
            seen = _cut_at(mp, k)
            try:
                ck.save_checkpoint(out, model, _run_state(sc))
                done = True
            except _Killed:
                done = False
        found = ck.find_checkpoint(out)
        assert found is not None, f"no whole checkpoint after a cut at operation {k}: {seen}"
        steps = found[1]["num_timesteps"]
        assert steps in (100, 200)
        ck.settle(out)
        fresh = _model(sc, seed=1)
        ck.load_checkpoint(out / ck.CHECKPOINT, ck.find_checkpoint(out)[1], fresh)
        assert fresh.num_timesteps == steps
        assert not (out / "checkpoint.new").exists() and not (out / "checkpoint.old").exists()
        outcomes.append(steps)
        if done:
            break
    assert k > 8  # every rename, fsync and removal of a save was cut once
    assert outcomes[0] == 100 and outcomes[-1] == 200  # the old one kept until the new is whole


STEPS = 3000  # the compiled learner makes 1200 in about a second: a drawn kill came after the end


def _train(out: Path, resume: bool) -> subprocess.Popen:
    """``tetherperch train`` in its own process; on resume with the run's own --set values
    (agreeing with its Scenario, so accepted)."""
    extra = ("learn.checkpoint_interval=100", "learn.eval_interval=1500")  # saves, few evaluations
    sets = [x for kv in (*TINY, *extra) for x in ("--set", kv)]
    where = ["--resume" if resume else "--out", str(out)]
    return subprocess.Popen(
        [sys.executable, "-m", "tetherperch.cli", "train", *where, *sets, "--no-progress",
         "--timesteps", str(STEPS)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )  # fmt: skip


def _saved_beyond(out: Path, steps: int, proc: subprocess.Popen, timeout_s: float = 120) -> bool:
    """Wait until ``out`` holds a complete checkpoint of more than ``steps`` steps."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout_s and proc.poll() is None:
        found = ck.find_checkpoint(out)
        if found is not None and found[1]["num_timesteps"] > steps:
            return True
        time.sleep(0.05)
    return False


def test_training_killed_at_drawn_moments_resumes_to_its_saved_steps(sc, tmp_path) -> None:
    from tetherperch.learn.train import read_state

    out, rng, saved = tmp_path / "run", random.Random(18), [0]
    for _ in range(2):
        proc = _train(out, resume=saved[-1] > 0)
        # once it has saved past where it was (start-up takes 5-15 s, by the machine's load),
        # a drawn moment within the next 1.5 s: saves come every ~0.3 s, so some kills land
        # inside one
        assert _saved_beyond(out, saved[-1], proc), proc.stderr.read().decode()[-2000:]
        time.sleep(rng.uniform(0.0, 1.5))
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        state = read_state(out)
        resumed = _model(ck.scenario_from_state(state))
        ck.settle(out)
        ck.load_checkpoint(out / ck.CHECKPOINT, state, resumed)
        assert resumed.num_timesteps == state["num_timesteps"] > 0
        saved.append(state["num_timesteps"])
    assert saved[1] < saved[2] < STEPS  # each kill kept what the run had saved
    proc = _train(out, resume=True)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert read_state(out)["num_timesteps"] == STEPS


def test_sigterm_saves_the_checkpoint_like_ctrl_c(sc, tmp_path) -> None:
    """`kill` (SIGTERM, a batch scheduler's stop) is handled as Ctrl-C: the checkpoint of
    the step it stopped at is saved whole (the test above resumes such runs), exit 130."""
    import re

    from tetherperch.learn.train import read_state

    out = tmp_path / "run"
    proc = _train(out, resume=False)
    assert _saved_beyond(out, 0, proc), proc.stderr.read().decode()[-2000:]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    text = err.decode()
    assert proc.returncode == 130, text[-2000:]
    stopped = re.search(r"interrupted at (\d+) steps; checkpoint saved", text)
    assert stopped is not None and "Traceback" not in text, text[-2000:]
    steps = int(stopped.group(1))
    assert 0 < steps < STEPS and read_state(out)["num_timesteps"] == steps  # saved on the signal
    assert ck.find_checkpoint(out)[1]["num_timesteps"] == steps  # whole: --resume reads it
