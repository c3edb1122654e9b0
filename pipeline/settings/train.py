"""Schema of ``conf/train`` (SAC training, paper Sec. 3, Table 2). Add a key here and in the yaml together."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from pipeline.io.errors import ConfigError
from pipeline.settings import chain
from pipeline.settings.actuators import FLAPS
from pipeline.settings.chain import schema
from pipeline.settings.fields import flag, non_negative, positive, value

SENSOR_OUTPUTS = tuple(f"acc_{station}{side}" for station in range(1, 6) for side in "ab")
POLICY_SELECTIONS = ("final", "last_stable", "gates")


@dataclass
class ObservationConfig:
    sensors: List[str] = value(choices=SENSOR_OUTPUTS, nonempty=True)
    acceleration_scale_ms2: float = positive("[m/s^2]")
    flap_scale_deg: float = positive("[deg]")
    measured_flaps: Any = flag(True, "observe the measured active-flap deflections (Eq. 18); false: the "
                                     "accelerometers only")
    command_history: int = non_negative("the policy's own last N commands observed beside the measurements (a "
                                        "command register: with the actuator dead time in the training plant "
                                        "the commands in flight are part of the state); 0: none", default=0)


@dataclass
class RewardConfig:
    w_acceleration: float = non_negative()
    w_integrated_acceleration: float = non_negative()
    w_flap_total: float = non_negative("divided by the number of active flaps (Eq. 22)")
    w_flap_rate_total: float = non_negative("[1/(deg/s)^2] squared measured flap rate, divided by n_a (0: Eq. 22)")


@dataclass
class SmoothnessConfig:
    """CAPS terms on the actor loss (pipeline/control/smoothness.py)."""

    temporal_weight: float = non_negative("||mu(o_t) - mu(o_t+1)||, actions in [-1, 1]")
    spatial_weight: float = non_negative("||mu(o) - mu(o + spatial_std n)||")
    spatial_std: float = positive("normalised observation units (0.1 = 1 m/s^2)")
    spatial_std_flap: Optional[float] = positive("the same for the measured-flap observations; null: spatial_std")
    spatial_std_register: Optional[float] = value(ge=0, default=None, doc="the same for the command register "
                                                  "(action units); null: spatial_std")
    squared: Any = flag(False, "squared distances instead of the norms")


@dataclass
class SACConfig:
    learning_rate: float = value(gt=0, le=1)
    ent_coef_learning_rate: Optional[float] = value(gt=0, le=1, doc="null: SB3's (learning_rate)")
    gamma: float = value(gt=0, le=1)
    tau: float = value(gt=0, le=1)
    batch_size: int = positive()
    buffer_size: int = positive()
    learning_starts: int = non_negative("warm-start steps with random actions")
    episodes: int = positive("budget in equivalent episodes")
    ent_coef: Any = "auto"
    n_step_returns: int = positive()
    actor_trunk: List[int] = positive(nonempty=True)
    actor_mean_hidden: List[int] = positive()
    initial_std: Optional[float] = value(gt=0, le=5, doc="pre-tanh exploration std at the start; null: as initialised")
    initial_mean_scale: Optional[float] = value(gt=0, le=1, doc="scale of the mean's initial output layer; null: 1")
    odd_actor: Any = flag(False)
    critic: List[int] = positive(nonempty=True)
    n_critics: int = positive()
    smoothness: SmoothnessConfig = field(default_factory=SmoothnessConfig)

    def check(self, path: str) -> None:
        if self.batch_size > self.buffer_size:
            raise ConfigError(f"{path}.batch_size", "batch_size",
                              f"at most {path}.buffer_size = {self.buffer_size} (a batch is drawn from the buffer)",
                              repr(self.batch_size))
        memory = physical_memory_bytes()
        need = self.buffer_size * MIN_TRANSITION_BYTES
        if memory is not None and need > memory:
            raise ConfigError(f"{path}.buffer_size", "buffer_size",
                              f"a replay buffer this machine can hold ({memory / 2**30:.0f} GiB of memory; at least "
                              f"{MIN_TRANSITION_BYTES} bytes per transition)",
                              f"{self.buffer_size:g} transitions (>= {need / 2**30:.3g} GiB)")
        c = self.ent_coef
        ok = ((isinstance(c, (int, float)) and not isinstance(c, bool) and c > 0)
              or (isinstance(c, str) and (c == "auto" or (c.startswith("auto_") and _positive_number(c[5:])))))
        if not ok:
            raise ConfigError(f"{path}.ent_coef", "ent_coef", "a number > 0, 'auto' or 'auto_<initial value>'",
                              repr(c))


# A replay-buffer transition holds at least an observation, the next one, an action and a reward, float32 each
# (the smallest task: one observation, one command): 4 x 4 bytes. A lower bound, so the check never refuses a
# buffer that fits.
MIN_TRANSITION_BYTES = 16
# The fastest collection measured (the batched linear environment, 2.4 M steps/s at N = 256, bench_env.py) and the
# longest training a stage is meant to run: a budget above it is a typo (episodes=1e9), not a plan.
MAX_ENV_STEPS_PER_S = 2.4e6
MAX_TRAINING_DAYS = 7.0


def physical_memory_bytes() -> int | None:
    """This machine's physical memory [bytes]; None where the platform does not say."""
    import os

    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def _positive_number(text: str) -> bool:
    try:
        return float(text) > 0
    except ValueError:
        return False


