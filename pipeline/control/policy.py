"""The paper's actor network (Fig. 4) as an SB3 SAC policy.

Actor: shared trunk (64-32, ReLU) -> mean branch (16, ReLU -> n_a) and standard-deviation branch
(linear -> softplus); the Gaussian sample is squashed by tanh (SB3's ``SquashedDiagGaussianDistribution``).
SB3 parameterises the distribution by ``log_std``, so the softplus standard deviation is passed on as its
logarithm, clamped to SB3's usual range. Critics: SB3's ``ContinuousCritic`` (observation and action
concatenated), ``n_critics`` of them.

Odd-symmetric mean (``odd_mean=True``)
--------------------------------------
The linear plant and the reward are symmetric under a sign change of the whole state (gust, deflections and
accelerations all flip; Eqs. 20-22 are quadratic), so the optimal deterministic policy is an odd function of the
observation. The option builds that in: with ``g`` the paper's network, the mean is ``(g(o) - g(-o)) / 2`` and
the standard deviation the even part ``(s(o) + s(-o)) / 2``. Then ``a(0) = 0`` exactly: the controller
commands no flap deflection when nothing is measured, which the plain network only learns if the reward
makes it (with several flaps it did not: static, opposite flap deflections produce no acceleration, and
the saturated reward hardly sees their deflection penalty -- docs/training.md). The symmetric network is still
an ordinary ReLU network: :func:`odd_policy_layers` writes it as one plain MLP of twice the width, so the
exported controllers need no new format.
"""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, Actor, SACPolicy
from torch import nn

# Smallest standard deviation the softplus head can produce; keeps log() finite.
_STD_FLOOR = 1e-6


