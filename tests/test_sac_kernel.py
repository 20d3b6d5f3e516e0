"""learn.sac_kernel / learn.compiled_sac: the compiled SAC update is LeanSAC's update (torch's
autograd and Adam) to float32 rounding, and the compiled learner keeps SB3's model live."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from tetherperch.config import load_scenario
from tetherperch.learn import sac_kernel
from tetherperch.learn.buffer import ArrayBatch
from tetherperch.learn.compiled_sac import CompiledSAC
from tetherperch.learn.sac import LeanSAC
from tetherperch.learn.train import make_env, new_model, sac_arguments

B = 256


def _model(cls, sc, steps: int):
    torch.set_num_threads(1)
    model = cls(env=make_env(sc, 3), **sac_arguments(sc, 3, None))
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(steps)
    return model


@pytest.fixture(scope="module")
def lean():
    """LeanSAC after 120 updates: Adam's moments and step counts are those of a run."""
    return _model(LeanSAC, load_scenario("paper"), 2480)


def _flat(tensors) -> np.ndarray:
    return torch.cat([t.detach().reshape(-1) for t in tensors]).numpy().copy()


def _moment(opt, key: str) -> np.ndarray:
    return _flat(opt.state[p][key] for g in opt.param_groups for p in g["params"])


def _snapshot(model) -> dict[str, np.ndarray]:
    """Every number the update changes, flat, by name."""
    opts = {
        "actor": model.actor.optimizer,
        "critic": model.critic.optimizer,
        "alpha": model.ent_coef_optimizer,
    }
    out = {
        "actor": _flat(model.actor.parameters()),
        "critic": _flat(model.critic.parameters()),
        "target": _flat(model.critic_target.parameters()),
        "alpha": model.log_ent_coef.detach().numpy().copy(),
    }
    for name, opt in opts.items():
        out[f"m_{name}"] = _moment(opt, "exp_avg")
        out[f"v_{name}"] = _moment(opt, "exp_avg_sq")
    first = {n: next(iter(o.state.values()))["step"] for n, o in opts.items()}
    out["steps"] = np.array([float(first[n]) for n in ("actor", "critic", "alpha")])
    return out


def _batch(seed: int, obs_dim: int) -> ArrayBatch:
    rng = np.random.default_rng(seed)
    f32 = np.float32
    return ArrayBatch(
        rng.normal(size=(B, obs_dim)).astype(f32),
        rng.uniform(-1, 1, size=(B, 1)).astype(f32),
        rng.normal(size=(B, obs_dim)).astype(f32),
        rng.normal(size=B).astype(f32),
        (rng.random(B) < 0.1).astype(f32),
    )


def _torch_update(model, b: ArrayBatch, noise_seed: int) -> dict[str, float]:
    """LeanSAC's update on batch ``b`` at the current learning rate; its logged means."""
    cols = (b.observations, b.actions, b.next_observations, b.dones[:, None], b.rewards[:, None])
    data = ReplayBufferSamples(*(torch.as_tensor(c) for c in cols))
    model.replay_buffer.sample = lambda *a, **k: data
    model._update_learning_rate = lambda optimizers: None
    torch.manual_seed(noise_seed)
    LeanSAC.train(model, 1, B)
    names = ("ent_coef", "actor_loss", "critic_loss", "ent_coef_loss")
    return {n: model.logger.name_to_value[f"train/{n}"] for n in names}


