"""learn.sac.LeanSAC: SB3's SAC update in fewer operations gives SB3's weights bit for bit."""

from __future__ import annotations

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger

from tetherperch.config import load_scenario
from tetherperch.learn.sac import LeanSAC, polyak_average
from tetherperch.learn.train import make_env, sac_arguments


def _trained(cls, sc, steps: int, foreach: bool) -> list[torch.Tensor]:
    args = sac_arguments(sc, 3, None)
    if not foreach:
        args["policy_kwargs"] = {**args["policy_kwargs"], "optimizer_kwargs": {}}
    torch.set_num_threads(1)
    model = cls(env=make_env(sc, 3), **args)
    model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-<date> temp folder
    model.learn(steps)
    opt = [
        t
        for o in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer)
        for st in o.state_dict()["state"].values()
        for t in st.values()
    ]
    return [p.detach().clone() for p in model.policy.parameters()] + [
        model.log_ent_coef.detach().clone(),
        *opt,
    ]


def test_lean_sac_gives_sb3s_weights_bit_for_bit() -> None:
    # 2300 steps: 300 after learning_starts, 75 updates of the actor, critics, alpha, targets
    sc = load_scenario("paper")
    sb3 = _trained(SAC, sc, 2300, foreach=False)
    lean = _trained(LeanSAC, sc, 2300, foreach=True)
    assert len(sb3) == len(lean)
    assert all(torch.equal(a, b) for a, b in zip(sb3, lean, strict=True))
    moved = _trained(SAC, sc, 2000, foreach=False)  # the same run 75 updates earlier
    assert not all(torch.equal(a, b) for a, b in zip(sb3[:4], moved[:4], strict=True))


def test_polyak_average_is_sb3s_arithmetic() -> None:
    from stable_baselines3.common.utils import polyak_update

    g = torch.Generator().manual_seed(0)
    params = [torch.randn(64, 19, generator=g), torch.randn(64, generator=g)]
    a = [torch.randn(64, 19, generator=g), torch.randn(64, generator=g)]
    b = [t.clone() for t in a]
    polyak_average(params, a, 0.01)
    polyak_update(params, b, 0.01)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    polyak_average(params, a, 1.0)  # tau = 1: a copy
    assert all(torch.equal(x, p) for x, p in zip(a, params, strict=True))
