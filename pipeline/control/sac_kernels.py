"""Compiled (numba, nopython) kernels of the fast SAC learner (:mod:`pipeline.control.fast_sac`).

One SAC update of K agents, acting, and Q values, on flat float32 parameter buffers. The networks are ReLU
MLPs described by a layer table: row ``l`` = ``(w_offset, b_offset, n_in, n_out)`` into one agent's (or one
critic's) parameter block, ``W`` stored ``(n_in, n_out)`` row-major (``y = x W + b``). Blocks are agent-major:
agent k's actor starts at ``k * actor_block``, its critic c at ``(k * C + c) * critic_block``.

Why compiled: the networks are tiny (~10 MFLOP per update), so an eager framework spends most of an update
dispatching ~150 small operations (~3 us each); here the matrix products are BLAS calls (``np.dot``) and all
element-wise work is loops in one function, so the update costs about its arithmetic.

Numerics: the matrix products are float32 (as torch's); element-wise work is evaluated in float64 and stored
in float32, and sums accumulate in float64, so results agree with SB3's float32 computation to round-off
(``tests/test_fast_sac.py``). Compilation takes several seconds on first use and is cached on disk with the
simulation core's kernels (``~/.cache/gla-pipeline/numba`` unless ``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from pipeline.sim import compiled as _sim_compiled  # noqa: F401  (sets numba's cache outside the sources)

# SB3's clamp of the log standard deviation (stable_baselines3.sac.policies.LOG_STD_MIN/MAX), the epsilon of its
# squashed Gaussian (SquashedDiagGaussianDistribution) and torch.distributions.Normal's constant; the floor of
# the softplus std (pipeline.control.policy._STD_FLOOR); torch's softplus threshold.
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
TANH_EPS = 1e-6
LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
STD_FLOOR = 1e-6
SOFTPLUS_THRESHOLD = 20.0

# hyper-parameter vector of sac_update; the last four are the CAPS smoothness terms
# (pipeline.control.smoothness: temporal and spatial weight, perturbation std, 1.0 for squared distances)
(H_GAMMA, H_TAU, H_LR, H_LR_ENT, H_BETA1, H_BETA2, H_EPS, H_TARGET_ENTROPY,
 H_CAPS_TEMPORAL, H_CAPS_SPATIAL, H_CAPS_STD, H_CAPS_SQUARED) = range(12)
N_HYPER = 12


# ---- MLP pieces --------------------------------------------------------------------------------------
@njit(cache=True)
def _workspace_size(layers, first, last, rows):
    n = 0
    for l in range(first, last):
        n += rows * layers[l, 3]
    return n


@njit(cache=True)
def _mlp_forward(params, base, layers, first, last, x, ws, relu_last):
    """Layers ``first .. last-1`` on x (R, n_in): each layer's output (R, n_out) is stored in ``ws``, one after
    the other; ReLU after every layer but the last (and after the last with ``relu_last``). Returns the
    output."""
    R = x.shape[0]
    h = x
    pos = 0
    for l in range(first, last):
        w_off, b_off, n_in, n_out = layers[l, 0], layers[l, 1], layers[l, 2], layers[l, 3]
        W = params[base + w_off:base + w_off + n_in * n_out].reshape(n_in, n_out)
        b = params[base + b_off:base + b_off + n_out]
        out = ws[pos:pos + R * n_out].reshape(R, n_out)
        np.dot(h, W, out)
        relu = l < last - 1 or relu_last
        for i in range(R):
            for j in range(n_out):
                v = out[i, j] + b[j]
                out[i, j] = v if (v > 0 or not relu) else 0.0
        h = out
        pos += R * n_out
    return h


@njit(cache=True)
def _mlp_backward(params, grads, base, layers, first, last, x, ws, rows, d, weight_grads, input_grad):
    """Backpropagate ``d`` = dL/dz (rows, n_out) of the last layer's pre-activation through the MLP whose
    forward pass :func:`_mlp_forward` stored in ``ws`` (from x, R rows); only the first ``rows`` rows carry a
    gradient. With ``weight_grads`` dL/dW, dL/db overwrite ``grads`` (same layout as ``params``). Returns
    dL/dx (rows, n_in) if ``input_grad`` (else ``d`` unchanged)."""
    R = x.shape[0]
    n_layers = last - first
    offsets = np.empty(n_layers, np.int64)
    pos = 0
    for l in range(first, last):
        offsets[l - first] = pos
        pos += R * layers[l, 3]
    for l in range(last - 1, first - 1, -1):
        w_off, b_off, n_in, n_out = layers[l, 0], layers[l, 1], layers[l, 2], layers[l, 3]
        if l == first:
            a_in = x[:rows]
        else:
            o = offsets[l - 1 - first]
            a_in = ws[o:o + R * n_in].reshape(R, n_in)[:rows]
        W = params[base + w_off:base + w_off + n_in * n_out].reshape(n_in, n_out)
        if weight_grads:
            gW = grads[base + w_off:base + w_off + n_in * n_out].reshape(n_in, n_out)
            np.dot(a_in.T, d, gW)
            for j in range(n_out):
                s = 0.0
                for i in range(rows):
                    s += d[i, j]
                grads[base + b_off + j] = s
        if l > first or input_grad:
            d_in = np.empty((rows, n_in), np.float32)
            np.dot(d, W.T, d_in)
            if l > first:
                for i in range(rows):
                    for j in range(n_in):
                        if a_in[i, j] <= 0:
                            d_in[i, j] = 0.0
            d = d_in
    return d


@njit(cache=True)
def _adam(param, grad, m, v, start, stop, step, lr, beta1, beta2, eps):
    """torch.optim.Adam's update (no weight decay, no AMSGrad) of ``param[start:stop]`` at step ``step``."""
    bias_correction1 = 1.0 - beta1 ** step
    bias_correction2_sqrt = math.sqrt(1.0 - beta2 ** step)
    step_size = lr / bias_correction1
    for i in range(start, stop):
        g = grad[i]
        m_i = m[i] + (1.0 - beta1) * (g - m[i])
        v_i = beta2 * v[i] + (1.0 - beta2) * g * g
        m[i] = m_i
        v[i] = v_i
        param[i] -= step_size * m[i] / (math.sqrt(v[i]) / bias_correction2_sqrt + eps)