@pytest.mark.parametrize("log_std_bias", [None, 5.0], ids=["free", "log-std-clipped"])
def test_one_compiled_update_is_torchs_update_to_float32_rounding(lean, log_std_bias) -> None:
    import copy

    model = copy.deepcopy(lean)
    if log_std_bias is not None:  # every row's log std above SB3's clip at 2: no gradient
        with torch.no_grad():
            model.actor.log_std.bias.fill_(log_std_bias)
    before = _snapshot(model)
    b = _batch(1, model.observation_space.shape[0])
    torch.manual_seed(5)  # the noise LeanSAC draws: actions at o, then at o'
    eps_pi = torch.empty((B, 1)).normal_().numpy().copy()
    eps_next = torch.empty((B, 1)).normal_().numpy().copy()
    logged = _torch_update(model, b, noise_seed=5)
    want = _snapshot(model)

    k = before  # the kernel's copy, updated in place
    lr = model.actor.optimizer.param_groups[0]["lr"]
    hyper = np.array([lr, model.gamma, model.tau, model.target_entropy, 0.9, 0.999, 1e-8])
    out = np.zeros(4)
    sac_kernel.update_once(
        (k["actor"], k["critic"], k["target"], k["alpha"]),
        (k["m_actor"], k["v_actor"], k["m_critic"], k["v_critic"], k["m_alpha"], k["v_alpha"]),
        k["steps"],
        (b.observations, b.actions, b.next_observations, b.rewards, b.dones),
        *(eps_pi, eps_next, hyper, 5, model.actor.latent_pi[0].out_features, out),
    )
    assert np.array_equal(k["steps"], want["steps"])
    for name in ("actor", "critic", "target", "alpha"):  # Adam steps ~1e-3; rounding ~1e-7
        np.testing.assert_allclose(k[name], want[name], rtol=0, atol=1e-5, err_msg=name)
    for name in ("m_actor", "m_critic", "m_alpha", "v_actor", "v_critic", "v_alpha"):
        scale = np.abs(want[name]).max()  # 0.1 of this update's gradient is in m
        np.testing.assert_allclose(k[name], want[name], rtol=0, atol=1e-5 * scale, err_msg=name)
    moved = np.abs(want["m_actor"] - _snapshot(lean)["m_actor"]).max()
    assert moved > 1e3 * 1e-5 * np.abs(want["m_actor"]).max()  # the comparison can fail
    got = dict(zip(("ent_coef", "actor_loss", "critic_loss", "ent_coef_loss"), out, strict=True))
    for name, value in logged.items():
        assert got[name] == pytest.approx(value, rel=1e-5, abs=1e-7), name


def test_the_compiled_learner_trains_the_policys_own_weights() -> None:
    sc = load_scenario("paper", sets=["learn.backend=numba"])
    model = new_model(sc, make_env(sc, 3), 3, None)
    assert isinstance(model, CompiledSAC)
    start = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(2208)  # 13 vector steps of 16 after learning_starts, 4 updates each
    assert model._n_updates == 52
    for opt in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer):
        assert all(float(st["step"]) == 52.0 for st in opt.state.values())
    now = list(model.policy.parameters())
    assert all(not torch.equal(a, b) for a, b in zip(start, now, strict=True))  # all moved
    # what flies is what was trained: the actor's forward reads the updated views
    obs = torch.zeros((2, model.observation_space.shape[0]))
    with torch.no_grad():
        a1 = model.actor(obs, deterministic=True).clone()
        model.actor.mu.bias.add_(1.0)
        a2 = model.actor(obs, deterministic=True)
    assert not torch.equal(a1, a2)
    for name in ("ent_coef", "actor_loss", "critic_loss", "ent_coef_loss"):
        assert np.isfinite(model.logger.name_to_value[f"train/{name}"])


def test_a_loaded_optimizer_state_is_bound_anew_and_trains_on() -> None:
    """A checkpoint's load replaces Adam's moments: the next update reads those."""
    import copy

    sc = load_scenario("paper", sets=["learn.backend=numba"])
    model = new_model(sc, make_env(sc, 3), 3, None)
    model.learn(2208)
    sd = copy.deepcopy(model.critic.optimizer.state_dict())  # as read from a file
    for st in sd["state"].values():
        st["exp_avg"].mul_(2.0)
    model.critic.optimizer.load_state_dict(sd)
    old = model._bound[1].m
    bound = model._bind()[1]
    assert bound.m is not old
    loaded = [sd["state"][i]["exp_avg"] for i in range(len(sd["state"]))]
    assert torch.equal(bound.m, torch.cat([t.reshape(-1) for t in loaded]))
    lo, hi = bound.m.data_ptr(), bound.m.data_ptr() + 4 * bound.m.numel()
    for p in model.critic.parameters():  # the optimizer's state is the new views
        assert lo <= model.critic.optimizer.state[p]["exp_avg"].data_ptr() < hi
    model.learn(208, reset_num_timesteps=False)
    assert all(float(st["step"]) == 104.0 for st in model.critic.optimizer.state.values())