class GLAActor(Actor):
    """SB3 SAC actor with a hidden layer in the mean branch and a softplus standard-deviation head."""

    def __init__(self, *args, mean_hidden: list[int] = (16,), odd_mean: bool = False,
                 initial_std: float | None = None, initial_mean_scale: float | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.mean_hidden = list(mean_hidden)
        self.odd_mean = bool(odd_mean)
        self.initial_std = initial_std
        self.initial_mean_scale = initial_mean_scale
        trunk_dim = self.net_arch[-1] if self.net_arch else self.features_dim
        action_dim = self.action_space.shape[0]
        # Replace SB3's linear heads: mu gets the extra hidden layer(s), log_std becomes the softplus branch.
        self.mu = nn.Sequential(*create_mlp(trunk_dim, action_dim, self.mean_hidden, self.activation_fn))
        self.log_std = nn.Linear(trunk_dim, action_dim)
        if initial_std is not None:
            # Start from (about) the same exploration noise everywhere: bias = softplus^-1(initial_std), small
            # weights. With the default head the pre-tanh std starts near softplus(0) = 0.69, i.e. flap noise of
            # several degrees per sample on every flap; see docs/training.md for why that matters.
            with th.no_grad():
                self.log_std.weight.mul_(0.01)
                self.log_std.bias.fill_(float(np.log(np.expm1(initial_std))))
        if initial_mean_scale is not None:
            # Start close to "no flap command": a random initial network may feed the accelerations back with
            # gains that destabilise the wing, and the reciprocal reward then stays ~0 for every action.
            output = [m for m in self.mu if isinstance(m, nn.Linear)][-1]
            with th.no_grad():
                output.weight.mul_(initial_mean_scale)
                output.bias.mul_(initial_mean_scale)

    def _mean_and_std(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        latent = self.latent_pi(features)
        return self.mu(latent), nn.functional.softplus(self.log_std(latent))

    def get_action_dist_params(self, obs):
        features = self.extract_features(obs, self.features_extractor)
        mean_actions, std = self._mean_and_std(features)
        if self.odd_mean:
            mirrored_mean, mirrored_std = self._mean_and_std(-features)
            mean_actions = 0.5 * (mean_actions - mirrored_mean)
            std = 0.5 * (std + mirrored_std)
        log_std = th.clamp(th.log(std + _STD_FLOOR), LOG_STD_MIN, LOG_STD_MAX)
        return mean_actions, log_std, {}

    def _get_constructor_parameters(self):
        data = super()._get_constructor_parameters()
        data["mean_hidden"] = self.mean_hidden
        data["odd_mean"] = self.odd_mean
        data["initial_std"] = self.initial_std
        data["initial_mean_scale"] = self.initial_mean_scale
        return data


class GLASACPolicy(SACPolicy):
    """``SACPolicy`` whose actor is :class:`GLAActor`; ``actor_mean_hidden`` sets the mean-branch layers,
    ``odd_actor`` makes the mean an odd function of the observation."""

    def __init__(self, *args, actor_mean_hidden: list[int] = (16,), odd_actor: bool = False,
                 actor_initial_std: float | None = None, actor_initial_mean_scale: float | None = None,
                 **kwargs):
        self.actor_mean_hidden = list(actor_mean_hidden)
        self.odd_actor = bool(odd_actor)
        self.actor_initial_std = actor_initial_std
        self.actor_initial_mean_scale = actor_initial_mean_scale
        super().__init__(*args, **kwargs)

    def make_actor(self, features_extractor=None) -> GLAActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return GLAActor(**actor_kwargs, mean_hidden=self.actor_mean_hidden, odd_mean=self.odd_actor,
                        initial_std=self.actor_initial_std,
                        initial_mean_scale=self.actor_initial_mean_scale).to(self.device)

    def _get_constructor_parameters(self):
        data = super()._get_constructor_parameters()
        data["actor_mean_hidden"] = self.actor_mean_hidden
        data["odd_actor"] = self.odd_actor
        data["actor_initial_std"] = self.actor_initial_std
        data["actor_initial_mean_scale"] = self.actor_initial_mean_scale
        return data


def mean_branch_layers(actor: GLAActor) -> list[tuple[np.ndarray, np.ndarray]]:
    """The deterministic path (trunk then mean branch) as ``(W (n_in, n_out), b (n_out,))`` float32 pairs,
    ReLU between consecutive layers, no activation after the last; odd actors in the form of
    :func:`odd_policy_layers`. Raises ``ValueError`` for layers other than Linear with ReLU between them."""
    modules = list(actor.latent_pi) + list(actor.mu)
    linears = [m for m in modules if isinstance(m, nn.Linear)]
    others = [m for m in modules if not isinstance(m, nn.Linear)]
    if any(not isinstance(m, nn.ReLU) for m in others) or len(others) != len(linears) - 1:
        raise ValueError("exporter supports Linear layers with ReLU between them only")
    layers = [(lin.weight.detach().cpu().numpy().T.copy(), lin.bias.detach().cpu().numpy().copy())
              for lin in linears]
    return odd_policy_layers(layers) if getattr(actor, "odd_mean", False) else layers


def odd_policy_layers(layers: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Plain ReLU network computing ``(g(x) - g(-x)) / 2`` for the ReLU network ``g`` given by ``layers``.

    Both evaluations run side by side in a network of twice the width: the first layer sees ``[x, -x]``
    (weights ``[W, -W]``), hidden layers are block diagonal, and the last layer takes half the difference of
    the two branches (its biases cancel). Exact in exact arithmetic; in float32 equal to the two-pass form
    to round-off.
    """
    if len(layers) < 2:
        raise ValueError("an odd network needs at least one hidden layer")
    (W_first, b_first), *hidden, (W_last, _b_last) = layers
    out = [(np.concatenate([W_first, -W_first], axis=1), np.concatenate([b_first, b_first]))]
    for W, b in hidden:
        zero = np.zeros_like(W)
        out.append((np.block([[W, zero], [zero, W]]), np.concatenate([b, b])))
    out.append((np.concatenate([0.5 * W_last, -0.5 * W_last], axis=0), np.zeros(W_last.shape[1], W_last.dtype)))
    return out
