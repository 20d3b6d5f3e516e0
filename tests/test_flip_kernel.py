"""The flip's compiled step replays the golden trajectories bit for bit (issue 19).

``tests/data/flip_golden.npz`` was recorded by ``benchmarks/flip_golden.py`` from the numpy
implementation the compiled kernel (``flip.kernel``) replaced. Every output must be the same
bits (dtype, shape and bytes, directly or through SHA-1 digests): the shipped policy's card
is re-evaluated and training re-creates it weight for weight, so a 1-ulp change is a failure.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from tetherperch.config import Scenario, load_scenario
from tetherperch.flip import ENV_ID, register_envs
from tetherperch.flip.checks import check_failures
from tetherperch.flip.dynamics import FlipParams, FlipState, step
from tetherperch.flip.env import FlipCore, FlipVectorEnv

GOLDEN = Path(__file__).parent / "data" / "flip_golden.npz"
# The goldens hold a dropped frame's position (recorded before learn.dropout_position); the
# predicted position has its own tests (tests/test_learn_randomize.py).
HELD = "learn.dropout_position=held"


@pytest.fixture(scope="module")
def paper() -> Scenario:
    """The paper preset as the goldens were recorded: dropped frames held."""
    return load_scenario("paper", sets=[HELD])


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def digest(a) -> np.ndarray:
    """SHA-1 of an array's dtype, shape and bytes (as benchmarks/flip_golden.py)."""
    a = np.ascontiguousarray(a)
    if a.dtype == object:
        a = a.astype(str)
    h = hashlib.sha1(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return np.frombuffer(h.digest(), dtype=np.uint8).copy()


def same_bits(a, b) -> bool:
    """Equal dtype, shape and bytes (NaN included: np.array_equal says NaN != NaN)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _first_mismatch(got: np.ndarray, want: np.ndarray, names) -> str:
    bad = np.argwhere(np.any(got != want, axis=-1))
    t, j = bad[0][:2] if bad.shape[1] >= 2 else (bad[0][0], 0)
    return f"{len(bad)} digests differ; first at step {t}, output {names[j]!r}"


def _core_arrays(core: FlipCore, out, g) -> list[np.ndarray]:
    obs, reward, term, trunc, info = out
    s = core.state
    return [
        obs,
        reward,
        term,
        trunc,
        *(info[str(k)] for k in g["info_keys"]),
        *(getattr(s, str(f)) for f in g["state_fields"]),
        core.energy_j,
        core.peak_tension_n,
        core.disarm_time_s,
        core.r2_near,
        core.critic_state(),
    ]


def _replay_core(g, key: str, n: int, rand: bool, paper: Scenario, acts, seeds, full=None):
    core = FlipCore(paper, n, rand)
    obs = core.reset(seeds=[int(s) for s in seeds])
    first = [digest(obs), *(digest(getattr(core.state, str(f))) for f in g["state_fields"])]
    first.append(digest(core.critic_state()))
    assert np.array_equal(np.array(first), g[f"{key}/first"]), f"{key}: reset differs"
    names = [str(x) for x in g["core_names"]]
    dig = np.empty_like(g[f"{key}/digests"])
    for t in range(acts.shape[0]):
        out = core.step(acts[t])
        arrays = [np.array(x, copy=True) for x in _core_arrays(core, out, g)]
        done = out[2] | out[3]
        reset_obs = core.reset(done) if done.any() else np.zeros((0, 5), dtype=np.float32)
        arrays.append(reset_obs)
        dig[t] = [digest(x) for x in arrays]
        if full is not None:
            for j, name in enumerate(names[:-1]):
                want = g[f"{key}/full/{name}"][t]
                assert same_bits(arrays[j], want), f"{key}: step {t}, {name}"
    want = g[f"{key}/digests"]
    assert np.array_equal(dig, want), f"{key}: " + _first_mismatch(dig, want, names)


@pytest.mark.parametrize("rand", [False, True], ids=["nominal", "rand"])
@pytest.mark.parametrize("n", [1, 16, 257, 4096])
def test_core_replays_golden(golden, paper: Scenario, n: int, rand: bool) -> None:
    key = f"core/n{n}/{'rand' if rand else 'nominal'}"
    acts, seeds = golden[f"core/n{n}/actions"], golden[f"core/n{n}/seeds"]
    _replay_core(golden, key, n, rand, paper, acts, seeds, full=n == 1 or None)


@pytest.mark.parametrize("rand", [False, True], ids=["nominal", "rand"])
def test_baseline_episodes_replay_golden(golden, paper: Scenario, rand: bool) -> None:
    # the baseline arrives and disarms: the hanging, thrust-off paths
    key = f"baseline/n16/{'rand' if rand else 'nominal'}"
    _replay_core(golden, key, 16, rand, paper, golden[f"{key}/actions"], golden[f"{key}/seeds"])


@pytest.mark.parametrize("rand", [False, True], ids=["nominal", "rand"])
def test_gym_env_replays_golden(golden, paper: Scenario, rand: bool) -> None:
    register_envs()
    key = f"env/{'rand' if rand else 'nominal'}"
    env = gym.make(ENV_ID, scenario=paper, randomize=rand)
    acts = golden[f"{key}/actions"]
    obs0, _ = env.reset(seed=42)
    names = ("obs", "reward", "terminated", "truncated", *(str(k) for k in golden["env_info"]))
    rows: dict[str, list] = {k: [] for k in names}
    resets = [obs0]
    for t in range(acts.shape[0]):
        obs, reward, term, trunc, info = env.step(acts[t])
        assert type(reward) is float and type(term) is bool and type(trunc) is bool
        for k, v in zip(names, (obs, reward, term, trunc), strict=False):
            rows[k].append(v)
        for k in names[4:]:
            rows[k].append(info[k])
        if term or trunc:
            resets.append(env.reset()[0])
    env.close()
    for k in names:
        assert same_bits(np.array(rows[k]), golden[f"{key}/{k}"]), f"{key}: {k}"
    assert same_bits(np.array(resets), golden[f"{key}/reset_obs"])


@pytest.mark.parametrize("rand", [False, True], ids=["nominal", "rand"])
def test_vector_env_replays_golden(golden, paper: Scenario, rand: bool) -> None:
    key = f"vec/{'rand' if rand else 'nominal'}"
    venv = FlipVectorEnv(16, paper, randomize=rand)
    obs, _ = venv.reset(seed=3)
    assert np.array_equal(digest(obs), golden[f"{key}/first"][0])
    acts = golden[f"{key}/actions"]
    dig = np.empty_like(golden[f"{key}/digests"])
    for t in range(acts.shape[0]):
        obs, reward, term, trunc, infos = venv.step(acts[t])
        row = [digest(obs), digest(reward), digest(term), digest(trunc)]
        dig[t] = row + [digest(infos[str(k)]) for k in golden["info_keys"]]
    want = golden[f"{key}/digests"]
    names = ["obs", "reward", "terminated", "truncated", *(str(k) for k in golden["info_keys"])]
    assert np.array_equal(dig, want), f"{key}: " + _first_mismatch(dig, want, names)


def test_dynamics_and_checks_replay_golden(golden, paper: Scenario) -> None:
    # odd states: any angle round the branch, any roll, thrust and slack, some disarmed
    p = FlipParams.from_scenario(paper)
    fields = [str(f) for f in golden["state_fields"]]
    state = FlipState(**{f: golden[f"dyn/start/{f}"] for f in fields})
    action = golden["dyn/action"]
    dig = []
    for _ in range(30):
        state = step(p, state, action)
        dig.append([digest(getattr(state, f)) for f in fields] + [digest(check_failures(p, state))])
    want = golden["dyn/digests"]
    got = np.array(dig)
    assert np.array_equal(got, want), _first_mismatch(got, want, [*fields, "check_failures"])


_PLAIN_PYTHON = """
import numpy as np
from tetherperch.config import load_scenario
from tetherperch.flip.env import FlipCore
with np.load({path!r}, allow_pickle=False) as g:
    acts, seeds = g["core/n1/actions"], g["core/n1/seeds"]
    want = g["core/n1/rand/full/obs"], g["core/n1/rand/full/reward"]
core = FlipCore(load_scenario("paper", sets=[{held!r}]), 1, randomize=True)
core.reset(seeds=[int(s) for s in seeds])
for t in range(60):
    obs, reward, term, trunc, _ = core.step(acts[t])
    assert obs.tobytes() == want[0][t].tobytes() and reward.tobytes() == want[1][t].tobytes(), t
    if term[0] or trunc[0]:
        core.reset(term | trunc)
"""


def test_plain_python_kernel_gives_the_same_bits() -> None:
    # NUMBA_DISABLE_JIT=1 runs the kernel as Python (for debugging): the same numbers
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    code = _PLAIN_PYTHON.format(path=str(GOLDEN), held=HELD)
    subprocess.run([sys.executable, "-W", "ignore", "-c", code], check=True, env=env)


def test_a_core_compiles_nothing_until_it_steps() -> None:
    # the kernel compiles (and numba is imported) at the first reset or step, not before
    code = (
        "import sys; from tetherperch.config import load_scenario; "
        "from tetherperch.flip.env import FlipCore; "
        "c = FlipCore(load_scenario('paper'), 3); c.state, c.critic_state(); "
        "assert 'numba' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def _run_rows(sc: Scenario, seeds: np.ndarray, acts: np.ndarray) -> list[np.ndarray]:
    """Every step's observations, rewards, flags and state of a core of ``seeds`` (one env
    each) under ``acts`` (T, N), with same-step autoresets."""
    core = FlipCore(sc, seeds.size, True)
    rows = [core.reset(seeds=[int(s) for s in seeds])]
    for a in acts:
        obs, reward, term, trunc, info = core.step(a)
        s = core.state
        rows += [obs, reward, term, trunc, info["tension_n"], s.pos_m, s.vel_mps, s.roll_rad]
        rows += [s.tangent_angle_rad, s.free_length_m, core.critic_state()]
        done = term | trunc
        again = np.full((seeds.size, 5), np.nan, dtype=np.float32)  # the reset envs' obs
        if done.any():
            again[done] = core.reset(done)
        rows.append(again)
    return [np.array(r, copy=True) for r in rows]


def test_an_envs_bits_do_not_depend_on_its_batch_block_or_thread_count(paper: Scenario) -> None:
    """The sub-steps run a block of envs in turn (flip.kernel.BLOCK) and big batches over
    numba's threads: an env's numbers must be its own, wherever it sits."""
    import numba

    from tetherperch.flip import kernel

    n = kernel.PARALLEL_MIN_ENVS + kernel.BLOCK + 3  # parallel, with a partial block
    seeds = np.arange(n) + 900
    acts = np.random.default_rng(11).uniform(-1.0, 1.0, (60, n)).astype(np.float32)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one_thread = _run_rows(paper, seeds, acts)
    finally:
        numba.set_num_threads(before)
    many = _run_rows(paper, seeds, acts)
    assert all(same_bits(a, b) for a, b in zip(one_thread, many, strict=True))
    # rows across a block's edge, as a batch of their own and one env at a time
    pick = np.arange(kernel.BLOCK - 3, kernel.BLOCK + 4)
    alone = [_run_rows(paper, seeds[[j]], acts[:, [j]]) for j in pick]
    small = _run_rows(paper, seeds[pick], acts[:, pick])
    for k, j in enumerate(pick):
        for a, b, c in zip(small, many, alone[k], strict=True):
            assert same_bits(a[k], b[j]) and same_bits(a[k], c[0])
