"""Polish a trained actor on the score itself with an evolution strategy (issue 19).

SAC optimises a surrogate of what the targets score: a discounted return with an entropy
bonus and a training energy cost, under randomisation, through a learned critic. The targets
score the deterministic actor's undiscounted return on nominal flips, its success under
randomisation and its propeller strikes (``learn.targets``). A run whose SAC phase kept no
model meeting all five is therefore polished: OpenAI-ES (Salimans et al. 2017, "Evolution
Strategies as a Scalable Alternative to Reinforcement Learning": antithetic pairs, ranked
fitness, Adam on the parameter vector) moves the kept actor's weights along the fitness of
the flips themselves, flown by the compiled batched env.

Fitness of a member (docs/assumptions.md, "The polish"): its mean nominal return over the
baseline's, capped at :data:`RETURN_CAP` (above the target the return buys nothing and
robustness decides), minus :data:`FAILURE_WEIGHT` times its share of failed flips (nominal,
and randomised flips that fail or are still armed after :func:`armed_limit_s`), minus
:data:`STRIKE_WEIGHT` times its share of propeller strikes, minus :data:`ENERGY_WEIGHT` times
its nominal energy over the baseline's above :data:`ENERGY_KNEE`. The randomised flips are
drawn from the training ranges widened by ``learn.polish_widen``: a member robust to the
wider ranges keeps a margin inside the scored ones.

The functional core is here (:func:`flatten`, :func:`unflatten`, :class:`Population`,
:func:`fitness`, :func:`es_gradient`, :func:`adam_step`, :func:`widened`); the loop that
evaluates and keeps the centre is the training run's (``learn.train``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tetherperch import jit
from tetherperch.config import Scenario
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.evaluate import EpisodeBatch, joined_batches, run_episodes
from tetherperch.flip.strikes import ArmedFlights, fly_while_armed
from tetherperch.learn.targets import TARGETS

__all__ = [
    "ACTOR_KEYS",
    "AdamState",
    "Generation",
    "Population",
    "adam_step",
    "armed_limit_s",
    "es_gradient",
    "fitness",
    "flatten",
    "fly_generation",
    "unflatten",
    "widened",
]

#: the actor's tensors in the order of the parameter vector (``learn.weights``' names)
ACTOR_KEYS = (
    "latent_pi.0.weight",
    "latent_pi.0.bias",
    "latent_pi.2.weight",
    "latent_pi.2.bias",
    "mu.weight",
    "mu.bias",
)
RETURN_CAP = TARGETS.return_ratio + 0.04  # a margin above the target, then robustness decides
ENERGY_KNEE = TARGETS.energy_ratio - 0.02  # the energy target with the same kind of margin
FAILURE_WEIGHT = 10.0  # one failed flip in 64 costs 0.16: more than any return step
STRIKE_WEIGHT = 20.0  # a strike is a crash: on top of its failure
ENERGY_WEIGHT = 10.0
ARMED_LIMIT_FACTOR = 3.0  # of the baseline's nominal disarm: a flip armed longer is failing
NOMINAL_SEED = 1_000_000  # the polish's flips: apart from training's EVAL/CONFIRM/STRIKE seeds
RANDOM_SEED = 2_000_000
PROPELLER = FAILURE_CAUSES.index("propeller_tether")


def flatten(tensors: Mapping[str, np.ndarray]) -> np.ndarray:
    """The actor's weights (:data:`ACTOR_KEYS`) as one float64 parameter vector."""
    return np.concatenate([np.asarray(tensors[k], dtype=np.float64).ravel() for k in ACTOR_KEYS])