# ---- actor ----------------------------------------------------------------------------------------------
@njit(cache=True)
def _actor_input(obs_parts, odd):
    """Network rows for the observation blocks (P, R, n_o): [part 0, (-part 0), part 1, (-part 1), ...]."""
    P, R, n_o = obs_parts.shape
    G = 2 if odd else 1
    x = np.empty((P * G * R, n_o), np.float32)
    for p in range(P):
        for i in range(R):
            for j in range(n_o):
                x[(p * G) * R + i, j] = obs_parts[p, i, j]
                if odd:
                    x[(p * G + 1) * R + i, j] = -obs_parts[p, i, j]
    return x


@njit(cache=True)
def _actor_heads(actor, base, layers, n_trunk, n_mean, x, ws_trunk, ws_mean, s_raw):
    """Trunk, mean branch and std head on the network rows x: (latent, mean_raw); s_raw (R, n_a) filled."""
    latent = _mlp_forward(actor, base, layers, 0, n_trunk, x, ws_trunk, True)
    mean_raw = _mlp_forward(actor, base, layers, n_trunk, n_trunk + n_mean, latent, ws_mean, False)
    std_layer = n_trunk + n_mean
    w_off, b_off, n_in, n_out = layers[std_layer, 0], layers[std_layer, 1], layers[std_layer, 2], layers[std_layer, 3]
    W = actor[base + w_off:base + w_off + n_in * n_out].reshape(n_in, n_out)
    np.dot(latent, W, s_raw)
    for i in range(s_raw.shape[0]):
        for j in range(n_out):
            s_raw[i, j] += actor[base + b_off + j]
    return latent, mean_raw


