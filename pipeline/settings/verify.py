"""Schema of ``conf/verify`` (nonlinear verification scenarios, paper Secs. 2.5, 4.2, 4.4)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from pipeline.io.errors import ConfigError
from pipeline.settings.actuators import FLAPS
from pipeline.settings.fields import flag, fraction, positive, value


@dataclass
class VerifyChirpConfig:
    band_hz: List[float] = positive("[Hz]", increasing=True)
    segment_s: float = positive("Welch segment [s]")
    min_coherence: float = fraction()
    high_frequency_factor: float = positive("P6: amplification above this times the reference frequency")


@dataclass
class VerifyOneMinusCosConfig:
    start_s: float = value(ge=0, doc="[s]")
    duration_s: float = positive("[s]")


@dataclass
class HarmonicConfig:
    frequencies_hz: List[float] = positive("[Hz]; the reference frequency is always added", nonempty=True)
    duration_s: float = positive("[s]")
    transient_s: float = value(ge=0, doc="[s]")

    def check(self, path: str) -> None:
        if not self.transient_s < self.duration_s:
            raise ConfigError(f"{path}.transient_s", "transient_s", f"below duration_s = {self.duration_s:g}",
                              repr(self.transient_s))


@dataclass
class SequentialConfig:
    frequency_hz: Optional[float] = positive("[Hz]; null: the reference frequency")
    generators: int = value(choices=(1, 2))
    order: List[str] = value(nonempty=True)
    segment_s: float = positive("[s]")
    settle_s: float = value(ge=0, doc="[s]")


@dataclass
class RateLimitConfig:
    frequency_hz: Optional[float] = positive("[Hz]; null: the reference frequency")
    generators: int = value(choices=(1, 2))
    flap: str = value(choices=FLAPS)
    duration_s: float = positive("[s]")
    controller_on_s: float = value(ge=0, doc="[s]")
    controller_off_s: float = positive("[s]")
    injection_s: float = positive("[s]")
    rate_limit_degs: float = positive("[deg/s]")
    settle_s: float = value(ge=0, doc="[s]")

    def check(self, path: str) -> None:
        if not self.controller_on_s < self.injection_s < self.controller_off_s <= self.duration_s:
            raise ConfigError(path, "controller_on_s/injection_s/controller_off_s/duration_s",
                              "controller_on_s < injection_s < controller_off_s <= duration_s",
                              f"{self.controller_on_s:g}, {self.injection_s:g}, {self.controller_off_s:g}, "
                              f"{self.duration_s:g}")


@dataclass
class VerifyStabilityConfig:
    fd_step_acc_ms2: float = positive("[m/s^2]")
    fd_step_flap_rad: float = positive("[rad]")
    damping_band_hz: List[float] = positive("[Hz]", increasing=True)
    frequency_min_hz: float = positive("[Hz]")
    n_frequencies: int = positive()
    calm_air_s: float = positive("[s]")


@dataclass
class LimitCycleConfig:
    """The limit-cycle probes (issue 20): calm air with the sensor noise at every airspeed of
    ``flow.envelope_airspeeds_ms`` for ``calm_air_s`` (statistics after ``settle_s``), and the tails after the
    chirp and after each 1-cos gust (from ``tail_settle_s`` after the gust has passed). High-frequency content is
    that above ``high_pass_factor`` times the reference frequency."""

    calm_air_s: float = positive("[s]; at least 20 s to see a slow limit cycle build up")
    settle_s: float = value(ge=0, doc="[s]")
    tail_settle_s: float = value(ge=0, doc="[s]")
    high_pass_factor: float = positive("times the reference frequency")

    def check(self, path: str) -> None:
        if not self.settle_s < self.calm_air_s:
            raise ConfigError(f"{path}.settle_s", "settle_s", f"less than calm_air_s = {self.calm_air_s:g}",
                              repr(self.settle_s))


@dataclass
class VerifyConfig:
    nominal_set: str = value()
    actuator_sets: List[str] = value(nonempty=True)
    policy_file: str = value()
    actuator_source: str = value(choices=("identified", "table1"))
    identified_file: str = value()
    sensor_noise: Any = flag(True)
    chirp: VerifyChirpConfig = field(default_factory=VerifyChirpConfig)
    one_minus_cos: VerifyOneMinusCosConfig = field(default_factory=VerifyOneMinusCosConfig)
    harmonic: HarmonicConfig = field(default_factory=HarmonicConfig)
    sequential: SequentialConfig = field(default_factory=SequentialConfig)
    rate_limit: RateLimitConfig = field(default_factory=RateLimitConfig)
    stability: VerifyStabilityConfig = field(default_factory=VerifyStabilityConfig)
    limit_cycles: LimitCycleConfig = field(default_factory=LimitCycleConfig)

    def check(self, path: str) -> None:
        if self.nominal_set not in self.actuator_sets:
            raise ConfigError(f"{path}.nominal_set", "nominal_set", f"one of {path}.actuator_sets "
                              f"{list(self.actuator_sets)}", repr(self.nominal_set))
