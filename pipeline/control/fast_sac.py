"""A fast SAC learner for the GLA task: K agents (seeds) trained as one vectorised ensemble.

Same algorithm as SB3's ``SAC.train`` (the reference, ``train.backend: sb3``) with the networks of
:mod:`pipeline.control.policy`: squashed Gaussian actor with the Fig. 4 trunk, mean branch and softplus std
(optionally odd-symmetric), ``n_critics`` Q networks on ``[obs, action]`` with Polyak-averaged targets, the
entropy coefficient learnt towards ``target_entropy`` at its own rate, Adam for all three. What differs is how
the arithmetic is run:

- the parameters of all K agents live in flat float32 buffers (actors, critics, target critics, each with its
  gradient and Adam moments), agent-major;
- one update of all K agents is one compiled function (:func:`pipeline.control.sac_kernels.sac_update`):
  matrix products are BLAS calls, the backward passes (ReLU MLPs, tanh squashing, softplus std, odd symmetry)
  are written out, Adam (torch's formula) and the Polyak average (SB3's) are loops over the buffers. An eager
  framework spends most of such a tiny update (~10 MFLOP) dispatching ~150 operations; SB3 takes ~4-5 ms;
- collection runs the actor through the same compiled code, one call per batched step for all K x N copies,
  and the replay buffer is one preallocated (K, capacity, row) array written in place.

:meth:`SACEnsemble.from_sb3` / :meth:`SACEnsemble.to_sb3` move the complete learner state (weights, targets,
temperature, Adam moments and step counts) from and to SB3 ``SAC`` models: SB3 builds and initialises the
agents (one definition of the configuration) and exports them (``sac_model.zip``, TorchScript, NumPy actor)
exactly as on the SB3 path. ``tests/test_fast_sac.py`` checks losses, gradients and the updated state against
SB3 on the same batch and noise.

Shapes: K agents, C critics, B batch size, n_o observation size, n_a action size, N environment copies per
agent. Observations are normalised (O(1)), actions in [-1, 1].
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numba
import numpy as np
import torch as th
from torch import nn

from pipeline.control import sac_kernels as kernels
from pipeline.control.policy import _STD_FLOOR, GLAActor
from pipeline.control.smoothness import SmoothnessWeights

# The kernels' constants are SB3's and the policy's (asserted, so that a change there cannot go unnoticed).
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN  # noqa: E402

assert (kernels.LOG_STD_MIN, kernels.LOG_STD_MAX, kernels.STD_FLOOR) == (LOG_STD_MIN, LOG_STD_MAX, _STD_FLOOR)


class NetworkLayout:
    """Layer table of one ReLU MLP block: ``sizes`` [n_0, ..., n_L], layer l maps n_l -> n_{l+1}, stored as
    ``W (n_l, n_{l+1})`` then ``b (n_{l+1},)``. Several MLPs in one block: concatenate their tables
    (:meth:`concatenate`)."""

    def __init__(self, rows: list[tuple[int, int, int, int]]):
        self.rows = rows
        self.numel = max(b + n_out for _, b, _, n_out in rows) if rows else 0
        self.table = np.array(rows, dtype=np.int64).reshape(-1, 4)

    @classmethod
    def mlp(cls, sizes: Sequence[int], offset: int = 0) -> "NetworkLayout":
        rows = []
        for n_in, n_out in zip(sizes[:-1], sizes[1:]):
            rows.append((offset, offset + n_in * n_out, n_in, n_out))
            offset += n_in * n_out + n_out
        return cls(rows)

    @classmethod
    def concatenate(cls, *sizes: Sequence[int]) -> "NetworkLayout":
        rows, offset = [], 0
        for s in sizes:
            part = cls.mlp(s, offset)
            rows += part.rows
            offset = part.numel
        return cls(rows)

    def views(self, buffer: np.ndarray, base: int, first: int = 0, last: int | None = None):
        """``[(W (n_in, n_out), b (n_out,)), ...]`` views of the block at ``base`` of ``buffer``."""
        return [(buffer[base + w:base + w + n_in * n_out].reshape(n_in, n_out), buffer[base + b:base + b + n_out])
                for w, b, n_in, n_out in self.rows[first:last]]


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
    n_steps: int = 1                 # critic targets from n-step returns (SB3's ``n_steps``; 1: one-step SAC)
    adam_betas: tuple[float, float] = (0.9, 0.999)   # torch.optim.Adam's defaults, as SB3 uses them
    adam_eps: float = 1e-8
    smoothness: SmoothnessWeights = SmoothnessWeights()   # CAPS terms on the actor loss (off by default)

    def vector(self) -> np.ndarray:
        h = np.zeros(kernels.N_HYPER)
        c = self.smoothness
        h[[kernels.H_GAMMA, kernels.H_TAU, kernels.H_LR, kernels.H_LR_ENT, kernels.H_BETA1, kernels.H_BETA2,
           kernels.H_EPS, kernels.H_TARGET_ENTROPY, kernels.H_CAPS_TEMPORAL, kernels.H_CAPS_SPATIAL,
           kernels.H_CAPS_STD, kernels.H_CAPS_SQUARED]] = (
            self.gamma, self.tau, self.learning_rate, self.ent_coef_learning_rate, *self.adam_betas,
            self.adam_eps, self.target_entropy, c.temporal, c.spatial, c.spatial_std, float(c.squared))
        return h


@dataclass
class UpdateLosses:
    """Per-agent values of an update or a round of updates, (K,) arrays (what SB3 logs as ``train/*``)."""

    critic: np.ndarray
    actor: np.ndarray             # the SAC actor loss, without the smoothness terms (as SB3 logs it)
    ent_coef: np.ndarray         # exp(log_ent_coef) used in the update
    ent_coef_loss: np.ndarray
    smoothness: np.ndarray        # the CAPS terms (0 when off)

    @classmethod
    def from_array(cls, losses: np.ndarray) -> "UpdateLosses":
        return cls(*(losses[:, i].copy() for i in range(5)))


class SACEnsemble:
    """Parameters, optimiser states and the SAC update of K agents with identical architecture.

    ``trunk`` [h_1, ..., h_T], ``mean_hidden`` [m_1, ...], ``critic_hidden`` [c_1, ...] as in the
    configuration (``train.sac.actor_trunk``, ``actor_mean_hidden``, ``critic``); ``n_critics`` C.
    """

    def __init__(self, n_agents: int, n_obs: int, n_actions: int, trunk: Sequence[int],
                 mean_hidden: Sequence[int], critic_hidden: Sequence[int], n_critics: int, settings: SACSettings):
        K, C = int(n_agents), int(n_critics)
        self.K, self.C, self.n_obs, self.n_actions, self.settings = K, C, n_obs, n_actions, settings
        trunk_sizes = [n_obs] + list(trunk)
        self.n_trunk, self.n_mean = len(trunk), len(mean_hidden) + 1
        self.actor_layout = NetworkLayout.concatenate(trunk_sizes, [trunk_sizes[-1]] + list(mean_hidden) + [n_actions],
                                                      [trunk_sizes[-1], n_actions])
        self.critic_layout = NetworkLayout.mlp([n_obs + n_actions] + list(critic_hidden) + [1])
        self.actor_block, self.critic_block = self.actor_layout.numel, self.critic_layout.numel
        f32 = lambda n: np.zeros(n, dtype=np.float32)  # noqa: E731
        n_actor, n_critic = K * self.actor_block, K * C * self.critic_block
        self.actor, self.actor_grad, self.actor_m, self.actor_v = (f32(n_actor) for _ in range(4))
        self.critic, self.critic_grad, self.critic_m, self.critic_v = (f32(n_critic) for _ in range(4))
        self.target = f32(n_critic)
        self.log_ent, self.log_ent_grad, self.ent_m, self.ent_v = (f32(K) for _ in range(4))
        self.adam_steps = 0              # every update steps all optimisers of all agents
        self.n_updates = 0
        self._hyper = settings.vector()
        self._round: list[np.ndarray] = []

    # ---- update -----------------------------------------------------------------------------------
    def update(self, data: np.ndarray, index: np.ndarray, noise: np.ndarray, round_step: int = 0,
               perturbation: np.ndarray | None = None) -> np.ndarray:
        """One SAC gradient step of every agent (:func:`pipeline.control.sac_kernels.sac_update`).

        data (K, capacity, row) replay rows ``[obs, action, next_obs, reward]`` (:class:`ReplayBuffer`);
        index (K, B) the rows of the batch; noise (K, 2, B, n_a) standard-normal draws of the reparameterised
        actions at obs and next_obs; ``round_step``: the update's index in its round (SB3's ``gradient_step``,
        for the target update interval); ``perturbation`` (K, B, n_o) standard-normal draws of the spatial
        smoothness term (needed only when ``settings.smoothness`` is active). Returns the losses (K, 5):
        critic, actor, entropy coefficient, its loss, smoothness.
        """
        s = self.settings
        if s.smoothness.active and perturbation is None:
            raise ValueError("the smoothness terms need the observation perturbation (K, B, n_obs)")
        perturbation = np.zeros((1, 1, 1), np.float32) if perturbation is None else \
            np.ascontiguousarray(perturbation, np.float32)
        losses = np.empty((self.K, 5))
        self.adam_steps += 1
        kernels.sac_update(data, np.ascontiguousarray(index, dtype=np.int64), np.ascontiguousarray(noise, np.float32),
                           perturbation,
                           self.actor, self.actor_grad, self.actor_m, self.actor_v, self.actor_block,
                           self.actor_layout.table, self.n_trunk, self.n_mean,
                           self.critic, self.critic_grad, self.critic_m, self.critic_v, self.target,
                           self.critic_block, self.critic_layout.table, self.C,
                           self.log_ent, self.log_ent_grad, self.ent_m, self.ent_v,
                           self._hyper, self.adam_steps, s.learn_ent_coef, round_step % s.target_update_interval == 0,
                           s.odd_actor, self.n_obs, losses)
        self.n_updates += 1
        self._round.append(losses)
        return losses

    def update_on(self, obs, actions, rewards, next_obs, noise, next_noise, perturbation=None,
                  discounts=None) -> UpdateLosses:
        """:meth:`update` on an explicit batch: obs, next_obs (K, B, n_o), actions, noise, next_noise
        (K, B, n_a), rewards (K, B), perturbation (K, B, n_o) or None, discounts (K, B) the n-step rows'
        bootstrap factors or None (``settings.gamma``) (arrays or tensors)."""
        obs, actions, rewards, next_obs, noise, next_noise = (
            np.asarray(v, dtype=np.float32) for v in (obs, actions, rewards, next_obs, noise, next_noise))
        K, B = rewards.shape
        columns = [obs, actions, next_obs, rewards[..., None]]
        if discounts is not None:
            columns.append(np.asarray(discounts, dtype=np.float32).reshape(K, B, 1))
        data = np.concatenate(columns, axis=2)
        index = np.broadcast_to(np.arange(B), (K, B))
        perturbation = None if perturbation is None else np.asarray(perturbation, dtype=np.float32)
        return UpdateLosses.from_array(self.update(data, index, np.stack([noise, next_noise], axis=1),
                                                   perturbation=perturbation))

    def begin_round(self) -> None:
        """Start a training round (SB3: one ``train`` call); :meth:`round_losses` averages over its updates."""
        self._round = []

    def round_losses(self) -> UpdateLosses | None:
        """Mean losses over the updates of the last round, (K,) each (what SB3 logs after a ``train`` call)."""
        return UpdateLosses.from_array(np.mean(self._round, axis=0)) if self._round else None

    # ---- acting -----------------------------------------------------------------------------------
    def act(self, obs: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Actions in [-1, 1], (K, N, n_a) float32, for normalised observations (K, N, n_o): tanh of the
        Gaussian sample mean + std * noise (``noise`` (K, N, n_a) standard normal), or of the mean
        (``noise=None``, the deterministic policy)."""
        obs = np.ascontiguousarray(obs, dtype=np.float32)
        stochastic = noise is not None
        noise = np.ascontiguousarray(noise, dtype=np.float32) if stochastic else \
            np.zeros((1, 1, 1), dtype=np.float32)
        return kernels.act(self.actor, self.actor_block, self.actor_layout.table, self.n_trunk, self.n_mean, obs,
                           noise, stochastic, self.settings.odd_actor)

    def q_values(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Q of every critic (K, C, R) at obs (K, R, n_o) and actions (K, R, n_a)."""
        x = np.concatenate([np.asarray(obs, np.float32), np.asarray(actions, np.float32)], axis=2)
        return kernels.q_values(self.critic, self.critic_block, self.critic_layout.table, self.C, x)

    def initial_values(self) -> np.ndarray:
        """Q0 of every agent (K,): the smaller critic's value at the zero observation (wing at rest) under the
        deterministic action (the history's ``q0``, as :func:`pipeline.control.training.initial_value`)."""
        zero = np.zeros((self.K, 1, self.n_obs), dtype=np.float32)
        return self.q_values(zero, self.act(zero)).min(axis=1)[:, 0].astype(float)

    # ---- views of agent k ----------------------------------------------------------------------------
    def actor_views(self, k: int, buffer: np.ndarray | None = None):
        """``[(W, b), ...]`` of agent k's actor in ``buffer`` (default the parameters): trunk, mean, std."""
        return self.actor_layout.views(self.actor if buffer is None else buffer, k * self.actor_block)

    def critic_views(self, k: int, c: int, buffer: np.ndarray | None = None):
        """``[(W, b), ...]`` of agent k's critic c in ``buffer`` (default the critic parameters)."""
        return self.critic_layout.views(self.critic if buffer is None else buffer,
                                        (k * self.C + c) * self.critic_block)

    # ---- SB3 state transfer ------------------------------------------------------------------------
    @staticmethod
    def actor_linears(actor: GLAActor) -> list[nn.Linear]:
        """The SB3 actor's layers in the order of :meth:`actor_views`."""
        return ([m for m in actor.latent_pi if isinstance(m, nn.Linear)]
                + [m for m in actor.mu if isinstance(m, nn.Linear)] + [actor.log_std])

    @staticmethod
    def critic_linears(q_net) -> list[nn.Linear]:
        return [m for m in q_net if isinstance(m, nn.Linear)]

    def _transfer_plan(self, k: int, model):
        """(SB3 layers, ensemble buffer names (param, m, v), SB3 optimiser, view function) per network."""
        critic = lambda name: [(c, self.critic_linears(q), name) for c, q in enumerate(model.critic.q_networks)]  # noqa: E731
        target = [(c, self.critic_linears(q), "target") for c, q in enumerate(model.critic_target.q_networks)]
        return [([(None, self.actor_linears(model.actor), "actor")], ("actor_m", "actor_v"), model.actor.optimizer),
                (critic("critic"), ("critic_m", "critic_v"), model.critic.optimizer),
                (target, None, None)]

    def _views(self, k: int, c, name: str):
        buffer = getattr(self, name)
        return self.actor_views(k, buffer) if c is None else self.critic_views(k, c, buffer)

    @classmethod
    def from_sb3(cls, models: Sequence) -> "SACEnsemble":
        """An ensemble holding the complete state of the SB3 ``SAC`` models (one per agent; same
        architecture and hyper-parameters): weights, target critics, temperature, Adam moments and steps."""
        first = models[0]
        _check_supported(first)
        actor = first.actor
        trunk = [m.out_features for m in actor.latent_pi if isinstance(m, nn.Linear)]
        mean_hidden = [m.out_features for m in actor.mu if isinstance(m, nn.Linear)][:-1]
        critic_hidden = [m.out_features for m in cls.critic_linears(first.critic.q_networks[0])][:-1]
        ent_rate = getattr(first, "ent_coef_learning_rate", None)
        optimizer = first.actor.optimizer.defaults
        settings = SACSettings(
            gamma=float(first.gamma), tau=float(first.tau), batch_size=int(first.batch_size),
            learning_rate=float(first.learning_rate),
            ent_coef_learning_rate=float(first.learning_rate if ent_rate is None else ent_rate),
            target_entropy=float(first.target_entropy), learn_ent_coef=first.ent_coef_optimizer is not None,
            odd_actor=bool(actor.odd_mean), target_update_interval=int(first.target_update_interval),
            adam_betas=tuple(float(b) for b in optimizer["betas"]), adam_eps=float(optimizer["eps"]),
            smoothness=getattr(first, "smoothness_weights", SmoothnessWeights()), n_steps=_n_steps(first))
        n_obs, n_actions = int(first.observation_space.shape[0]), int(first.action_space.shape[0])
        ensemble = cls(len(models), n_obs, n_actions, trunk, mean_hidden, critic_hidden,
                       len(first.critic.q_networks), settings)
        steps = set()
        for k, model in enumerate(models):
            _check_same(first, model)
            steps |= ensemble._load_agent(k, model)
        if len(steps) != 1:
            raise ValueError(f"the optimisers of the SB3 models have made different numbers of steps: {sorted(steps)}")
        ensemble.adam_steps = steps.pop()
        ensemble.n_updates = int(first._n_updates)
        return ensemble

    def _load_agent(self, k: int, model) -> set[int]:
        steps = set()
        with th.no_grad():
            for networks, moments, optimizer in self._transfer_plan(k, model):
                for c, linears, name in networks:
                    for lin, (W, b) in zip(linears, self._views(k, c, name)):
                        W[:] = lin.weight.detach().numpy().T
                        b[:] = lin.bias.detach().numpy()
                    if moments is None:
                        continue
                    for lin, views_m, views_v in zip(linears, self._views(k, c, moments[0]),
                                                     self._views(k, c, moments[1])):
                        for param, view_m, view_v, transpose in ((lin.weight, views_m[0], views_v[0], True),
                                                                 (lin.bias, views_m[1], views_v[1], False)):
                            state = optimizer.state.get(param)
                            steps.add(_adam_steps(state))
                            if state:
                                for key, view in (("exp_avg", view_m), ("exp_avg_sq", view_v)):
                                    value = state[key].numpy()
                                    view[:] = value.T if transpose else value
            if model.ent_coef_optimizer is not None:
                self.log_ent[k] = float(model.log_ent_coef.detach()[0])
                state = model.ent_coef_optimizer.state.get(model.log_ent_coef)
                steps.add(_adam_steps(state))
                if state:
                    self.ent_m[k], self.ent_v[k] = float(state["exp_avg"][0]), float(state["exp_avg_sq"][0])
            else:
                self.log_ent[k] = float(th.log(model.ent_coef_tensor))
        return steps

    def to_sb3(self, models: Sequence, agents: Sequence[int] | None = None, weights_only: bool = False) -> None:
        """Write agent k's state into ``models[k]`` (the inverse of :meth:`from_sb3`), for ``agents`` (default
        all). ``weights_only``: actor, critic and target weights, not the optimiser states and counters."""
        with th.no_grad():
            for k in range(self.K) if agents is None else agents:
                model = models[k]
                for networks, moments, optimizer in self._transfer_plan(k, model):
                    for c, linears, name in networks:
                        for lin, (W, b) in zip(linears, self._views(k, c, name)):
                            lin.weight.copy_(th.from_numpy(W.T.copy()))
                            lin.bias.copy_(th.from_numpy(b.copy()))
                        if moments is None or weights_only or self.adam_steps == 0:
                            continue
                        for lin, views_m, views_v in zip(linears, self._views(k, c, moments[0]),
                                                         self._views(k, c, moments[1])):
                            for param, m, v, transpose in ((lin.weight, views_m[0], views_v[0], True),
                                                           (lin.bias, views_m[1], views_v[1], False)):
                                optimizer.state[param] = {
                                    "step": th.tensor(float(self.adam_steps)),
                                    "exp_avg": th.from_numpy(np.ascontiguousarray(m.T if transpose else m).copy()),
                                    "exp_avg_sq": th.from_numpy(np.ascontiguousarray(v.T if transpose else v).copy())}
                if model.ent_coef_optimizer is not None:
                    model.log_ent_coef.data[0] = float(self.log_ent[k])
                    if self.adam_steps > 0 and not weights_only:
                        model.ent_coef_optimizer.state[model.log_ent_coef] = {
                            "step": th.tensor(float(self.adam_steps)),
                            "exp_avg": th.tensor([self.ent_m[k]]), "exp_avg_sq": th.tensor([self.ent_v[k]])}
                if not weights_only:
                    model._n_updates = self.n_updates
                    # the rates the updates used (SB3's train() would set them: GLASAC._update_learning_rate)
                    for optimizer, rate in ((model.actor.optimizer, self.settings.learning_rate),
                                            (model.critic.optimizer, self.settings.learning_rate),
                                            (model.ent_coef_optimizer, self.settings.ent_coef_learning_rate)):
                        if optimizer is not None:
                            for group in optimizer.param_groups:
                                group["lr"] = rate


def _adam_steps(state) -> int:
    return int(state["step"]) if state else 0


def _check_supported(model) -> None:
    """The fast learner implements SB3 SAC for the GLA networks without the options it does not model."""
    problems = []
    if not isinstance(model.actor, GLAActor):
        problems.append("actor is not pipeline.control.policy.GLAActor")
    if model.use_sde:
        problems.append("gSDE")
    if callable(model.learning_rate):
        problems.append("a learning-rate schedule")
    if model.policy.share_features_extractor or list(model.actor.features_extractor.parameters()):
        problems.append("a learnt or shared features extractor")
    for module in [model.actor.latent_pi, model.actor.mu] + list(model.critic.q_networks):
        if any(not isinstance(m, (nn.Linear, nn.ReLU)) for m in module):
            problems.append("layers other than Linear and ReLU")
            break
    optimizer = model.actor.optimizer
    if not isinstance(optimizer, th.optim.Adam) or optimizer.defaults["weight_decay"] or optimizer.defaults["amsgrad"]:
        problems.append("an optimiser other than plain Adam")
    if problems:
        raise ValueError("fast SAC learner does not support " + ", ".join(problems) + " (use train.backend: sb3)")


def _n_steps(model) -> int:
    """SB3's n-step setting of a model (its replay buffer's ``n_steps``; 1 for the plain buffer)."""
    return int(getattr(model.replay_buffer, "n_steps", 1))


def _check_same(first, model) -> None:
    if _n_steps(first) != _n_steps(model):
        raise ValueError(f"ensemble members differ in n_steps: {_n_steps(first)} vs {_n_steps(model)}")
    for name in ("gamma", "tau", "batch_size", "learning_rate", "target_entropy", "target_update_interval"):
        if getattr(first, name) != getattr(model, name):
            raise ValueError(f"ensemble members differ in {name}: {getattr(first, name)} vs {getattr(model, name)}")
    if first.actor.odd_mean != model.actor.odd_mean:
        raise ValueError("ensemble members differ in odd_actor")
    if getattr(first, "smoothness_weights", None) != getattr(model, "smoothness_weights", None):
        raise ValueError("ensemble members differ in the smoothness weights")


# ---- replay buffer and training loop ---------------------------------------------------------------------
class ReplayBuffer:
    """Transitions of K agents in one preallocated (K, capacity, row) float32 array, written in place.

    Row: ``[obs (n_o), action (n_a), next_obs (n_o), reward]``, plus ``discount`` (the bootstrap factor
    gamma^k of an n-step row, :class:`NStepReturns`) when ``discounts``. A ring buffer per agent, N rows per
    batched step (``capacity`` a multiple of N, as SB3's ``buffer_size // n_envs`` slots of ``n_envs``); batches
    are drawn uniformly with replacement over the ``size`` stored rows, as SB3's (:func:`train_ensemble`).
    """

    def __init__(self, n_agents: int, capacity: int, n_copies: int, n_obs: int, n_actions: int,
                 discounts: bool = False):
        self.capacity = max(n_copies, capacity // n_copies * n_copies)
        self.n_copies, self.n_obs, self.n_actions = n_copies, n_obs, n_actions
        self.has_discounts = bool(discounts)
        self.row = 2 * n_obs + n_actions + 1 + int(self.has_discounts)
        self.data = np.zeros((n_agents, self.capacity, self.row), dtype=np.float32)
        self.pos, self.size = 0, 0
        o, a = n_obs, n_actions
        self._cols = (slice(0, o), slice(o, o + a), slice(o + a, 2 * o + a), 2 * o + a)

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray,
            discounts: np.ndarray | None = None) -> None:
        """One batched step: obs, next_obs (K, N, n_o), actions (K, N, n_a), rewards and discounts (K, N)."""
        rows = self.data[:, self.pos:self.pos + self.n_copies]
        c_obs, c_act, c_next, c_rew = self._cols
        rows[..., c_obs] = obs
        rows[..., c_act] = actions
        rows[..., c_next] = next_obs
        rows[..., c_rew] = rewards
        if (discounts is not None) != self.has_discounts:
            raise ValueError("discounts are given exactly when the buffer has their column (n-step rows)")
        if discounts is not None:
            rows[..., c_rew + 1] = discounts
        self.pos = (self.pos + self.n_copies) % self.capacity
        self.size = min(self.size + self.n_copies, self.capacity)



class NStepReturns:
    """n-step transitions from one-step ones, per environment copy, as SB3's ``NStepReplayBuffer`` forms them.

    :meth:`push` takes one batched step (the transition ``obs, action -> reward, next_obs`` of each copy and
    whether its episode ended there) and, once n steps are held, returns the n-step transition that started
    n - 1 steps earlier: reward ``sum_i gamma^i r_i`` over the window, the observation after its last step and
    the bootstrap factor ``gamma^k``, where the window stops early (k < n) at an episode's end. The GLA task
    ends episodes by time limit only, so every window is bootstrapped (SB3: ``dones = 0``, timeouts).

    Why: the deployed actuator holds each command for its dead time (6 samples) before the flap moves; a
    one-step target ``r + gamma Q(s', a')`` then does not depend on the action, and the actor learns nothing
    from the dead time (docs/training.md, "The loop the tunnel will have"). With n > dead time the action's
    effect on the load is inside the target.

    Shapes: (K, N) copies, n_o observation and n_a action size; rewards summed in float64.
    """

    def __init__(self, n_steps: int, gamma: float, copies: tuple[int, int], n_obs: int, n_actions: int):
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        self.n, self.gamma = int(n_steps), float(gamma)
        K, N = copies
        self._obs = np.zeros((self.n, K, N, n_obs), np.float32)
        self._actions = np.zeros((self.n, K, N, n_actions), np.float32)
        self._rewards = np.zeros((self.n, K, N), np.float64)
        self._next = np.zeros((self.n, K, N, n_obs), np.float32)
        self._done = np.zeros((self.n, K, N), bool)
        self.count = 0

    def push(self, obs, actions, rewards, next_obs, done):
        """Add a batched step: obs, next_obs (K, N, n_o), actions (K, N, n_a), rewards, done (K, N). Returns
        ``(obs, actions, returns, next_obs, discounts)`` of the window that started n - 1 steps ago (float32),
        or None while fewer than n steps are held."""
        slot = self.count % self.n
        self._obs[slot], self._actions[slot], self._rewards[slot] = obs, actions, rewards
        self._next[slot], self._done[slot] = next_obs, done
        self.count += 1
        if self.count < self.n:
            return None
        start = self.count - self.n
        first = start % self.n
        returns = np.zeros(self._rewards.shape[1:], np.float64)
        next_obs_out = np.empty_like(self._next[0])
        discounts = np.empty(self._rewards.shape[1:], np.float64)
        running = np.ones(self._rewards.shape[1:], bool)         # the window has not reached an episode's end
        for i in range(self.n):
            s = (start + i) % self.n
            returns += np.where(running, self.gamma ** i * self._rewards[s], 0.0)
            ends = running & (self._done[s] | (i == self.n - 1))
            next_obs_out[ends] = self._next[s][ends]
            discounts[ends] = self.gamma ** (i + 1)
            running &= ~ends
        return (self._obs[first].copy(), self._actions[first].copy(), returns.astype(np.float32), next_obs_out,
                discounts.astype(np.float32))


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


def train_ensemble(learner: SACEnsemble, env, schedule: LoopSchedule, rngs: Sequence[np.random.Generator],
                   callback=None, buffer: ReplayBuffer | None = None, timings: dict | None = None,
                   update_threads: Callable[[], int] | None = None) -> int:
    """Collect and learn until every agent has ``schedule.total_steps`` transitions; returns that count.

    ``env``: K x N copies, agent k owning copies [k N, (k + 1) N): ``reset() -> obs (K N, n_o)`` and
    ``step(actions (K N, n_a)) -> result`` with ``observation``, ``reward``, ``terminal_observation`` (the
    observation after the step, before any reset) and ``finished`` (dicts with ``copy``), as
    :class:`pipeline.control.simulator.BatchedGLASimulator`. ``rngs[k]`` draws agent k's random actions,
    exploration noise, replay indices and update noise, so an agent's training does not depend on the other
    members of the ensemble (the update computes each agent separately, in the same order). ``callback``:
    ``on_start(learner)``, ``on_step(learner, env_steps, finished_per_agent)`` after every batched step,
    ``on_end(learner, env_steps)``. ``buffer``: the replay buffer to fill (default a new one of
    ``schedule.buffer_size`` rows per agent). With ``learner.settings.n_steps`` > 1 the buffer holds n-step
    transitions (:class:`NStepReturns`), each stored n - 1 batched steps after it started. ``timings``: a dict
    that receives ``update_wall_s``, the wall time of the learning rounds (replay sampling and gradient updates;
    the rest is collection and the callback's work). ``update_threads``: asked before every learning round
    for numba's thread count of its updates (the agents update in parallel threads; their bits do not depend on
    the count), e.g. the second core while the checkpoint gates' worker has nothing to do; the caller's count is
    set again after the last round.
    """
    K, N, n_o, n_a = learner.K, schedule.n_copies, learner.n_obs, learner.n_actions
    if len(rngs) != K:
        raise ValueError(f"one random generator per agent: {len(rngs)} for {K} agents")
    B = learner.settings.batch_size
    n_steps = learner.settings.n_steps
    if buffer is None:
        buffer = ReplayBuffer(K, schedule.buffer_size, N, n_o, n_a, discounts=n_steps > 1)
    windows = NStepReturns(n_steps, learner.settings.gamma, (K, N), n_o, n_a) if n_steps > 1 else None
    obs = np.asarray(env.reset(), dtype=np.float32).reshape(K, N, n_o)
    actions = np.empty((K, N, n_a), dtype=np.float32)
    noise = np.empty((K, N, n_a), dtype=np.float32)
    index = np.empty((K, B), dtype=np.int64)
    update_noise = np.empty((K, 2, B, n_a), dtype=np.float32)
    # the spatial smoothness term's draws come after the update noise, and only when it is on (the plain
    # update draws exactly what it drew before the smoothness terms existed)
    caps = learner.settings.smoothness.active
    perturbation = np.empty((K, B, n_o), dtype=np.float32) if caps else None
    scale = learner.settings.smoothness.spatial_scale
    scale = None if scale is None else np.asarray(scale, dtype=np.float32)
    steps, update_wall = 0, 0.0
    threads_at_start = numba.get_num_threads()
    no_finished = [[] for _ in range(K)]
    if callback is not None:
        callback.on_start(learner)
    while steps < schedule.total_steps:
        for _ in range(schedule.train_freq):
            if steps < schedule.learning_starts:
                for k, rng in enumerate(rngs):
                    actions[k] = rng.uniform(-1.0, 1.0, size=(N, n_a))
            else:
                for k, rng in enumerate(rngs):
                    rng.standard_normal(dtype=np.float32, out=noise[k])
                actions = learner.act(obs, noise)
            result = env.step(actions.reshape(K * N, n_a))
            if windows is None:
                buffer.add(obs, actions, result.reward.reshape(K, N), result.terminal_observation.reshape(K, N, n_o))
            else:
                window = windows.push(obs, actions, result.reward.reshape(K, N),
                                      result.terminal_observation.reshape(K, N, n_o), result.done.reshape(K, N))
                if window is not None:
                    buffer.add(*window)
            obs = result.observation.astype(np.float32).reshape(K, N, n_o)
            steps += N
            finished = no_finished
            if result.finished:
                finished = [[] for _ in range(K)]
                for summary in result.finished:
                    finished[summary["copy"] // N].append(summary)
            if callback is not None:
                callback.on_step(learner, steps, finished)
        if steps > schedule.learning_starts and buffer.size > 0:     # n-step rows arrive n - 1 steps late
            round_start = time.perf_counter()
            if update_threads is not None:
                threads = update_threads()
                if threads != numba.get_num_threads():
                    numba.set_num_threads(threads)
            learner.begin_round()
            for g in range(schedule.gradient_steps):
                for k, rng in enumerate(rngs):
                    index[k] = rng.integers(0, buffer.size, size=B)
                    rng.standard_normal(dtype=np.float32, out=update_noise[k])
                    if caps:
                        rng.standard_normal(dtype=np.float32, out=perturbation[k])
                        if scale is not None:     # per-observation perturbation sizes (spatial_std_flap)
                            perturbation[k] *= scale
                learner.update(buffer.data, index, update_noise, g, perturbation)
            update_wall += time.perf_counter() - round_start
    # the rounds' thread counts end with them: the last checkpoint and the policy selection after it run at the
    # caller's (beside a gate worker that may still be at work)
    numba.set_num_threads(threads_at_start)
    if timings is not None:
        timings["update_wall_s"] = update_wall
    if callback is not None:
        callback.on_end(learner, steps)
    return steps