@njit(cache=True)
def _softplus(x):
    return x if x > SOFTPLUS_THRESHOLD else math.log1p(math.exp(x))


@njit(cache=True)
def _mean_std(mean_raw, s_raw, p, R, i, j, odd):
    """Mean and (pre-floor) std of sample i of block p (R samples per block), action j."""
    if odd:
        pos, neg = (2 * p) * R + i, (2 * p + 1) * R + i
        return (0.5 * (mean_raw[pos, j] - mean_raw[neg, j]),
                0.5 * (_softplus(s_raw[pos, j]) + _softplus(s_raw[neg, j])))
    row = p * R + i
    return mean_raw[row, j], _softplus(s_raw[row, j])


@njit(cache=True)
def _log_std(std):
    raw = math.log(std + STD_FLOOR)
    return min(max(raw, LOG_STD_MIN), LOG_STD_MAX), raw


@njit(cache=True)
def act(actor, actor_block, layers, n_trunk, n_mean, obs, noise, stochastic, odd):
    """Actions (K, N, n_a) float32 in [-1, 1] for normalised observations obs (K, N, n_o): tanh of
    mean + std * noise (``stochastic``; noise (K, N, n_a) standard normal) or of the mean."""
    K, N, n_o = obs.shape
    n_a = layers[n_trunk + n_mean, 3]
    out = np.empty((K, N, n_a), np.float32)
    G = 2 if odd else 1
    R = G * N
    ws_trunk = np.empty(_workspace_size(layers, 0, n_trunk, R), np.float32)
    ws_mean = np.empty(_workspace_size(layers, n_trunk, n_trunk + n_mean, R), np.float32)
    s_raw = np.empty((R, n_a), np.float32)
    for k in range(K):
        x = _actor_input(obs[k:k + 1], odd)
        _, mean_raw = _actor_heads(actor, k * actor_block, layers, n_trunk, n_mean, x, ws_trunk, ws_mean, s_raw)
        for i in range(N):
            for j in range(n_a):
                mean, std = _mean_std(mean_raw, s_raw, 0, N, i, j, odd)
                if stochastic:
                    log_std, _ = _log_std(std)
                    mean = mean + noise[k, i, j] * math.exp(log_std)
                out[k, i, j] = math.tanh(mean)
    return out


@njit(cache=True)
def q_values(critic, critic_block, layers, n_critics, x):
    """Q of every critic (K, C, R) at critic inputs x (K, R, n_o + n_a)."""
    K, R, _ = x.shape
    n_layers = layers.shape[0]
    q = np.empty((K, n_critics, R), np.float32)
    ws = np.empty(_workspace_size(layers, 0, n_layers, R), np.float32)
    for k in range(K):
        xk = np.ascontiguousarray(x[k])
        for c in range(n_critics):
            out = _mlp_forward(critic, (k * n_critics + c) * critic_block, layers, 0, n_layers, xk, ws, False)
            for i in range(R):
                q[k, c, i] = out[i, 0]
    return q


