"""Schemas of ``conf/baselines`` (model-based baseline controllers) and ``conf/controllers`` (every controller
side by side)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List

from pipeline.io.errors import ConfigError
from pipeline.settings.actuators import FLAPS
from pipeline.settings.fields import non_negative, positive, value
from pipeline.settings.train import SENSOR_OUTPUTS


@dataclass
class GridConfig:
    f_min_hz: float = positive("[Hz]")
    f_max_hz: float = positive("[Hz]")
    points: int = positive()

    def check(self, path: str) -> None:
        if not self.f_min_hz < self.f_max_hz:
            raise ConfigError(f"{path}.f_max_hz", "f_max_hz", f"above f_min_hz = {self.f_min_hz:g}",
                              repr(self.f_max_hz))


@dataclass
class ObjectiveConfig:
    w_acc: float = non_negative()
    w_int_acc: float = non_negative()
    w_flap_total: float = non_negative()
    integrator_leak_hz: float = positive("[Hz]")


@dataclass
class VariantConfig:
    design_airspeeds_ms: List[float] = positive("[m/s]", nonempty=True)
    input_gain_factors: List[float] = positive(nonempty=True)


@dataclass
class StaticGainConfig:
    variants: Dict[str, VariantConfig] = value(nonempty=True)
    max_iter: int = positive()
    design_order: int = positive()


@dataclass
class GainGridConfig:
    min: float = positive()
    max: float = positive()
    points: int = positive()


@dataclass
class DamperConfig:
    actuator_set: str = value()
    sensor_weights: Dict[str, float] = value(nonempty=True)
    bandpass_damping: float = positive()
    integrator_leak_hz: float = positive("[Hz]")
    centre_factors: List[float] = positive(nonempty=True)
    gain_grid: GainGridConfig = field(default_factory=GainGridConfig)
    min_gain_margin_db: float = non_negative("[dB]")
    min_phase_margin_deg: float = non_negative("[deg]")


@dataclass
class LqgConfig:
    reduced_order: int = positive()
    command_weight_per_deg2: float = positive("[1/deg^2]")
    input_noise_deg: float = positive("[deg]")
    acc_noise_ms2: float = positive("[m/s^2]")
    flap_noise_deg: float = positive("[deg]")


@dataclass
class BaselinesVerificationConfig:
    harmonic_frequencies_hz: List[float] = positive("[Hz]; the reference frequency is always added", nonempty=True)


@dataclass
class BaselinesConfig:
    check_airspeeds_ms: List[float] = positive("[m/s]", nonempty=True)
    sensors: List[str] = value(choices=SENSOR_OUTPUTS, nonempty=True)
    actuator_sets: Dict[str, List[str]] = value(nonempty=True)
    command_limit_deg: float = value(gt=0, le=30, doc="[deg]")
    first_mode_band_hz: List[float] = positive("[Hz]", increasing=True)
    analysis_band_hz: List[float] = positive("[Hz]", increasing=True)
    margin_grid: GridConfig = field(default_factory=GridConfig)
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    static_gain: StaticGainConfig = field(default_factory=StaticGainConfig)
    damper: DamperConfig = field(default_factory=DamperConfig)
    lqg: LqgConfig = field(default_factory=LqgConfig)
    verification: BaselinesVerificationConfig = field(default_factory=BaselinesVerificationConfig)

    def check(self, path: str) -> None:
        for name, flaps in self.actuator_sets.items():
            if not flaps or any(f not in FLAPS for f in flaps) or len(set(flaps)) != len(flaps):
                raise ConfigError(f"{path}.actuator_sets.{name}", name, f"distinct flaps from {list(FLAPS)}",
                                  repr(list(flaps)))
        damper_set = self.damper.actuator_set
        if damper_set not in self.actuator_sets or len(self.actuator_sets[damper_set]) != 1:
            raise ConfigError(f"{path}.damper.actuator_set", "actuator_set",
                              f"a one-flap set of {path}.actuator_sets", repr(damper_set))
        unknown = sorted(set(self.damper.sensor_weights) - set(self.sensors))
        if unknown:
            raise ConfigError(f"{path}.damper.sensor_weights", "sensor_weights",
                              f"sensors among {path}.sensors {list(self.sensors)}", str(unknown))
        check = [float(v) for v in self.check_airspeeds_ms]
        for name, variant in self.static_gain.variants.items():
            missing = [float(v) for v in variant.design_airspeeds_ms if float(v) not in check]
            if missing:
                raise ConfigError(f"{path}.static_gain.variants.{name}.design_airspeeds_ms", "design_airspeeds_ms",
                                  f"airspeeds among {path}.check_airspeeds_ms {check}", str(missing))


@dataclass
class TunnelSweepConfig:
    generators: List[int] = value(choices=(1, 2), nonempty=True)
    frequencies_hz: List[float] = positive("[Hz]; the reference frequency is always added", nonempty=True)
    repeats: int = positive()
    resonance_band_hz: List[float] = positive("[Hz]", increasing=True)
    resonance_repeats: int = positive()
    record_s: float = positive("[s]")
    transient_s: float = non_negative("[s]")
    seed: int = non_negative()

    def check(self, path: str) -> None:
        if not self.transient_s < self.record_s:
            raise ConfigError(f"{path}.transient_s", "transient_s", f"below record_s = {self.record_s:g}",
                              repr(self.transient_s))


@dataclass
class ControllersConfig:
    sac_sets: List[str] = value()
    policy_file: str = value()
    baselines_metrics: str = value()
    data_dir: str = value()
    harmonic_frequencies_hz: List[float] = positive("[Hz]", nonempty=True)
    one_minus_cos_plot_gradient_m: float = positive("[m]")
    tunnel: TunnelSweepConfig = field(default_factory=TunnelSweepConfig)
    mlflow_experiment: str = value()
