"""The GLA training task: which signals the agent sees and drives, its reward, and its episode.

:class:`GLATask` is the validated, unit-converted form of ``cfg.train`` (plus ``cfg.gust.chirp``): SI and
radians only. :func:`make_task` (or :func:`task_for`) builds it from the typed settings (:mod:`pipeline.settings`, which
names the key of a bad value when the config is loaded).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.io.errors import ConfigError
from pipeline.settings import TrainConfig, TrainingSettings
from pipeline.settings.flow import ChirpConfig
from pipeline.sim.filters import CommandFilter, design_command_filter

WRBM = "Mx"
MONITORED_ACCELERATION = "acc_5a"


@dataclass(frozen=True)
class RewardWeights:
    """Eq. 22 weights; ``flap`` and ``flap_rate`` are already divided by the number of active flaps.

    ``flap_rate`` [1/(deg/s)^2] weighs the squared rate of the measured flap deflections (not in the paper; 0
    keeps Eq. 22): it makes fast flap motion -- sensor noise and high-frequency loop gain fed to the flaps --
    cost reward.
    """

    acceleration: float
    integrated_acceleration: float
    flap: float
    flap_rate: float = 0.0


@dataclass(frozen=True)
class GLATask:
    """Observation, action, reward and episode of the training environment (Eqs. 16-22).

    ``sensors``: accelerometer outputs observed (m/s^2); ``flaps``: active flaps (their command is the action;
    their measured deflection is observed when ``observe_flaps``: Eq. 18). ``acceleration_scale`` [m/s^2] and
    ``flap_scale`` [rad] normalise
    the observation; ``max_deflection`` [rad] scales the action. ``gust`` is the gust angle per step [rad],
    shape (n_steps,); an episode has ``n_steps`` steps of ``dt`` seconds.

    ``command_history`` N > 0 gives the policy a command register: besides the measurements it observes its own
    last N actions (in [-1, 1], newest first, every flap per sample: :attr:`register_names`). With a dead time in
    front of the actuators, the commands in flight are part of the plant's state; without them an action changes
    no observation for the length of the dead time, and the critic cannot tell what it did. The exported
    controller keeps the register (:class:`pipeline.sim.controllers.SACNumpyActor`).

    ``command_filter``: a fixed filter between the scaled action and the flap command
    (:mod:`pipeline.sim.filters`), stepped by the training simulator and kept by the exported actor; None: the
    scaled action is the command.
    """

    sensors: tuple[str, ...]
    flaps: tuple[str, ...]
    acceleration_scale: float
    flap_scale: float
    max_deflection: float
    reward: RewardWeights
    gust: np.ndarray
    dt: float
    observe_flaps: bool = True
    command_history: int = 0
    command_filter: CommandFilter | None = None

    @property
    def n_actions(self) -> int:
        return len(self.flaps)

    @property
    def register_names(self) -> tuple[str, ...]:
        """Names of the command-register entries of the observation: ``<flap>_cmd[k-j]``, j = 1 .. N."""
        return tuple(f"{c}[k-{j}]" for j in range(1, self.command_history + 1) for c in self.command_names)

    @property
    def n_observations(self) -> int:
        """Length of the policy's observation vector: the measured signals, then the command register."""
        return len(self.observation_names) + len(self.register_names)

    @property
    def n_steps(self) -> int:
        return len(self.gust)

    @property
    def observation_names(self) -> tuple[str, ...]:
        return self.sensors + self.observed_flaps

    @property
    def observed_flaps(self) -> tuple[str, ...]:
        """The flaps whose measured deflection is observed: all active ones, or none (``observe_flaps``)."""
        return self.flaps if self.observe_flaps else ()

    @property
    def command_names(self) -> tuple[str, ...]:
        return tuple(f"{f}_cmd" for f in self.flaps)

    @property
    def observation_scale(self) -> np.ndarray:
        """Divisor per observation entry, shape (n_obs,): physical units -> normalised."""
        return np.array([self.acceleration_scale] * len(self.sensors) + [self.flap_scale] * len(self.observed_flaps))