@njit(cache=True)
def _add_smoothness_gradient(mean_raw, s_raw, B, n_a, odd, w_temporal, w_spatial, squared, d_mean_net):
    """The CAPS terms on the deterministic actions mu_p = tanh(mean) of blocks p = 0 (obs), 1 (next_obs),
    2 (perturbed obs): ``w_T mean_i f(|mu_0 - mu_1|) + w_S mean_i f(|mu_0 - mu_2|)``, f(d) = d or d^2
    (``squared``). Adds its gradient with respect to the mean network's outputs to ``d_mean_net`` (rows of
    all three blocks, odd-symmetric layout as :func:`_mean_std`) and returns the loss. The plain norm's
    gradient at d = 0 is taken as 0 (torch's subgradient of vector_norm)."""
    loss = 0.0
    mu = np.empty((3, n_a))
    d_mu = np.empty((3, n_a))
    for i in range(B):
        for p in range(3):
            for j in range(n_a):
                mean, _ = _mean_std(mean_raw, s_raw, p, B, i, j, odd)
                mu[p, j] = math.tanh(mean)
                d_mu[p, j] = 0.0
        for q, w in ((1, w_temporal), (2, w_spatial)):
            if w <= 0.0:
                continue
            dist2 = 0.0
            for j in range(n_a):
                dist2 += (mu[0, j] - mu[q, j]) ** 2
            if squared:
                loss += w * dist2 / B
                g = 2.0 * w / B
            else:
                dist = math.sqrt(dist2)
                loss += w * dist / B
                g = w / (B * dist) if dist > 0.0 else 0.0
            for j in range(n_a):
                diff = g * (mu[0, j] - mu[q, j])
                d_mu[0, j] += diff
                d_mu[q, j] -= diff
        for p in range(3):
            for j in range(n_a):
                d_mean = d_mu[p, j] * (1.0 - mu[p, j] * mu[p, j])
                if odd:
                    d_mean_net[(2 * p) * B + i, j] += 0.5 * d_mean
                    d_mean_net[(2 * p + 1) * B + i, j] -= 0.5 * d_mean
                else:
                    d_mean_net[p * B + i, j] += d_mean
    return loss


# ---- the update -----------------------------------------------------------------------------------------
@njit(cache=True, parallel=True)
def sac_update(data, index, noise, perturbation,
               actor, actor_grad, actor_m, actor_v, actor_block, actor_layers, n_trunk, n_mean,
               critic, critic_grad, critic_m, critic_v, target, critic_block, critic_layers, n_critics,
               log_ent, log_ent_grad, ent_m, ent_v,
               hyper, step, learn_ent, polyak, odd, n_obs, losses):
    """One SAC gradient step of each of K agents, in SB3's order (``SAC.train``): temperature loss, critic
    targets and critic step, actor loss through the updated critics and actor step, temperature step (its new
    value is not used in this update, so its place in the order does not matter), Polyak average.

    data (K, capacity, row) replay rows ``[obs, action, next_obs, reward]``, or ``[obs, action, next_obs,
    reward, discount]`` for n-step returns (the row's bootstrap factor, gamma^k, instead of ``hyper[H_GAMMA]``:
    :class:`pipeline.control.fast_sac.NStepReturns`); index (K, B) rows to use;
    noise (K, 2, B, n_a) standard-normal draws at obs and next_obs. Parameters, gradients and Adam moments are
    updated in place; ``step``: Adam's step number of this update (all three optimisers step together);
    ``polyak``: whether the targets move this update. ``losses`` (K, 5) receives critic loss, actor loss,
    entropy coefficient, entropy-coefficient loss and the smoothness loss. All transitions are bootstrapped:
    the GLA task ends episodes by time limit only (SB3 stores them with ``dones = 0``).

    CAPS smoothness terms (``hyper[H_CAPS_TEMPORAL]`` or ``hyper[H_CAPS_SPATIAL]`` > 0; the same loss as
    :func:`pipeline.control.smoothness.smoothness_loss`, added to the actor's gradient before its step):
    the deterministic action tanh(mean) is evaluated at obs, next_obs and obs + std * ``perturbation``
    (K, B, n_o) standard normal -- a third block of network rows, back-propagated with the first two. With
    both weights 0 the perturbation is not read and the update is the plain SAC update.

    The agents are updated in parallel threads (``prange``; as many as ``numba.set_num_threads`` allows -- the
    training takes the cores its gate workers leave): each reads and writes only its own blocks, and its arithmetic is the same whichever thread runs it, so the
    bits do not depend on the threads.
    """
    for k in prange(index.shape[0]):    # agents in parallel: each writes only its own blocks
        _update_agent(k, data, index, noise, perturbation,
                      actor, actor_grad, actor_m, actor_v, actor_block, actor_layers, n_trunk, n_mean,
                      critic, critic_grad, critic_m, critic_v, target, critic_block, critic_layers, n_critics,
                      log_ent, log_ent_grad, ent_m, ent_v, hyper, step, learn_ent, polyak, odd, n_obs, losses)


