"""Files from elsewhere run no code (issue 18): crafted policy files (SB3 zips, pickles,
safetensors, ONNX) and checkpoints (npz with object arrays, edited state) for every path that
reads one. Each is refused with one line, and the payload's marker file never appears."""

from __future__ import annotations

import base64
import json
import os
import pickle
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from tetherperch.errors import UserError
from tetherperch.io import LOCK_NAME


class _Payload:
    """Unpickling this touches ``marker``: what a hostile checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _pickle(marker: Path) -> bytes:
    return pickle.dumps(_Payload(marker))


def _evil_sb3_zip(path: Path, marker: Path) -> Path:
    """An SB3-shaped zip whose ``data`` holds a pickle in ``ep_info_buffer`` (as SB3 saves
    its ``:serialized:`` fields), and a pickled ``policy.pth``."""
    data = {
        "ep_info_buffer": {
            ":type:": "<class 'collections.deque'>",
            ":serialized:": base64.b64encode(_pickle(marker)).decode(),
        }
    }
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(data))
        z.writestr("policy.pth", _pickle(marker))
        z.writestr("_stable_baselines3_version", "2.9.2")
    return path


def _one_line(r, *needles: str) -> None:
    assert r.code == 2, (r.code, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    for n in needles:
        assert n in r.stderr, r.stderr


# ----------------------------------------------------------------------- policy files


def test_an_sb3_zip_is_never_opened_by_any_command(cli, tmp_path) -> None:
    marker = tmp_path / "ran"
    evil = _evil_sb3_zip(tmp_path / "evil.zip", marker)
    run_dir = tmp_path / "downloaded_run"
    run_dir.mkdir()
    shutil.copy(evil, run_dir / "best_model.zip")
    for args in (
        ("flip", "--controller", f"policy:{evil}", "--episodes", "2"),
        ("flip", "--controller", f"policy:{run_dir}", "--episodes", "2"),
        ("export-policy", "--policy", str(evil), "--onnx", str(tmp_path / "a.onnx")),
        ("export-policy", "--policy", str(run_dir), "--onnx", str(tmp_path / "a.onnx")),
    ):
        _one_line(cli(*args), "convert-policy", "--trust-this-file")
        assert not marker.exists(), args
    assert not (tmp_path / "a.onnx").exists()
    # a zip that is not there is not there: no advice to convert it
    _one_line(cli("flip", "--controller", f"policy:{tmp_path / 'gone.zip'}"), "no such file")
    _one_line(cli("flip", "--controller", "policy:/dev/null"), "not a regular file")


def test_convert_policy_needs_the_users_word_and_reads_no_data_pickle(cli, tmp_path) -> None:
    marker = tmp_path / "ran"
    evil = _evil_sb3_zip(tmp_path / "evil.zip", marker)
    out = tmp_path / "p.safetensors"
    _one_line(cli("convert-policy", "--zip", str(evil), "--out", str(out)), "--trust-this-file")
    # trusted, it still reads only policy.pth, with torch's weights-only unpickler
    r = cli("convert-policy", "--zip", str(evil), "--out", str(out), "--trust-this-file")
    _one_line(r, "not a stable-baselines3 SAC zip")
    assert not marker.exists() and not out.exists()


def test_convert_policy_of_ones_own_zip_flies_bit_for_bit(cli, tmp_path) -> None:
    from stable_baselines3 import SAC

    from tetherperch.flip.env import FlipEnv
    from tetherperch.learn.policy import PolicyController

    model = SAC("MlpPolicy", FlipEnv(), policy_kwargs={"net_arch": [8, 8]}, seed=0)
    model.save(tmp_path / "mine.zip")
    out = tmp_path / "mine.safetensors"
    r = cli("convert-policy", "--zip", str(tmp_path / "mine.zip"), "--out", str(out),
            "--trust-this-file", "--json")  # fmt: skip
    assert r.code == 0, r.stderr
    assert r.json()["hidden_units"] == [8, 8]
    obs = np.random.default_rng(0).uniform(-2, 2, (256, 5)).astype(np.float32)
    live = PolicyController(model.policy.actor)(obs)
    assert np.array_equal(PolicyController.load(out)(obs), live)


def _save(tmp_path: Path, name: str, tensors: dict, meta_json: str | None) -> Path:
    from safetensors.torch import save_file

    path = tmp_path / name
    save_file(
        tensors, str(path), metadata=None if meta_json is None else {"tetherperch": meta_json}
    )
    return path


@pytest.fixture(scope="module")
def shipped():
    from tetherperch.learn.policy import load_actor

    actor = load_actor(None)
    return actor.tensors(), json.loads(actor.meta.to_json())


def _crafted_safetensors(tmp_path: Path, shipped) -> list[tuple[Path, str]]:
    tensors, meta = shipped
    cases = []

    def add(name, t, m, needle):
        cases.append(
            (
                _save(tmp_path, name, t, m if m is None or isinstance(m, str) else json.dumps(m)),
                needle,
            )
        )

    add("nometa.safetensors", tensors, None, "format is not")
    add("notjson.safetensors", tensors, "{nope", "metadata is not JSON")
    add("format.safetensors", tensors, meta | {"format": "other/9"}, "format is not")
    add("fields.safetensors", tensors, {"format": meta["format"]}, "lacks or mistypes")
    add("obs.safetensors", tensors, meta | {"obs_names": ["a"] * 5}, "it observes")
    add("huge.safetensors", tensors, meta | {"hidden_units": [10**9, 64]}, "hidden sizes")
    add("shape.safetensors", tensors, meta | {"hidden_units": [32, 64]}, "tensor")
    extra = tensors | {"evil": torch.zeros(2)}
    add("extra.safetensors", extra, meta, "not the actor's")
    nan = dict(tensors)
    nan["mu.bias"] = torch.tensor([float("nan")])
    add("nan.safetensors", nan, meta, "NaN")
    f64 = dict(tensors)
    f64["mu.bias"] = f64["mu.bias"].double()
    add("f64.safetensors", f64, meta, "float32")
    good = _save(tmp_path, "good.safetensors", tensors, json.dumps(meta))
    blob = good.read_bytes()
    (tmp_path / "cut.safetensors").write_bytes(blob[: len(blob) // 2])
    cases.append((tmp_path / "cut.safetensors", "not a safetensors file"))
    bad_header = (2**40).to_bytes(8, "little") + blob[8:]  # a header "larger than the file"
    (tmp_path / "header.safetensors").write_bytes(bad_header)
    cases.append((tmp_path / "header.safetensors", "not a safetensors file"))
    (tmp_path / "pickle.safetensors").write_bytes(_pickle(tmp_path / "ran"))
    cases.append((tmp_path / "pickle.safetensors", "not a safetensors file"))
    big = tmp_path / "big.safetensors"
    with open(big, "wb") as fh:  # sparse: 70 MiB claimed, nothing stored
        fh.truncate(70 * 2**20)
    cases.append((big, "over the"))
    return cases


def test_crafted_safetensors_are_refused_in_one_line(cli, tmp_path, shipped) -> None:
    from tetherperch.learn.policy import PolicyController

    for path, needle in _crafted_safetensors(tmp_path, shipped):
        with pytest.raises(UserError, match=re.escape(needle)):
            PolicyController.load(path)
        r = cli("flip", "--controller", f"policy:{path}", "--episodes", "1")
        _one_line(r, path.name)
    assert not (tmp_path / "ran").exists()
    assert PolicyController.load(tmp_path / "good.safetensors")  # the control case loads


def _onnx(path: Path, *, op="Tanh", domain="", in_name="obs", width=5, scale=1.0, external=False):
    from onnx import TensorProto, helper

    w = helper.make_tensor("w", TensorProto.FLOAT, [width, 1], [scale] * width)
    if external:
        w.data_location = TensorProto.EXTERNAL
        w.ClearField("float_data")
        w.external_data.add(key="location", value="../../etc/passwd")
    nodes = [helper.make_node("MatMul", [in_name, "w"], ["z"]),
             helper.make_node(op, ["z"], ["action"], domain=domain)]  # fmt: skip
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info(in_name, TensorProto.FLOAT, ["batch", width])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 1])],
        [w],
    )
    opsets = [helper.make_opsetid("", 17)] + ([helper.make_opsetid(domain, 1)] if domain else [])
    model = helper.make_model(graph, opset_imports=opsets)
    model.metadata_props.add(key="__import__('os')", value="\x1b[31m" * 1000)
    path.write_bytes(model.SerializeToString())
    return path


def test_crafted_onnx_files_are_refused_and_a_plain_graph_flies(cli, tmp_path) -> None:
    from tetherperch.learn.policy import PolicyController

    cases = [
        (_onnx(tmp_path / "custom.onnx", op="Evil", domain="com.evil"), "domain"),
        (_onnx(tmp_path / "external.onnx", external=True), "external files"),
        (_onnx(tmp_path / "name.onnx", in_name="x"), "obs -> action"),
        (_onnx(tmp_path / "width.onnx", width=7), "expected float (N, 5)"),
        (tmp_path / "junk.onnx", "ONNX"),
    ]
    (tmp_path / "junk.onnx").write_bytes(b"\x08\x07garbage" * 10)
    for path, needle in cases:
        with pytest.raises(UserError, match=re.escape(needle)):
            PolicyController.load(path)
        _one_line(cli("flip", "--controller", f"policy:{path}", "--episodes", "1"), path.name)
    # an odd metadata field is data, not code: the plain tanh graph flies
    ctrl = PolicyController.load(_onnx(tmp_path / "plain.onnx"))
    obs = np.ones((3, 5), dtype=np.float32)
    assert np.allclose(ctrl(obs), np.tanh(5.0))


def test_an_exported_policy_flies_like_the_shipped_one(cli, tmp_path) -> None:
    r = cli("export-policy", "--onnx", str(tmp_path / "flip.onnx"), "--json")
    assert r.code == 0 and r.json()["max_abs_diff_vs_torch"] <= 1e-5
    a = cli("flip", "--controller", f"policy:{tmp_path / 'flip.onnx'}", "--episodes", "8",
            "--json").json()  # fmt: skip
    b = cli("flip", "--controller", "policy", "--episodes", "8", "--json").json()
    assert a["success_rate"] == b["success_rate"] == 1.0
    assert a["mean_time_to_disarm_s"] == pytest.approx(b["mean_time_to_disarm_s"], abs=0.03)


# ------------------------------------------------------------------------- checkpoints


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    """A tiny training run with a checkpoint at 300 steps (copied per test)."""
    from test_learn_train import TINY
    from tetherperch.config import load_scenario
    from tetherperch.learn.train import train

    out = tmp_path_factory.mktemp("trust") / "run"
    sc = load_scenario("paper", sets=TINY)
    train(sc, out, timesteps=300, seed=1, progress=False, tensorboard=False)
    return out


def _copy(run_folder: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(run_folder, dst)
    return dst


def _edit_state(folder: Path, **changes) -> None:
    path = folder / "checkpoint" / "state.json"
    state = json.loads(path.read_text())
    for k, v in changes.items():
        state[k] = v
    path.write_text(json.dumps(state))


def test_old_pickled_checkpoints_are_not_read(cli, tmp_path) -> None:
    marker = tmp_path / "ran"
    ck = tmp_path / "old" / "checkpoint"
    ck.mkdir(parents=True)
    _evil_sb3_zip(ck / "model.zip", marker)
    (ck / "replay_buffer.pkl").write_bytes(_pickle(marker))
    (ck / "state.json").write_text('{"num_timesteps": 1, "total_timesteps": 2, "seed": 0}')
    _one_line(cli("train", "--resume", str(tmp_path / "old")), "old format")
    assert not marker.exists()


def test_a_replay_buffer_with_object_arrays_is_refused(cli, run_folder, tmp_path) -> None:
    marker = tmp_path / "ran"
    run = _copy(run_folder, tmp_path)
    npz = run / "checkpoint" / "replay_buffer.npz"
    with np.load(npz) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["rewards"] = np.array([_Payload(marker)], dtype=object)
    np.savez(npz, **arrays)  # numpy pickles object arrays
    _edit_state(run, files=json.loads((run / "checkpoint" / "state.json").read_text())["files"]
                | {"replay_buffer.npz": npz.stat().st_size})  # fmt: skip
    _one_line(cli("train", "--resume", str(run), "--no-progress"), "cannot load the checkpoint")
    assert not marker.exists()


@pytest.mark.parametrize(
    "changes",
    [
        {"num_timesteps": "abc"},
        {"num_timesteps": -5},
        {"num_timesteps": 10**30},
        {"seed": 2**70},
        {"history": [{"timesteps": 1, "evil": 2}]},
        {"weights_log": [[1, 2]]},
        {"reference": {}},
        {"scenario": {"name": "x", "drone": {"mass_kg": -1.0}}},
        {"scenario": "not a table"},
        {"pending": [{"index": 0, "confirmed": False}]},  # record 0's screen is not pending
        {"pending": [{"index": "0", "confirmed": False}]},
        {"pending": [{"index": 0}]},
        {"pending": "not a list"},
        {"due": [{"timesteps": 0}]},  # not after the history's last record
        {"due": [{"timesteps": "600"}]},
        {"due": [{"timesteps": 10**30}]},
        {"due": [{}]},
        {"due": [{"timesteps": 10**11}]},  # no weights of its actor
        {"due": "not a list"},
    ],
)
def test_a_hand_edited_state_is_refused_in_one_line(cli, run_folder, tmp_path, changes) -> None:
    run = _copy(run_folder, tmp_path)
    _edit_state(run, **changes)

    def files() -> list[str]:
        return sorted(p.name for p in run.rglob("*") if p.name != LOCK_NAME)

    before = files()
    _one_line(cli("train", "--resume", str(run), "--no-progress"), "--resume")
    assert files() == before  # nothing written


@pytest.mark.parametrize("weights", ["the actor's", "another shape", "none", "one too many"])
def test_pending_screens_whose_weights_do_not_fit_are_refused(
    cli, run_folder, tmp_path, weights
) -> None:
    """A checkpoint's waiting strike screens (learn.callbacks.Pending) must be the run's
    actor, one set of weights for each record that waits, nothing else."""
    from safetensors.torch import load_file, save_file

    from tetherperch.learn.checkpoint import PENDING

    run = _copy(run_folder, tmp_path)
    state = json.loads((run / "checkpoint" / "state.json").read_text())
    policy = load_file(str(run / "checkpoint" / "policy.safetensors"))  # SAC's: actor.*
    actor = {k[6:]: v for k, v in policy.items() if k.startswith(("actor.latent_pi", "actor.mu."))}
    tensors = {f"0/{k}": v for k, v in actor.items()}
    if weights == "another shape":
        tensors["0/mu.weight"] = torch.zeros(2, 3)
    elif weights == "none":
        tensors = {}
    elif weights == "one too many":
        tensors |= {f"7/{k}": v.clone() for k, v in actor.items()}
    save_file(tensors, str(run / "checkpoint" / PENDING))
    state["history"][0]["screen_pending"] = True
    files = state["files"] | {PENDING: (run / "checkpoint" / PENDING).stat().st_size}
    _edit_state(run, history=state["history"], pending=[{"index": 0, "confirmed": False}],
                files=files)  # fmt: skip
    r = cli("train", "--resume", str(run), "--no-progress", "--json")
    if weights == "the actor's":  # the control: the screen flies, nothing waits any more
        assert r.code == 0, r.stderr
        record = json.loads((run / "training.json").read_text())["history"][0]
        assert "screen_pending" not in record and record["strike_check_episodes"] > 0
    else:
        _one_line(r, "cannot load the checkpoint")


def test_resume_keeps_the_runs_scenario_and_refuses_another(cli, run_folder, tmp_path) -> None:
    from tetherperch.learn.train import read_state

    run = _copy(run_folder, tmp_path)
    r = cli("train", "--resume", str(run), "--set", "learn.batch_size=64", "--no-progress")
    _one_line(r, "learn.batch_size", "32")
    # without --set the run's own Scenario (TINY's small nets) goes on: a default-size
    # network would not load the checkpoint's 16-unit weights
    r = cli("train", "--resume", str(run), "--timesteps", "400", "--no-progress", "--json")
    assert r.code == 0, r.stderr
    assert read_state(run)["num_timesteps"] == 400
    assert read_state(run)["scenario"]["learn"]["hidden_units"] == 16


def test_a_run_that_kept_no_model_is_not_flown_in_its_place(cli, tmp_path) -> None:
    """Issue 19: a run whose every model struck keeps no best_policy; its folder names no
    policy, and its final actor flies only when the user names that file."""
    from tetherperch.learn.policy import FINAL_POLICY, shipped_policy_path

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    shutil.copy(shipped_policy_path(), run_dir / FINAL_POLICY)
    for args in (
        ("flip", "--controller", f"policy:{run_dir}", "--episodes", "2"),
        ("export-policy", "--policy", str(run_dir), "--onnx", str(tmp_path / "a.onnx")),
    ):
        _one_line(cli(*args), "kept no model", FINAL_POLICY)
    assert not (tmp_path / "a.onnx").exists()
    named = cli("flip", "--controller", f"policy:{run_dir / FINAL_POLICY}", "--episodes", "2")
    assert named.code == 0, named.stderr