def test_the_compiled_learner_refuses_what_its_kernel_does_not_compute() -> None:
    sc = load_scenario("paper", sets=["learn.backend=numba"])
    args = sac_arguments(sc, 3, None)
    with pytest.raises(ValueError, match="entropy coefficient"):
        CompiledSAC(env=make_env(sc, 3), **{**args, "ent_coef": 0.1})
    three = {**args["policy_kwargs"], "net_arch": [16, 16, 16]}
    with pytest.raises(ValueError, match="two hidden ReLU layers"):
        CompiledSAC(env=make_env(sc, 3), **{**args, "policy_kwargs": three})


@pytest.fixture(scope="module")
def compiled_model():
    sc = load_scenario("paper", sets=["learn.backend=numba"])
    model = new_model(sc, make_env(sc, 3), 3, None)
    model.learn(3008)
    return model


def test_a_compiled_batch_is_the_rows_sample_draws(compiled_model) -> None:
    buf = compiled_model.replay_buffer
    for seed in range(3):
        np.random.seed(seed)
        want = buf.sample(B)
        np.random.seed(seed)
        got = buf.sample_arrays(B)
        pairs = [
            (want.observations, got.observations),
            (want.actions, got.actions),
            (want.next_observations, got.next_observations),
            (want.rewards[:, 0], got.rewards),
            (want.dones[:, 0], got.dones),
        ]
        assert all(np.array_equal(w.numpy(), g) for w, g in pairs)
    assert got.dones.max() == 1.0 and got.dones.min() == 0.0  # both kinds drawn
    with pytest.raises(ValueError, match="normalised"):
        buf.sample_arrays(B, env=object())


def test_a_compiled_exploration_action_is_sb3s_for_the_same_noise(compiled_model) -> None:
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    model = compiled_model
    model._last_obs = model.env.reset()
    for seed in range(3):
        torch.manual_seed(seed)
        env_action, buffer_action = model._sample_action(0, None, model.n_envs)
        torch.manual_seed(seed)
        sb3_env, sb3_buffer = OffPolicyAlgorithm._sample_action(model, 0, None, model.n_envs)
        np.testing.assert_allclose(buffer_action, sb3_buffer, rtol=0, atol=1e-6)
        np.testing.assert_allclose(env_action, sb3_env, rtol=0, atol=1e-6)
    assert np.abs(buffer_action).max() < 1.0 and np.unique(buffer_action).size > 1


def test_a_stop_while_blas_is_looked_up_lands_after_the_lookup(monkeypatch, ctrl_c) -> None:
    """threadpoolctl lists the loaded libraries in a ctypes callback, where a Ctrl-C is
    ignored (the run went on to its end, exit 0): the lookup holds the stop (jit.signals_held)."""
    import os
    import signal

    import threadpoolctl

    from tetherperch.learn import compiled_sac

    done = []

    class Controller:
        def __init__(self) -> None:
            os.kill(os.getpid(), signal.SIGINT)  # as if during the library listing
            done.append(True)

        def select(self, user_api: str) -> str:
            return user_api

    monkeypatch.setattr(threadpoolctl, "ThreadpoolController", Controller)
    compiled_sac._blas.cache_clear()
    try:
        with pytest.raises(KeyboardInterrupt):
            compiled_sac._blas()
        assert done == [True]  # the lookup finished before the interrupt
    finally:
        compiled_sac._blas.cache_clear()


