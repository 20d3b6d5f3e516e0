"""SAC's update compiled: the arithmetic of ``learn.sac.LeanSAC.train`` with no autograd and
no per-operation dispatch (issue 19).

One update (Haarnoja et al. 2018, as stable-baselines3 2.9 does it; the paper's learner,
§III-B) is, in order:

1. the actor's squashed Gaussian on the batch's observations: a = tanh(mu + std eps),
   log pi(a|o) = sum(-eps^2 / 2 - log std - log(2 pi) / 2) - sum(log(1 - a^2 + 1e-6)),
   log std clipped to [-20, 2];
2. the entropy coefficient: alpha = exp(log_alpha) before its step, its loss
   -mean(log_alpha (log pi + target)), one Adam step;
3. the soft Bellman target y = r + (1 - done) gamma (min of the target critics at
   (o', a') - alpha log pi(a'|o')), a' drawn from the actor at o';
4. the critics' loss 0.5 sum over both of mean((Q(o, a) - y)^2), one Adam step;
5. the actor's loss mean(alpha log pi - min Q(o, a_pi)) on the critics just stepped (the
   critics take no gradient from it), one Adam step;
6. the target critics' Polyak average: target <- (1 - tau) target + tau critic.

Each network's weights are one flat float32 vector in torch's parameter order (so torch's
``nn.Parameter`` views of it stay the live weights, ``learn.compiled_sac``): the actor
``W1 b1 W2 b2 Wmu bmu Wstd bstd``, a critic ``W1 b1 W2 b2 W3 b3`` and the two critics one
after the other. Layers are ``(out, in)`` as in ``torch.nn.Linear``; matrix products go to
BLAS (numba's ``np.dot``). The gradients are derived by hand, checked against torch's
autograd in ``tests/test_sac_kernel.py``. The compiled entries: ``batches`` (a ``train``
call's updates in one loop, each on a batch given or drawn there from numpy's global
generator, ``learn.draws``; :func:`update_once` is one update through it, so every update
runs the same compiled code), ``act`` (the exploration action of step 1 at a batch of
observations) and ``gather`` (a replay batch copied out of the buffer's arrays).
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from tetherperch import jit
from tetherperch.learn import draws
from tetherperch.learn.draws import randint_into

__all__ = [
    "LOG_STD_MAX",
    "LOG_STD_MIN",
    "actor_size",
    "compiled",
    "critic_size",
    "idle_source",
    "idle_stored",
    "round_buffers",
    "update_once",
]

# stable-baselines3's clip of the actor's log std (sac/policies.py)
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_TANH_EPS = 1e-6  # SB3's TanhBijector.log_prob_correction: log(1 - tanh^2 + 1e-6)


def actor_size(obs: int, hidden: int, act: int) -> int:
    """Weights of the actor: two hidden layers, then the mean and log-std heads."""
    return hidden * obs + hidden + hidden * hidden + hidden + 2 * (act * hidden + act)


def critic_size(inp: int, hidden: int) -> int:
    """Weights of one critic on ``inp`` numbers (observation and action) to one Q."""
    return hidden * inp + hidden + hidden * hidden + hidden + hidden + 1


def _layer(flat, o, rows, cols):
    """The ``(rows, cols)`` weight and ``(rows,)`` bias at offset ``o`` of ``flat``."""
    w = flat[o : o + rows * cols].reshape((rows, cols))
    b = flat[o + rows * cols : o + rows * cols + rows]
    return w, b, o + rows * cols + rows


def _dense(x, w, b, relu):
    """x W^T + b, and its ReLU where ``relu``."""
    z = np.dot(x, w.T)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            v = z[i, j] + b[j]
            z[i, j] = max(v, np.float32(0.0)) if relu else v
    return z


def _back(g, x, gw, gb):
    """Add the weight and bias gradients of z = x W^T + b for upstream ``g`` to ``gw``,
    ``gb`` (the input's gradient, g W, is the caller's ``np.dot``)."""
    gw += np.dot(g.T, x)
    for j in range(g.shape[1]):
        s = np.float32(0.0)
        for i in range(g.shape[0]):
            s += g[i, j]
        gb[j] += s


def _relu_mask(g, h):
    """g where the ReLU output h is positive, else 0, in place."""
    for i in range(g.shape[0]):
        for j in range(g.shape[1]):
            if h[i, j] <= 0.0:
                g[i, j] = 0.0


def _actor(p, x, eps, hidden):
    """The squashed Gaussian at observations ``x`` with noise ``eps``: the activations
    (h1, h2, log std before the clip, std), the action and log pi(a|x) (step 1)."""
    n, act = x.shape[0], eps.shape[1]
    w1, b1, o = _layer(p, 0, hidden, x.shape[1])
    w2, b2, o = _layer(p, o, hidden, hidden)
    wm, bm, o = _layer(p, o, act, hidden)
    ws, bs, o = _layer(p, o, act, hidden)
    h1 = _dense(x, w1, b1, True)
    h2 = _dense(h1, w2, b2, True)
    mu = _dense(h2, wm, bm, False)
    ls = _dense(h2, ws, bs, False)
    std = np.empty_like(ls)
    a = np.empty_like(ls)
    logp = np.empty(n, dtype=np.float32)
    for i in range(n):
        s = np.float32(0.0)
        for j in range(act):
            c = min(max(ls[i, j], np.float32(LOG_STD_MIN)), np.float32(LOG_STD_MAX))
            std[i, j] = np.exp(c)
            aij = np.tanh(mu[i, j] + std[i, j] * eps[i, j])
            a[i, j] = aij
            e = eps[i, j]
            s += -np.float32(0.5) * e * e - c - np.float32(_HALF_LOG_2PI)
            s -= np.log(np.float32(1.0) - aij * aij + np.float32(_TANH_EPS))
        logp[i] = s
    return h1, h2, ls, std, a, logp


def _critic(p, o, s, hidden):
    """One critic's Q at inputs ``s`` (observation and action), and its activations."""
    w1, b1, o = _layer(p, o, hidden, s.shape[1])
    w2, b2, o = _layer(p, o, hidden, hidden)
    w3, b3, o = _layer(p, o, 1, hidden)
    h1 = _dense(s, w1, b1, True)
    h2 = _dense(h1, w2, b2, True)
    return _dense(h2, w3, b3, False)[:, 0], h1, h2


