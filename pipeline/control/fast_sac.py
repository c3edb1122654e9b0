"""A fast SAC learner for the GLA task: K agents (seeds) trained as one vectorised ensemble.

Same algorithm as SB3's ``SAC.train`` (the reference, ``train.backend: sb3``) with the networks of
:mod:`pipeline.control.policy`: squashed Gaussian actor with the Fig. 4 trunk, mean branch and softplus std
(optionally odd-symmetric), ``n_critics`` Q networks on ``[obs, action]`` with Polyak-averaged targets, the
entropy coefficient learnt towards ``target_entropy`` at its own rate, Adam for all three. What differs is how
the arithmetic is dispatched:

- the parameters of all K agents live in flat float32 buffers (one for the actors, one for the critics, one
  for the target critics); every layer is a ``(G, n_in, n_out)`` view, with G = K for actors and G = K x C for
  critics, so one ``torch.baddbmm`` evaluates the layer for every agent and critic at once;
- the backward passes are written out (ReLU MLPs, tanh squashing, softplus std): no autograd graph, no
  per-parameter ``.grad`` tensors; the gradients land in a flat buffer and Adam (the formula of
  ``torch.optim.Adam``) and the Polyak average (SB3's formula) are a handful of operations on whole buffers;
- one update serves all K agents, so torch's per-operation cost (~3 us, the bulk of SB3's ~4 ms per update for
  these tiny networks) is paid once per ensemble, not once per seed;
- collection runs the actor in NumPy on views of the same buffers (no copies, no torch call per step), and the
  replay buffer is one preallocated (K, capacity, row) array written in place, one row per transition.

:func:`pipeline.control.fast_sac.SACEnsemble.from_sb3` / ``to_sb3`` move the complete learner state (weights,
targets, temperature, Adam moments and step counts) from and to SB3 ``SAC`` models, so that SB3 builds and
initialises the agents (one definition of the configuration) and exports them (``sac_model.zip``, TorchScript,
NumPy actor) exactly as on the SB3 path. ``tests/test_fast_sac.py`` checks losses, gradients and updated
parameters against SB3 on the same batch and noise.

Shapes: K agents, C critics, B batch size, n_o observation size, n_a action size, N environment copies per
agent. Observations are normalised (O(1)), actions in [-1, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import torch as th
from torch import nn

# SB3's clamp of the log standard deviation (stable_baselines3.sac.policies) and the epsilon of its squashed
# Gaussian log-probability (SquashedDiagGaussianDistribution); the floor added to the softplus std before the
# logarithm (pipeline.control.policy).
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN

from pipeline.control.policy import _STD_FLOOR, GLAActor

_TANH_EPS = 1e-6
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))   # as torch.distributions.Normal.log_prob
_softplus_backward = th.ops.aten.softplus_backward
_relu_backward = th.ops.aten.threshold_backward


# ---- flat parameter buffers ---------------------------------------------------------------------------
class LayerStack:
    """Layout of a stack of G equally shaped ReLU MLPs in one flat buffer.

    ``sizes`` [n_0, ..., n_L]: layer l maps n_l -> n_{l+1}. Layer-major: all G weights of layer 0
    (G, n_0, n_1), then its G biases (G, 1, n_1), then layer 1, ... so that every layer is one contiguous
    batched matrix for ``torch.baddbmm``.
    """

    def __init__(self, sizes: Sequence[int], groups: int):
        self.sizes, self.groups = list(sizes), int(groups)
        self.offsets = []
        offset = 0
        for n_in, n_out in zip(self.sizes[:-1], self.sizes[1:]):
            w, b = groups * n_in * n_out, groups * n_out
            self.offsets.append((offset, offset + w, offset + w + b))
            offset += w + b
        self.numel = offset

    def views(self, flat):
        """``[(W (G, n_in, n_out), b (G, 1, n_out)), ...]`` views of ``flat`` (torch tensor or NumPy array)."""
        out = []
        for (start, mid, end), n_in, n_out in zip(self.offsets, self.sizes[:-1], self.sizes[1:]):
            out.append((flat[start:mid].reshape(self.groups, n_in, n_out),
                        flat[mid:end].reshape(self.groups, 1, n_out)))
        return out


def _mlp_forward(layers, x: th.Tensor, relu_last: bool = False) -> list[th.Tensor]:
    """Inputs and outputs of every layer: ``[x, h_1, ..., y]``, ReLU after every layer but the last (and after
    the last too with ``relu_last``); x (G, R, n_0)."""
    acts = [x]
    last = len(layers) - 1
    for i, (W, b) in enumerate(layers):
        x = th.baddbmm(b, x, W)
        if i < last or relu_last:
            x = x.relu_()
        acts.append(x)
    return acts


def _mlp_backward(layers, grads, acts: list[th.Tensor], d: th.Tensor,
                  input_grad: bool = False) -> th.Tensor | None:
    """Backpropagate ``d`` = dL/dz (G, R, n_L), z the last layer's output before any activation, through the
    MLP whose activations are ``acts`` (from :func:`_mlp_forward`, possibly row slices of them).

    ``grads``: views like ``layers`` that receive dL/dW and dL/db (overwritten); ``None``: no weight gradients
    (only the input gradient). Returns dL/dx when ``input_grad``.
    """
    for i in range(len(layers) - 1, -1, -1):
        a_in = acts[i]
        W = layers[i][0]
        if grads is not None:
            th.bmm(a_in.transpose(1, 2), d, out=grads[i][0])
            th.sum(d, dim=1, keepdim=True, out=grads[i][1])
        if i > 0:
            d = _relu_backward(th.bmm(d, W.transpose(1, 2)), a_in, 0)
        elif input_grad:
            return th.bmm(d, W.transpose(1, 2))
    return None


class Adam:
    """``torch.optim.Adam`` (no weight decay, no AMSGrad) on one flat buffer, in place; one step count for
    the whole buffer (all its parameters are updated together). The same formula and order of operations as
    torch's single-tensor implementation."""

    def __init__(self, param: th.Tensor, grad: th.Tensor, lr: float, betas=(0.9, 0.999), eps: float = 1e-8):
        self.param, self.grad = param, grad
        self.lr, self.betas, self.eps = float(lr), (float(betas[0]), float(betas[1])), float(eps)
        self.exp_avg, self.exp_avg_sq = th.zeros_like(param), th.zeros_like(param)
        self.step_count = 0
        self._denom = th.empty_like(param)

    def step(self) -> None:
        beta1, beta2 = self.betas
        self.step_count += 1
        bias_correction1 = 1 - beta1 ** self.step_count
        bias_correction2_sqrt = math.sqrt(1 - beta2 ** self.step_count)
        self.exp_avg.lerp_(self.grad, 1 - beta1)
        self.exp_avg_sq.mul_(beta2).addcmul_(self.grad, self.grad, value=1 - beta2)
        th.sqrt(self.exp_avg_sq, out=self._denom)
        self._denom.div_(bias_correction2_sqrt).add_(self.eps)
        self.param.addcdiv_(self.exp_avg, self._denom, value=-self.lr / bias_correction1)


