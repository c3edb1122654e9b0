"""SBX (``sbx-rl``, the JAX port of SB3's SAC) as a peer of the training benchmark (``bench_train.py --backends
...,sbx``; issue 24). Not a runtime dependency: the optional extra ``bench-sbx`` (pyproject.toml) installs it, and
nothing outside this helper imports sbx or jax.

The agent gets what :func:`pipeline.control.training.build_agent` gives SB3, from the same ``train`` group: the
paper's networks (Fig. 4: trunk ``actor_trunk``, mean branch ``actor_mean_hidden``, softplus standard-deviation
head, the odd-symmetric mean of ``odd_actor``; critics ``critic`` x ``n_critics``, ReLU), learning rate, buffer,
``learning_starts``, batch, tau, gamma, ``train_freq``/``gradient_steps`` of ``train.schedule``, ``ent_coef``,
``n_step_returns``. What SBX has no place for is refused or reported by :func:`unmatched_settings`: the CAPS
smoothness terms (``train.sac.smoothness``: SBX's actor loss is plain SAC's, so each SBX update does less work
than SB3's or the fast learner's), a temperature learning rate different from ``learning_rate`` (SBX drives the
temperature with the actor's rate) and the initial-std / initial-mean-scale head initialisation.

The trained actor's deterministic path becomes a :class:`pipeline.sim.controllers.SACNumpyActor`
(:func:`numpy_actor_from_sbx`), so it is evaluated on the linear plant exactly as the exported SB3/fast policies.
"""

from __future__ import annotations

import os

# JAX on the CPU, one thread, as torch and BLAS in the other backends: set before jax is first imported.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                           + " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1").strip()

import functools  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402

import flax.linen as nn  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import sbx  # noqa: E402
from importlib.metadata import version  # noqa: E402
from sbx.common.distributions import TanhTransformedDistribution  # noqa: E402
from sbx.common.policies import tfd  # noqa: E402

from pipeline.control.policy import odd_policy_layers  # noqa: E402
from pipeline.settings import TrainConfig, group  # noqa: E402
from pipeline.sim.controllers import SACNumpyActor  # noqa: E402

# SB3's clamp of log_std (stable_baselines3.sac.policies LOG_STD_MIN/MAX), as pipeline.control.policy uses it
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
_STD_FLOOR = 1e-6   # pipeline.control.policy._STD_FLOOR


def versions() -> dict:
    return {"sbx-rl": version("sbx-rl"), "jax": jax.__version__, "flax": version("flax"),
            "optax": version("optax"), "jax_backend": jax.default_backend()}


class GLAActorJax(nn.Module):
    """:class:`pipeline.control.policy.GLAActor` in flax: ReLU trunk ``net_arch``, mean branch ``mean_hidden``
    then ``action_dim``, standard deviation ``softplus`` of a linear head on the trunk; with ``odd_mean`` the mean
    ``(g(o) - g(-o)) / 2`` and the std the even part. The squashed Gaussian is SBX's (its ``mode()`` is the tanh of
    the mean: the deterministic action)."""

    net_arch: Sequence[int]
    action_dim: int
    mean_hidden: Sequence[int] = (16,)
    odd_mean: bool = False
    activation_fn: Callable[[jnp.ndarray], jnp.ndarray] = nn.relu

    def get_std(self):   # as sbx's SquashedGaussianActor (gSDE hook)
        return jnp.array(0.0)

    def setup(self):
        self.trunk = [nn.Dense(n) for n in self.net_arch]
        self.mean_layers = [nn.Dense(n) for n in self.mean_hidden] + [nn.Dense(self.action_dim)]
        self.std_head = nn.Dense(self.action_dim)

    def _mean_and_std(self, x):
        for layer in self.trunk:
            x = self.activation_fn(layer(x))
        mean = x
        for layer in self.mean_layers[:-1]:
            mean = self.activation_fn(layer(mean))
        return self.mean_layers[-1](mean), nn.softplus(self.std_head(x))

    def __call__(self, x: jnp.ndarray):
        x = x.reshape((x.shape[0], -1))
        mean, std = self._mean_and_std(x)
        if self.odd_mean:
            mirrored_mean, mirrored_std = self._mean_and_std(-x)
            mean, std = 0.5 * (mean - mirrored_mean), 0.5 * (std + mirrored_std)
        log_std = jnp.clip(jnp.log(std + _STD_FLOOR), LOG_STD_MIN, LOG_STD_MAX)
        return TanhTransformedDistribution(tfd.MultivariateNormalDiag(loc=mean, scale_diag=jnp.exp(log_std)))


