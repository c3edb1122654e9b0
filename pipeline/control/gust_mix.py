"""Gust-mix randomisation of the training episodes (``train.gust_mix``): every episode of every copy its own gust.

Without it every training episode is the task's chirp (``GLATask.gust``). With it, each episode draws

- its **kind**: a 1-cos gust train with probability ``one_minus_cos.probability``, harmonic segments with
  ``harmonic.probability``, calm air (no gust at all) with ``calm_probability``, else the chirp;
- for the chirp, its amplitude: the task's chirp times ``U(lo, hi)`` of ``chirp_amplitude_scale``;
- for a 1-cos train, one gust (paper Eq. 10, :func:`pipeline.sim.gusts.one_minus_cos`) every ``interval_s``
  seconds, centred in its interval, each with its own gradient length ``H ~ U(gradient_m)`` and amplitude
  ``alpha_hat ~ U(amplitude_deg)`` (peak gust angle 2 alpha_hat), at the airspeed of the copy's plant;
- for harmonic segments, one sinusoid (:func:`pipeline.sim.gusts.harmonic`) per ``segment_s`` seconds, each with
  its own frequency ``~ U(frequency_hz)`` and amplitude ``~ U(amplitude_deg)``, starting at zero phase (the gust
  angle is continuous at the junctions);
- independently of the kind, with probability ``initial_state.probability``, a **random initial state**: the wing
  starts the episode in the state that ``preroll_s`` seconds of a white-noise gust angle (1 sigma
  ``gust_std_deg``, one sample per step) left it in, flaps at rest -- as if it had just flown through turbulence
  with GLA off. The state is reached through the gust path of the model itself, so it is a state the wing can be
  in (every mode excited, the aerodynamic lags consistent), and it decays freely once the episode starts.

All draws come from the generator handed in (the simulator's own gust stream), in a fixed order, so a seed
gives the same gusts. The gust signals are the simulation core's (:mod:`pipeline.sim.gusts`); the responses
to them are the plant's (:meth:`pipeline.sim.plant.ModalPlant.response_to_gust`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.io.errors import ConfigError
from pipeline.sim.gusts import harmonic, one_minus_cos

KINDS = ("chirp", "one_minus_cos", "harmonic", "calm")


def _pair(name: str, pair, lower: float = -math.inf) -> tuple[float, float]:
    lo, hi = (float(v) for v in pair)
    if not lower <= lo <= hi:
        raise ValueError(f"{name} must be [lo, hi] with {lower:g} <= lo <= hi, got {pair}")
    return lo, hi


@dataclass(frozen=True)
class OneMinusCosMix:
    """1-cos gust trains: probability of the kind, ``gradient_m`` H range [m], ``amplitude_deg`` alpha_hat range
    [deg] (Eq. 10: peak 2 alpha_hat), one gust every ``interval_s`` [s]."""

    probability: float = 0.0
    gradient_m: tuple[float, float] = (0.5, 2.5)
    amplitude_deg: tuple[float, float] = (0.1, 0.2)
    interval_s: float = 2.5

    def __post_init__(self):
        object.__setattr__(self, "gradient_m", _pair("gradient_m", self.gradient_m, 1e-12))
        object.__setattr__(self, "amplitude_deg", _pair("amplitude_deg", self.amplitude_deg, 0.0))
        if not self.interval_s > 0:
            raise ValueError(f"interval_s must be > 0, got {self.interval_s}")


@dataclass(frozen=True)
class HarmonicMix:
    """Harmonic segments: probability of the kind, ``frequency_hz`` range [Hz], ``amplitude_deg`` range [deg],
    a new frequency and amplitude every ``segment_s`` [s]."""

    probability: float = 0.0
    frequency_hz: tuple[float, float] = (4.0, 20.0)
    amplitude_deg: tuple[float, float] = (0.1, 0.2)
    segment_s: float = 5.0

    def __post_init__(self):
        object.__setattr__(self, "frequency_hz", _pair("frequency_hz", self.frequency_hz, 1e-12))
        object.__setattr__(self, "amplitude_deg", _pair("amplitude_deg", self.amplitude_deg, 0.0))
        if not self.segment_s > 0:
            raise ValueError(f"segment_s must be > 0, got {self.segment_s}")


@dataclass(frozen=True)
class InitialStateMix:
    """Random initial states: probability per episode, 1-sigma white-noise gust angle ``gust_std_deg`` [deg] over
    ``preroll_s`` [s] before the episode."""

    probability: float = 0.0
    gust_std_deg: float = 0.2
    preroll_s: float = 1.0

    def __post_init__(self):
        if not self.gust_std_deg >= 0 or not self.preroll_s > 0:
            raise ValueError(f"initial state needs gust_std_deg >= 0 and preroll_s > 0, got {self}")


@dataclass(frozen=True)
class GustMix:
    """The gust of each training episode (module docstring). The defaults are no randomisation: every episode
    the task's chirp, at its amplitude, from rest (:attr:`active` False)."""

    chirp_amplitude_scale: tuple[float, float] = (1.0, 1.0)
    calm_probability: float = 0.0
    one_minus_cos: OneMinusCosMix = field(default_factory=OneMinusCosMix)
    harmonic: HarmonicMix = field(default_factory=HarmonicMix)
    initial_state: InitialStateMix = field(default_factory=InitialStateMix)

    def __post_init__(self):
        object.__setattr__(self, "chirp_amplitude_scale",
                           _pair("chirp_amplitude_scale", self.chirp_amplitude_scale, 0.0))
        for name, p in (("calm_probability", self.calm_probability),
                        ("one_minus_cos.probability", self.one_minus_cos.probability),
                        ("harmonic.probability", self.harmonic.probability),
                        ("initial_state.probability", self.initial_state.probability)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {p}")
        if sum(self.kind_probabilities) > 1.0 + 1e-12:
            raise ValueError(f"the probabilities of 1-cos, harmonic and calm episodes add up to more than 1: "
                             f"{self.kind_probabilities}")

    @property
    def kind_probabilities(self) -> tuple[float, float, float]:
        """Probabilities of a 1-cos, a harmonic and a calm episode (the chirp has the rest)."""
        return (self.one_minus_cos.probability, self.harmonic.probability, self.calm_probability)

    @property
    def active(self) -> bool:
        """False when every episode is the task's chirp at its amplitude from rest (today's training)."""
        return (self.chirp_amplitude_scale != (1.0, 1.0) or any(p > 0 for p in self.kind_probabilities)
                or self.initial_state.probability > 0)


@dataclass(frozen=True)
class EpisodeGust:
    """One episode's draw. ``kind`` one of :data:`KINDS`; ``chirp_scale``: factor on the task's chirp (0 for
    the other kinds); ``gust`` (n_steps,) [rad]: the gust of the other kinds (None for the chirp); ``preroll``
    (n_pre,) [rad]: the white-noise gust before the episode (None: the episode starts at rest); ``parameters``:
    the drawn values (``gradient_m``, ``amplitude_rad``, ``start_s`` of each 1-cos gust; ``frequency_hz``,
    ``amplitude_rad``, ``start_s`` of each harmonic segment)."""

    kind: str
    chirp_scale: float
    gust: np.ndarray | None
    preroll: np.ndarray | None = None
    parameters: dict = field(default_factory=dict)

    def angle(self, chirp: np.ndarray) -> np.ndarray:
        """The episode's gust angle history (n_steps,) [rad] for the task's ``chirp``."""
        return self.chirp_scale * chirp if self.gust is None else self.gust


def draw_episode_gust(mix: GustMix, rng: np.random.Generator, n_steps: int, dt: float,
                      airspeed_ms: float) -> EpisodeGust:
    """One episode's gust (:class:`EpisodeGust`) drawn from ``rng``: first the kind (one uniform number), then
    the kind's values, then (only when ``initial_state.probability`` > 0) whether and which initial state."""
    u = rng.random()
    p_cos, p_harm, p_calm = mix.kind_probabilities
    t_end = n_steps * dt
    if u < p_cos:
        c = mix.one_minus_cos
        n_gusts = max(1, math.ceil(t_end / c.interval_s - 1e-9))
        gradient = rng.uniform(*c.gradient_m, size=n_gusts)
        amplitude = np.deg2rad(rng.uniform(*c.amplitude_deg, size=n_gusts))
        duration = 2.0 * gradient / airspeed_ms
        start = np.arange(n_gusts) * c.interval_s + 0.5 * (c.interval_s - duration)
        gust = np.zeros(n_steps)
        for h, a, s in zip(gradient, amplitude, start):
            gust += one_minus_cos(n_steps, dt, airspeed_ms, h, a, s)
        episode = dict(kind="one_minus_cos", chirp_scale=0.0, gust=gust,
                       parameters={"gradient_m": gradient, "amplitude_rad": amplitude, "start_s": start})
    elif u < p_cos + p_harm:
        h = mix.harmonic
        segment = max(1, int(round(h.segment_s / dt)))
        n_segments = -(-n_steps // segment)
        frequency = rng.uniform(*h.frequency_hz, size=n_segments)
        amplitude = np.deg2rad(rng.uniform(*h.amplitude_deg, size=n_segments))
        gust = np.concatenate([harmonic(segment, dt, f, a) for f, a in zip(frequency, amplitude)])[:n_steps]
        episode = dict(kind="harmonic", chirp_scale=0.0, gust=gust,
                       parameters={"frequency_hz": frequency, "amplitude_rad": amplitude,
                                   "start_s": np.arange(n_segments) * segment * dt})
    elif u < p_cos + p_harm + p_calm:
        episode = dict(kind="calm", chirp_scale=0.0, gust=np.zeros(n_steps))
    else:
        episode = dict(kind="chirp", chirp_scale=float(rng.uniform(*mix.chirp_amplitude_scale)), gust=None)
    preroll = None
    s = mix.initial_state
    if s.probability > 0 and rng.random() < s.probability:
        preroll = np.deg2rad(s.gust_std_deg) * rng.standard_normal(max(1, int(round(s.preroll_s / dt))))
    return EpisodeGust(preroll=preroll, **episode)


def episode_gust_response(plant, episode: EpisodeGust, n_steps: int) -> np.ndarray:
    """Outputs due to the episode's gust alone, (n_steps + 1, n_y), the layout of ``plant.gust_response``: the
    chirp as the plant's own chirp response times its scale (exact superposition), any other gust and the
    pre-roll through :meth:`~pipeline.sim.plant.ModalPlant.response_to_gust`."""
    response = None
    if episode.preroll is not None:
        n_pre = len(episode.preroll)
        record = np.concatenate([episode.preroll, np.zeros(n_steps) if episode.gust is None else episode.gust])
        response = plant.response_to_gust(record)[n_pre:]
    elif episode.gust is not None:
        response = plant.response_to_gust(episode.gust)
    if episode.gust is None:
        chirp = episode.chirp_scale * plant.gust_response
        response = chirp if response is None else response + chirp
    return response


def gust_mix_from_config(node, dt: float, key: str = "train.gust_mix") -> GustMix:
    """``train.gust_mix`` (the typed :class:`pipeline.settings.train.GustMixConfig`, ranges already checked by
    the schema) as a :class:`GustMix`; checks what needs the model's ``dt``: harmonic frequencies below the
    Nyquist frequency. A mix option whose effect is nil is a ConfigError naming its key (it would train on the
    plain chirp without a word): a kind with probability > 0 and zero amplitude, an initial-state probability with
    zero noise."""
    if node is None:
        return GustMix()
    c, h, s = node.one_minus_cos, node.harmonic, node.initial_state
    nyquist = 0.5 / dt
    if h.probability > 0 and not max(h.frequency_hz) < nyquist:
        raise ConfigError(f"{key}.harmonic.frequency_hz", "frequency_hz",
                          f"frequencies below the Nyquist frequency {nyquist:g} Hz of the model's dt = {dt:g} s",
                          repr(list(h.frequency_hz)))
    for name, part in (("one_minus_cos", c), ("harmonic", h)):
        if part.probability > 0 and max(part.amplitude_deg) == 0.0:
            raise ConfigError(f"{key}.{name}.amplitude_deg", "amplitude_deg",
                              f"an amplitude > 0 when {key}.{name}.probability > 0", repr(list(part.amplitude_deg)))
    if s.probability > 0 and s.gust_std_deg == 0.0:
        raise ConfigError(f"{key}.initial_state.gust_std_deg", "gust_std_deg",
                          f"> 0 when {key}.initial_state.probability > 0", repr(s.gust_std_deg))
    return GustMix(
        chirp_amplitude_scale=tuple(node.chirp_amplitude_scale), calm_probability=float(node.calm_probability),
        one_minus_cos=OneMinusCosMix(float(c.probability), tuple(c.gradient_m), tuple(c.amplitude_deg),
                                     float(c.interval_s)),
        harmonic=HarmonicMix(float(h.probability), tuple(h.frequency_hz), tuple(h.amplitude_deg), float(h.segment_s)),
        initial_state=InitialStateMix(float(s.probability), float(s.gust_std_deg), float(s.preroll_s)))