# ---- the learner ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SACSettings:
    """Hyper-parameters of the update (from the SB3 agents, :meth:`SACEnsemble.from_sb3`)."""

    gamma: float
    tau: float
    batch_size: int
    learning_rate: float             # actor and critic (SB3: one rate)
    ent_coef_learning_rate: float    # temperature
    target_entropy: float
    learn_ent_coef: bool             # False: fixed entropy coefficient exp(log_ent_coef)
    odd_actor: bool
    target_update_interval: int = 1


@dataclass
class UpdateLosses:
    """Losses of one update per agent, (K,) tensors (the quantities SB3 logs as ``train/*``)."""

    critic: th.Tensor
    actor: th.Tensor
    ent_coef: th.Tensor          # exp(log_ent_coef) used in the update
    ent_coef_loss: th.Tensor


@dataclass
class _UpdateRecord:
    """The tensors of one update the losses follow from (computed only when asked: logging is rare)."""

    q: th.Tensor                 # (K, C, B) critics at (obs, action)
    target: th.Tensor            # (K, B)
    log_prob: th.Tensor          # (K, B) at obs
    min_q_pi: th.Tensor          # (K, B)
    ent_coef: th.Tensor          # (K,)
    log_ent_coef: th.Tensor      # (K,) before its step

    def losses(self) -> UpdateLosses:
        gap = (self.log_prob + self._target_entropy).mean(1)
        return UpdateLosses(critic=0.5 * ((self.q - self.target[:, None]) ** 2).mean(2).sum(1),
                            actor=(self.ent_coef[:, None] * self.log_prob - self.min_q_pi).mean(1),
                            ent_coef=self.ent_coef, ent_coef_loss=-self.log_ent_coef * gap)

    _target_entropy: float = 0.0