def reward(accelerations: np.ndarray, integrated_accelerations: np.ndarray, flap_deflections_rad: np.ndarray,
           weights: RewardWeights, flap_rates_rads: np.ndarray | None = None) -> np.ndarray:
    """Eqs. 20-21 for a batch: ``R = 1 / (1 + W^T J)``.

    ``accelerations`` [m/s^2] and ``integrated_accelerations`` [m/s], shape (n, n_sensors);
    ``flap_deflections_rad`` shape (n, n_flaps), penalised in degrees as in the paper; ``flap_rates_rads``
    (n, n_flaps) [rad/s], penalised in deg/s with ``weights.flap_rate`` (needed only when that is > 0).
    Returns shape (n,).
    """
    # Row-wise sums of squares; einsum avoids the temporaries and reduction overhead of sum(x**2, axis=1).
    j_acc = np.einsum("ij,ij->i", accelerations, accelerations)
    j_int = np.einsum("ij,ij->i", integrated_accelerations, integrated_accelerations)
    j_flap = np.einsum("ij,ij->i", flap_deflections_rad, flap_deflections_rad) * np.rad2deg(1.0) ** 2
    cost = (weights.acceleration * j_acc + weights.integrated_acceleration * j_int + weights.flap * j_flap)
    if weights.flap_rate > 0.0:
        if flap_rates_rads is None:
            raise ValueError("a flap-rate weight needs the flap rates")
        cost = cost + weights.flap_rate * np.einsum("ij,ij->i", flap_rates_rads, flap_rates_rads) \
            * np.rad2deg(1.0) ** 2
    return 1.0 / (1.0 + cost)


def task_for(settings: TrainingSettings, dt: float, actuator_set: str | None = None) -> GLATask:
    """:func:`make_task` from a training's typed settings (:class:`~pipeline.settings.root.TrainingSettings`:
    its ``train`` group and the chirp ``gust.chirp``)."""
    return make_task(settings.train, settings.gust.chirp, dt, actuator_set)


def make_task(train: TrainConfig, chirp: ChirpConfig, dt: float, actuator_set: str | None = None) -> GLATask:
    """The task for ``actuator_set`` (default: ``train.actuator_set``) from the typed ``train`` group and the
    verification chirp ``gust.chirp`` (:class:`~pipeline.settings.TrainConfig`,
    :class:`~pipeline.settings.flow.ChirpConfig`); ``dt``: the model's time step [s].

    The keys' types, ranges and relations (flap and sensor names, positive scales, ``train.episode_s`` >= the
    chirp sweep, ...) are the schema's, checked when the config was loaded (:mod:`pipeline.settings`); what
    depends on the arguments is checked here: ``actuator_set`` among ``train.actuator_sets`` and the chirp below
    the Nyquist frequency of ``dt``.
    """
    from pipeline.sim.gusts import linear_chirp

    name = train.actuator_set if actuator_set is None else actuator_set
    if name not in train.actuator_sets:
        raise ConfigError("train.actuator_set", "actuator_set", f"one of {list(train.actuator_sets)}", repr(name))
    flaps = tuple(train.actuator_sets[name])
    sensors = tuple(train.observation.sensors)
    n_flaps = len(flaps)
    r = train.reward
    weights = RewardWeights(acceleration=float(r.w_acceleration),
                            integrated_acceleration=float(r.w_integrated_acceleration),
                            flap=float(r.w_flap_total) / n_flaps, flap_rate=float(r.w_flap_rate_total) / n_flaps)
    f0, f1 = float(chirp.f0_hz), float(chirp.f1_hz)
    if not f1 < 0.5 / dt:
        raise ConfigError("gust.chirp.f1_hz", "f1_hz", f"a frequency below the Nyquist frequency {0.5 / dt:g} Hz "
                          f"of the model's dt = {dt:g} s", repr(f1))
    # The training chirp may be weaker than the verification chirp (train.chirp_amplitude_deg, null = the
    # verification chirp's gust.chirp.amplitude_deg): see conf/train/sac_paper.yaml for why.
    amplitude_deg = chirp.amplitude_deg if train.chirp_amplitude_deg is None else train.chirp_amplitude_deg
    n_steps = int(round(float(train.episode_s) / dt))
    f = train.command_filter
    if f.kind != "none" and not float(f.frequency_hz) < 0.5 / dt:
        raise ConfigError("train.command_filter.frequency_hz", "frequency_hz", f"a frequency below the Nyquist "
                          f"frequency {0.5 / dt:g} Hz of the model's dt = {dt:g} s", repr(f.frequency_hz))
    gust = linear_chirp(n_steps, dt, f0, f1, float(chirp.sweep_s), np.deg2rad(float(amplitude_deg)))
    return GLATask(sensors=sensors, flaps=flaps, acceleration_scale=float(train.observation.acceleration_scale_ms2),
                   flap_scale=np.deg2rad(float(train.observation.flap_scale_deg)),
                   max_deflection=np.deg2rad(float(train.max_deflection_deg)), reward=weights, gust=gust, dt=dt,
                   observe_flaps=bool(train.observation.measured_flaps),
                   command_history=int(train.observation.command_history),
                   command_filter=design_command_filter(f.kind, float(f.frequency_hz), float(f.quality), int(f.order),
                                                        dt))
