"""Short training runs (seconds): outputs, checkpoints resume to the same step count, Ctrl-C,
bad input on the train command."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from tetherperch.config import Scenario, load_scenario
from tetherperch.errors import UserError

TINY = [
    "learn.n_envs=4",
    "learn.hidden_units=16",
    "learn.batch_size=32",
    "learn.learning_starts=100",
    "learn.buffer_size=5000",
    "learn.eval_interval=400",
    "learn.eval_episodes=4",
    "learn.checkpoint_interval=300",
    "learn.polish_generations=0",  # the polish has its own tests (test_learn_polish.py)
    "learn.strike_check_episodes=2000",  # the check runs, in a fifteenth of the default's flips
]


@pytest.fixture(scope="module")
def tiny() -> Scenario:
    return load_scenario("paper", sets=TINY)


def _strike_free(monkeypatch) -> None:
    """The real evaluations, their propeller strikes not counted: the tiny model strikes in
    every one (test_an_untrained_run_that_strikes_keeps_no_model), and a run keeps only a
    model that struck none."""
    from dataclasses import replace

    from tetherperch.learn import callbacks

    real = callbacks.evaluate_pair

    def clean(*args, **kwargs):
        return replace(real(*args, **kwargs), propeller_strikes=0, rand_propeller_strikes=0)

    monkeypatch.setattr(callbacks, "evaluate_pair", clean)


def test_an_untrained_run_that_strikes_keeps_no_model(cli, tmp_path) -> None:
    """Issue 19: a model that strikes a propeller is never kept, however few models a run saw."""
    from tetherperch.learn.policy import FINAL_POLICY, PolicyController

    out = tmp_path / "run"
    sets = [x for kv in TINY for x in ("--set", kv)]
    run = cli("train", "--out", str(out), "--timesteps", "800", "--seed", "3", "--json", *sets)
    assert run.code == 0, run.stderr
    info = run.json()
    history = json.loads((out / "training.json").read_text())["history"]
    assert [h["timesteps"] for h in history] == [400, 800]
    assert all(h["propeller_strikes"] + h["rand_propeller_strikes"] > 0 for h in history)
    assert info["best_policy"] is None and info["best"] is None
    assert 0 < info["eval_beside_s"] <= info["eval_s"]  # the 400-step one flew beside
    assert not (out / "best_policy.safetensors").exists()
    assert json.loads((out / "training.json").read_text())["best_path"] is None
    assert (out / FINAL_POLICY).is_file()
    with pytest.raises(UserError, match="kept no model"):
        PolicyController.load(out)


def test_train_writes_outputs_and_resumes(
    tiny: Scenario, tmp_path, write_audit, monkeypatch
) -> None:
    from tetherperch.learn.policy import PolicyController
    from tetherperch.learn.train import read_state, train

    _strike_free(monkeypatch)
    out = tmp_path / "run"
    from tetherperch.report.learn_figures import training_figures

    unchecked = tiny.with_values(learn={"strike_check_episodes": 0})  # no strike-check flights
    res = train(unchecked, out, timesteps=800, seed=3, progress=False, tensorboard=True)
    assert res.timesteps == 800 and not res.interrupted
    assert not list(out.glob("fig*"))  # figures are the caller's (tetherperch train's)
    training_figures(unchecked, res, out)
    write_audit.check(out)  # policies, checkpoint, figures: written whole, then renamed
    for name in (
        "best_policy.safetensors",
        "final_policy.safetensors",
        "training.json",
        "fig4_reward_weights.png",
        "fig6_reward_vs_baseline.png",
    ):
        assert (out / name).is_file(), name
    assert any((out / "tb").rglob("events.out.tfevents.*"))
    st = read_state(out)
    assert st["num_timesteps"] == 800 and st["seed"] == 3
    assert sorted(p.name for p in (out / "checkpoint").iterdir()) == [
        "optimizers.safetensors",
        "policy.safetensors",
        "replay_buffer.npz",
        "state.json",
    ]
    assert not list(out.rglob("*.pkl")) and not list(out.rglob("*.zip"))  # nothing pickled
    assert PolicyController.load(out)(np.zeros((3, 5))).shape == (3, 1)  # the folder's best
    assert [h["timesteps"] for h in st["history"]] == [400, 800]
    log = res.weights_log
    assert log[0][1:] == (1.0, 0.0) and log[-1][1:] == pytest.approx((0.2, 0.8))
    # resume: same folder, more steps; the history goes on where it stopped
    res2 = train(unchecked, out, timesteps=1200, resume=True, progress=False)
    assert res2.timesteps == 1200 and res2.seed == 3
    assert [h["timesteps"] for h in res2.history] == [400, 800, 1200]
    assert read_state(out)["num_timesteps"] == 1200
    t = json.loads((out / "training.json").read_text())
    assert t["timesteps"] == 1200 and t["update_s"] > 0 and t["env_s"] > 0


@pytest.mark.parametrize("beside", [True, False])
def test_ctrl_c_saves_a_checkpoint_that_resumes(
    tiny: Scenario, tmp_path, monkeypatch, beside: bool
) -> None:
    """Ctrl-C where the 400-step record is reported: in turn, at step 400; beside the
    training, where the record landed (a step or more later, never an interval)."""
    import tempfile

    from tetherperch.learn.train import read_state, train

    def interrupt(rec) -> None:
        raise KeyboardInterrupt

    system_tmp = tmp_path / "system-tmp"  # SB3's default logger writes SB3-<date> here
    system_tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(system_tmp))
    out = tmp_path / "run"
    res = train(
        tiny,
        out,
        timesteps=1200,
        progress=False,
        tensorboard=False,
        on_eval=interrupt,
        beside=beside,
    )
    assert res.interrupted and (res.timesteps == 400 if not beside else 400 <= res.timesteps < 800)
    state = read_state(out)
    assert state["num_timesteps"] == res.timesteps
    assert [h["timesteps"] for h in state["history"]] == [400] and state["due"] == []
    res2 = train(tiny, out, resume=True, progress=False, tensorboard=False, beside=beside)
    assert res2.timesteps == 1200 and not res2.interrupted  # the run's own total
    assert [h["timesteps"] for h in res2.history] == [400, 800, 1200]
    assert not list(system_tmp.iterdir())  # no TensorBoard: nothing written outside out


def test_resume_errors(tiny: Scenario, tmp_path) -> None:
    from tetherperch.learn.train import read_state

    with pytest.raises(UserError, match=r"--resume .*no complete checkpoint"):
        read_state(tmp_path / "nope")
    bad = tmp_path / "bad" / "checkpoint"
    bad.mkdir(parents=True)
    (bad / "state.json").write_text("{not json")
    with pytest.raises(UserError, match="no complete checkpoint"):
        read_state(tmp_path / "bad")
    (bad / "model.zip").write_text("x")  # the old, pickled format: never opened
    with pytest.raises(UserError, match="old format"):
        read_state(tmp_path / "bad")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--timesteps", "0"], "--timesteps 0: expected a positive integer"),
        (["--timesteps", "-5"], "--timesteps -5"),
        (["--timesteps", "abc"], "--timesteps"),
        (["--resume", "/nonexistent/run"], "--resume '/nonexistent/run': no complete checkpoint"),
    ],
)
def test_train_bad_input(cli, tmp_path, args, needle) -> None:
    r = (
        cli("train", "--out", str(tmp_path / "o"), *args)
        if "--resume" not in args
        else cli("train", *args)
    )
    assert r.code == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # nothing written half-way


_SPY = """
import json, os, sys
import tetherperch.commands.train as command
real = command.quiet_openmp_workers
def spy():
    real()
    seen = {"torch_loaded": "torch" in sys.modules, "policy": os.environ.get("OMP_WAIT_POLICY")}
    print(json.dumps(seen))
    raise SystemExit(0)  # before any training
