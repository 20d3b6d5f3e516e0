"""The asymmetric actor-critic (learn/critic.py): the critic's state appended to the SB3 env's
observation, an actor that reads the observation only, a critic that reads all."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from conftest import baseline_action
from tetherperch.config import Scenario, load_scenario
from tetherperch.flip.env import CRITIC_NAMES, OBS_NAMES


def _rollout(env, steps: int, action: float):
    env.reset()
    out = []
    for _ in range(steps):
        out.append(env.step(np.full((env.num_envs, 1), action, dtype=np.float32)))
    return out


def test_observation_is_the_plain_one_followed_by_the_critic_state(paper: Scenario) -> None:
    from tetherperch.flip.sb3 import FlipSB3VecEnv

    plain = FlipSB3VecEnv(3, paper, seed=4, randomize=True)
    full = FlipSB3VecEnv(3, paper, seed=4, randomize=True, critic_state=True)
    k = len(OBS_NAMES)
    assert full.observation_space.shape == (k + len(CRITIC_NAMES),)
    for (o1, r1, d1, i1), (o2, r2, d2, i2) in zip(
        _rollout(plain, 520, baseline_action(paper)),
        _rollout(full, 520, baseline_action(paper)),
        strict=True,
    ):
        assert np.array_equal(o1, o2[:, :k]) and np.array_equal(r1, r2)
        assert np.array_equal(d1, d2)
        assert full.observation_space.contains(o2[0])
        for a, b in zip(i1, i2, strict=True):
            if "terminal_observation" in a:
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"][:k])


def test_critic_state_holds_time_r2_level_latch_and_draws(paper: Scenario) -> None:
    from tetherperch.flip.sb3 import FlipSB3VecEnv

    env = FlipSB3VecEnv(2, paper, seed=0, randomize=True, critic_state=True)
    env.reset()
    col = {name: 5 + i for i, name in enumerate(CRITIC_NAMES)}
    core = env.core
    t_max, dt = paper.flip.t_max_s, 1.0 / paper.flip.control_rate_hz
    disarmed_seen = False
    for step in range(1, 101):
        obs, _, done, infos = env.step(np.full((2, 1), baseline_action(paper), np.float32))
        assert not done.any()
        assert obs[:, col["time_fraction"]] == pytest.approx(step * dt / t_max, rel=1e-5)
        r2 = np.array([i["r2"] for i in infos])
        assert obs[:, col["r2_level"]] == pytest.approx(r2 / 30.0, rel=1e-5, abs=1e-6)
        assert np.array_equal(obs[:, col["r2_near_latched"]] == 1.0, core.r2_near)
        disarmed = np.array([i["disarmed"] for i in infos])
        assert np.array_equal(obs[:, col["disarmed"]] == 1.0, disarmed)
        disarmed_seen |= disarmed.any()
        assert np.allclose(obs[:, [col["y_true_m"], col["z_true_m"]]], core.state.pos_m, atol=1e-6)
        assert np.allclose(obs[:, col["roll_setpoint_rad"]], core.state.roll_setpoint_rad)
    assert disarmed_seen  # the baseline disarms by 2 s
    lc = paper.learn
    assert np.all(np.abs(obs[:, col["thrust_scale"]] - 1.0) <= lc.thrust_spread)
    assert np.all(np.abs(obs[:, col["free_length_scale"]] - 1.0) <= lc.free_length_spread)
    lag = obs[:, col["attitude_lag_s"]] * lc.attitude_lag_max_s
    assert np.all((lag >= lc.attitude_lag_min_s - 1e-7) & (lag <= lc.attitude_lag_max_s + 1e-7))
    assert core.disarm_time_s[0] == pytest.approx(1.24, abs=0.15)
    assert math.isfinite(float(obs.sum()))


@pytest.fixture(scope="module")
def asym_model(paper: Scenario):
    from stable_baselines3 import SAC

    from tetherperch.flip.sb3 import FlipSB3VecEnv
    from tetherperch.learn.critic import AsymmetricSACPolicy

    env = FlipSB3VecEnv(2, paper, seed=0, critic_state=True)
    return SAC(AsymmetricSACPolicy, env, policy_kwargs={"net_arch": [16, 16]}, seed=0)


def test_actor_reads_the_observation_only_and_the_critic_all(asym_model) -> None:
    pol = asym_model.policy
    rng = np.random.default_rng(0)
    obs = torch.as_tensor(rng.normal(size=(64, 5 + len(CRITIC_NAMES))), dtype=torch.float32)
    other = obs.clone()
    other[:, 5:] = torch.as_tensor(rng.normal(size=(64, len(CRITIC_NAMES))))
    with torch.no_grad():
        a = pol.actor(obs, deterministic=True)
        assert torch.equal(a, pol.actor(other, deterministic=True))
        assert torch.equal(a, pol.actor(obs[:, :5], deterministic=True))  # as flown
        q = pol.critic(obs, a)[0]
        assert not torch.allclose(q, pol.critic(other, a)[0])
    assert pol.actor.features_extractor.features_dim == 5
    assert pol.critic.features_extractor.features_dim == 5 + len(CRITIC_NAMES)


def test_asymmetric_policy_trains_loads_and_exports(tmp_path) -> None:
    from test_learn_train import TINY
    from tetherperch.learn.export import export_onnx, onnx_actions
    from tetherperch.learn.policy import FINAL_POLICY, PolicyController, load_actor
    from tetherperch.learn.train import train

    sc = load_scenario("paper", sets=[*TINY, "learn.critic_state=true"])
    res = train(sc, tmp_path / "run", timesteps=600, seed=1, progress=False, tensorboard=False)
    final = res.out / FINAL_POLICY  # the tiny model strikes: no best is kept (issue 19)
    actor = load_actor(final)  # trained on (5 + 13,), it flies on the 5
    assert actor.meta.hidden_units == (16, 16) and actor.obs_dim == 5
    ctrl = PolicyController.load(final)
    obs = np.random.default_rng(2).uniform(-1, 1, (32, 5)).astype(np.float32)
    longer = np.hstack([obs, np.ones((32, len(CRITIC_NAMES)), dtype=np.float32)])
    assert np.array_equal(ctrl(obs), ctrl(longer))
    path = export_onnx(actor, tmp_path / "a.onnx")
    assert np.max(np.abs(onnx_actions(path, obs) - ctrl(obs))) <= 1e-5