def unflatten(theta: np.ndarray, shapes: Mapping[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """The parameter vector back to named float32 tensors of ``shapes`` (what a policy file
    stores)."""
    out, i = {}, 0
    for k in ACTOR_KEYS:
        n = math.prod(shapes[k])
        out[k] = theta[i : i + n].reshape(shapes[k]).astype(np.float32)
        i += n
    if i != theta.size:
        raise ValueError(f"parameter vector of {theta.size}, expected {i}")
    return out


class Population:
    """M actors (rows of ``thetas``) flying ``per`` flips each, member ``m`` on rows
    ``m * per .. (m + 1) * per - 1``: ``tanh(mu(relu(relu(obs W1' + b1) W2' + b2)))``,
    SAC's deterministic action (``learn.weights.SafeActor``), in float64."""

    def __init__(self, thetas: np.ndarray, shapes: Mapping[str, tuple[int, ...]], per: int) -> None:
        layers, i = [], 0
        for k in ACTOR_KEYS:
            n = math.prod(shapes[k])
            layers.append(thetas[:, i : i + n].reshape(len(thetas), *shapes[k]))
            i += n
        w1, b1, w2, b2, w3, b3 = layers
        # (M, in, out) for obs @ W: transposed once, not per step
        self.w = [np.ascontiguousarray(w.transpose(0, 2, 1)) for w in (w1, w2, w3)]
        self.b = [b[:, None, :] for b in (b1, b2, b3)]
        self.members, self.per = len(thetas), per

    def _forward(self, x: np.ndarray, m: slice | np.ndarray) -> np.ndarray:
        (w1, w2, w3), (b1, b2, b3) = self.w, self.b
        h = np.maximum(x @ w1[m] + b1[m], 0.0)
        h = np.maximum(h @ w2[m] + b2[m], 0.0)
        return np.tanh(h @ w3[m] + b3[m])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (M per, 1) for observations (M per, 5)."""
        x = obs.reshape(self.members, self.per, -1)
        return self._forward(x, slice(None)).reshape(-1, 1)

    def live_actions(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        """Actions of the members that still fly a live flip; 0 for the others' rows (the
        kernel ignores a disarmed or ended flip's action)."""
        act = np.zeros((self.members, self.per, 1))
        m = np.flatnonzero(live.reshape(self.members, self.per).any(axis=1))
        if m.size:
            x = obs.reshape(self.members, self.per, -1)[m]
            act[m] = self._forward(x, m)
        return act.reshape(-1, 1)


def widened(sc: Scenario, factor: float) -> Scenario:
    """``sc`` with the randomisation ranges of ``[learn]`` widened by ``factor`` (each
    spread, the noise and dropout bounds, the lag's span above its minimum), each kept inside
    its own bound."""
    lc = sc.learn
    lag_span = lc.attitude_lag_max_s - lc.attitude_lag_min_s

    def spread(x: float) -> float:
        return min(x * factor, 0.95)  # the spreads are fractions below 1

    return sc.with_values(
        learn={
            "free_length_spread": spread(lc.free_length_spread),
            "thrust_spread": spread(lc.thrust_spread),
            "mass_spread": spread(lc.mass_spread),
            "dropout_max_fraction": spread(lc.dropout_max_fraction),
            "position_noise_max_m": min(lc.position_noise_max_m * factor, 10.0),
            "dropout_max_burst_s": min(lc.dropout_max_burst_s * factor, 60.0),
            "attitude_lag_max_s": min(lc.attitude_lag_min_s + lag_span * factor, 10.0),
        }
    )


@dataclass(frozen=True)
class Generation:
    """The flips one generation's members flew: nominal to t_max, randomised while armed."""

    nominal: EpisodeBatch  # (M nominal,)
    randomised: ArmedFlights  # (M randomised,)
    members: int


def armed_limit_s(sc: Scenario, baseline_disarm_s: float) -> float:
    """How long a randomised flip of the polish may stay armed before it counts as failed:
    :data:`ARMED_LIMIT_FACTOR` times the baseline's nominal disarm on this kit (1.34 s on the
    paper's: 4.02 s), at most the episode (``flip.t_max_s``, also where the baseline never
    disarms)."""
    if not math.isfinite(baseline_disarm_s):
        return sc.flip.t_max_s
    return min(ARMED_LIMIT_FACTOR * baseline_disarm_s, sc.flip.t_max_s)


def fly_generation(
    sc: Scenario,
    wide: Scenario,
    members: np.ndarray,
    shapes: Mapping[str, tuple[int, ...]],
    generation: int,
    nominal: int,
    randomised: int,
    armed_s: float,
) -> Generation:
    """Fly every member (rows of ``members``) on the same ``nominal`` nominal flips (the
    score's scenario ``sc``) and the same ``randomised`` flips of ``wide`` (common random
    numbers: the members differ by their weights alone), those flown for at most
    ``armed_s`` while armed (:func:`armed_limit_s`); new seeds each generation.

    The members are split over the cores (``jit.on_cores``): each member's flips are its
    own, however many fly beside them.
    """
    limit = round(armed_s * sc.flip.control_rate_hz)

    def fly(rows: np.ndarray) -> tuple[EpisodeBatch, ArmedFlights]:  # some members' flips
        m = len(rows)
        nk = NOMINAL_SEED + generation * nominal + np.tile(np.arange(nominal), m)
        rk = RANDOM_SEED + generation * randomised + np.tile(np.arange(randomised), m)
        nom = run_episodes(sc, Population(rows, shapes, nominal), nk, record=None)
        return nom, fly_while_armed(wide, Population(rows, shapes, randomised), rk, True, limit)

    parts = [p for p in np.array_split(np.arange(len(members)), jit.cores()) if p.size]
    flown = jit.on_cores([functools.partial(fly, members[p]) for p in parts])
    ran = [r for _, r in flown]
    return Generation(
        nominal=joined_batches([n for n, _ in flown]),
        randomised=ArmedFlights(
            disarmed=np.concatenate([r.disarmed for r in ran]),
            failure=np.concatenate([r.failure for r in ran]),
            control_steps=max(r.control_steps for r in ran),
        ),
        members=len(members),
    )


def fitness(g: Generation, base_return: float, base_energy_j: float) -> np.ndarray:
    """Each member's fitness (M,), the module docstring's sum."""
    m = g.members

    def share(x: np.ndarray) -> np.ndarray:
        return x.reshape(m, -1).mean(axis=1)

    nom, ran = g.nominal, g.randomised
    ret = np.minimum(share(nom.episode_return) / base_return, RETURN_CAP)
    failed = share(~nom.success) + share(~ran.disarmed)
    struck = share(nom.failure == PROPELLER) + share(ran.failure == PROPELLER)
    energy = np.maximum(share(nom.energy_j) / base_energy_j - ENERGY_KNEE, 0.0)
    return ret - FAILURE_WEIGHT * failed - STRIKE_WEIGHT * struck - ENERGY_WEIGHT * energy


def es_gradient(fit: np.ndarray, eps: np.ndarray, sigma: float) -> np.ndarray:
    """OpenAI-ES's gradient estimate from antithetic pairs: members ``theta + sigma eps[i]``
    then ``theta - sigma eps[i]`` (fit (2P,), eps (P, D)), on centred ranks in [-0.5, 0.5]
    (robust to the fitness's scale and outliers)."""
    p = len(eps)
    rank = np.empty(2 * p)
    rank[np.argsort(fit, kind="stable")] = np.linspace(-0.5, 0.5, 2 * p)
    return (rank[:p] - rank[p:]) @ eps / (2 * p * sigma)


@dataclass(frozen=True)
class AdamState:
    """Adam's moments (Kingma & Ba 2015) and its step count."""

    m: np.ndarray
    v: np.ndarray
    t: int = 0

    @classmethod
    def zeros(cls, n: int) -> AdamState:
        return cls(np.zeros(n), np.zeros(n), 0)


def adam_step(
    theta: np.ndarray, grad: np.ndarray, state: AdamState, lr: float
) -> tuple[np.ndarray, AdamState]:
    """One Adam ascent step on ``grad`` (beta 0.9, 0.999, eps 1e-8)."""
    t = state.t + 1
    m = 0.9 * state.m + 0.1 * grad
    v = 0.999 * state.v + 0.001 * grad * grad
    step = lr * (m / (1 - 0.9**t)) / (np.sqrt(v / (1 - 0.999**t)) + 1e-8)
    return theta + step, AdamState(m, v, t)