def _critic_back(p, gp, o, s, h1, h2, gq, hidden):
    """Backpropagate ``gq`` (dL/dQ per row) through one critic at offset ``o`` into its
    weight gradients in ``gp`` (the critics' layout)."""
    _, _, o1 = _layer(p, o, hidden, s.shape[1])
    w2, _, o2 = _layer(p, o1, hidden, hidden)
    w3, _, _ = _layer(p, o2, 1, hidden)
    gw1, gb1, _ = _layer(gp, o, hidden, s.shape[1])
    gw2, gb2, _ = _layer(gp, o1, hidden, hidden)
    gw3, gb3, _ = _layer(gp, o2, 1, hidden)
    g = gq.reshape((gq.shape[0], 1)).copy()
    _back(g, h2, gw3, gb3)
    g2 = np.dot(g, w3)
    _relu_mask(g2, h2)
    _back(g2, h1, gw2, gb2)
    g1 = np.dot(g2, w2)
    _relu_mask(g1, h1)
    _back(g1, s, gw1, gb1)


def _critic_input_grad(p, o, s, h1, h2, gq, hidden):
    """The gradient (rows, inputs) at the inputs ``s`` of one critic at offset ``o`` for
    upstream ``gq``; its weights take none."""
    w1, _, o1 = _layer(p, o, hidden, s.shape[1])
    w2, _, o2 = _layer(p, o1, hidden, hidden)
    w3, _, _ = _layer(p, o2, 1, hidden)
    g2 = np.dot(gq.reshape((gq.shape[0], 1)).copy(), w3)
    _relu_mask(g2, h2)
    g1 = np.dot(g2, w2)
    _relu_mask(g1, h1)
    return np.dot(g1, w1)