class SACEnsemble:
    """Parameters, optimiser states and the SAC update of K agents with identical architecture.

    ``trunk`` [n_o, h_1, ..., h_T], ``mean_hidden`` [m_1, ...], ``critic_hidden`` [c_1, ...] as in the
    configuration (``train.sac.actor_trunk``, ``actor_mean_hidden``, ``critic``); ``n_critics`` C.
    """

    def __init__(self, n_agents: int, n_obs: int, n_actions: int, trunk: Sequence[int],
                 mean_hidden: Sequence[int], critic_hidden: Sequence[int], n_critics: int, settings: SACSettings):
        K, C = int(n_agents), int(n_critics)
        self.K, self.C, self.n_obs, self.n_actions, self.settings = K, C, n_obs, n_actions, settings
        trunk_sizes = [n_obs] + list(trunk)
        self.trunk_layout = LayerStack(trunk_sizes, K)
        self.mean_layout = LayerStack([trunk_sizes[-1]] + list(mean_hidden) + [n_actions], K)
        self.std_layout = LayerStack([trunk_sizes[-1], n_actions], K)
        self.critic_layout = LayerStack([n_obs + n_actions] + list(critic_hidden) + [1], K * C)
        n_actor = self.trunk_layout.numel + self.mean_layout.numel + self.std_layout.numel
        self.actor_flat, self.actor_grad = th.zeros(n_actor), th.zeros(n_actor)
        self.critic_flat, self.critic_grad = th.zeros(self.critic_layout.numel), th.zeros(self.critic_layout.numel)
        self.target_flat = th.zeros(self.critic_layout.numel)
        self.log_ent_coef, self.log_ent_coef_grad = th.zeros(K), th.zeros(K)
        self.actor_layers, self.actor_grads = self._actor_views(self.actor_flat), self._actor_views(self.actor_grad)
        self.critic_layers = self.critic_layout.views(self.critic_flat)
        self.critic_grads = self.critic_layout.views(self.critic_grad)
        self.target_layers = self.critic_layout.views(self.target_flat)
        self.actor_adam = Adam(self.actor_flat, self.actor_grad, settings.learning_rate)
        self.critic_adam = Adam(self.critic_flat, self.critic_grad, settings.learning_rate)
        self.ent_adam = Adam(self.log_ent_coef, self.log_ent_coef_grad, settings.ent_coef_learning_rate)
        self.n_updates = 0
        self._round: list[_UpdateRecord] = []
        # NumPy views for collection (share memory with the torch buffers, so they follow every update).
        self._np_actor = self._actor_views(self.actor_flat.numpy())

    def _actor_views(self, flat):
        t, m = self.trunk_layout.numel, self.mean_layout.numel
        return {"trunk": self.trunk_layout.views(flat[:t]), "mean": self.mean_layout.views(flat[t:t + m]),
                "std": self.std_layout.views(flat[t + m:])}

    # ---- actor --------------------------------------------------------------------------------------
    def _actor_forward(self, parts: Sequence[th.Tensor]):
        """Actor on the observation blocks ``parts`` (each (K, R, n_o)): mean and log_std (K, P x R, n_a) in
        the order of the parts, and the activations for :meth:`_actor_backward`. The network's input rows are
        [part 0, (-part 0,) part 1, (-part 1,) ...]: the odd actor evaluates each block and its mirror image."""
        odd = self.settings.odd_actor
        x = th.cat([p for o in parts for p in ((o, -o) if odd else (o,))], dim=1) if len(parts) > 1 or odd \
            else parts[0]
        trunk = _mlp_forward(self.actor_layers["trunk"], x, relu_last=True)
        latent = trunk[-1]
        mean_acts = _mlp_forward(self.actor_layers["mean"], latent)
        (Ws, bs), = self.actor_layers["std"]
        s_raw = th.baddbmm(bs, latent, Ws)
        sp = th.nn.functional.softplus(s_raw)
        K, R, n_a = self.K, parts[0].shape[1], self.n_actions
        if odd:
            m = mean_acts[-1].view(K, len(parts), 2, R, n_a)
            sp2 = sp.view(K, len(parts), 2, R, n_a)
            mean = (0.5 * (m[:, :, 0] - m[:, :, 1])).reshape(K, len(parts) * R, n_a)
            std = (0.5 * (sp2[:, :, 0] + sp2[:, :, 1])).reshape(K, len(parts) * R, n_a)
        else:
            mean, std = mean_acts[-1], sp
        raw_log_std = th.log(std + _STD_FLOOR)
        log_std = th.clamp(raw_log_std, LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std, (trunk, mean_acts, s_raw, std, raw_log_std)

    def _actor_backward(self, cache, rows: int, d_mean: th.Tensor, d_log_std: th.Tensor) -> None:
        """Gradients of the actor parameters (into ``actor_grad``) from dL/dmean and dL/dlog_std (K, rows, n_a)
        of the first observation block (``rows`` rows; the other blocks carry no gradient)."""
        trunk, mean_acts, s_raw, std, raw_log_std = cache
        clamp_pass = (raw_log_std[:, :rows] >= LOG_STD_MIN) & (raw_log_std[:, :rows] <= LOG_STD_MAX)
        d_std = d_log_std * clamp_pass / (std[:, :rows] + _STD_FLOOR)
        if self.settings.odd_actor:
            # network rows [0, rows): +obs, [rows, 2 rows): -obs of the same samples
            d_mean_net = th.cat([0.5 * d_mean, -0.5 * d_mean], dim=1)
            d_sp = th.cat([0.5 * d_std, 0.5 * d_std], dim=1)
            rows = 2 * rows
        else:
            d_mean_net, d_sp = d_mean, d_std
        d_s = _softplus_backward(d_sp, s_raw[:, :rows], 1.0, 20.0)
        latent = trunk[-1][:, :rows]
        d_latent = _mlp_backward(self.actor_layers["mean"], self.actor_grads["mean"],
                                 [a[:, :rows] for a in mean_acts], d_mean_net, input_grad=True)
        (Ws, _), = self.actor_layers["std"]
        (gWs, gbs), = self.actor_grads["std"]
        th.bmm(latent.transpose(1, 2), d_s, out=gWs)
        th.sum(d_s, dim=1, keepdim=True, out=gbs)
        d_latent = _relu_backward(th.baddbmm(d_latent, d_s, Ws.transpose(1, 2)), latent, 0)
        _mlp_backward(self.actor_layers["trunk"], self.actor_grads["trunk"], [a[:, :rows] for a in trunk],
                      d_latent)
        if self.settings.odd_actor:
            # The output bias of the mean cancels in (g(o) - g(-o)) / 2: its gradient is zero (autograd gives
            # round-off, which Adam would turn into steps of ~lr).
            self.actor_grads["mean"][-1][1].zero_()

    # ---- critics ------------------------------------------------------------------------------------
    def _critic_input(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """[obs, action] for every critic: (K x C, R, n_o + n_a)."""
        x = th.cat([obs, actions], dim=2)
        return x.unsqueeze(1).expand(self.K, self.C, *x.shape[1:]).reshape(self.K * self.C, *x.shape[1:])

    def _q(self, layers, x: th.Tensor) -> tuple[th.Tensor, list[th.Tensor]]:
        acts = _mlp_forward(layers, x)
        return acts[-1].view(self.K, self.C, x.shape[1]), acts

    # ---- one update ---------------------------------------------------------------------------------
    @th.no_grad()
    def update(self, obs: th.Tensor, actions: th.Tensor, rewards: th.Tensor, next_obs: th.Tensor,
               noise: th.Tensor, next_noise: th.Tensor) -> "_UpdateRecord":
        """One SAC gradient step of every agent, in SB3's order (``SAC.train``): temperature, critics, actor,
        target critics.

        obs, next_obs (K, B, n_o); actions (K, B, n_a); rewards (K, B); noise, next_noise (K, B, n_a): the
        standard-normal draws of the reparameterised actions at obs and next_obs. All transitions are
        bootstrapped: the GLA episodes end by time limit only (SB3 stores them with ``dones = 0``).
        """
        s = self.settings
        K, B = obs.shape[0], obs.shape[1]
        # Actor at obs and next_obs in one pass (the actor is the same for both until its own step).
        mean, log_std, cache = self._actor_forward([obs, next_obs])
        std = log_std.exp()
        eps = th.cat([noise, next_noise], dim=1)
        u = mean + eps * std
        a = th.tanh(u)
        log_prob = (-((u - mean) ** 2) / (2 * std ** 2) - log_std - _LOG_SQRT_2PI).sum(2)
        log_prob -= th.log(1 - a ** 2 + _TANH_EPS).sum(2)
        log_prob_pi, log_prob_next = log_prob[:, :B], log_prob[:, B:]
        a_pi, a_next = a[:, :B], a[:, B:]

        # Temperature: loss -(log alpha * (log pi + target)).mean(), with alpha before its step.
        ent_coef = self.log_ent_coef.exp()
        entropy_gap = (log_prob_pi + s.target_entropy).mean(1)
        log_ent_coef = self.log_ent_coef.clone()
        if s.learn_ent_coef:
            th.neg(entropy_gap, out=self.log_ent_coef_grad)
            self.ent_adam.step()

        # Critic targets from the target critics at (next_obs, next action).
        q_next, _ = self._q(self.target_layers, self._critic_input(next_obs, a_next))
        target = rewards + s.gamma * (q_next.amin(1) - ent_coef[:, None] * log_prob_next)

        # Critic loss 0.5 * sum_c mean_b (q_c - target)^2 and its gradient.
        q, acts = self._q(self.critic_layers, self._critic_input(obs, actions))
        d_q = (q - target[:, None]) / B
        _mlp_backward(self.critic_layers, self.critic_grads, acts, d_q.view(K * self.C, B, 1))
        self.critic_adam.step()

        # Actor loss mean_b(alpha log pi - min_c q_c(obs, a_pi)) with the updated critics.
        x_pi = self._critic_input(obs, a_pi)
        q_pi, acts_pi = self._q(self.critic_layers, x_pi)
        min_q, which = q_pi.min(1)
        d_qpi = th.zeros_like(q_pi).scatter_(1, which.unsqueeze(1), -1.0 / B)
        d_x = _mlp_backward(self.critic_layers, None, acts_pi, d_qpi.view(K * self.C, B, 1), input_grad=True)
        d_a = d_x.view(K, self.C, B, -1)[..., self.n_obs:].sum(1)
        # d(-log(1 - a^2 + eps))/da = 2a / (1 - a^2 + eps); tanh' = 1 - a^2.
        alpha_b = (ent_coef / B)[:, None, None]
        d_a = d_a + alpha_b * (2 * a_pi / (1 - a_pi ** 2 + _TANH_EPS))
        d_u = d_a * (1 - a_pi ** 2)
        # u = mean + eps exp(log_std); log pi has -log_std (the Gaussian's quadratic term is -eps^2/2).
        d_log_std = d_u * eps[:, :B] * std[:, :B] - alpha_b
        self._actor_backward(cache, B, d_u, d_log_std)
        self.actor_adam.step()

        if self.n_updates % s.target_update_interval == 0:
            # SB3's polyak_update: target <- (1 - tau) target + tau critic
            self.target_flat.mul_(1 - s.tau).add_(self.critic_flat, alpha=s.tau)
        self.n_updates += 1
        record = _UpdateRecord(q, target, log_prob_pi, min_q, ent_coef, log_ent_coef, s.target_entropy)
        self._round.append(record)
        return record

    def begin_round(self) -> None:
        """Start a training round (SB3: one ``train`` call); :meth:`round_losses` averages over its updates."""
        self._round = []

    def round_losses(self) -> UpdateLosses | None:
        """Mean losses over the updates of the last round, (K,) each (what SB3 logs after a ``train`` call)."""
        if not self._round:
            return None
        losses = [r.losses() for r in self._round]
        return UpdateLosses(*(th.stack([getattr(l, f) for l in losses]).mean(0)
                              for f in ("critic", "actor", "ent_coef", "ent_coef_loss")))

    # ---- acting (NumPy) ----------------------------------------------------------------------------
    def _np_mean_std(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R = obs.shape[1]
        x = np.concatenate([obs, -obs], axis=1) if self.settings.odd_actor else obs
        for W, b in self._np_actor["trunk"]:
            x = np.matmul(x, W)
            x += b
            np.maximum(x, 0.0, out=x)
        latent = x
        mean_layers = self._np_actor["mean"]
        for W, b in mean_layers[:-1]:
            x = np.matmul(x, W)
            x += b
            np.maximum(x, 0.0, out=x)
        W, b = mean_layers[-1]
        m = np.matmul(x, W)
        m += b
        (Ws, bs), = self._np_actor["std"]
        sp = np.matmul(latent, Ws)
        sp += bs
        sp = np.where(sp > 20.0, sp, np.log1p(np.exp(np.minimum(sp, 20.0))))   # torch's softplus, threshold 20
        if self.settings.odd_actor:
            return 0.5 * (m[:, :R] - m[:, R:]), 0.5 * (sp[:, :R] + sp[:, R:])
        return m, sp

    def act(self, obs: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Actions in [-1, 1], (K, N, n_a) float32, for normalised observations (K, N, n_o): tanh of the
        Gaussian sample mean + std * noise (``noise`` (K, N, n_a) standard normal), or of the mean
        (``noise=None``, the deterministic policy)."""
        mean, std = self._np_mean_std(np.asarray(obs, dtype=np.float32))
        if noise is not None:
            log_std = np.clip(np.log(std + np.float32(_STD_FLOOR)), LOG_STD_MIN, LOG_STD_MAX)
            mean += np.exp(log_std) * noise
        return np.tanh(mean)

    @th.no_grad()
    def initial_values(self) -> np.ndarray:
        """Q0 of every agent (K,): the smaller critic's value at the zero observation (wing at rest) under the
        deterministic action (the history's ``q0``, as :func:`pipeline.control.training.initial_value`)."""
        zero = np.zeros((self.K, 1, self.n_obs), dtype=np.float32)
        action = th.from_numpy(self.act(zero))
        q, _ = self._q(self.critic_layers, self._critic_input(th.from_numpy(zero), action))
        return q.amin(1)[:, 0].numpy().astype(float)

    # ---- SB3 state transfer ------------------------------------------------------------------------
    @staticmethod
    def _actor_linears(actor: GLAActor) -> list[nn.Linear]:
        return ([m for m in actor.latent_pi if isinstance(m, nn.Linear)]
                + [m for m in actor.mu if isinstance(m, nn.Linear)] + [actor.log_std])

    def _actor_pairs(self, k: int, actor: GLAActor):
        layers = self.actor_layers["trunk"] + self.actor_layers["mean"] + self.actor_layers["std"]
        return list(zip(self._actor_linears(actor), [(W[k], b[k, 0]) for W, b in layers]))

    def _critic_pairs(self, k: int, critic, layers):
        pairs = []
        for c, q_net in enumerate(critic.q_networks):
            linears = [m for m in q_net if isinstance(m, nn.Linear)]
            g = k * self.C + c
            pairs += [(lin, (W[g], b[g, 0])) for lin, (W, b) in zip(linears, layers)]
        return pairs

    @classmethod
    def from_sb3(cls, models: Sequence) -> "SACEnsemble":
        """An ensemble holding the complete state of the SB3 ``SAC`` models (one per agent; same
        architecture and hyper-parameters): weights, target critics, temperature, Adam moments and steps."""
        first = models[0]
        _check_supported(first)
        actor = first.actor
        trunk = [m.out_features for m in actor.latent_pi if isinstance(m, nn.Linear)]
        mean_hidden = [m.out_features for m in actor.mu if isinstance(m, nn.Linear)][:-1]
        critic_hidden = [m.out_features for m in first.critic.q_networks[0] if isinstance(m, nn.Linear)][:-1]
        learn = first.ent_coef_optimizer is not None
        ent_rate = getattr(first, "ent_coef_learning_rate", None)
        settings = SACSettings(
            gamma=float(first.gamma), tau=float(first.tau), batch_size=int(first.batch_size),
            learning_rate=float(first.learning_rate),
            ent_coef_learning_rate=float(first.learning_rate if ent_rate is None else ent_rate),
            target_entropy=float(first.target_entropy), learn_ent_coef=learn, odd_actor=bool(actor.odd_mean),
            target_update_interval=int(first.target_update_interval))
        n_obs, n_actions = int(first.observation_space.shape[0]), int(first.action_space.shape[0])
        ensemble = cls(len(models), n_obs, n_actions, trunk, mean_hidden, critic_hidden,
                       len(first.critic.q_networks), settings)
        for k, model in enumerate(models):
            _check_same(first, model, settings)
            ensemble._load_agent(k, model)
        ensemble.n_updates = int(first._n_updates)
        return ensemble

    def _transfer_plan(self, k: int, model):
        """(module parameter, ensemble view, flat buffer owner) for agent ``k``'s actor, critic and target."""
        return [(self._actor_pairs(k, model.actor), self.actor_adam, model.actor.optimizer),
                (self._critic_pairs(k, model.critic, self.critic_layers), self.critic_adam, model.critic.optimizer),
                (self._critic_pairs(k, model.critic_target, self.target_layers), None, None)]

    def _load_agent(self, k: int, model) -> None:
        with th.no_grad():
            for pairs, adam, optimizer in self._transfer_plan(k, model):
                for lin, (W, b) in pairs:
                    W.copy_(lin.weight.T)
                    b.copy_(lin.bias)
                if adam is not None:
                    self._load_adam(adam, optimizer, pairs)
            if model.ent_coef_optimizer is not None:
                self.log_ent_coef[k] = model.log_ent_coef.detach()[0]
                state = model.ent_coef_optimizer.state.get(model.log_ent_coef)
                if state:
                    self.ent_adam.exp_avg[k] = state["exp_avg"][0]
                    self.ent_adam.exp_avg_sq[k] = state["exp_avg_sq"][0]
                self.ent_adam.step_count = _adam_steps(state)
            else:
                self.log_ent_coef[k] = th.log(model.ent_coef_tensor)

    def _load_adam(self, adam: Adam, optimizer, pairs) -> None:
        steps = set()
        for lin, (W, b) in pairs:
            for param, view, transpose in ((lin.weight, W, True), (lin.bias, b, False)):
                state = optimizer.state.get(param)
                steps.add(_adam_steps(state))
                if state:
                    for key, buffer in (("exp_avg", adam.exp_avg), ("exp_avg_sq", adam.exp_avg_sq)):
                        value = state[key].T if transpose else state[key]
                        _view_like(buffer, adam.param, view).copy_(value)
        if len(steps) != 1:
            raise ValueError(f"Adam step counts differ between parameters of one optimiser: {sorted(steps)}")
        adam.step_count = steps.pop()

    def to_sb3(self, models: Sequence, agents: Sequence[int] | None = None, weights_only: bool = False) -> None:
        """Write agent k's state into ``models[k]`` (the inverse of :meth:`from_sb3`), for ``agents`` (default
        all). ``weights_only``: actor, critic and target weights, not the optimiser states and counters."""
        with th.no_grad():
            for k in range(self.K) if agents is None else agents:
                model = models[k]
                for pairs, adam, optimizer in self._transfer_plan(k, model):
                    for lin, (W, b) in pairs:
                        lin.weight.copy_(W.T)
                        lin.bias.copy_(b)
                    if adam is not None and not weights_only and adam.step_count > 0:
                        self._store_adam(adam, optimizer, pairs)
                if model.ent_coef_optimizer is not None:
                    model.log_ent_coef.data[0] = self.log_ent_coef[k]
                    if self.ent_adam.step_count > 0 and not weights_only:
                        model.ent_coef_optimizer.state[model.log_ent_coef] = {
                            "step": th.tensor(float(self.ent_adam.step_count)),
                            "exp_avg": self.ent_adam.exp_avg[k:k + 1].clone(),
                            "exp_avg_sq": self.ent_adam.exp_avg_sq[k:k + 1].clone()}
                if not weights_only:
                    model._n_updates = self.n_updates

    def _store_adam(self, adam: Adam, optimizer, pairs) -> None:
        for lin, (W, b) in pairs:
            for param, view, transpose in ((lin.weight, W, True), (lin.bias, b, False)):
                m = _view_like(adam.exp_avg, adam.param, view)
                v = _view_like(adam.exp_avg_sq, adam.param, view)
                optimizer.state[param] = {"step": th.tensor(float(adam.step_count)),
                                          "exp_avg": (m.T if transpose else m).clone().contiguous(),
                                          "exp_avg_sq": (v.T if transpose else v).clone().contiguous()}


def _adam_steps(state) -> int:
    return int(state["step"]) if state else 0


def _view_like(buffer: th.Tensor, flat: th.Tensor, view: th.Tensor) -> th.Tensor:
    """The part of ``buffer`` (same layout as ``flat``) that ``view`` (a view of ``flat``) covers."""
    offset = view.storage_offset() - flat.storage_offset()
    return buffer.as_strided(view.shape, view.stride(), buffer.storage_offset() + offset)


def _check_supported(model) -> None:
    """The fast learner implements SB3 SAC for the GLA networks without the options it does not model."""
    problems = []
    if not isinstance(model.actor, GLAActor):
        problems.append("actor is not pipeline.control.policy.GLAActor")
    if model.use_sde:
        problems.append("gSDE")
    if callable(model.learning_rate):
        problems.append("a learning-rate schedule")
    if getattr(model.replay_buffer, "n_steps", 1) != 1:
        problems.append("n-step returns")
    if model.policy.share_features_extractor or list(model.actor.features_extractor.parameters()):
        problems.append("a learnt or shared features extractor")
    for module in [model.actor.latent_pi, model.actor.mu] + list(model.critic.q_networks):
        if any(not isinstance(m, (nn.Linear, nn.ReLU)) for m in module):
            problems.append("layers other than Linear and ReLU")
            break
    if problems:
        raise ValueError("fast SAC learner does not support " + ", ".join(problems) + " (use train.backend: sb3)")


def _check_same(first, model, settings: SACSettings) -> None:
    for name, a, b in (("gamma", first.gamma, model.gamma), ("tau", first.tau, model.tau),
                       ("batch_size", first.batch_size, model.batch_size),
                       ("learning_rate", first.learning_rate, model.learning_rate),
                       ("odd_actor", first.actor.odd_mean, model.actor.odd_mean),
                       ("target_entropy", first.target_entropy, model.target_entropy)):
        if a != b:
            raise ValueError(f"ensemble members differ in {name}: {a} vs {b}")


# ---- replay buffer and training loop ---------------------------------------------------------------------
class ReplayBuffer:
    """Transitions of K agents in one preallocated (K, capacity, row) float32 tensor, written in place.

    Row: ``[obs (n_o), action (n_a), next_obs (n_o), reward]``. A ring buffer per agent, N rows per batched
    step (``capacity`` a multiple of N, as SB3's ``buffer_size // n_envs`` slots of ``n_envs``); sampling is
    uniform with replacement over the stored rows, as SB3's.
    """

    def __init__(self, n_agents: int, capacity: int, n_copies: int, n_obs: int, n_actions: int):
        self.capacity = max(n_copies, capacity // n_copies * n_copies)
        self.n_copies, self.n_obs, self.n_actions = n_copies, n_obs, n_actions
        self.row = 2 * n_obs + n_actions + 1
        self.data = th.zeros(n_agents, self.capacity, self.row)
        self._np = self.data.numpy()
        self.pos, self.size = 0, 0
        self._offsets = (np.arange(n_agents) * self.capacity)[:, None]
        o, a = n_obs, n_actions
        self._cols = (slice(0, o), slice(o, o + a), slice(o + a, 2 * o + a), 2 * o + a)

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray) -> None:
        """One batched step: obs, next_obs (K, N, n_o), actions (K, N, n_a), rewards (K, N)."""
        rows = self._np[:, self.pos:self.pos + self.n_copies]
        c_obs, c_act, c_next, c_rew = self._cols
        rows[..., c_obs] = obs
        rows[..., c_act] = actions
        rows[..., c_next] = next_obs
        rows[..., c_rew] = rewards
        self.pos = (self.pos + self.n_copies) % self.capacity
        self.size = min(self.size + self.n_copies, self.capacity)

    def sample(self, rng: np.random.Generator, batch_size: int) -> th.Tensor:
        """(K, B, row): B rows of every agent's buffer, drawn uniformly with replacement."""
        K = self.data.shape[0]
        index = rng.integers(0, self.size, size=(K, batch_size)) + self._offsets
        flat = self.data.view(K * self.capacity, self.row)
        return flat.index_select(0, th.from_numpy(index.reshape(-1))).view(K, batch_size, self.row)

    def split(self, batch: th.Tensor):
        """obs, actions, next_obs (K, B, .) and rewards (K, B) views of a sampled batch."""
        c_obs, c_act, c_next, c_rew = self._cols
        return batch[..., c_obs], batch[..., c_act], batch[..., c_next], batch[..., c_rew]


@dataclass(frozen=True)
class LoopSchedule:
    """When to act randomly and when to learn (SB3's ``learn`` loop, per agent): ``total_steps`` transitions
    per agent, N copies per batched step; every ``train_freq`` batched steps, once more than
    ``learning_starts`` transitions are stored, ``gradient_steps`` updates. Random uniform actions while fewer
    than ``learning_starts`` transitions were collected."""

    total_steps: int
    n_copies: int
    train_freq: int
    gradient_steps: int
    learning_starts: int
    buffer_size: int


def train_ensemble(learner: SACEnsemble, env, schedule: LoopSchedule, rng: np.random.Generator,
                   callback=None) -> int:
    """Collect and learn until every agent has ``schedule.total_steps`` transitions; returns that count.

    ``env``: K x N copies, agent k owning copies [k N, (k + 1) N): ``reset() -> obs (K N, n_o)`` and
    ``step(actions (K N, n_a)) -> result`` with ``observation``, ``reward``, ``terminal_observation`` (the
    observation after the step, before any reset) and ``finished`` (dicts with ``copy``), as
    :class:`pipeline.control.simulator.BatchedGLASimulator`. ``rng`` draws the random actions, exploration
    noise, replay indices and update noise. ``callback``: ``on_start(learner)``, ``on_step(learner,
    env_steps, finished_per_agent)`` after every batched step, ``on_end(learner, env_steps)``.
    """
    K, N, n_o, n_a = learner.K, schedule.n_copies, learner.n_obs, learner.n_actions
    B = learner.settings.batch_size
    buffer = ReplayBuffer(K, schedule.buffer_size, N, n_o, n_a)
    obs = np.asarray(env.reset(), dtype=np.float32).reshape(K, N, n_o)
    steps = 0
    no_finished = [[] for _ in range(K)]
    if callback is not None:
        callback.on_start(learner)
    while steps < schedule.total_steps:
        for _ in range(schedule.train_freq):
            if steps < schedule.learning_starts:
                actions = rng.uniform(-1.0, 1.0, size=(K, N, n_a)).astype(np.float32)
            else:
                actions = learner.act(obs, rng.standard_normal((K, N, n_a), dtype=np.float32))
            result = env.step(actions.reshape(K * N, n_a))
            next_obs = result.terminal_observation.reshape(K, N, n_o)
            buffer.add(obs, actions, result.reward.reshape(K, N), next_obs)
            obs = result.observation.astype(np.float32).reshape(K, N, n_o)
            steps += N
            finished = no_finished
            if result.finished:
                finished = [[] for _ in range(K)]
                for summary in result.finished:
                    finished[summary["copy"] // N].append(summary)
            if callback is not None:
                callback.on_step(learner, steps, finished)
        if steps > schedule.learning_starts:
            learner.begin_round()
            for _ in range(schedule.gradient_steps):
                obs_b, act_b, next_b, rew_b = buffer.split(buffer.sample(rng, B))
                noise = th.from_numpy(rng.standard_normal((2, K, B, n_a), dtype=np.float32))
                learner.update(obs_b, act_b, rew_b, next_b, noise[0], noise[1])
    if callback is not None:
        callback.on_end(learner, steps)
    return steps
