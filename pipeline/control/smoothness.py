"""Action-smoothness regularisation of the actor (CAPS: Mysore et al., "Regularizing action policies for smooth
control with reinforcement learning", ICRA 2021).

Two terms are added to the actor loss, both on the deterministic action ``mu(o)`` (the squashed mean, in
[-1, 1]) of a replay batch of normalised observations ``o``:

- temporal ``w_T * mean ||mu(o_t) - mu(o_{t+1})||``: consecutive samples should give close commands, which
  penalises the policy's gain on whatever changes from one 1 ms sample to the next (sensor noise, the
  high-frequency content near the Nyquist frequency);
- spatial ``w_S * mean ||mu(o) - mu(o + sigma * n)||``, ``n ~ N(0, I)``: a bound on the policy's local
  Lipschitz constant at the scale ``sigma`` (normalised observation units; the 1 m/s^2 accelerometer noise is
  0.1 with the default 10 m/s^2 scale), i.e. on its gain from measurement noise to the command.

The norms are Euclidean over the actions, as in CAPS; with ``squared`` their squares are used instead. The plain
norm pulls the policy's gain towards zero with a constant force however small the gain (an L1-like shrinkage:
measured here, weights >= 1 on the plain norm left the flap4 policy at zero gain); the squared spatial term is
``sigma^2 ||J||_F^2`` on average, the variance of the command that observation noise of std ``sigma`` causes
through the policy Jacobian ``J``, and its pull vanishes with the gain. The function is learner-independent
(SB3's loop calls it through :func:`attach_to_sb3_actor`; a faster learner calls :func:`smoothness_loss`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch as th

from pipeline.settings import group
from pipeline.settings.train import SmoothnessConfig


@dataclass(frozen=True)
class SmoothnessWeights:
    """``temporal``, ``spatial`` (>= 0, dimensionless weights on actions in [-1, 1]) and ``spatial_std``
    (> 0, normalised observation units); ``spatial_scale`` (n_obs,) multiplies it per observation (None: 1 for
    every observation), e.g. a larger perturbation of the measured flaps, whose loop gain the deployed dead time
    limits."""

    temporal: float = 0.0
    spatial: float = 0.0
    spatial_std: float = 0.1
    squared: bool = False
    spatial_scale: tuple[float, ...] | None = None

    @property
    def active(self) -> bool:
        return self.temporal > 0.0 or self.spatial > 0.0

    @classmethod
    def from_config(cls, node: SmoothnessConfig | None,
                    observation_names: tuple[str, ...] | None = None) -> "SmoothnessWeights":
        """From the typed ``train.sac.smoothness`` group (``temporal_weight``, ``spatial_weight`` >= 0,
        ``spatial_std`` > 0, ``spatial_std_flap`` > 0 or null, ``squared``: checked by the schema); ``None``
        gives no regularisation. ``observation_names`` tell which observations are measured flaps (``flap*``)
        for ``spatial_std_flap``."""
        if node is None:
            return cls()
        s = group(node, SmoothnessConfig, "train.sac.smoothness")
        scale = None
        if observation_names is not None and (s.spatial_std_flap is not None or s.spatial_std_register is not None):
            std = float(s.spatial_std)
            flap = 1.0 if s.spatial_std_flap is None else float(s.spatial_std_flap) / std
            register = 1.0 if s.spatial_std_register is None else float(s.spatial_std_register) / std
            # command-register entries are named "<flap>_cmd[k-j]" (GLATask.register_names)
            scale = tuple(register if "[k-" in name else flap if name.startswith("flap") else 1.0
                          for name in observation_names)
        return cls(temporal=float(s.temporal_weight), spatial=float(s.spatial_weight),
                   spatial_std=float(s.spatial_std), squared=s.squared, spatial_scale=scale)


def smoothness_loss(mean_action: Callable[[th.Tensor], th.Tensor], observations: th.Tensor,
                    next_observations: th.Tensor, weights: SmoothnessWeights,
                    perturbation: th.Tensor | None = None) -> th.Tensor:
    """The CAPS terms (scalar tensor) for ``mean_action(obs) -> actions`` (batch, n_a) on a batch of
    observations (batch, n_obs) and their successors. The spatial perturbation is ``spatial_std`` times
    ``perturbation`` (standard-normal draws, batch x n_obs), by default drawn from torch's global generator
    (seeded by the learner), so a seeded training stays reproducible."""
    def distance(a, b):
        d = th.linalg.vector_norm(a - b, dim=-1)
        return (d * d if weights.squared else d).mean()

    action = mean_action(observations)
    loss = action.new_zeros(())
    if weights.temporal > 0.0:
        loss = loss + weights.temporal * distance(action, mean_action(next_observations))
    if weights.spatial > 0.0:
        draws = th.randn_like(observations) if perturbation is None else perturbation
        if weights.spatial_scale is not None and perturbation is None:
            draws = draws * th.as_tensor(weights.spatial_scale, dtype=draws.dtype)
        perturbed = observations + weights.spatial_std * draws
        loss = loss + weights.spatial * distance(action, mean_action(perturbed))
    return loss


def attach_to_sb3_actor(model, weights: SmoothnessWeights) -> None:
    """Add the CAPS terms to the actor loss of the SB3 SAC ``model``.

    SB3's ``SAC.train`` samples a batch, back-propagates the actor loss and steps the actor's optimiser; this
    records each sampled batch and, just before every actor step, back-propagates :func:`smoothness_loss` on that
    batch into the actor's gradients (which then hold the gradient of the sum). Nothing is copied from SB3's
    update, so the rest of the algorithm stays SB3's. The last loss value is kept in ``model.smoothness_last``.
    """
    model.smoothness_weights = weights      # read by the fast learner (pipeline.control.fast_sac)
    if not weights.active:
        return
    buffer, actor = model.replay_buffer, model.actor
    sample, step = buffer.sample, actor.optimizer.step
    last = {}

    def recording_sample(*args, **kwargs):
        batch = sample(*args, **kwargs)
        last["batch"] = batch
        return batch

    def regularised_step(*args, **kwargs):
        batch = last.pop("batch", None)
        if batch is not None:
            loss = smoothness_loss(lambda o: actor(o, deterministic=True), batch.observations,
                                   batch.next_observations, weights)
            loss.backward()
            model.smoothness_last = float(loss.detach())
        return step(*args, **kwargs)

    buffer.sample = recording_sample
    actor.optimizer.step = regularised_step
