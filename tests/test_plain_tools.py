"""docs/flip.md's recipes load the shipped policy with plain tools (numpy + safetensors, or
onnxruntime alone) and compute the same actions as tetherperch's PolicyController."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from tetherperch.learn.policy import PolicyController

DOC = ROOT / "docs" / "flip.md"
SRC = ROOT / "src"

# The child may import neither tetherperch (not on its path) nor torch or SB3 (blocked).
PRELUDE = """
import importlib.abc, importlib.util, json, sys
sys.path[:] = json.loads({paths!r})
assert importlib.util.find_spec("tetherperch") is None, "tetherperch is importable"
class _Blocked(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in {{"tetherperch", "torch", "stable_baselines3"}}:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked by the test)")
        return None
sys.meta_path.insert(0, _Blocked())
"""
EPILOGUE = """
import numpy as _np
_np.save(sys.argv[2], act(_np.load(sys.argv[1])))
print(json.dumps(sorted(m for m in sys.modules if m.partition(".")[0] in
      {"tetherperch", "torch", "stable_baselines3"})))
"""


def doc_block(tool: str) -> str:
    """The python block after ``<!-- run by tests/test_plain_tools.py: TOOL -->``."""
    pattern = rf"<!-- run by tests/test_plain_tools.py: {re.escape(tool)} -->\n```python\n(.*?)```"
    found = re.findall(pattern, DOC.read_text(), flags=re.S)
    assert len(found) == 1, f"docs/flip.md: expected one block for {tool!r}"
    return found[0]


def _child_path() -> list[str]:
    """This interpreter's path without src/ or the working folder (no .pth is read: -S)."""
    keep = [p for p in sys.path if p and Path(p).resolve() != SRC.resolve()]
    return [p for p in keep if Path(p).resolve() != ROOT.resolve() and "tests" not in Path(p).parts]


def run_recipe(code: str, obs: np.ndarray, cwd: Path, tmp: Path) -> np.ndarray:
    """Run ``code`` isolated (``python -I -S``) in ``cwd``: its ``act(obs)``."""
    script = tmp / "recipe.py"
    prelude = PRELUDE.format(paths=json.dumps(_child_path()))
    script.write_text(prelude + "\n" + code + "\n" + textwrap.dedent(EPILOGUE))
    np.save(tmp / "obs.npy", obs)
    proc = subprocess.run(
        [sys.executable, "-I", "-S", str(script), str(tmp / "obs.npy"), str(tmp / "act.npy")],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []  # none of them was loaded
    return np.load(tmp / "act.npy")


# Two float32 forward passes that sum in different orders (the recipe's numpy, torch) agree
# to a few ulps of the output layer's sum |W||h| + |b|, which reaches tens where the hidden
# units are large: that bound per observation, derived from the shipped weights, and never
# above the 1e-5 of the ONNX export's parity (issue 19).
ULPS = 4
PARITY = 1e-5


def _allowed(obs: np.ndarray) -> np.ndarray:
    """Per observation: ULPS float32 ulps of the output layer's sum of magnitudes, capped."""
    from safetensors.numpy import load_file

    from tetherperch.learn.policy import shipped_policy_path

    w = {k: v.astype(np.float64) for k, v in load_file(shipped_policy_path()).items()}
    h = obs.astype(np.float64)
    for i in sorted({int(k.split(".")[1]) for k in w if k.startswith("latent_pi.")}):
        h = np.maximum(h @ w[f"latent_pi.{i}.weight"].T + w[f"latent_pi.{i}.bias"], 0.0)
    size = np.abs(h) @ np.abs(w["mu.weight"].T) + np.abs(w["mu.bias"])
    return np.minimum(ULPS * np.finfo(np.float32).eps * size[:, 0], PARITY)


@pytest.fixture(scope="module")
def observations() -> tuple[np.ndarray, np.ndarray]:
    """Observations along flown flips (baseline and policy, randomised) and uniform over the
    policy's observation bounds, each (N, 5) float32."""
    from tetherperch.config import load_scenario
    from tetherperch.flip.baseline import BaselineController
    from tetherperch.flip.env import FlipCore

    policy = PolicyController.load()
    sc = load_scenario("paper")
    flown = []
    for ctrl in (BaselineController.from_scenario(sc), policy):
        core = FlipCore(sc, 8, randomize=True)
        obs = core.reset(seeds=list(range(8)))
        for _ in range(150):
            flown.append(obs)
            obs = core.step(ctrl(obs))[0]
    lo, hi = np.array(policy.actor.meta.obs_low), np.array(policy.actor.meta.obs_high)
    wide = np.random.default_rng(0).uniform(lo, hi, (512, 5))
    return np.vstack(flown).astype(np.float32), wide.astype(np.float32)


def _check(recipe, observations) -> None:
    """The recipe's actions against PolicyController's."""
    flown, wide = observations
    got = recipe(np.vstack([flown, wide]))
    want = PolicyController.load()(np.vstack([flown, wide]))
    assert got.shape == want.shape == (len(flown) + len(wide), 1)
    err = np.abs(got - want)[:, 0]
    assert np.all(err <= _allowed(np.vstack([flown, wide])))
    assert np.ptp(want[: len(flown)]) > 0.5  # the observations ask for different actions


def test_the_numpy_recipe_is_the_policy_controller(observations, tmp_path) -> None:
    code = doc_block("numpy + safetensors")
    _check(lambda obs: run_recipe(code, obs, ROOT, tmp_path), observations)


def test_the_onnx_recipe_is_the_policy_controller(observations, tmp_path) -> None:
    from tetherperch.learn.export import export_onnx
    from tetherperch.learn.policy import load_actor

    work = tmp_path / "work"
    work.mkdir()
    export_onnx(load_actor(None), work / "flip.onnx")
    code = doc_block("onnxruntime")
    _check(lambda obs: run_recipe(code, obs, work, tmp_path), observations)


def test_the_child_cannot_import_tetherperch(tmp_path) -> None:
    """The isolation the recipes run in is real: the same child fails on ``import tetherperch``
    and on ``import torch``."""
    for name in ("tetherperch", "torch"):
        code = f"import {name}\ndef act(obs):\n    return obs\n"
        script = tmp_path / "probe.py"
        script.write_text(PRELUDE.format(paths=json.dumps(_child_path())) + code)
        proc = subprocess.run(
            [sys.executable, "-I", "-S", str(script)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode != 0 and "ModuleNotFoundError" in proc.stderr, name
