"""The flip replay buffer: the disarmed tail folds into the disarm transition exactly, hanging
transitions are never sampled, weights re-label every stored reward."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from tetherperch.learn.buffer import RelabelReplayBuffer

OBS = gym.spaces.Box(-10, 10, (5,), np.float32)
ACT = gym.spaces.Box(-1, 1, (1,), np.float32)


def _info(r1, r2, disarmed):
    return {"r1": r1, "r2": r2, "disarmed": disarmed, "TimeLimit.truncated": False}


def test_tail_folds_into_the_disarm_step() -> None:
    g = 0.9
    buf = RelabelReplayBuffer(100, OBS, ACT, device="cpu", n_envs=1, gamma=g, reward_scale=2.0)
    buf.set_weights(0.5, 0.5)
    o, a = np.zeros((1, 5), np.float32), np.zeros((1, 1), np.float32)
    seq = [(1.0, 2.0, False), (3.0, 4.0, True), (5.0, 6.0, True), (7.0, 8.0, True)]
    for k, (r1, r2, dis) in enumerate(seq):
        done = np.array([k == len(seq) - 1])
        buf.add(o, o, a, np.zeros(1), done, [_info(r1, r2, dis)])
    tail1 = g * 5.0 + g * g * 7.0
    tail2 = g * 6.0 + g * g * 8.0
    want = 2.0 * (0.5 * (3.0 + tail1) + 0.5 * (4.0 + tail2))
    assert np.isclose(buf.rewards[1, 0], want)
    assert buf.dones[1, 0] == 1.0  # terminal: the tail is in the reward
    assert list(buf.valid[:4, 0]) == [True, True, False, False]
    batch = buf.sample(64)
    r = batch.rewards.numpy().ravel()
    assert np.all(np.isclose(r, 3.0) | np.isclose(r, want))
    buf.set_weights(1.0, 0.0)  # relabel keeps the tail
    assert np.isclose(buf.rewards[1, 0], 2.0 * (3.0 + tail1))


def test_undiscounted_tail_is_the_scored_sum_of_the_hanging_rewards(paper) -> None:
    # learn.tail_discount = 1 (the default): the disarm transition carries the hanging
    # rewards exactly as the score sums them, so its R1 + R2 parts add up to the episode's.
    assert paper.learn.tail_discount == 1.0 and paper.learn.fold_disarmed_tail is True
    buf = RelabelReplayBuffer(100, OBS, ACT, device="cpu", n_envs=1, gamma=1.0)
    buf.set_weights(0.2, 0.8)
    o, a = np.zeros((1, 5), np.float32), np.zeros((1, 1), np.float32)
    rng = np.random.default_rng(0)
    r1, r2 = rng.uniform(0, 30, 40), rng.uniform(0, 20, 40)
    for k in range(40):  # disarm at step 10, hang to step 39
        buf.add(o, o, a, np.zeros(1), np.array([k == 39]), [_info(r1[k], r2[k], k >= 10)])
    scored = 0.2 * r1.sum() + 0.8 * r2.sum()
    stored = buf.rewards[: buf.pos, 0][buf.valid[: buf.pos, 0]]
    assert stored.size == 11  # ten flight steps and the disarm; the tail is never sampled
    assert np.isclose(stored.sum(), scored, rtol=1e-5)
    assert np.isclose(buf.rewards[10, 0], 0.2 * r1[10:].sum() + 0.8 * r2[10:].sum(), rtol=1e-5)


def test_energy_cost_is_subtracted_and_survives_relabelling() -> None:
    buf = RelabelReplayBuffer(
        10, OBS, ACT, device="cpu", n_envs=2, reward_scale=0.5, energy_weight=2.0
    )
    o, a = np.zeros((2, 5), np.float32), np.zeros((2, 1), np.float32)
    infos = [
        {**_info(3.0, 4.0, False), "step_energy_j": 1.5},
        {**_info(3.0, 4.0, True), "step_energy_j": 0.0},  # hanging: no thrust, no cost
    ]
    buf.add(o, o, a, np.zeros(2), np.zeros(2, bool), infos)
    assert np.allclose(buf.rewards[0], [0.5 * (3.0 - 2.0 * 1.5), 0.5 * 3.0])
    buf.set_weights(0.2, 0.8)
    assert np.allclose(buf.rewards[0], [0.5 * (0.2 * 3 + 0.8 * 4 - 3.0), 0.5 * (0.6 + 3.2)])
    plain = RelabelReplayBuffer(10, OBS, ACT, device="cpu", n_envs=2, reward_scale=0.5)
    plain.add(o, o, a, np.zeros(2), np.zeros(2, bool), infos)
    assert np.allclose(plain.rewards[0], [1.5, 1.5])  # the paper's rewards alone by default


def test_env_reports_each_steps_energy_until_the_disarm(paper) -> None:
    from conftest import baseline_action
    from tetherperch.flip.sb3 import FlipSB3VecEnv

    env = FlipSB3VecEnv(1, paper, seed=0)
    env.reset()
    total, disarmed_steps = 0.0, 0
    for _ in range(100):
        _, _, _, (info,) = env.step(np.full((1, 1), baseline_action(paper), np.float32))
        total += info["step_energy_j"]
        assert np.isclose(total, info["energy_j"])
        if info["disarmed"]:
            disarmed_steps += 1
            if disarmed_steps > 1:  # the disarm step still flew on thrust
                assert info["step_energy_j"] == 0.0
    assert disarmed_steps > 1