@njit(cache=True)
def _update_agent(k, data, index, noise, perturbation,
                  actor, actor_grad, actor_m, actor_v, actor_block, actor_layers, n_trunk, n_mean,
                  critic, critic_grad, critic_m, critic_v, target, critic_block, critic_layers, n_critics,
                  log_ent, log_ent_grad, ent_m, ent_v, hyper, step, learn_ent, polyak, odd, n_obs, losses):
    """Agent ``k``'s part of :func:`sac_update` (its own scratch arrays: agents run in parallel threads)."""
    B = index.shape[1]
    n_a = noise.shape[3]
    n_o = n_obs
    d_in = n_o + n_a
    C = n_critics
    gamma, tau, lr, lr_ent = hyper[H_GAMMA], hyper[H_TAU], hyper[H_LR], hyper[H_LR_ENT]
    beta1, beta2, eps, target_entropy = hyper[H_BETA1], hyper[H_BETA2], hyper[H_EPS], hyper[H_TARGET_ENTROPY]
    G = 2 if odd else 1
    w_temporal, w_spatial = hyper[H_CAPS_TEMPORAL], hyper[H_CAPS_SPATIAL]
    caps = w_temporal > 0.0 or w_spatial > 0.0
    P = 3 if caps else 2              # observation blocks: obs, next_obs (and the perturbed obs for CAPS)
    R = P * G * B                     # network rows: the blocks and their mirror images
    n_cl = critic_layers.shape[0]
    std_layer = n_trunk + n_mean

    obs_parts = np.empty((P, B, n_o), np.float32)
    actions = np.empty((B, n_a), np.float32)
    rewards = np.empty(B, np.float64)
    discounts = np.full(B, gamma, np.float64)
    row_discount = data.shape[2] > 2 * n_o + n_a + 1     # n-step rows carry their own bootstrap factor
    ws_trunk = np.empty(_workspace_size(actor_layers, 0, n_trunk, R), np.float32)
    ws_mean = np.empty(_workspace_size(actor_layers, n_trunk, n_trunk + n_mean, R), np.float32)
    s_raw = np.empty((R, n_a), np.float32)
    a = np.empty((2, B, n_a), np.float32)
    log_prob = np.empty((2, B), np.float64)
    # per sample of the obs block, for the actor's backward pass
    std_pre = np.empty((B, n_a), np.float64)
    std_e = np.empty((B, n_a), np.float64)
    raw_log_std = np.empty((B, n_a), np.float64)
    x_critic = np.empty((B, d_in), np.float32)
    ws_critic = np.empty((C, _workspace_size(critic_layers, 0, n_cl, B)), np.float32)
    q = np.empty((C, B), np.float64)
    y = np.empty(B, np.float64)
    d_q = np.empty((B, 1), np.float32)


    # -- batch
    for i in range(B):
        r = index[k, i]
        for j in range(n_o):
            obs_parts[0, i, j] = data[k, r, j]
            obs_parts[1, i, j] = data[k, r, n_o + n_a + j]
            if caps:
                obs_parts[2, i, j] = obs_parts[0, i, j] + hyper[H_CAPS_STD] * perturbation[k, i, j]
        for j in range(n_a):
            actions[i, j] = data[k, r, n_o + j]
        rewards[i] = data[k, r, 2 * n_o + n_a]
        if row_discount:
            discounts[i] = data[k, r, 2 * n_o + n_a + 1]

    # -- actor at obs and next_obs (same parameters until the actor's own step)
    a_base = k * actor_block
    x = _actor_input(obs_parts, odd)
    latent, mean_raw = _actor_heads(actor, a_base, actor_layers, n_trunk, n_mean, x, ws_trunk, ws_mean, s_raw)
    for p in range(2):
        for i in range(B):
            lp = 0.0
            for j in range(n_a):
                mean, std = _mean_std(mean_raw, s_raw, p, B, i, j, odd)
                log_std, raw = _log_std(std)
                s_e = math.exp(log_std)
                u = mean + noise[k, p, i, j] * s_e
                a_ij = math.tanh(u)
                a[p, i, j] = a_ij
                lp += -((u - mean) ** 2) / (2.0 * s_e * s_e) - log_std - LOG_SQRT_2PI
                lp -= math.log(1.0 - a_ij * a_ij + TANH_EPS)
                if p == 0:
                    std_pre[i, j], std_e[i, j], raw_log_std[i, j] = std, s_e, raw
            log_prob[p, i] = lp

    # -- temperature: loss -(log alpha (log pi + target)).mean() with alpha before its step
    alpha = math.exp(log_ent[k])
    gap = 0.0
    for i in range(B):
        gap += log_prob[0, i]
    gap = gap / B + target_entropy
    log_ent_grad[k] = -gap
    losses[k, 2] = alpha
    losses[k, 3] = -log_ent[k] * gap

    # -- critic targets at (next_obs, next action) from the target critics
    for i in range(B):
        for j in range(n_o):
            x_critic[i, j] = obs_parts[1, i, j]
        for j in range(n_a):
            x_critic[i, n_o + j] = a[1, i, j]
    for c in range(C):
        out = _mlp_forward(target, (k * C + c) * critic_block, critic_layers, 0, n_cl, x_critic, ws_critic[c],
                           False)
        for i in range(B):
            q[c, i] = out[i, 0]
    for i in range(B):
        q_min = q[0, i]
        for c in range(1, C):
            q_min = min(q_min, q[c, i])
        y[i] = rewards[i] + discounts[i] * (q_min - alpha * log_prob[1, i])

    # -- critic loss 0.5 sum_c mean_b (q_c - y)^2, its gradient, critic step
    for i in range(B):
        for j in range(n_o):
            x_critic[i, j] = obs_parts[0, i, j]
        for j in range(n_a):
            x_critic[i, n_o + j] = actions[i, j]
    critic_loss = 0.0
    for c in range(C):
        c_base = (k * C + c) * critic_block
        out = _mlp_forward(critic, c_base, critic_layers, 0, n_cl, x_critic, ws_critic[c], False)
        for i in range(B):
            err = out[i, 0] - y[i]
            critic_loss += 0.5 * err * err / B
            d_q[i, 0] = err / B
        _mlp_backward(critic, critic_grad, c_base, critic_layers, 0, n_cl, x_critic, ws_critic[c], B, d_q,
                      True, False)
    losses[k, 0] = critic_loss
    _adam(critic, critic_grad, critic_m, critic_v, k * C * critic_block, (k + 1) * C * critic_block, step,
          lr, beta1, beta2, eps)

    # -- actor loss mean_b (alpha log pi - min_c q_c(obs, a_pi)) with the updated critics
    for i in range(B):
        for j in range(n_a):
            x_critic[i, n_o + j] = a[0, i, j]
    for c in range(C):
        out = _mlp_forward(critic, (k * C + c) * critic_block, critic_layers, 0, n_cl, x_critic, ws_critic[c],
                           False)
        for i in range(B):
            q[c, i] = out[i, 0]
    actor_loss = 0.0
    d_a = np.zeros((B, n_a), np.float64)
    which = np.zeros(B, np.int64)
    for i in range(B):
        for c in range(1, C):
            if q[c, i] < q[which[i], i]:    # first index on ties, as torch.min
                which[i] = c
        actor_loss += (alpha * log_prob[0, i] - q[which[i], i]) / B
    losses[k, 1] = actor_loss
    for c in range(C):
        for i in range(B):
            d_q[i, 0] = -1.0 / B if which[i] == c else 0.0
        d_x = _mlp_backward(critic, critic_grad, (k * C + c) * critic_block, critic_layers, 0, n_cl, x_critic,
                            ws_critic[c], B, d_q, False, True)
        for i in range(B):
            for j in range(n_a):
                d_a[i, j] += d_x[i, n_o + j]

    # -- actor backward: tanh squashing, reparameterisation, clamp, log, odd symmetry, softplus
    rows_sac = G * B                  # the obs block carries the SAC loss's gradient
    rows = P * G * B if caps else rows_sac
    d_mean_net = np.zeros((rows, n_a), np.float32)
    d_s = np.empty((rows_sac, n_a), np.float32)
    alpha_b = alpha / B
    for i in range(B):
        for j in range(n_a):
            a_ij = float(a[0, i, j])
            one_minus = 1.0 - a_ij * a_ij
            d_aij = d_a[i, j] + alpha_b * 2.0 * a_ij / (one_minus + TANH_EPS)  # -log(1 - a^2 + eps)
            d_u = d_aij * one_minus
            d_log_std = d_u * noise[k, 0, i, j] * std_e[i, j] - alpha_b        # log pi has -log_std
            clamp_pass = LOG_STD_MIN <= raw_log_std[i, j] <= LOG_STD_MAX
            d_std = d_log_std / (std_pre[i, j] + STD_FLOOR) if clamp_pass else 0.0
            if odd:
                for row, sign in ((i, 1.0), (B + i, -1.0)):
                    d_mean_net[row, j] = 0.5 * sign * d_u
                    s = s_raw[row, j]
                    d_s[row, j] = 0.5 * d_std * (1.0 if s > SOFTPLUS_THRESHOLD else 1.0 / (1.0 + math.exp(-s)))
            else:
                d_mean_net[i, j] = d_u
                s = s_raw[i, j]
                d_s[i, j] = d_std * (1.0 if s > SOFTPLUS_THRESHOLD else 1.0 / (1.0 + math.exp(-s)))
    losses[k, 4] = _add_smoothness_gradient(mean_raw, s_raw, B, n_a, odd, w_temporal, w_spatial,
                                            hyper[H_CAPS_SQUARED] > 0.0, d_mean_net) if caps else 0.0
    d_latent = _mlp_backward(actor, actor_grad, a_base, actor_layers, n_trunk, n_trunk + n_mean, latent,
                             ws_mean, rows, d_mean_net, True, True)
    w_off, b_off = actor_layers[std_layer, 0], actor_layers[std_layer, 1]
    n_lat = actor_layers[std_layer, 2]
    gW = actor_grad[a_base + w_off:a_base + w_off + n_lat * n_a].reshape(n_lat, n_a)
    latent_rows = latent[:rows_sac]
    np.dot(latent_rows.T, d_s, gW)
    W_std = actor[a_base + w_off:a_base + w_off + n_lat * n_a].reshape(n_lat, n_a)
    d_latent_std = np.empty((rows_sac, n_lat), np.float32)
    np.dot(d_s, W_std.T, d_latent_std)
    for j in range(n_a):
        s = 0.0
        for i in range(rows_sac):
            s += d_s[i, j]
        actor_grad[a_base + b_off + j] = s
    for i in range(rows):
        for j in range(n_lat):
            if latent[i, j] <= 0:
                d_latent[i, j] = 0.0
            elif i < rows_sac:
                d_latent[i, j] = d_latent[i, j] + d_latent_std[i, j]
    _mlp_backward(actor, actor_grad, a_base, actor_layers, 0, n_trunk, x, ws_trunk, rows, d_latent, True, False)
    if odd:
        # the mean's output bias cancels in (g(o) - g(-o)) / 2: its gradient is zero
        last = n_trunk + n_mean - 1
        for j in range(n_a):
            actor_grad[a_base + actor_layers[last, 1] + j] = 0.0

    _adam(actor, actor_grad, actor_m, actor_v, a_base, a_base + actor_block, step, lr, beta1, beta2, eps)
    if learn_ent:
        _adam(log_ent, log_ent_grad, ent_m, ent_v, k, k + 1, step, lr_ent, beta1, beta2, eps)
    if polyak:
        # SB3's polyak_update: target <- (1 - tau) target + tau critic
        for i in range(k * C * critic_block, (k + 1) * C * critic_block):
            target[i] = (1.0 - tau) * target[i] + tau * critic[i]
