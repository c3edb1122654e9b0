"""Schemas of ``conf/flow`` (airspeeds, air) and ``conf/gust`` (gust generators, chirp, 1-cos gusts)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

from pipeline.io.errors import ConfigError
from pipeline.settings.fields import positive, value


@dataclass
class FlowConfig:
    """The one airspeed source: ``airspeed_ms`` is the design airspeed of every stage (training model, baselines'
    design model, virtual tunnel); ``airspeeds_ms`` the verification airspeeds (scenarios, comparisons);
    ``envelope_airspeeds_ms`` the airspeed grid of the deployment checks (the implementation loop's stability and
    margins, the limit-cycle probes, the training gates), which must span the verification airspeeds. The
    ``assemble`` stage writes a model for every airspeed of both lists (:meth:`assembled_airspeeds`)."""

    airspeed_ms: float = positive("design airspeed U_inf [m/s]")
    airspeeds_ms: List[float] = positive("airspeeds of the verification models [m/s]", nonempty=True)
    envelope_airspeeds_ms: List[float] = positive("airspeed grid of the deployment checks [m/s]", nonempty=True)
    air_density_kgm3: float = positive("[kg/m^3]")
    speed_of_sound_ms: float = positive("[m/s]")
    mach: float = value(ge=0, lt=1, doc="Mach number of the DLM tables")

    def check(self, path: str) -> None:
        speeds = [float(u) for u in self.airspeeds_ms]
        if float(self.airspeed_ms) not in speeds:
            raise ConfigError(f"{path}.airspeeds_ms", "airspeeds_ms",
                              f"a list that includes the design airspeed {path}.airspeed_ms = {self.airspeed_ms:g}",
                              str(speeds))
        if len(set(speeds)) != len(speeds):
            raise ConfigError(f"{path}.airspeeds_ms", "airspeeds_ms", "distinct airspeeds", str(speeds))
        grid = [float(u) for u in self.envelope_airspeeds_ms]
        if len(set(grid)) != len(grid) or min(grid) > min(speeds) or max(grid) < max(speeds) \
                or float(self.airspeed_ms) not in grid:
            raise ConfigError(f"{path}.envelope_airspeeds_ms", "envelope_airspeeds_ms",
                              f"distinct airspeeds from {min(speeds):g} to {max(speeds):g} m/s (the span of "
                              f"{path}.airspeeds_ms) including the design airspeed {self.airspeed_ms:g}", str(grid))

    def assembled_airspeeds(self) -> list[float]:
        """Every airspeed [m/s] with a model: the verification airspeeds and the envelope grid, ascending."""
        return sorted({float(u) for u in self.airspeeds_ms} | {float(u) for u in self.envelope_airspeeds_ms})


@dataclass
class ChirpConfig:
    f0_hz: float = positive("[Hz]")
    f1_hz: float = positive("[Hz]")
    sweep_s: float = positive("[s]")
    duration_s: float = positive("[s]")
    amplitude_deg: float = positive("gust angle amplitude [deg]")

    def check(self, path: str) -> None:
        if not self.f0_hz < self.f1_hz:
            raise ConfigError(f"{path}.f1_hz", "f1_hz", f"a frequency above f0_hz = {self.f0_hz:g}", repr(self.f1_hz))
        if self.sweep_s > self.duration_s:
            raise ConfigError(f"{path}.sweep_s", "sweep_s", f"at most duration_s = {self.duration_s:g}",
                              repr(self.sweep_s))


@dataclass
class OneMinusCosConfig:
    amplitude_deg: float = positive("[deg]")
    gradients_m: List[float] = positive("gust gradients H [m]", nonempty=True)


@dataclass
class GustConfig:
    reference_frequency_hz: Optional[float] = value(
        gt=0, doc="test frequency of the headline metrics [Hz]; null: first bending of the design model")
    reference_frequency_resolution_hz: float = positive("rounding of the first bending frequency [Hz]")
    one_generator_amplitude_deg: float = positive("[deg]")
    two_generator_amplitude_deg: float = positive("[deg]")
    chirp: ChirpConfig = field(default_factory=ChirpConfig)
    one_minus_cos: OneMinusCosConfig = field(default_factory=OneMinusCosConfig)