def unmatched_settings(train_cfg: TrainConfig) -> list[str]:
    """The settings of ``train.sac`` that the SBX agent does not reproduce (reported beside its numbers)."""
    sac = group(train_cfg, TrainConfig, "train").sac
    out = []
    s = sac.smoothness
    if float(s.temporal_weight) > 0 or float(s.spatial_weight) > 0:
        out.append(f"train.sac.smoothness (temporal {float(s.temporal_weight):g}, spatial {float(s.spatial_weight):g}):"
                   " SBX's actor loss has no CAPS terms")
    if sac.ent_coef_learning_rate is not None and float(sac.ent_coef_learning_rate) != float(sac.learning_rate):
        out.append(f"train.sac.ent_coef_learning_rate {float(sac.ent_coef_learning_rate):g}: SBX uses the "
                   f"learning rate {float(sac.learning_rate):g}")
    if sac.initial_std is not None or sac.initial_mean_scale is not None:
        out.append("train.sac.initial_std / initial_mean_scale: not applied (flax's initialisation)")
    return out


def build_sbx_agent(train_cfg: TrainConfig, env, schedule, seed: int) -> "sbx.SAC":
    """SBX's SAC with the settings :func:`pipeline.control.training.build_agent` gives SB3 (one source: the
    typed ``train`` group and the :class:`~pipeline.control.training.Schedule`)."""
    sac = group(train_cfg, TrainConfig, "train").sac
    actor = functools.partial(GLAActorJax, mean_hidden=tuple(int(n) for n in sac.actor_mean_hidden),
                              odd_mean=bool(sac.odd_actor))
    policy_kwargs = dict(net_arch=dict(pi=[int(n) for n in sac.actor_trunk], qf=[int(n) for n in sac.critic]),
                         n_critics=int(sac.n_critics), activation_fn=nn.relu, actor_class=actor)
    ent_coef = sac.ent_coef if isinstance(sac.ent_coef, str) else float(sac.ent_coef)
    return sbx.SAC("MlpPolicy", env, learning_rate=float(sac.learning_rate), buffer_size=int(sac.buffer_size),
                   learning_starts=int(sac.learning_starts), batch_size=int(sac.batch_size), tau=float(sac.tau),
                   gamma=float(sac.gamma), train_freq=(schedule.train_freq_steps, "step"),
                   gradient_steps=schedule.gradient_steps, ent_coef=ent_coef, n_steps=int(sac.n_step_returns),
                   policy_kwargs=policy_kwargs, seed=seed, verbose=0)


def mean_path_layers(agent) -> list[tuple[np.ndarray, np.ndarray]]:
    """The SBX actor's deterministic path (trunk, mean branch) as ``(W (n_in, n_out), b)`` float32 pairs in the
    form of :func:`pipeline.control.policy.mean_branch_layers` (odd actors as one plain ReLU network)."""
    params = agent.policy.actor_state.params["params"]
    actor = agent.policy.actor
    names = ([f"trunk_{i}" for i in range(len(actor.net_arch))]
             + [f"mean_layers_{i}" for i in range(len(actor.mean_hidden) + 1)])
    layers = [(np.asarray(params[n]["kernel"], dtype=np.float32), np.asarray(params[n]["bias"], dtype=np.float32))
              for n in names]
    return odd_policy_layers(layers) if actor.odd_mean else layers


def numpy_actor_from_sbx(agent, task) -> SACNumpyActor:
    """The deterministic actor of a trained SBX ``agent`` on ``task`` as :func:`pipeline.control.export.task_actor`
    builds it for SB3 (normalisation, action scaling, signals, command register and filter of the task)."""
    return SACNumpyActor(mean_path_layers(agent), task.observation_scale, task.max_deflection,
                         task.observation_names, task.command_names, task.dt, task.command_history,
                         task.command_filter)