def _adam(p, g, m, v, lr, beta1, beta2, eps, step):
    """One Adam step of ``p`` on ``g`` (torch's arithmetic per element, float32; ``step``
    counts this one), moments ``m``, ``v`` in place."""
    bc1 = 1.0 - beta1**step
    bc2_sqrt = math.sqrt(1.0 - beta2**step)
    step_size = np.float32(lr / bc1)
    c1, b2, c2 = np.float32(1.0 - beta1), np.float32(beta2), np.float32(1.0 - beta2)
    r2, e = np.float32(bc2_sqrt), np.float32(eps)
    for k in range(p.shape[0]):
        gk = g[k]
        m[k] += c1 * (gk - m[k])
        v[k] = v[k] * b2 + c2 * gk * gk
        p[k] -= step_size * m[k] / (np.sqrt(v[k]) / r2 + e)


# Copies are loops, not slice assignments: numba compiles a slice assignment's shape-error
# message (string formatting, about 2 s a shape) into every kernel that has one.


def _columns(x, n):
    """The first ``n`` columns of ``x``, C-contiguous (the actor's part of an observation)."""
    out = np.empty((x.shape[0], n), dtype=np.float32)
    for i in range(x.shape[0]):
        for j in range(n):
            out[i, j] = x[i, j]
    return out


def _inputs(obs, a):
    """The critic's input: the observation and the action side by side."""
    n, d, k = obs.shape[0], obs.shape[1], a.shape[1]
    s = np.empty((n, d + k), dtype=np.float32)
    for i in range(n):
        for j in range(d):
            s[i, j] = obs[i, j]
        for j in range(k):
            s[i, d + j] = a[i, j]
    return s


def _alpha_step(log_alpha, logp, target_entropy, m, v, adam, step):
    """Step 2: alpha = exp(log_alpha) read before its Adam step on the loss
    -mean(log_alpha (log pi + target)); (alpha, that loss)."""
    n = logp.shape[0]
    inv_n = np.float32(1.0 / n)
    alpha = np.float32(np.exp(log_alpha[0]))
    s_t = np.float32(0.0)
    for i in range(n):
        s_t += logp[i] + np.float32(target_entropy)
    grad = np.empty(1, dtype=np.float32)
    grad[0] = -s_t * inv_n
    loss = -log_alpha[0] * s_t * inv_n
    _adam(log_alpha, grad, m, v, adam[0], adam[1], adam[2], adam[3], step)
    return alpha, loss


def _bellman(actor, target, next_obs, eps_next, rew, done, alpha, gamma, actor_obs, hidden):
    """Step 3: y = r + (1 - done) gamma (min of the target critics at (o', a') - alpha
    log pi(a'|o')), a' drawn at o' with ``eps_next``."""
    xn = _columns(next_obs, actor_obs)
    a_next, logp_next = _actor(actor, xn, eps_next, hidden)[4:]
    sn = _inputs(next_obs, a_next)
    size = critic_size(sn.shape[1], hidden)
    q1t = _critic(target, 0, sn, hidden)[0]
    q2t = _critic(target, size, sn, hidden)[0]
    y = np.empty(next_obs.shape[0], dtype=np.float32)
    for i in range(y.shape[0]):
        nq = min(q1t[i], q2t[i]) - alpha * logp_next[i]
        y[i] = rew[i] + (np.float32(1.0) - done[i]) * np.float32(gamma) * nq
    return y


def _critic_grads(critic, obs, act, y, hidden):
    """Step 4's loss 0.5 sum over both critics of mean((Q(o, a) - y)^2): its gradient
    (flat, the critics' layout) and its value."""
    n = obs.shape[0]
    inv_n = np.float32(1.0 / n)
    s = _inputs(obs, act)
    size = critic_size(s.shape[1], hidden)
    gc = np.zeros_like(critic)
    loss = np.float32(0.0)
    for k in range(2):
        q, c1, c2 = _critic(critic, k * size, s, hidden)
        gq = np.empty(n, dtype=np.float32)
        sq = np.float32(0.0)
        for i in range(n):
            d = q[i] - y[i]
            sq += d * d
            gq[i] = d * inv_n  # d/dq of 0.5 mean(d^2)
        loss += np.float32(0.5) * (sq * inv_n)
        _critic_back(critic, gc, k * size, s, c1, c2, gq, hidden)
    return gc, loss


