"""The reward curriculum (Fig. 4) as a function, and as a callback that sets the env's weights."""

from __future__ import annotations

import numpy as np
import pytest

from tetherperch.config import ConfigError, Scenario, load_scenario
from tetherperch.learn.schedule import RewardSchedule


def test_schedule_shape(paper: Scenario) -> None:
    s = RewardSchedule.from_scenario(paper)
    assert s.final == (0.2, 0.8)
    w1, w2 = s.weights(0.0)
    assert (float(w1), float(w2)) == (1.0, 0.0)
    assert tuple(map(float, s.weights(s.imitation_end))) == (1.0, 0.0)
    assert np.allclose(s.weights(s.transition_end), (0.2, 0.8))
    assert np.allclose(s.weights(1.0), (0.2, 0.8))
    f = np.linspace(0, 1, 201)
    w1, w2 = s.weights(f)
    assert np.all(np.diff(w1) <= 1e-12) and np.all(np.diff(w2) >= -1e-12)
    assert np.allclose(w1 + w2, 1.0)
    mid = 0.5 * (s.imitation_end + s.transition_end)
    assert [s.phase(x) for x in (0.0, mid, 0.9)] == ["imitation", "transition", "exploration"]


def test_schedule_bounds_are_validated() -> None:
    with pytest.raises(ConfigError, match=r"learn\.transition_end_fraction"):
        load_scenario(
            "paper", sets=["learn.imitation_end_fraction=0.5", "learn.transition_end_fraction=0.2"]
        )
    with pytest.raises(ConfigError, match=r"learn\.randomize"):
        load_scenario("paper", sets=["learn.randomize=2"])


def test_callback_changes_the_weights_the_env_sees(paper: Scenario) -> None:
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger

    from tetherperch.flip.sb3 import FlipSB3VecEnv
    from tetherperch.learn.buffer import RelabelReplayBuffer
    from tetherperch.learn.callbacks import CurriculumCallback

    env = FlipSB3VecEnv(4, paper, seed=0, randomize=True)
    seen: list[tuple[float, float]] = []
    step = env.step_wait

    def spy():
        seen.append(tuple(env.core.weights[0]))
        return step()

    env.step_wait = spy
    model = SAC(
        "MlpPolicy",
        env,
        learning_starts=100,
        batch_size=32,
        policy_kwargs={"net_arch": [8, 8]},
        replay_buffer_class=RelabelReplayBuffer,
        seed=0,
        device="cpu",
    )
    model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-<date> temp folder
    total = 800
    cb = CurriculumCallback(RewardSchedule.from_scenario(paper), total)
    model.learn(total, callback=cb)
    w = np.array(seen)
    assert tuple(w[0]) == (1.0, 0.0) and np.allclose(w[-1], (0.2, 0.8))
    assert np.all(np.diff(w[:, 0]) <= 1e-12)  # w1 only falls
    assert len(np.unique(w[:, 0])) > 5  # it moves in the transition
    assert np.allclose(env.core.weights, (0.2, 0.8))
    # the buffer re-weights old transitions: stored rewards = scale (w1 R1 + w2 R2) now
    buf = model.replay_buffer
    assert buf.weights == pytest.approx((0.2, 0.8))
    end = buf.pos
    want = 0.2 * (buf.r1 + buf.tail1) + 0.8 * (buf.r2 + buf.tail2)
    assert np.allclose(buf.rewards[:end], want[:end], atol=1e-4)


def test_learning_rate_is_constant_then_falls_linearly_to_the_final() -> None:
    from tetherperch.learn.schedule import learning_rate_at

    assert learning_rate_at(0.0, 1e-3, 1e-4, 0.6) == 1e-3
    assert learning_rate_at(0.6, 1e-3, 1e-4, 0.6) == 1e-3
    assert learning_rate_at(0.8, 1e-3, 1e-4, 0.6) == pytest.approx(5.5e-4)
    assert learning_rate_at(1.0, 1e-3, 1e-4, 0.6) == pytest.approx(1e-4)
    assert learning_rate_at(1.7, 1e-3, 1e-4, 0.6) == pytest.approx(1e-4)  # clipped
    assert learning_rate_at(0.9, 1e-3, 1e-4, 1.0) == 1e-3  # no exploration phase: constant
    lr = [learning_rate_at(f, 1e-3, 1e-4, 0.3) for f in np.linspace(0, 1, 101)]
    assert np.all(np.diff(lr) <= 0.0)


def test_sac_runs_on_the_scenarios_learning_rate(tmp_path) -> None:
    from stable_baselines3 import SAC

    from tetherperch.learn.train import make_env, new_model

    sc = load_scenario(
        "paper",
        sets=[
            "learn.n_envs=2",
            "learn.learning_rate_final=2e-4",
            "learn.transition_end_fraction=0.6",
            "learn.hidden_units=8",
        ],
    )
    model = new_model(sc, make_env(sc, 0), 0, None)
    # SB3 passes the progress remaining: 1 at the start, 0 at the end
    assert model.lr_schedule(1.0) == pytest.approx(1e-3)
    assert model.lr_schedule(0.4) == pytest.approx(1e-3)  # transition_end_fraction = 0.6
    assert model.lr_schedule(0.0) == pytest.approx(2e-4)
    model.save(tmp_path / "m.zip")
    assert SAC.load(tmp_path / "m.zip").lr_schedule(0.2) == pytest.approx(6e-4)