@dataclass
class ScheduleConfig:
    n_envs: int = positive()
    train_freq_steps: int = positive()
    gradient_steps: int = positive()
    stagger_starts: Any = flag(True)


def _check_scatter(self, path: str) -> None:
    ranges = chain.scattered("gain_db") + chain.scattered("steps")
    for name in ("noise_scale", *(e.scatter.key for e in ranges), "sensor_delay_steps"):
        _check_pair(path, name, getattr(self, name))


ScatterConfig = schema(
    "ScatterConfig", __name__,
    """Domain randomisation: every episode of every copy draws its own values (relative half-widths r, ranges
    [lo, hi]). The actuator chain's entries come from :data:`pipeline.settings.chain.CHAIN` (each element's
    ``scatter``, grouped by kind: relative spreads, then the gain in dB, then whole-sample delays; see
    :class:`pipeline.settings.chain.Scatter`); the sensor chain's are written here.""",
    [*(chain.scatter_field(e) for e in chain.scattered("relative")),
     ("noise_scale", List[float], non_negative("noise level x U(lo, hi)")),
     *(chain.scatter_field(e) for e in chain.scattered("gain_db")),
     *(chain.scatter_field(e) for e in chain.scattered("steps")),
     ("sensor_delay_steps", List[int], value(doc="accelerometer delay + U{lo..hi} whole samples of the model's dt"))],
    {"check": _check_scatter})


def _check_pair(path: str, name: str, pair) -> None:
    """``pair`` is ``[lo, hi]`` with ``lo <= hi``, else a ConfigError naming ``<path>.<name>``."""
    pair = list(pair)
    if len(pair) != 2 or pair[0] > pair[1]:
        raise ConfigError(f"{path}.{name}", name, "[lo, hi] with lo <= hi", repr(pair))


def _check_plant(self, path: str) -> None:
    if self.dead_time_at_sensors and (self.actuators == "linear" or not self.dead_time or not self.sensor_delay):
        raise ConfigError(f"{path}.dead_time_at_sensors", "dead_time_at_sensors",
                          f"false unless {path}.actuators is identified or table1 with {path}.dead_time and "
                          f"{path}.sensor_delay true (it moves the one into the other)",
                          f"actuators {self.actuators}, dead_time {self.dead_time}, "
                          f"sensor_delay {self.sensor_delay}")
    if self.dead_time_at_flap_measurement and not self.dead_time_at_sensors:
        raise ConfigError(f"{path}.dead_time_at_flap_measurement", "dead_time_at_flap_measurement",
                          f"false unless {path}.dead_time_at_sensors is true (it moves the same dead time)",
                          "true")
    # a scatter without the effect it varies would train on the nominal plant without a word
    sc = self.scatter
    if chain.actuator_scatter_active(sc) and self.actuators == "linear":
        varied = ", ".join(e.scatter.key for e in chain.scattered("relative") + chain.scattered("gain_db"))
        raise ConfigError(f"{path}.scatter", "scatter", f"no actuator scatter ({varied}) unless "
                          f"{path}.actuators is identified or table1",
                          f"actuator scatter with {path}.actuators: linear (the model's actuators do not vary)")
    if [float(v) for v in sc.noise_scale] != [1.0, 1.0] and not self.sensor_noise:
        raise ConfigError(f"{path}.scatter.noise_scale", "noise_scale",
                          f"[1.0, 1.0] unless {path}.sensor_noise is true", "a noise scale without sensor noise")


TrainingPlantConfig = schema(
    "TrainingPlantConfig", __name__,
    """The plant the policy learns on: the simulation core's actuator and sensor chains, each effect switchable
    (the actuator chain's switches, in signal order, from :data:`pipeline.settings.chain.CHAIN`).""",
    [("actuators", str, value(choices=("linear", "identified", "table1"))),
     *chain.switch_fields(),
     ("sensor_delay", Any, flag(False)),
     ("sensor_noise", Any, flag(False)),
     ("dead_time_at_sensors", Any, flag(False, "the actuator dead time added to the accelerometer delay instead")),
     ("dead_time_at_flap_measurement", Any, flag(False, "with dead_time_at_sensors: the measured flaps delayed by "
                                                         "the dead time too (every observed loop as deployed)")),
     ("scatter", ScatterConfig, field(default_factory=ScatterConfig))],
    {"check": _check_plant})


