"""Schema of ``conf/wing`` (the wing definition): keys, types, signs and the wing's geometry (one value per
station, stations from the root, span positions on the wing, the four flaps and ten sensors in order), so
:func:`pipeline.model.wing.wing_from_config` builds a consistent wing from the typed group."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import List

from omegaconf import MISSING

from pipeline.io.errors import ConfigError
from pipeline.settings.actuators import FLAPS
from pipeline.settings.fields import fraction, non_negative, positive, value
from pipeline.settings.train import SENSOR_OUTPUTS

SENSOR_STATIONS = tuple(name.removeprefix("acc_") for name in SENSOR_OUTPUTS)
"""The ten accelerometer stations 1a .. 5b of the wing's ``sensors``, in order."""


@dataclass
class StationsConfig:
    """Planform and beam properties at spanwise stations (one value per station, linear in between)."""

    y_m: List[float] = value(ge=0, increasing=True, doc="span position from the root [m]")
    leading_edge_x_m: List[float] = MISSING
    chord_m: List[float] = positive("[m]")
    dihedral_deg: List[float] = value(gt=-90, lt=90, doc="[deg]")
    elastic_axis: List[float] = fraction("chord fraction")
    centre_of_gravity: List[float] = fraction("chord fraction")
    EI_out_of_plane_Nm2: List[float] = positive("[N m^2]")
    EI_in_plane_Nm2: List[float] = positive("[N m^2]")
    GJ_Nm2: List[float] = positive("[N m^2]")
    EA_N: List[float] = positive("[N]")
    mass_per_length_kgm: List[float] = positive("[kg/m]")
    inertia_about_ea_kgm: List[float] = positive("[kg m]")

    def check(self, path: str) -> None:
        y = self.y_m
        for f in dataclasses.fields(self):
            values = getattr(self, f.name)
            if len(values) != len(y):
                raise ConfigError(f"{path}.{f.name}", f.name, f"a list of {len(y)} numbers (one per station of "
                                  f"{path}.y_m)", f"{len(values)} numbers")
        if len(y) < 2 or y[0] != 0.0:
            raise ConfigError(f"{path}.y_m", "y_m", "at least two stations, the first at the root (0)", repr(list(y)))


@dataclass
class PointMassConfig:
    y_m: float = non_negative("[m]")
    chord_position: float = fraction()
    mass_kg: float = non_negative("[kg]")
    inertia_kgm2: float = non_negative("about the spanwise axis through the mass [kg m^2]", default=0.0)


@dataclass
class StructureConfig:
    n_elements: int = value(ge=2, doc="beam elements")
    n_modes: int = positive("retained modes, at most 6 per element")
    modal_damping: float = value(ge=0, lt=1, doc="structural damping ratio of every mode")

    def check(self, path: str) -> None:
        if self.n_modes > 6 * self.n_elements:
            raise ConfigError(f"{path}.n_modes", "n_modes", f"at most 6 n_elements = {6 * self.n_elements}",
                              repr(self.n_modes))


@dataclass
class AeroConfig:
    spanwise_panels: int = positive()
    chordwise_panels: int = positive()
    reduced_frequencies: List[float] = value(ge=0, increasing=True, nonempty=True,
                                             doc="k = omega c_ref / (2 U) of the DLM table, from 0")

    def check(self, path: str) -> None:
        k = self.reduced_frequencies
        if len(k) < 3 or k[0] != 0.0:
            raise ConfigError(f"{path}.reduced_frequencies", "reduced_frequencies",
                              "at least three reduced frequencies, the first 0", repr(list(k)))


@dataclass
class FlapConfig:
    name: str = value(choices=FLAPS)
    y_start_m: float = non_negative("[m]")
    y_end_m: float = positive("[m]")
    chord_fraction: float = value(gt=0, lt=0.6, doc="flap chord / local chord")

    def check(self, path: str) -> None:
        if not self.y_end_m > self.y_start_m:
            raise ConfigError(f"{path}.y_end_m", "y_end_m", f"greater than y_start_m = {self.y_start_m:g}",
                              repr(self.y_end_m))


@dataclass
class SensorConfig:
    name: str = MISSING
    y_m: float = non_negative("[m]")
    chord_position: float = fraction()


@dataclass
class StabilitySweepConfig:
    """Airspeeds of this wing's flutter/divergence sweep (model.stability)."""

    airspeed_min_ms: float = positive("[m/s]")
    airspeed_max_ms: float = positive("[m/s]")
    airspeed_step_ms: float = positive("[m/s]")


@dataclass
class WingConfig:
    name: str = MISSING
    reference_chord_m: float = positive("c_ref of the reduced frequency [m]")
    balance_point_m: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0],
                                         metadata={"doc": "root-balance point of the root loads [m]"})
    stations: StationsConfig = field(default_factory=StationsConfig)
    non_structural_masses: List[PointMassConfig] = field(default_factory=list)
    structure: StructureConfig = field(default_factory=StructureConfig)
    stability_sweep: StabilitySweepConfig = field(default_factory=StabilitySweepConfig)
    aero: AeroConfig = field(default_factory=AeroConfig)
    flaps: List[FlapConfig] = value(nonempty=True)
    sensors: List[SensorConfig] = value(nonempty=True)

    def check(self, path: str) -> None:
        semi_span = self.stations.y_m[-1]
        positions = [(f"non_structural_masses[{i}]", "y_m", m.y_m) for i, m in enumerate(self.non_structural_masses)]
        positions += [(f"flaps[{i}]", key, getattr(f, key)) for i, f in enumerate(self.flaps)
                      for key in ("y_start_m", "y_end_m")]
        positions += [(f"sensors[{i}]", "y_m", s.y_m) for i, s in enumerate(self.sensors)]
        for where, key, y in positions:
            if y > semi_span:
                raise ConfigError(f"{path}.{where}.{key}", key,
                                  f"a span position in [0, {semi_span:g}] m ({path}.stations.y_m)", repr(y))
        names = [f.name for f in self.flaps]
        if names != list(FLAPS):
            raise ConfigError(f"{path}.flaps", "flaps", f"the four flaps {list(FLAPS)} in that order", str(names))
        names = [s.name for s in self.sensors]
        if names != list(SENSOR_STATIONS):
            raise ConfigError(f"{path}.sensors", "sensors",
                              f"the ten accelerometers {list(SENSOR_STATIONS)} in that order", str(names))