def _min_q_grads(critic, obs, a_pi, alpha, logp, hidden):
    """Step 5's mean(alpha log pi - min Q(o, a_pi)) on the critics as they are: its value
    and its gradient with respect to a_pi (the critics' weights take none)."""
    n = obs.shape[0]
    inv_n = np.float32(1.0 / n)
    sp = _inputs(obs, a_pi)
    size = critic_size(sp.shape[1], hidden)
    q1p, d11, d12 = _critic(critic, 0, sp, hidden)
    q2p, d21, d22 = _critic(critic, size, sp, hidden)
    g1 = np.zeros(n, dtype=np.float32)
    g2 = np.zeros(n, dtype=np.float32)
    total = np.float32(0.0)
    for i in range(n):
        first = q1p[i] <= q2p[i]  # torch.min's index: the first on a tie
        total += alpha * logp[i] - (q1p[i] if first else q2p[i])
        if first:
            g1[i] = -inv_n
        else:
            g2[i] = -inv_n
    gs = _critic_input_grad(critic, 0, sp, d11, d12, g1, hidden)
    gs += _critic_input_grad(critic, size, sp, d21, d22, g2, hidden)
    return total * inv_n, gs[:, obs.shape[1] :]


def _actor_grads(actor, x, h1, h2, ls, std, a_pi, eps_pi, g_a, alpha, hidden):
    """Backpropagate step 5's loss into the actor's weights (flat, its layout): ``g_a`` is
    its gradient at the action, alpha / n its gradient at each log pi; through the tanh,
    the Gaussian's sample mu + std eps, the clip of log std, the heads and the ReLUs."""
    n, act_n = a_pi.shape[0], a_pi.shape[1]
    g_mu = np.empty((n, act_n), dtype=np.float32)
    g_ls = np.empty((n, act_n), dtype=np.float32)
    g_logp = alpha * np.float32(1.0 / n)
    for i in range(n):
        for j in range(act_n):
            aij = a_pi[i, j]
            one = np.float32(1.0) - aij * aij
            gu = g_a[i, j] * one + g_logp * np.float32(2.0) * aij * one / (
                one + np.float32(_TANH_EPS)
            )
            g_mu[i, j] = gu
            inside = LOG_STD_MIN <= ls[i, j] <= LOG_STD_MAX  # the clip's gradient
            g_ls[i, j] = (gu * std[i, j] * eps_pi[i, j] - g_logp) if inside else 0.0
    gp = np.zeros_like(actor)
    _, _, o1 = _layer(actor, 0, hidden, x.shape[1])
    w2, _, o2 = _layer(actor, o1, hidden, hidden)
    wm, _, o3 = _layer(actor, o2, act_n, hidden)
    ws, _, _ = _layer(actor, o3, act_n, hidden)
    gw1, gb1, _ = _layer(gp, 0, hidden, x.shape[1])
    gw2, gb2, _ = _layer(gp, o1, hidden, hidden)
    gwm, gbm, _ = _layer(gp, o2, act_n, hidden)
    gws, gbs, _ = _layer(gp, o3, act_n, hidden)
    _back(g_mu, h2, gwm, gbm)
    gh2 = np.dot(g_mu, wm)
    _back(g_ls, h2, gws, gbs)
    gh2 += np.dot(g_ls, ws)
    _relu_mask(gh2, h2)
    _back(gh2, h1, gw2, gb2)
    gh1 = np.dot(gh2, w2)
    _relu_mask(gh1, h1)
    _back(gh1, x, gw1, gb1)
    return gp


def _polyak(target, critic, tau):
    """Step 6: target <- target (1 - tau) + tau critic (SB3's multiply, then add)."""
    keep, mix = np.float32(1.0 - tau), np.float32(tau)
    for k in range(target.shape[0]):
        target[k] = target[k] * keep + mix * critic[k]


