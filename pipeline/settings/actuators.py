"""Schemas of ``conf/actuators`` (Table 1), ``conf/rig`` (synthetic ground tests) and ``conf/identify``.

The groups that list the actuator chain's elements (the nominal values, the rig's spreads, the acceptance bounds
and the physical bounds) are generated from the chain's table, :data:`pipeline.settings.chain.CHAIN` (its
docstring says why generated).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import List

from pipeline.io.errors import ConfigError

from pipeline.settings import chain
from pipeline.settings.chain import schema
from pipeline.settings.fields import fraction, non_negative, positive, value

FLAPS = ("flap1", "flap2", "flap3", "flap4")


ActuatorsConfig = schema(
    "ActuatorsConfig", __name__,
    """``conf/actuators``: the flaps, the nominal actuator chain of Table 1 (one field per element of
    :data:`~pipeline.settings.chain.CHAIN` that has a nominal value, in its config unit), the accelerometers and
    the controller's sampling time.""",
    [("flaps", List[str], value(choices=FLAPS, nonempty=True)),
     *chain.nominal_fields(),
     ("sensor_delay_s", float, non_negative("accelerometer delay [s]")),
     ("sensor_noise_ms2", float, non_negative("accelerometer noise, 1 sigma [m/s^2]")),
     ("controller_dt_s", float, positive("[s]"))])

TruthSpreadConfig = schema(
    "TruthSpreadConfig", __name__,
    """``rig.truth_spread``: the half-widths of the synthetic rig's true parameters around the nominal ones, one
    per element of :data:`~pipeline.settings.chain.CHAIN` (its ``truth_spread`` key), and of the Hall-sensor
    gain.""",
    [*chain.truth_spread_fields(),
     ("hall_gain_rel", float, non_negative())])


@dataclass
class RigSensorsConfig:
    noise_factor: float = non_negative()
    laser_noise_deg: float = non_negative("[deg]")
    hall_noise_deg: float = non_negative("[deg]")
    hall_resolution_deg: float = non_negative("[deg]")


@dataclass
class FrfTestConfig:
    frequencies_hz: List[float] = positive("[Hz]", nonempty=True)
    amplitude_deg: float = positive("[deg]")
    fade_in_min_s: float = non_negative("[s]")
    settle_min_s: float = non_negative("[s]")
    analysis_min_s: float = positive("[s]")
    analysis_min_periods: int = positive()


@dataclass
class StaticTestConfig:
    range_deg: float = positive("[deg]")
    increment_deg: float = positive("[deg]")
    hold_s: float = positive("[s]")


@dataclass
class StepTestConfig:
    amplitudes_deg: List[float] = positive("[deg]", nonempty=True)
    preload_deg: float = non_negative("[deg]")
    ramp_rate_degs: float = positive("[deg/s]")
    hold_before_s: float = positive("[s]")
    hold_after_s: float = positive("[s]")


@dataclass
class CyclicTestConfig:
    amplitude_deg: float = positive("[deg]")
    frequency_hz: float = positive("[Hz]")
    periods: int = positive()
    settle_periods: int = non_negative()


@dataclass
class RigConfig:
    sample_rate_hz: float = positive("[Hz]")
    seed: int = non_negative()
    truth_spread: TruthSpreadConfig = field(default_factory=TruthSpreadConfig)
    sensors: RigSensorsConfig = field(default_factory=RigSensorsConfig)
    frf: FrfTestConfig = field(default_factory=FrfTestConfig)
    static: StaticTestConfig = field(default_factory=StaticTestConfig)
    step: StepTestConfig = field(default_factory=StepTestConfig)
    cyclic: CyclicTestConfig = field(default_factory=CyclicTestConfig)


@dataclass
class IdentifyStaticConfig:
    jump_threshold_deg: float = positive("[deg]")
    settled_fraction: float = value(gt=0, le=1)
    saturation_tolerance_deg: float = positive("[deg]")


@dataclass
class IdentifyStepConfig:
    jump_threshold_deg: float = positive("[deg]")
    pre_window_s: float = positive("[s]")
    settled_fraction: float = value(gt=0, le=1)
    settle_tolerance_deg: float = positive("[deg]")
    ramp_window: List[float] = fraction(increasing=True)
    rate_steps_min_amplitude_deg: float = positive("[deg]")


@dataclass
class IdentifyCyclicConfig:
    central_fraction: float = value(gt=0, le=1)


AcceptanceConfig = schema(
    "AcceptanceConfig", __name__,
    """``identify.acceptance``: the bound on identified minus true of each element of
    :data:`~pipeline.settings.chain.CHAIN` (relative or absolute: its ``tolerance``), for synthetic rig data.""",
    chain.acceptance_fields())


def _check_bounds(self, path: str) -> None:
    for f in dataclasses.fields(self):
        if len(getattr(self, f.name)) != 2:
            raise ConfigError(f"{path}.{f.name}", f.name, "[min, max]", repr(list(getattr(self, f.name))))


PhysicalBoundsConfig = schema(
    "PhysicalBoundsConfig", __name__,
    """The range [min, max] an identified parameter of a real flap actuator can have (one per element of
    :data:`~pipeline.settings.chain.CHAIN`, in its config unit); a value outside is bad rig data (a clipped or
    mislabelled channel), not an actuator, and the identify stage stops naming file and parameter.""",
    chain.bounds_fields(), {"check": _check_bounds})


@dataclass
class IdentifyConfig:
    deflection_sensor: str = value(choices=("laser", "hall"))
    iterations: int = positive()
    static: IdentifyStaticConfig = field(default_factory=IdentifyStaticConfig)
    step: IdentifyStepConfig = field(default_factory=IdentifyStepConfig)
    cyclic: IdentifyCyclicConfig = field(default_factory=IdentifyCyclicConfig)
    acceptance: AcceptanceConfig = field(default_factory=AcceptanceConfig)
    bounds: PhysicalBoundsConfig = field(default_factory=PhysicalBoundsConfig)
