"""An evolution strategy on the compiled flip env, against SAC's targets (a lever of issue 19).

Run: ``.venv/bin/python benchmarks/es_probe.py [--seed 0] [--generations 80] [--hidden 32]``.

The learner that needs no gradient of a network: OpenAI-ES (antithetic pairs, ranked
fitness, Adam on the parameter vector) over an actor of SAC's shape (5 -> H -> H -> 1, ReLU,
tanh out), every member flying ``--episodes`` randomised flips of the batched env in one
batch (``flip.evaluate.run_episodes``) with the score's final weights. The start is the
baseline's constant action (the output bias), as the paper's curriculum starts from the
baseline. Fitness per member: mean return / the baseline's nominal return, minus 4 per
failed flip and 20 per propeller strike (shares of its flips). Every 5 generations the
centre is scored as the card scores a policy: 500 nominal + 500 randomised flips, seeds
0..499, against the baseline's nominal return and energy.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from tetherperch.config import load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.evaluate import EpisodeBatch, run_episodes
from tetherperch.report.flip_outputs import scored_scenario

STRIKE = FAILURE_CAUSES.index("propeller_tether")
OBS_SCALE = np.array([2.0, 2.0, 1.0, 0.5, 0.5])  # y, z [m], roll [rad], vy, vz [m/s]: ~unit


class Population:
    """M actors of one shape flying ``per`` flips each: obs (M per, 5) -> action (M per, 1)."""

    def __init__(self, thetas: np.ndarray, hidden: int, per: int) -> None:
        shapes = [(5, hidden), (hidden,), (hidden, hidden), (hidden,), (hidden, 1), (1,)]
        self.w, i = [], 0
        for s in shapes:
            k = math.prod(s)
            self.w.append(thetas[:, i : i + k].reshape(len(thetas), *s))
            i += k
        self.per = per

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        w1, b1, w2, b2, w3, b3 = self.w
        x = (obs / OBS_SCALE).reshape(len(w1), self.per, 5)
        h = np.maximum(x @ w1 + b1[:, None], 0.0)
        h = np.maximum(h @ w2 + b2[:, None], 0.0)
        return np.tanh(h @ w3 + b3[:, None]).reshape(-1, 1)


def start(hidden: int, action: float, rng: np.random.Generator) -> np.ndarray:
    """Random hidden layers, a near-zero output layer, the output bias at ``action``."""
    parts = [rng.normal(0, 1 / math.sqrt(5), (5, hidden)), np.zeros(hidden)]
    parts += [rng.normal(0, 1 / math.sqrt(hidden), (hidden, hidden)), np.zeros(hidden)]
    parts += [0.01 * rng.normal(0, 1 / math.sqrt(hidden), (hidden, 1)), [math.atanh(action)]]
    return np.concatenate([np.ravel(p) for p in parts])


def disarm_energy(b: EpisodeBatch) -> float:
    return float(np.mean(b.energy_j[b.success])) if b.success.any() else math.inf


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--generations", type=int, default=80)
    ap.add_argument("--hidden", type=int, default=32)
    ap.add_argument("--pairs", type=int, default=48)
    ap.add_argument("--episodes", type=int, default=32, help="flips per member")
    ap.add_argument("--sigma", type=float, default=0.02)
    ap.add_argument("--lr", type=float, default=0.02)
    args = ap.parse_args()
    sc = scored_scenario(load_scenario("paper"))
    f, rng = sc.flip, np.random.default_rng(args.seed)
    card = np.arange(500)
    base = run_episodes(sc, BaselineController.from_scenario(sc), card, record=None)
    base_return, base_energy = float(base.episode_return.mean()), disarm_energy(base)
    theta = start(
        args.hidden, f.baseline_roll_rate_rad_s / f.control_rate_hz / f.max_roll_step_rad, rng
    )
    m, v, p, e = np.zeros_like(theta), np.zeros_like(theta), args.pairs, args.episodes
    t0 = time.perf_counter()
    for g in range(1, args.generations + 1):
        eps = rng.normal(size=(p, theta.size))
        members = np.concatenate([theta + args.sigma * eps, theta - args.sigma * eps])
        keys = 10_000_000 * (args.seed + 1) + g * e + np.tile(np.arange(e), 2 * p)
        b = run_episodes(sc, Population(members, args.hidden, e), keys, None, randomize=True)
        share = lambda mask: mask.reshape(2 * p, e).mean(1)  # noqa: E731
        fit = (
            share(b.episode_return / base_return)
            - 4 * share(~b.success)
            - 20 * share(b.failure == STRIKE)
        )
        rank = np.empty(2 * p)
        rank[np.argsort(fit)] = np.linspace(-0.5, 0.5, 2 * p)
        grad = (rank[:p] - rank[p:]) @ eps / (2 * p * args.sigma)
        m, v = 0.9 * m + 0.1 * grad, 0.999 * v + 0.001 * grad**2
        theta = theta + args.lr * (m / (1 - 0.9**g)) / (np.sqrt(v / (1 - 0.999**g)) + 1e-8)
        if g % 5 == 0:
            centre = Population(theta[None], args.hidden, len(card))
            nom = run_episodes(sc, centre, card, record=None)
            ran = run_episodes(sc, centre, card, record=None, randomize=True)
            print(
                f"generation {g:3d}, {time.perf_counter() - t0:5.0f} s: return "
                f"{nom.episode_return.mean() / base_return:.3f}x, nominal success "
                f"{nom.success.mean():.1%}, energy {disarm_energy(nom) / base_energy:.3f}x, "
                f"randomised success {ran.success.mean():.1%}, strikes "
                f"{int((nom.failure == STRIKE).sum() + (ran.failure == STRIKE).sum())}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