def _update(nets, moments, steps, batch, eps_pi, eps_next, hyper, actor_obs, hidden, out):
    """One SAC update in place (steps 1-6 above).

    Args:
        nets: (actor, critics, target critics, log_alpha (1,)), flat float32.
        moments: Adam's (m, v) of the actor, the critics and log_alpha, in that order.
        steps: Adam's step counts (actor, critics, alpha), float64, incremented here.
        batch: (obs, actions, next obs, rewards (n,), dones (n,)), float32.
        eps_pi, eps_next: the Gaussian noise (n, act) of the actions at o and at o'.
        hyper: (learning rate, gamma, tau, target entropy, beta1, beta2, Adam's eps).
        actor_obs, hidden: the actor's input width (the first numbers of obs), the width
            of every hidden layer.
        out: receives (alpha, actor loss, critic loss, alpha loss), as SB3 logs them.
    """
    actor, critic, target, log_alpha = nets
    obs, act, next_obs, rew, done = batch
    adam = (hyper[0], hyper[4], hyper[5], hyper[6])
    x = _columns(obs, actor_obs)
    h1, h2, ls, std, a_pi, logp = _actor(actor, x, eps_pi, hidden)
    steps[2] += 1.0
    alpha, out[3] = _alpha_step(log_alpha, logp, hyper[3], moments[4], moments[5], adam, steps[2])
    y = _bellman(actor, target, next_obs, eps_next, rew, done, alpha, hyper[1], actor_obs, hidden)
    gc, out[2] = _critic_grads(critic, obs, act, y, hidden)
    steps[1] += 1.0
    _adam(critic, gc, moments[2], moments[3], adam[0], adam[1], adam[2], adam[3], steps[1])
    out[1], g_a = _min_q_grads(critic, obs, a_pi, alpha, logp, hidden)
    out[0] = alpha
    gp = _actor_grads(actor, x, h1, h2, ls, std, a_pi, eps_pi, g_a, alpha, hidden)
    steps[0] += 1.0
    _adam(actor, gp, moments[0], moments[1], adam[0], adam[1], adam[2], adam[3], steps[0])
    _polyak(target, critic, hyper[2])


def _act(actor, obs, eps, obs_in, hidden, out):
    """The actor's squashed Gaussian action tanh(mu + std eps) at the first ``obs_in``
    numbers of each observation, into ``out`` (what SB3's ``predict`` samples)."""
    a = _actor(actor, _columns(obs, obs_in), eps, hidden)[4]
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = a[i, j]


def _gather(valid, rows, envs, skip_row, taken, obs, act, nxt, rew, done, timeout, b):
    """Copy the transitions (rows[k], envs[k]) that are ``valid`` (and not in row
    ``skip_row``) into batch ``b``'s arrays (obs, actions, next obs, rewards, dones) from
    position ``taken``, in draw order, until it is full; the count it then holds."""
    n = b[0].shape[0]
    for k in range(rows.shape[0]):
        if taken == n:
            break
        r, e = rows[k], envs[k]
        if not valid[r, e] or r == skip_row:
            continue
        for j in range(obs.shape[2]):
            b[0][taken, j] = obs[r, e, j]
            b[2][taken, j] = nxt[r, e, j]
        for j in range(act.shape[2]):
            b[1][taken, j] = act[r, e, j]
        b[3][taken] = rew[r, e]
        b[4][taken] = done[r, e] * (np.float32(1.0) - timeout[r, e])
        taken += 1
    return taken


