"""The GLA training task: which signals the agent sees and drives, its reward, and its episode.

:class:`GLATask` is the validated, unit-converted form of ``cfg.train`` (plus ``cfg.gust.chirp``): SI and
radians only. :func:`task_from_config` checks every key before anything is built, so a bad configuration
fails with a :class:`~pipeline.io.errors.ConfigError` that names the key.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.io.ase_model import FLAP_NAMES, SENSOR_NAMES
from pipeline.io.errors import ConfigError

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

    ``sensors``: accelerometer outputs observed (m/s^2); ``flaps``: active flaps (their measured deflection is
    observed, their command is the action). ``acceleration_scale`` [m/s^2] and ``flap_scale`` [rad] normalise
    the observation; ``max_deflection`` [rad] scales the action. ``gust`` is the gust angle per step [rad],
    shape (n_steps,); an episode has ``n_steps`` steps of ``dt`` seconds.
    """

    sensors: tuple[str, ...]
    flaps: tuple[str, ...]
    acceleration_scale: float
    flap_scale: float
    max_deflection: float
    reward: RewardWeights
    gust: np.ndarray
    dt: float

    @property
    def n_actions(self) -> int:
        return len(self.flaps)

    @property
    def n_steps(self) -> int:
        return len(self.gust)

    @property
    def observation_names(self) -> tuple[str, ...]:
        return self.sensors + self.flaps

    @property
    def command_names(self) -> tuple[str, ...]:
        return tuple(f"{f}_cmd" for f in self.flaps)

    @property
    def observation_scale(self) -> np.ndarray:
        """Divisor per observation entry, shape (n_obs,): physical units -> normalised."""
        return np.array([self.acceleration_scale] * len(self.sensors) + [self.flap_scale] * len(self.flaps))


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


def task_from_config(cfg, dt: float, actuator_set: str | None = None) -> GLATask:
    """Validate ``cfg.train`` / ``cfg.gust.chirp`` and build the task for ``actuator_set`` (default: the configured one)."""
    from pipeline.sim.gusts import linear_chirp

    train = cfg.train
    name = train.actuator_set if actuator_set is None else actuator_set
    sets = train.actuator_sets
    if name not in sets:
        raise ConfigError("train.actuator_set", "actuator_set", f"one of {list(sets)}", repr(name))
    flaps = tuple(sets[name])
    for flap in flaps:
        if flap not in FLAP_NAMES:
            raise ConfigError(f"train.actuator_sets.{name}", "flap", f"flap names from {list(FLAP_NAMES)}", repr(flap))
    if not flaps or len(set(flaps)) != len(flaps):
        raise ConfigError(f"train.actuator_sets.{name}", "flaps", "a non-empty list without repeats", str(list(flaps)))
    sensors = tuple(train.observation.sensors)
    for sensor in sensors:
        if sensor.removeprefix("acc_") not in SENSOR_NAMES or not sensor.startswith("acc_"):
            raise ConfigError("train.observation.sensors", "sensor",
                              f"accelerometer outputs acc_1a .. acc_5b", repr(sensor))

    acc_scale = _positive(train.observation.acceleration_scale_ms2, "train.observation.acceleration_scale_ms2")
    flap_scale = np.deg2rad(_positive(train.observation.flap_scale_deg, "train.observation.flap_scale_deg"))
    max_deflection = np.deg2rad(_positive(train.max_deflection_deg, "train.max_deflection_deg"))
    weights = RewardWeights(
        acceleration=_non_negative(train.reward.w_acceleration, "train.reward.w_acceleration"),
        integrated_acceleration=_non_negative(train.reward.w_integrated_acceleration,
                                              "train.reward.w_integrated_acceleration"),
        flap=_non_negative(train.reward.w_flap_total, "train.reward.w_flap_total") / len(flaps),
        flap_rate=_non_negative(train.reward.get("w_flap_rate_total", 0.0), "train.reward.w_flap_rate_total")
        / len(flaps),
    )

    chirp = cfg.gust.chirp
    sweep_s = _positive(chirp.sweep_s, "gust.chirp.sweep_s")
    episode_s = _positive(train.episode_s, "train.episode_s")
    if episode_s < sweep_s:
        raise ConfigError("train.episode_s", "episode_s", f">= the chirp sweep gust.chirp.sweep_s = {sweep_s} s",
                          str(episode_s))
    f0, f1 = float(chirp.f0_hz), float(chirp.f1_hz)
    if not 0 < f0 < f1 < 0.5 / dt:
        raise ConfigError("gust.chirp", "f0_hz/f1_hz", f"0 < f0 < f1 < Nyquist ({0.5 / dt:g} Hz)", f"{f0}, {f1}")
    # The training chirp may be weaker than the verification chirp (train.chirp_amplitude_deg, null = the
    # verification chirp's gust.chirp.amplitude_deg): see conf/train/sac_paper.yaml for why.
    if train.get("chirp_amplitude_deg") is not None:
        amplitude = np.deg2rad(_positive(train.chirp_amplitude_deg, "train.chirp_amplitude_deg"))
    else:
        amplitude = np.deg2rad(_positive(chirp.amplitude_deg, "gust.chirp.amplitude_deg"))
    n_steps = int(round(episode_s / dt))
    gust = linear_chirp(n_steps, dt, f0, f1, sweep_s, amplitude)
    return GLATask(sensors=sensors, flaps=flaps, acceleration_scale=acc_scale, flap_scale=flap_scale,
                   max_deflection=max_deflection, reward=weights, gust=gust, dt=dt)


def _positive(value, key: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ConfigError(key, key.rsplit(".", 1)[-1], "a finite value > 0", str(value))
    return value


def _non_negative(value, key: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0:
        raise ConfigError(key, key.rsplit(".", 1)[-1], "a finite value >= 0", str(value))
    return value