@dataclass
class OneMinusCosMixConfig:
    """1-cos gust trains of the gust mix (pipeline/control/gust_mix.py)."""

    probability: float = value(ge=0, le=1, doc="of an episode being a 1-cos gust train")
    gradient_m: List[float] = positive("[m] gradient length H ~ U(lo, hi), per gust")
    amplitude_deg: List[float] = non_negative("[deg] alpha_hat of Eq. 10 ~ U(lo, hi), per gust (peak 2 alpha_hat)")
    interval_s: float = positive("[s] one gust every interval_s, centred in its interval")

    def check(self, path: str) -> None:
        for name in ("gradient_m", "amplitude_deg"):
            _check_pair(path, name, getattr(self, name))


@dataclass
class HarmonicMixConfig:
    """Harmonic segments of the gust mix."""

    probability: float = value(ge=0, le=1, doc="of an episode being harmonic segments")
    frequency_hz: List[float] = positive("[Hz] ~ U(lo, hi), per segment")
    amplitude_deg: List[float] = non_negative("[deg] ~ U(lo, hi), per segment")
    segment_s: float = positive("[s] a new frequency and amplitude every segment_s")

    def check(self, path: str) -> None:
        for name in ("frequency_hz", "amplitude_deg"):
            _check_pair(path, name, getattr(self, name))


@dataclass
class InitialStateMixConfig:
    """Random initial states: the state a white-noise gust pre-roll leaves the wing in."""

    probability: float = value(ge=0, le=1, doc="of an episode starting from a random state")
    gust_std_deg: float = non_negative("[deg] 1 sigma of the pre-roll's gust angle, one sample per step")
    preroll_s: float = positive("[s] length of the pre-roll")


@dataclass
class GustMixConfig:
    """Gust of each training episode (pipeline/control/gust_mix.py); the defaults are every episode the chirp."""

    chirp_amplitude_scale: List[float] = non_negative("training chirp amplitude x U(lo, hi)")
    calm_probability: float = value(ge=0, le=1, doc="of an episode in calm air (no gust)")
    one_minus_cos: OneMinusCosMixConfig = field(default_factory=OneMinusCosMixConfig)
    harmonic: HarmonicMixConfig = field(default_factory=HarmonicMixConfig)
    initial_state: InitialStateMixConfig = field(default_factory=InitialStateMixConfig)

    def check(self, path: str) -> None:
        _check_pair(path, "chirp_amplitude_scale", self.chirp_amplitude_scale)
        total = self.calm_probability + self.one_minus_cos.probability + self.harmonic.probability
        if total > 1.0 + 1e-12:
            raise ConfigError(f"{path}.calm_probability", "calm_probability",
                              "calm + one_minus_cos + harmonic probabilities <= 1 (the chirp has the rest)",
                              f"{total:g} in all")


@dataclass
class RobustConfig:
    randomise_airspeed: Any = flag(False)
    airspeeds_ms: List[float] = positive("[m/s]", nonempty=True)


@dataclass
class SeedsConfig:
    """Several seeds per policy and the rule that picks the exported one (pipeline/control/seeds.py)."""

    count: int = positive("trainings with seeds seed, seed + 1, ...")
    count_by_set: Dict[str, int] = value(gt=0, doc="actuator set -> its seed count (sets not listed: count)")
    export: str = value(choices=("median", "first"))
    rank_metric: Optional[str] = value(default=None, doc="per-seed metric of the median rule; null: linear reduction")
    confidence: float = value(gt=0, lt=1, doc="level of the bootstrap interval")
    resamples: int = value(ge=100, doc="bootstrap resamples")


