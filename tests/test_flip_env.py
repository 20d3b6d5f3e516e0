"""The flip envs: gymnasium and SB3 checkers, batched == single, seeding, reward weights,
termination and failure causes, autoreset conventions."""

from __future__ import annotations

import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from conftest import baseline_action
from tetherperch.config import Scenario, load_scenario
from tetherperch.flip import ENV_ID, register_envs
from tetherperch.flip.dynamics import make_state, rest_position, rope_geometry
from tetherperch.flip.env import FlipCore, FlipEnv, FlipVectorEnv

register_envs()
BASELINE_ACTION = baseline_action(load_scenario("paper"))


def _actions(steps: int, n: int, seed: int = 1) -> np.ndarray:
    acts = np.random.default_rng(seed).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    acts[:, : n // 2] = BASELINE_ACTION  # half the envs live to t_max, half fail early
    return acts


def test_gymnasium_make_and_checkers() -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, FlipEnv)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["failure"] == ""


def test_make_vec_is_the_native_vector_env() -> None:
    venv = gym.make_vec(ENV_ID, num_envs=16, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, FlipVectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (16, 5) and venv.observation_space.contains(obs)
    obs, reward, term, trunc, info = venv.step(venv.action_space.sample())
    assert reward.shape == term.shape == trunc.shape == (16,)
    assert info["r1"].shape == (16,) and info["_r1"].all()
    assert set(info["failure"]) <= {
        "",
        "capstan_slip",
        "branch_collision",
        "propeller_tether",
        "body_tether",
    }


def test_vector_env_matches_single_envs_step_for_step(paper: Scenario) -> None:
    n, steps = 4, 520  # past t_max: autoresets included
    acts = _actions(steps, n)
    venv = FlipVectorEnv(n, paper)
    obs_v, _ = venv.reset(seed=11)
    singles = [FlipEnv(paper) for _ in range(n)]
    obs_s = np.stack([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    assert np.array_equal(obs_v, obs_s)
    again = [False] * n
    ends = 0
    for k in range(steps):
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(acts[k])
        for i, e in enumerate(singles):
            if again[i]:  # next-step autoreset: this step resets the env
                o, r, te, tr = e.reset()[0], 0.0, False, False
            else:
                o, r, te, tr, inf = e.step(acts[k, i])
                assert info_v["failure"][i] == inf["failure"]
                assert info_v["r1"][i] == inf["r1"] and info_v["r2"][i] == inf["r2"]
            again[i] = te or tr
            ends += te or tr
            assert np.array_equal(o, obs_v[i]) and r == rew_v[i]
            assert (te, tr) == (term_v[i], trunc_v[i])
    assert ends >= n  # every env ended at least once


def test_sb3_vec_env_matches_dummy_vec_env(paper: Scenario) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from tetherperch.flip.sb3 import FlipSB3VecEnv

    n, steps = 2, 505
    acts = _actions(steps, n, seed=2)
    ref = DummyVecEnv([lambda: FlipEnv(paper) for _ in range(n)])
    ref.seed(5)
    ours = FlipSB3VecEnv(n, paper, seed=5)
    assert np.array_equal(ref.reset(), ours.reset())
    saw_trunc = saw_term = False
    for k in range(steps):
        o1, r1, d1, i1 = ref.step(acts[k])
        o2, r2, d2, i2 = ours.step(acts[k])
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        for a, b in zip(i1, i2, strict=True):
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
                saw_trunc |= b["TimeLimit.truncated"]
                saw_term |= not b["TimeLimit.truncated"]
            assert a["failure"] == b["failure"] and a["r1"] == b["r1"]
    assert saw_trunc and saw_term


def test_reward_weights_at_run_time(paper: Scenario) -> None:
    from tetherperch.flip.sb3 import FlipSB3VecEnv

    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.unwrapped.set_reward_weights(0.2, 0.8)
    _, r, _, _, info = env.step(np.array([BASELINE_ACTION], dtype=np.float32))
    assert r == pytest.approx(0.2 * info["r1"] + 0.8 * info["r2"])
    env.set_wrapper_attr("reward_weights", (0.0, 1.0))
    assert env.get_wrapper_attr("reward_weights") == (0.0, 1.0)
    _, r, _, _, info = env.step(np.array([BASELINE_ACTION], dtype=np.float32))
    assert r == pytest.approx(info["r2"])

    venv = FlipVectorEnv(3, paper)
    venv.reset(seed=0)
    venv.call("set_reward_weights", 0.5, 0.5)
    venv.set_attr("reward_weights", [(1.0, 0.0), (0.0, 1.0), (0.5, 0.5)])
    assert venv.get_attr("reward_weights") == ((1.0, 0.0), (0.0, 1.0), (0.5, 0.5))
    _, r, _, _, info = venv.step(np.full((3, 1), BASELINE_ACTION, dtype=np.float32))
    assert r == pytest.approx([info["r1"][0], info["r2"][1], 0.5 * (info["r1"][2] + info["r2"][2])])

    sb3 = FlipSB3VecEnv(3, paper, seed=0)
    sb3.reset()
    sb3.env_method("set_reward_weights", 0.2, 0.8)
    sb3.set_attr("reward_weights", (1.0, 0.0), indices=[1])
    assert sb3.get_attr("reward_weights") == [(0.2, 0.8), (1.0, 0.0), (0.2, 0.8)]
    _, r, _, infos = sb3.step(np.full((3, 1), BASELINE_ACTION, dtype=np.float32))
    assert r[1] == pytest.approx(infos[1]["r1"])
    assert r[0] == pytest.approx(0.2 * infos[0]["r1"] + 0.8 * infos[0]["r2"], rel=1e-6)


def test_same_seed_same_trajectory_other_seed_other(paper: Scenario) -> None:
    def run(seed: int) -> np.ndarray:
        env = FlipEnv(paper)
        out = [env.reset(seed=seed)[0]]
        for a in _actions(60, 1, seed=9)[:, 0]:
            out.append(env.step(np.full(1, 0.3, dtype=np.float32) * 0 + a)[0])
        return np.array(out)

    assert np.array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


def test_observation_noise_is_gaussian_on_position_only(paper: Scenario) -> None:
    core = FlipCore(paper, 4096)
    obs = core.reset(seeds=list(range(4096)))
    err = obs[:, :2] - core.state.pos_m
    sigma = paper.flip.position_noise_std_m
    assert np.std(err, axis=0) == pytest.approx([sigma, sigma], rel=0.05)
    assert np.abs(np.mean(err, axis=0)).max() < 4 * sigma / math.sqrt(4096)
    assert np.allclose(obs[:, 2], core.state.roll_rad, atol=1e-6)
    assert np.allclose(obs[:, 3:], core.state.vel_mps, atol=1e-6)
    quiet = FlipCore(paper.with_values(flip={"position_noise_std_m": 0.0}), 8)
    obs = quiet.reset(seeds=list(range(8)))
    assert np.allclose(obs[:, :2], quiet.state.pos_m, atol=1e-6)


def test_action_is_clipped_and_scaled(paper: Scenario) -> None:
    a, b = FlipCore(paper, 1), FlipCore(paper, 1)
    a.reset(seeds=[0])
    b.reset(seeds=[0])
    a.step(np.array([5.0]))
    b.step(np.array([1.0]))
    assert (
        a.state.roll_setpoint_rad[0]
        == b.state.roll_setpoint_rad[0]
        == pytest.approx(paper.flip.max_roll_step_rad)
    )
    with pytest.raises(ValueError, match="finite"):
        a.step(np.array([np.nan]))


def test_episode_runs_to_t_max_and_disarms(paper: Scenario) -> None:
    env = FlipEnv(paper)
    env.reset(seed=0)
    p = env.core.params
    target = env.core.target[0].copy()
    # the final point: hanging upside down from the +y side of the branch (the rope unwound)
    assert target == pytest.approx(rest_position(p, env.core.state.rope_budget_m)[0])
    assert target[0] == p.branch_radius_m
    steps, disarmed_at, tail = 0, None, []
    while True:
        _, _, term, trunc, info = env.step(np.array([BASELINE_ACTION], dtype=np.float32))
        steps += 1
        if info["disarmed"] and disarmed_at is None:
            disarmed_at = info["time_s"]
            assert env.core.state.thrust_n[0] == 0.0  # thrust cut at the disarm
            assert np.linalg.norm(env.core.state.pos_m[0] - target) < 0.15
        s = env.core.state
        if s.time_s[0] > paper.flip.t_max_s - 4.0:  # the last 4 s (two swing periods)
            attach = s.pos_m - p.attach_offset_m * np.array(
                [[-math.sin(s.roll_rad[0]), math.cos(s.roll_rad[0])]]
            )
            _, _, _, n = rope_geometry(attach, s.tangent_angle_rad, p.branch_radius_m)
            tail.append(
                (s.pos_m[0, 0], s.pos_m[0, 1], s.roll_rad[0], math.atan2(n[0, 0], -n[0, 1]))
            )
        if term or trunc:
            break
    assert (term, trunc) == (False, True)
    assert steps == round(paper.flip.t_max_s * paper.flip.control_rate_hz)
    assert disarmed_at is not None and disarmed_at < paper.flip.t_i_s
    # hanging, disarmed: a small swing, upside down, about the point under the +y side of the
    # branch, its roll following the rope (body z along it, away from the branch)
    y, z, roll, rope_angle = np.array(tail).T
    assert 0.5 * (y.min() + y.max()) == pytest.approx(p.branch_radius_m, abs=0.01)
    assert 0.5 * (roll.min() + roll.max()) == pytest.approx(math.pi, abs=0.1)
    assert np.abs(roll - math.pi - rope_angle).max() < 0.05
    assert z.max() < -0.6


def _fails_with(core: FlipCore, action: float, expected: str, max_steps: int = 100) -> None:
    for _ in range(max_steps):
        _, _, term, trunc, info = core.step(np.array([action]))
        if term[0] or trunc[0]:
            break
    assert term[0] and not trunc[0]
    assert core.scenario is not None
    from tetherperch.flip.checks import FAILURE_CAUSES

    assert FAILURE_CAUSES[int(info["failure"][0])] == expected


def test_each_failure_cause_ends_the_episode(paper: Scenario) -> None:
    # no roll: the swing overtakes the drone, the tether sweeps into a rotor disc
    core = FlipCore(paper, 1)
    core.reset(seeds=[0])
    _fails_with(core, 0.0, "propeller_tether")
    # one wrap on a slippery branch cannot hold the drone's weight
    weak = FlipCore(paper.with_values(tether={"wraps": 1, "friction_coefficient": 0.05}), 1)
    weak.reset(seeds=[0])
    _fails_with(weak, BASELINE_ACTION, "capstan_slip")
    # constructed states: rolled far back (tether across the centre plate), and slack
    # rope falling onto the branch
    core.reset(seeds=[0])
    core.state = make_state(core.params, [[-0.8, 0.0]], roll_rad=-1.3, roll_setpoint_rad=-1.3)
    _fails_with(core, 0.0, "body_tether", 1)
    core.reset(seeds=[0])
    core.state = make_state(core.params, [[0.0, 0.25]], roll_rad=0.0, slack_m=0.5, thrust_n=0.0)
    _fails_with(core, 0.0, "branch_collision", 20)


def test_import_tetherperch_stays_light() -> None:
    code = (
        "import sys, tetherperch, tetherperch.flip.env, tetherperch.flip.evaluate; "
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