def _batches(k, g_steps, given, source, stored, batch, rows, envs, nets, moments, steps, eps, run):
    """Updates ``k`` to ``g_steps - 1`` in place (:func:`_update`), each on the first rows of
    ``batch``: for update ``k`` the ``given`` rows already there, else (and for every later
    update) a batch drawn and gathered here. Per round ``rows`` then ``envs`` are drawn from
    ``source`` (numpy's global generator's state, the buffer's high for each), at most 100
    rounds, as ``RelabelReplayBuffer.sample_arrays`` draws them; fewer rows than a batch if
    the rounds fell short. Returns where it stopped: ``g_steps``, or the update for which
    100 rounds found no valid transition (the caller fills that batch).

    ``stored``: (valid, skip row, obs, actions, next obs, rewards, dones, timeouts) of the
    buffer; ``batch``: (obs, actions, next obs, rewards (n,), dones (n,)); ``eps``:
    (g_steps, 2, n, act) noise; ``run``: (hyper, actor_obs, hidden, logged (g_steps, 4))."""
    state, end, n_envs = source
    valid, skip = stored[0], stored[1]
    n = batch[0].shape[0]
    while k < g_steps:
        got = given
        given = 0
        if got == 0:
            for _ in range(100):
                randint_into(state, end, rows)
                randint_into(state, n_envs, envs)
                got = _gather(valid, rows, envs, skip, got, *stored[2:], batch)
                if got == n:
                    break
        if got == 0:
            return k
        obs, act, nxt, rew, done = batch
        b = (obs[:got], act[:got], nxt[:got], rew[:got], done[:got])
        _update(nets, moments, steps, b, eps[k, 0], eps[k, 1], run[0], run[1], run[2], run[3][k])
        k += 1
    return k


def update_once(nets, moments, steps, batch, eps_pi, eps_next, hyper, actor_obs, hidden, out):
    """One update (:func:`_update`'s arguments; ``batch``'s rewards and dones (n,)) through
    the compiled ``batches`` with the batch given: the one compiled update every caller
    runs (the learner's own loop passes arrays of these types)."""
    n = eps_pi.shape[0]
    obs, actions = batch[0], batch[1]
    given = tuple(np.ascontiguousarray(a, dtype=np.float32) for a in batch)
    eps = np.stack([eps_pi, eps_next]).astype(np.float32)[None]
    logged = np.zeros((1, 4))
    compiled().batches(
        0, 1, n, idle_source(), idle_stored(obs.shape[1], actions.shape[1]), given,
        *round_buffers(n), nets, moments, steps, eps, (hyper, actor_obs, hidden, logged),
    )  # fmt: skip
    out[:] = logged[0]


def idle_source() -> tuple[np.ndarray, int, int]:
    """A generator state for a ``batches`` call that draws nothing (every batch given)."""
    return np.zeros(draws.STATE_WORDS, dtype=np.uint32), 1, 1


def idle_stored(obs_dim: int, act_dim: int) -> tuple[Any, ...]:
    """A buffer of one transition, never read, for a ``batches`` call that draws nothing."""
    f32 = np.float32
    arrays = (np.zeros((1, 1, obs_dim), f32), np.zeros((1, 1, act_dim), f32))
    return (np.zeros((1, 1), bool), -1, arrays[0], arrays[1], arrays[0].copy(),
            *(np.zeros((1, 1), f32) for _ in range(3)))  # fmt: skip


def round_buffers(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``batches``' round buffers for a batch of ``n``: a round's rows, then its envs."""
    return np.empty(4 * n, dtype=np.int64), np.empty(4 * n, dtype=np.int64)


@functools.lru_cache(maxsize=1)
def compiled() -> types.SimpleNamespace:
    """The compiled entries ``batches``, ``act`` and ``gather`` (imports numba; each
    compiles on its first call, or loads from :func:`tetherperch.jit.cache_dir` of this
    file and ``learn.draws``)."""
    from numba.extending import register_jitable

    helpers = (_layer, _dense, _back, _relu_mask, _actor, _critic, _adam, _columns, _inputs)
    grads = (_critic_back, _critic_input_grad)
    steps = (_alpha_step, _bellman, _critic_grads, _min_q_grads, _actor_grads, _polyak)
    draws.compiled()  # registers the draws for compiled callers
    for fn in (*helpers, *grads, *steps, _update, _gather, critic_size):
        register_jitable(error_model="numpy")(fn)
    entries: dict[str, tuple[Callable[..., Any], bool]] = {
        "batches": (_batches, False),
        "act": (_act, False),
        "gather": (_gather, False),
    }
    return jit.njit_entries([__file__, draws.__file__], entries)