@dataclass
class GatesConfig:
    """Deployment gates (pipeline/control/gates.py); every limit may be null (not gated)."""

    airspeeds_ms: Optional[List[float]] = positive("[m/s]; null: flow.envelope_airspeeds_ms")
    gain_margin_db_min: Optional[float] = value(default=None, doc="[dB] at every airspeed")
    phase_margin_deg_min: Optional[float] = value(default=None, doc="[deg] at every airspeed")
    amplification_db_max: Optional[float] = value(default=None, doc="[dB] gated chirp amplification")
    calm_air_flap_std_deg_max: Optional[float] = value(default=None, doc="[deg] calm air with sensor noise")
    one_minus_cos_attenuation_db_max: Optional[float] = value(default=None, doc="[dB] every 1-cos gust")
    reduction_pct_1gen_min: Optional[float] = value(default=None, doc="[%] harmonic, reference frequency")
    rate_limit_increase_pct_min: Optional[float] = value(default=None, doc="[%] P3")
    switch_overshoot_pct_max: Optional[float] = value(default=None, doc="[%] P4, off -> policy -> off")
    attenuation_db_min: Optional[float] = value(default=None, doc="[dB] P5, max chirp attenuation, nominal airspeed")
    limit_cycle_flap_std_deg_max: Optional[float] = value(
        default=None, doc="[deg] flap std in every limit-cycle probe (calm air over the envelope, gust tails)")
    limit_cycle_hf_flap_rms_deg_max: Optional[float] = value(
        default=None, doc="[deg] flap RMS above verify.limit_cycles.high_pass_factor x the reference frequency")


@dataclass
class SelectionConfig:
    on_no_pass: str = value(choices=("fail", "warn"))
    gates: GatesConfig = field(default_factory=GatesConfig)
    among_passing: str = value(choices=("latest", "best"), default="latest",
                               doc="which passing checkpoint: the latest, or the one with the largest gated "
                                   "8.6 Hz one-generator reduction on the verification plant")


@dataclass
class CommandFilterConfig:
    """``train.command_filter``: a fixed filter between the policy's output and the flap command, trained with and
    exported with the policy (:mod:`pipeline.sim.filters`)."""

    kind: str = value(choices=("none", "notch", "lowpass"), default="none", doc="none: the action is the command")
    frequency_hz: float = positive("[Hz] notch centre or low-pass corner", default=40.0)
    quality: float = positive("notch quality factor (bandwidth = frequency / quality)", default=0.7)
    order: int = positive("low-pass order", default=2)


@dataclass
class TrainConfig:
    actuator_set: str = value(doc="key of actuator_sets that a plain run trains")
    actuator_sets: Dict[str, List[str]] = value(nonempty=True)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    max_deflection_deg: float = value(gt=0, le=90, doc="flap command at |action| = 1 [deg]")
    reward: RewardConfig = field(default_factory=RewardConfig)
    episode_s: float = positive("[s]")
    chirp_amplitude_deg: Optional[float] = positive("[deg]; null: gust.chirp.amplitude_deg")
    backend: str = value(choices=("sb3", "fast"), doc="the learner: stable-baselines3's SAC or pipeline's fast SAC")
    sac: SACConfig = field(default_factory=SACConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    plant: TrainingPlantConfig = field(default_factory=TrainingPlantConfig)
    robust: RobustConfig = field(default_factory=RobustConfig)
    gust_mix: GustMixConfig = field(default_factory=GustMixConfig)
    command_filter: CommandFilterConfig = field(default_factory=CommandFilterConfig)
    by_set: Dict[str, Any] = value(doc="actuator set -> keys of this group that differ for its training (a recipe "
                                       "per set: pipeline.config.config_for_actuator_set)")
    progress_every_s: float = positive("[s]")
    moving_average_episodes: int = positive()
    mlflow_artifacts: str = value()
    checkpoints: int = non_negative("deterministic chirp evaluations during training (0: none)")
    policy_selection: str = value(choices=POLICY_SELECTIONS)
    seeds: SeedsConfig = field(default_factory=SeedsConfig)
    selection: SelectionConfig = field(default_factory=SelectionConfig)

    def check(self, path: str) -> None:
        if self.actuator_set not in self.actuator_sets:
            raise ConfigError(f"{path}.actuator_set", "actuator_set", f"a key of {path}.actuator_sets "
                              f"{sorted(self.actuator_sets)}", repr(self.actuator_set))
        for name, flaps in self.actuator_sets.items():
            if not flaps or any(f not in FLAPS for f in flaps) or len(set(flaps)) != len(flaps):
                raise ConfigError(f"{path}.actuator_sets.{name}", name, f"distinct flaps from {list(FLAPS)}",
                                  repr(list(flaps)))
        for name in self.by_set:
            if name not in self.actuator_sets:
                raise ConfigError(f"{path}.by_set.{name}", name,
                                  f"a key of {path}.actuator_sets {sorted(self.actuator_sets)}", "an unknown set")
        for name, count in self.seeds.count_by_set.items():
            if name not in self.actuator_sets:
                raise ConfigError(f"{path}.seeds.count_by_set.{name}", name,
                                  f"a key of {path}.actuator_sets {sorted(self.actuator_sets)}", "an unknown set")
            if isinstance(count, bool) or not isinstance(count, int) or count < 1:
                raise ConfigError(f"{path}.seeds.count_by_set.{name}", name, "an integer >= 1", repr(count))
