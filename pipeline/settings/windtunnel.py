"""Schemas of ``conf/windtunnel`` (the virtual tunnel) and ``conf/compare`` (simulation vs. experiment)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from pipeline.io.errors import ConfigError
from pipeline.settings.actuators import FLAPS
from pipeline.settings.fields import fraction, non_negative, positive, value


def check_phases(path: str, phases: list, record_s: float) -> None:
    """``[[t_start_s, controller label], ...]`` in time order from 0, inside the record."""
    times = []
    for i, phase in enumerate(phases):
        ok = (isinstance(phase, (list, tuple)) and len(phase) == 2 and isinstance(phase[0], (int, float))
              and not isinstance(phase[0], bool) and isinstance(phase[1], str))
        if not ok:
            raise ConfigError(f"{path}[{i}]", "phases", "[t_start_s, controller label]", repr(phase))
        times.append(float(phase[0]))
    if not times or times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])) or times[-1] >= record_s:
        raise ConfigError(path, "phases", f"start times increasing from 0 and below record_s = {record_s:g}",
                          str(times))


@dataclass
class SweepConfig:
    controller: str = value()
    generators: List[int] = value(choices=(1, 2), nonempty=True)
    frequencies_hz: List[float] = positive("[Hz]; the reference frequency is always added", nonempty=True)
    repeats: int = positive()
    resonance_band_hz: List[float] = positive("[Hz]", increasing=True)
    resonance_repeats: int = positive()
    record_s: float = positive("[s]")


@dataclass
class TunnelSequentialConfig:
    generators: int = value(choices=(1, 2))
    frequency_hz: Optional[float] = positive("[Hz]; null: the reference frequency")
    record_s: float = positive("[s]")
    phases: List[Any] = value(nonempty=True)

    def check(self, path: str) -> None:
        check_phases(f"{path}.phases", list(self.phases), self.record_s)


@dataclass
class TunnelRateLimitConfig:
    generators: int = value(choices=(1, 2))
    frequency_hz: Optional[float] = positive("[Hz]; null: the reference frequency")
    record_s: float = positive("[s]")
    phases: List[Any] = value(nonempty=True)
    injection_s: float = positive("[s]")
    flap: str = value(choices=FLAPS)
    rate_limit_degs: float = positive("[deg/s]")

    def check(self, path: str) -> None:
        check_phases(f"{path}.phases", list(self.phases), self.record_s)
        if not self.injection_s < self.record_s:
            raise ConfigError(f"{path}.injection_s", "injection_s", f"below record_s = {self.record_s:g}",
                              repr(self.injection_s))


@dataclass
class TruthStructureConfig:
    stiffness_scale: float = positive()
    damping_ratio_add: float = value(ge=0, lt=1)


@dataclass
class GustFieldConfig:
    tip_ratio: float = fraction()
    profile_exponent: float = positive()
    frequency_exponent: float = value(doc="generator amplitude a(f) = a_ref (f_ref / f)^frequency_exponent")
    run_scatter: float = non_negative("1-sigma relative scatter from run to run")
    onset_s: float = non_negative("[s]")


@dataclass
class TruthConfig:
    structure: TruthStructureConfig = field(default_factory=TruthStructureConfig)
    gust_field: GustFieldConfig = field(default_factory=GustFieldConfig)


@dataclass
class DaqNoiseConfig:
    force: float = non_negative("[N]")
    moment: float = non_negative("[N m]")
    acceleration: float = non_negative("[m/s^2]")
    flap: float = non_negative("[rad]")
    gust: float = non_negative("[rad]")


@dataclass
class DaqConfig:
    sample_rate_hz: float = positive("must divide the plant rate [Hz]")
    noise: DaqNoiseConfig = field(default_factory=DaqNoiseConfig)


@dataclass
class WindtunnelConfig:
    seed: int = non_negative()
    policy_file: str = value()
    sweep: SweepConfig = field(default_factory=SweepConfig)
    sequential: TunnelSequentialConfig = field(default_factory=TunnelSequentialConfig)
    rate_limit: TunnelRateLimitConfig = field(default_factory=TunnelRateLimitConfig)
    truth: TruthConfig = field(default_factory=TruthConfig)
    daq: DaqConfig = field(default_factory=DaqConfig)


@dataclass
class PaperPointConfig:
    frequency_hz: float = positive("[Hz]")
    open_nm: float = positive("[N m]")
    closed_nm: float = positive("[N m]")
    reduction_pct: float = value(le=100)


@dataclass
class PaperConfig:
    one_generator: PaperPointConfig = field(default_factory=PaperPointConfig)
    two_generators: PaperPointConfig = field(default_factory=PaperPointConfig)


@dataclass
class CompareConfig:
    campaign: str = value(doc="a campaign file in the measured-data format")
    policy_file: str = value()
    identified_actuators: str = value()
    transient_s: float = non_negative("[s]")
    resonance_band_hz: List[float] = positive("[Hz]", increasing=True)
    gust_onset_s: float = non_negative("[s]")
    seed: int = non_negative()
    paper: PaperConfig = field(default_factory=PaperConfig)
