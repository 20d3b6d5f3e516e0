"""The exported ONNX carries its metadata, read back with onnxruntime and onnx."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from tetherperch import __version__
from tetherperch.config import Scenario
from tetherperch.flip.env import OBS_NAMES, OBS_UNITS
from tetherperch.learn.export import export_onnx, onnx_actions
from tetherperch.learn.policy import PolicyController, load_actor
from tetherperch.learn.weights import FORMAT, SafeActor


def _props(path) -> dict[str, str]:
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return dict(sess.get_modelmeta().custom_metadata_map)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    actor = load_actor(None)
    path = export_onnx(actor, tmp_path_factory.mktemp("onnx") / "flip.onnx")
    return actor, path


def test_onnxruntime_reads_the_observation_action_and_versions(shipped, paper: Scenario) -> None:
    actor, path = shipped
    meta = actor.meta
    m = _props(path)
    assert (
        json.loads(m["obs_names"])
        == list(OBS_NAMES)
        == ["y_m", "z_m", "roll_rad", "vy_mps", "vz_mps"]
    )
    assert json.loads(m["obs_units"]) == list(OBS_UNITS) == ["m", "m", "rad", "m/s", "m/s"]
    assert json.loads(m["obs_low"]) == list(meta.obs_low)
    assert json.loads(m["obs_high"]) == list(meta.obs_high)
    assert float(m["action_scale_rad_per_unit"]) == meta.max_roll_step_rad
    assert float(m["action_scale_rad_per_unit"]) == paper.flip.max_roll_step_rad
    assert "max_roll_step_rad" in m["action"]
    assert m["policy_format"] == FORMAT
    assert m["tetherperch_version"] == __version__
    assert json.loads(m["trained_with"]) == meta.versions
    assert m["scenario_sha256"] == meta.scenario_sha256 and len(m["scenario_sha256"]) == 64
    assert json.loads(m["hidden_units"]) == list(meta.hidden_units)
    assert m["onnx_io"].startswith("obs (N, 5) float32 -> action (N, 1)")
    # the metadata describes the graph it sits in
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (inp,) = sess.get_inputs()
    assert inp.name == "obs" and inp.shape[1] == len(json.loads(m["obs_names"]))


def test_onnx_load_sees_the_same_metadata(shipped) -> None:
    onnx = pytest.importorskip("onnx")
    _, path = shipped
    model = onnx.load(str(path))
    props = {p.key: p.value for p in model.metadata_props}
    assert props == _props(path)
    assert "obs (N, 5)" in model.doc_string
    onnx.checker.check_model(model)


def test_the_metadata_comes_from_the_policy_file(shipped, tmp_path) -> None:
    """Another policy's metadata gives another ONNX metadata, and the graph still flies."""
    actor, _ = shipped
    meta = replace(actor.meta, max_roll_step_rad=0.05, source="a test", scenario_sha256="ab" * 32)
    other = SafeActor(actor.tensors(), meta)
    path = export_onnx(other, tmp_path / "other.onnx")
    m = _props(path)
    assert float(m["action_scale_rad_per_unit"]) == 0.05
    assert m["source"] == "a test" and m["scenario_sha256"] == "ab" * 32
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 5)).astype(np.float32)
    assert np.max(np.abs(onnx_actions(path, obs) - PolicyController(actor)(obs))) <= 1e-5


def test_an_actor_without_metadata_is_refused(tmp_path) -> None:
    class Bare:
        pass

    with pytest.raises(ValueError, match=r"no \.meta"):
        export_onnx(Bare(), tmp_path / "a.onnx")
    assert not (tmp_path / "a.onnx").exists()


def test_export_policy_writes_the_metadata(cli, tmp_path) -> None:
    out = tmp_path / "flip.onnx"
    run = cli("export-policy", "--onnx", str(out), "--json")
    assert run.code == 0, run.stderr
    assert run.json()["max_abs_diff_vs_torch"] <= 1e-5
    m = _props(out)
    assert json.loads(m["obs_names"]) == list(OBS_NAMES)
    assert m["policy_format"] == FORMAT