def test_a_compiled_training_and_its_resume_never_import_torchs_compiler(tmp_path) -> None:
    """torch.optim's wrappers would import torch._dynamo (1.5 s) at the first optimizer
    made; the compiled learner marks them done (compiled_sac._no_dynamo_import)."""
    import subprocess
    import sys

    from test_learn_train import TINY

    sets = [x for kv in TINY for x in ("--set", kv)]
    code = (
        "import sys; from tetherperch.cli import main\n"
        f"assert main(['train', '--out', {str(tmp_path)!r}, *{sets!r}, '--timesteps', '200', "
        "'--no-progress']) == 0\n"
        f"assert main(['train', '--resume', {str(tmp_path)!r}, *{sets!r}, '--timesteps', '300', "
        "'--no-progress']) == 0\n"
        "assert 'torch._dynamo' not in sys.modules\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]


def _run_snapshot(model) -> dict[str, np.ndarray]:
    """:func:`_snapshot` and where numpy's and torch's generators stand."""
    out = _snapshot(model)
    out["numpy"] = np.random.get_state()[1].copy()
    out["torch"] = torch.random.get_rng_state().numpy().copy()
    return out


def _learned(monkeypatch, inside: bool, steps: int = 2400, sets: tuple[str, ...] = ()):
    """A compiled learner after ``steps``: its batches drawn inside the kernel, or each
    from Python (no global state to draw from, as where numpy's generator is not MT19937)."""
    from tetherperch.learn import draws

    if not inside:
        monkeypatch.setattr(draws, "global_state", lambda: None)
    sc = load_scenario("paper", sets=["learn.backend=numba", *sets])
    model = new_model(sc, make_env(sc, 3), 3, None)
    model.learn(steps)
    return model


@pytest.mark.parametrize("sets", [(), ("learn.buffer_size=1600",)], ids=["filling", "wrapped"])
def test_batches_drawn_inside_the_kernel_train_bit_for_bit_as_drawn_from_python(
    monkeypatch, sets
) -> None:
    """Either way the same draws, rows and updates; in a buffer that has wrapped too (its
    row being written next is never drawn)."""
    snaps = []
    for inside in (True, False):
        model = _learned(monkeypatch, inside, sets=sets)
        assert model.replay_buffer.full == bool(sets)
        snaps.append(_run_snapshot(model))  # with the generators as this run left them
    inside, outside = snaps
    assert inside.keys() == outside.keys()
    for name, value in inside.items():
        assert np.array_equal(value, outside[name]), name


@pytest.mark.parametrize("valid", [3, 0], ids=["short", "none-valid"])
def test_a_short_or_empty_batch_trains_as_drawn_from_python(monkeypatch, valid) -> None:
    """With 3 valid transitions 100 rounds of draws gather fewer than a batch, which the
    kernel trains on; with none, the kernel stops there and SB3's uniform sampling stands
    in, from Python."""
    from tetherperch.learn.buffer import KernelDraws, RelabelReplayBuffer

    uniform, rows_drawn = [], []
    real = KernelDraws.fill_uniform
    monkeypatch.setattr(KernelDraws, "fill_uniform", lambda d: uniform.append(1) or real(d))
    drawn = RelabelReplayBuffer.fill_drawn

    def counted(buf, batch):
        rows_drawn.append(drawn(buf, batch))
        return rows_drawn[-1]

    monkeypatch.setattr(RelabelReplayBuffer, "fill_drawn", counted)
    snaps = []
    for inside in (True, False):
        model = _learned(monkeypatch, inside, steps=2208)
        buf = model.replay_buffer
        keep = buf.valid.copy()
        buf.valid[:] = False
        rows, envs = np.nonzero(keep[: buf.pos])
        buf.valid[rows[:valid], envs[:valid]] = True
        np.random.seed(5)
        torch.manual_seed(5)
        model.train(3, B)
        snaps.append(_run_snapshot(model))
    # the Python path's three batches: short, or SB3's whole uniform ones
    assert all((n == B) if valid == 0 else (0 < n < B) for n in rows_drawn[-3:])
    assert len(uniform) == (3 if valid == 0 else 0)  # only the kernel's stops call it
    for name, value in snaps[0].items():
        assert np.array_equal(value, snaps[1][name]), name


def test_every_update_runs_one_compiled_specialisation(monkeypatch) -> None:
    """The kernel's own draws, the batches from Python and a single update all run the same
    compiled ``batches`` (one compile, the same machine code)."""
    from tetherperch.learn import draws

    model = _learned(monkeypatch, True, steps=2208)
    monkeypatch.setattr(draws, "global_state", lambda: None)
    model.train(2, B)
    assert len(sac_kernel.compiled().batches.signatures) == 1


@pytest.mark.parametrize("batch", [B, 100], ids=["one-draw", "a-draw-a-piece"])
def test_the_updates_noise_is_a_draw_per_update_in_sb3s_order(batch) -> None:
    from tetherperch.learn.compiled_sac import _noise

    torch.manual_seed(3)
    got = _noise(4, batch, 1)
    torch.manual_seed(3)
    want = [[torch.empty((batch, 1)).normal_().numpy() for _ in range(2)] for _ in range(4)]
    assert got.shape == (4, 2, batch, 1) and got.dtype == np.float32
    assert np.array_equal(got, np.array(want))


def test_a_replaced_actor_weight_is_flown_and_trained(compiled_model) -> None:
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    model = compiled_model
    model._last_obs = model.env.reset()
    bias = model.actor.mu.bias
    bias.data = bias.data.clone() + 0.5  # a new tensor, outside the flat views
    torch.manual_seed(1)
    _, mine = model._sample_action(0, None, model.n_envs)
    torch.manual_seed(1)
    _, sb3 = OffPolicyAlgorithm._sample_action(model, 0, None, model.n_envs)
    np.testing.assert_allclose(mine, sb3, rtol=0, atol=1e-6)
    flat = model._bound[0].flat
    lo, hi = flat.data_ptr(), flat.data_ptr() + 4 * flat.numel()
    assert lo <= bias.data_ptr() < hi  # bound anew: the kernel trains what flies
    before = bias.detach().clone()
    model.train(1, B)
    assert not torch.equal(before, bias.detach())


def test_set_training_mode_still_sets_every_module() -> None:
    from stable_baselines3.sac.policies import SACPolicy

    sc = load_scenario("paper", sets=["learn.backend=numba"])
    policy = new_model(sc, make_env(sc, 3), 3, None).policy
    policy.set_training_mode(False)
    assert not any(m.training for m in policy.modules())
    policy.actor.latent_pi[0].train(True)  # one module set apart, behind SB3's back
    policy.set_training_mode(False)
    assert not any(m.training for m in policy.modules())
    for mode in (True, False, True):  # the flags SB3's own method leaves
        policy.set_training_mode(mode)
        ours = [m.training for m in policy.modules()]
        SACPolicy.set_training_mode(policy, mode)
        assert [m.training for m in policy.modules()] == ours
    assert policy.actor.training and not policy.critic_target.training


def test_blas_runs_on_one_thread_throughout_learn() -> None:
    from stable_baselines3.common.callbacks import BaseCallback

    from tetherperch.learn.compiled_sac import _blas

    threads: set[int] = set()

    class Probe(BaseCallback):
        def _on_step(self) -> bool:
            threads.update(lib["num_threads"] for lib in _blas().info())
            return True

    sc = load_scenario("paper", sets=["learn.backend=numba"])
    model = new_model(sc, make_env(sc, 3), 3, None)
    with _blas().limit(limits=2):  # two threads outside learn(), where the machine has them
        before = [lib["num_threads"] for lib in _blas().info()]
        model.learn(2100, callback=Probe())  # the probe runs between train() calls
        after = [lib["num_threads"] for lib in _blas().info()]
    assert threads == {1}
    assert after == before  # given back after