command.quiet_openmp_workers = spy
from tetherperch.cli import main
main(["train", "--out", sys.argv[1], "--timesteps", "400"])
"""


@pytest.mark.parametrize(("given", "want"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_train_quiets_openmp_workers_before_torch_loads(tmp_path, given, want) -> None:
    """Two trainings at once took 3.3x as long each while idle OpenMP workers spun
    (BENCHMARKS.md): ``tetherperch train`` sets OMP_WAIT_POLICY=PASSIVE, unless the user set
    it, before torch loads the OpenMP runtime that reads it once."""
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    proc = subprocess.run(
        [sys.executable, "-c", _SPY, str(tmp_path / "run")],
        capture_output=True, text=True, env=env, timeout=120, check=True,
    )  # fmt: skip
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert seen == {"torch_loaded": False, "policy": want}
    assert not (tmp_path / "run").exists()  # stopped before the run began


def test_a_run_cut_before_its_strike_screens_flew_resumes_to_the_uncut_runs_kept_model(
    tiny: Scenario, tmp_path, monkeypatch
) -> None:
    """The screens of would-be bests that miss a target wait for the SAC phase's end
    (learn.callbacks.Pending); a checkpoint holds them, and a resumed run flies them as the
    uncut run does: the same records and the same kept bytes."""
    from tetherperch.flip import strikes as flip_strikes
    from tetherperch.learn.checkpoint import PENDING
    from tetherperch.learn.policy import BEST_POLICY
    from tetherperch.learn.train import read_state, train

    _strike_free(monkeypatch)
    flights = []

    def count(
        sc, controller, n, seed, randomize=False, stop_at_strike=False, spread=False
    ):  # none here
        flights.append(n)
        return flip_strikes.StrikeCount(episodes=n, strikes=0, control_steps=1)

    monkeypatch.setattr(flip_strikes, "count_propeller_strikes", count)
    screen = min(tiny.learn.strike_screen_episodes, tiny.learn.strike_check_episodes)
    uncut = train(tiny, tmp_path / "uncut", timesteps=800, seed=3, progress=False)
    assert flights == [screen]  # one screen, at the end: the first clean one is kept
    assert not any("screen_pending" in h for h in uncut.history)

    def cut_at_800(rec) -> None:
        if rec.timesteps == 800:
            raise KeyboardInterrupt

    out = tmp_path / "cut"
    flights.clear()
    res = train(tiny, out, timesteps=800, seed=3, progress=False, on_eval=cut_at_800)
    assert res.interrupted and flights == [] and res.best_path is None
    state = read_state(out)
    waiting = [i for i, h in enumerate(state["history"]) if h.get("screen_pending")]
    assert waiting and [e["index"] for e in state["pending"]] == waiting
    assert (out / "checkpoint" / PENDING).is_file()
    done = train(tiny, out, resume=True, progress=False)
    assert flights == [screen]

    def records(history) -> str:  # as training.json holds them (NaN where none disarmed)
        return json.dumps([{**h, "wall_s": 0} for h in history])

    assert records(done.history) == records(uncut.history)
    assert (out / BEST_POLICY).read_bytes() == (tmp_path / "uncut" / BEST_POLICY).read_bytes()


def test_a_policys_source_is_the_command_that_trains_its_scenario() -> None:
    """learn.train.train_command: the defaults are the bare command; every other value is a
    --set that loads back to the same Scenario (the card's re-creating command)."""
    import shlex

    from tetherperch.learn.train import train_command
    from tetherperch.learn.weights import scenario_sha256

    assert train_command(load_scenario("paper"), 6) == "tetherperch train --seed 6"
    sets = ["learn.backend=torch", "learn.randomize=false", "flip.max_roll_step_rad=0.0925"]
    sc = load_scenario("paper", sets=sets)
    words = shlex.split(train_command(sc, 6))
    assert words[:4] == ["tetherperch", "train", "--seed", "6"]
    given = [w for i, w in enumerate(words) if i and words[i - 1] == "--set"]
    assert sorted(given) == sorted(sets) and words.count("--set") == len(sets)
    assert scenario_sha256(load_scenario("paper", sets=given)) == scenario_sha256(sc)


def _checks_strike_free(monkeypatch) -> None:
    """The strike checks and screens flown as counted, none striking (see _strike_free)."""
    from tetherperch.flip import strikes as flip_strikes

    def count(sc, controller, n, seed, randomize=False, stop_at_strike=False, spread=False):
        return flip_strikes.StrikeCount(episodes=n, strikes=0, control_steps=1)

    monkeypatch.setattr(flip_strikes, "count_propeller_strikes", count)


def _records(history) -> str:
    """Records as training.json holds them, but for their wall times (NaN where none disarmed)."""
    return json.dumps([{**h, "wall_s": 0} for h in history])


def test_evaluations_beside_the_training_decide_as_those_flown_in_turn(
    tiny: Scenario, tmp_path, monkeypatch
) -> None:
    """learn.beside: the same records, the same kept and final files, bit for bit."""
    from tetherperch.learn.policy import BEST_POLICY, FINAL_POLICY
    from tetherperch.learn.train import train

    _strike_free(monkeypatch)
    _checks_strike_free(monkeypatch)
    sc = tiny.with_values(learn={"eval_interval": 200})
    runs = {
        beside: train(sc, tmp_path / str(beside), timesteps=1200, seed=3, beside=beside,
                      progress=False, tensorboard=False)
        for beside in (False, True)
    }  # fmt: skip
    assert [h["timesteps"] for h in runs[True].history] == list(range(200, 1201, 200))
    assert _records(runs[True].history) == _records(runs[False].history)
    assert runs[True].eval_beside_s > 0 and runs[False].eval_beside_s == 0
    for name in (BEST_POLICY, FINAL_POLICY):
        assert (tmp_path / "True" / name).read_bytes() == (tmp_path / "False" / name).read_bytes()


def test_a_run_cut_with_evaluations_due_resumes_to_the_uncut_runs_records(
    tiny: Scenario, tmp_path, monkeypatch, capsys
) -> None:
    """Ctrl-C while evaluations wait beside the training: the one flying ends, the rest are
    due in the checkpoint with the actors they froze, and --resume flies them first."""
    import threading

    from tetherperch.learn import callbacks
    from tetherperch.learn.train import read_state, train

    _strike_free(monkeypatch)
    _checks_strike_free(monkeypatch)
    sc = tiny.with_values(learn={"eval_interval": 200})
    uncut = train(sc, tmp_path / "uncut", timesteps=800, seed=3, progress=False)
    gate, judge, cut = threading.Event(), callbacks.EvalCallback._judge, []

    def slow_at_400(self, candidate, timesteps, generation):
        if timesteps == 400:
            assert gate.wait(10.0)
        return judge(self, candidate, timesteps, generation)

    def ctrl_c_at_700(self) -> bool:
        if self.num_timesteps >= 700 and not cut:
            cut.append(self.num_timesteps)
            threading.Timer(0.3, gate.set).start()  # while stop() waits for the 400
            raise KeyboardInterrupt
        return True

    monkeypatch.setattr(callbacks.EvalCallback, "_judge", slow_at_400)
    monkeypatch.setattr(callbacks.UpdateTimer, "_on_step", ctrl_c_at_700)
    out = tmp_path / "cut"
    capsys.readouterr()
    res = train(sc, out, timesteps=800, seed=3, progress=False)
    assert res.interrupted and cut == [res.timesteps]
    assert "stopping once the evaluation in flight ends" in capsys.readouterr().err
    state = read_state(out)
    assert [h["timesteps"] for h in state["history"]] == [200, 400]
    assert state["due"] == [{"timesteps": 600}]
    monkeypatch.undo()
    _strike_free(monkeypatch)
    _checks_strike_free(monkeypatch)
    done = train(sc, out, resume=True, progress=False)
    assert [h["timesteps"] for h in done.history] == [200, 400, 600, 800]
    assert _records(done.history[:3]) == _records(uncut.history[:3])  # 600: its own actor
