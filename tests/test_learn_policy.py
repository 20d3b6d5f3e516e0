"""The shipped policy: a small batch against the baseline (final weights), `flip --controller
policy|both`, ONNX export matching torch to 1e-5, bad policy paths."""

from __future__ import annotations

import numpy as np
import pytest

from tetherperch.config import Scenario
from tetherperch.errors import UserError

EPISODES = 500  # the model card's batch: one batched evaluation, seconds


@pytest.fixture(scope="module")
def evals(paper: Scenario):
    from tetherperch.report.flip_outputs import evaluate

    nominal = evaluate(paper, "both", EPISODES, seed=0)
    rand = evaluate(paper, "both", EPISODES, seed=0, randomize=True)
    return nominal, rand


def test_shipped_policy_success_and_safety(evals) -> None:
    nominal, rand = evals
    b, p = nominal["baseline"], nominal["policy"]
    assert p.reward_weights == b.reward_weights == (0.2, 0.8)  # scored alike
    assert p.success_rate >= b.success_rate
    assert p.failures["propeller_tether"] == 0
    assert rand["policy"].success_rate >= 0.99  # issue 4's target (card: 99.8 %)


def test_shipped_policy_never_strikes_a_propeller(evals) -> None:
    """Issue 4: no propeller strike in the card's 500 + 500 episodes."""
    nominal, rand = evals
    assert nominal["policy"].failures["propeller_tether"] == 0
    assert rand["policy"].failures["propeller_tether"] == 0


def test_shipped_policy_never_strikes_in_ten_thousand_randomised_flips(paper) -> None:
    """Issue 19: `flip --controller policy --randomize --episodes 10000` has no strike (a
    strike is a crash), and the 99 % randomised success holds on those 10 000 too."""
    from tetherperch.report.flip_outputs import evaluate

    ev = evaluate(paper, "policy", 10_000, seed=0, randomize=True)["policy"]
    assert ev.failures["propeller_tether"] == 0
    assert ev.success_rate >= 0.99


def test_shipped_policy_matches_its_model_card(evals) -> None:
    import json

    from tetherperch.learn.policy import shipped_policy_path

    card = json.loads(shipped_policy_path().with_name("flip_sac.json").read_text())
    nominal, rand = evals
    for ev, key in ((nominal, "nominal"), (rand, "randomised")):
        want = card["table"][key]["policy"]
        got = ev["policy"]
        assert want["controller"] == got.controller == "policy"  # not the run's temp folder
        assert got.mean_return == pytest.approx(want["mean_return"], rel=1e-6)
        assert got.success_rate == want["success_rate"]
        assert got.mean_energy_j == pytest.approx(want["mean_energy_j"], rel=1e-6)


def test_shipped_policy_energy_target(evals) -> None:
    """Issue 4: energy to disarm at most 0.9x the baseline's (card: 0.860x)."""
    nominal, _ = evals
    assert nominal["policy"].mean_energy_j <= 0.9 * nominal["baseline"].mean_energy_j


def test_shipped_policy_return_target(evals) -> None:
    """Issue 4: mean return at least 1.18x the baseline's, final weights (card: 1.192x)."""
    nominal, _ = evals
    assert nominal["policy"].mean_return >= 1.18 * nominal["baseline"].mean_return


def test_flip_both_json(cli, tmp_path) -> None:
    r = cli("flip", "--controller", "both", "--episodes", "8", "--json", "--out", str(tmp_path))
    assert r.code == 0, r.stderr
    d = r.json()
    assert set(d) == {"baseline", "policy", "ratios"}
    for k in ("success_rate", "mean_return", "mean_energy_j", "failures", "reward_weights"):
        assert k in d["baseline"] and k in d["policy"]
    assert d["policy"]["controller"] == "policy" and d["baseline"]["reward_weights"] == [0.2, 0.8]
    assert d["ratios"]["mean_return"] == pytest.approx(
        d["policy"]["mean_return"] / d["baseline"]["mean_return"]
    )
    assert (tmp_path / "flip_fig7_baseline_vs_policy.png").is_file()


def test_onnx_matches_torch(tmp_path) -> None:
    from tetherperch.learn.export import export_onnx, onnx_actions
    from tetherperch.learn.policy import PolicyController, load_actor

    actor = load_actor(None)
    path = export_onnx(actor, tmp_path / "flip.onnx")
    rng = np.random.default_rng(1)
    obs = rng.uniform(actor.meta.obs_low, actor.meta.obs_high, (512, 5)).astype(np.float32)
    torch_a = PolicyController(actor)(obs)
    onnx_a = onnx_actions(path, obs)
    assert onnx_a.shape == (512, 1)
    assert np.max(np.abs(onnx_a - torch_a)) <= 1e-5


def test_bad_policy_paths(cli, tmp_path) -> None:
    from tetherperch.learn.policy import PolicyController

    with pytest.raises(UserError, match="no such file"):
        PolicyController.load(tmp_path / "missing.safetensors")
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(UserError, match="unpickles code when opened, so it is not read"):
        PolicyController.load(junk)
    r = cli("flip", "--controller", f"policy:{junk}", "--episodes", "2")
    assert r.code == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "junk.zip" in r.stderr
    r = cli("flip", "--controller", "polic", "--episodes", "2")
    assert r.code == 2 and "--controller 'polic'" in r.stderr
    out = tmp_path / "o"
    r = cli("export-policy", "--onnx", str(tmp_path / "nodir" / "a.onnx"))
    assert r.code == 2 and "--onnx" in r.stderr and "Traceback" not in r.stderr
    r = cli("export-policy", "--onnx", str(tmp_path / "a.txt"))
    assert r.code == 2 and "expected a file name ending in .onnx" in r.stderr
    r = cli("export-policy", "--onnx", str(tmp_path / "a.onnx"), "--policy", str(junk))
    assert r.code == 2 and "--policy" in r.stderr and not (tmp_path / "a.onnx").exists()
    assert not out.exists()


def test_a_loaded_policys_weights_sit_in_fresh_aligned_memory(tmp_path) -> None:
    """BLAS rounds by the alignment of its operands: the same weights loaded at another
    offset flew the paper's plan to another peak tension (40.04402327 against 40.04402382 N,
    a metadata 24 bytes longer). load_policy copies them into torch's own 64-byte-aligned
    memory, wherever the file (and safetensors' copy) put them, so a flight depends on the
    weights alone: the same flips whatever the metadata's length."""
    from dataclasses import replace

    from tetherperch.config import load_scenario
    from tetherperch.flip.evaluate import evaluate_controller
    from tetherperch.learn.policy import PolicyController
    from tetherperch.learn.weights import load_policy, save_policy

    shipped = PolicyController.load().actor
    sc = load_scenario("paper")
    results = []
    for pad in range(0, 64, 8):  # safetensors pads its header to 8 bytes
        meta = replace(shipped.meta, source=shipped.meta.source + " " * pad)
        actor = load_policy(save_policy(shipped.tensors(), meta, tmp_path / f"p{pad}.st"))
        assert all(t.data_ptr() % 64 == 0 for t in actor.state_dict().values())
        ev = evaluate_controller(sc, PolicyController(actor), 16, 7, record=None, randomize=True)
        results.append((ev.mean_return, ev.mean_energy_j, ev.mean_time_to_disarm_s))
    assert all(r == results[0] for r in results)
