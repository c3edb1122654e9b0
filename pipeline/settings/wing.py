"""Schema of ``conf/wing`` (the wing definition). Its geometry and physics are checked where the wing is built,
:func:`pipeline.model.wing.wing_from_config`; here: keys, types and signs."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from omegaconf import MISSING

from pipeline.settings.fields import fraction, non_negative, positive, value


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


@dataclass
class PointMassConfig:
    y_m: float = non_negative("[m]")
    chord_position: float = fraction()
    mass_kg: float = non_negative("[kg]")
    inertia_kgm2: float = non_negative("[kg m^2]")


@dataclass
class StructureConfig:
    n_elements: int = positive()
    n_modes: int = positive()
    modal_damping: float = value(ge=0, lt=1, doc="structural damping ratio of every mode")


@dataclass
class AeroConfig:
    spanwise_panels: int = positive()
    chordwise_panels: int = positive()
    reduced_frequencies: List[float] = value(ge=0, increasing=True, nonempty=True,
                                             doc="k = omega c_ref / (2 U) of the DLM table, from 0")


@dataclass
class FlapConfig:
    name: str = MISSING
    y_start_m: float = non_negative("[m]")
    y_end_m: float = positive("[m]")
    chord_fraction: float = value(gt=0, lt=1)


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
    balance_point_m: List[float] = MISSING
    stations: StationsConfig = field(default_factory=StationsConfig)
    non_structural_masses: List[PointMassConfig] = MISSING
    structure: StructureConfig = field(default_factory=StructureConfig)
    stability_sweep: StabilitySweepConfig = field(default_factory=StabilitySweepConfig)
    aero: AeroConfig = field(default_factory=AeroConfig)
    flaps: List[FlapConfig] = value(nonempty=True)
    sensors: List[SensorConfig] = value(nonempty=True)
