"""The wing definition: planform, beam properties, panelling, flaps and sensors, read from ``conf/wing``.

Coordinates: x downstream, y spanwise from the root (the tunnel wall), z up; SI units. Chord positions are
fractions of the local chord measured from the leading edge. Properties given at spanwise stations are
interpolated linearly in y. :func:`wing_from_config` builds the wing from the typed ``wing`` group, whose schema
(:mod:`pipeline.settings.wing`) validates everything at the boundary, so the physics functions downstream can
assume a consistent wing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.settings import WingConfig, group

STATION_FIELDS = (
    "y_m", "leading_edge_x_m", "chord_m", "dihedral_deg", "elastic_axis", "centre_of_gravity",
    "EI_out_of_plane_Nm2", "EI_in_plane_Nm2", "GJ_Nm2", "EA_N", "mass_per_length_kgm", "inertia_about_ea_kgm",
)


@dataclass(frozen=True)
class Flap:
    name: str
    y_start: float
    y_end: float
    chord_fraction: float


@dataclass(frozen=True)
class Sensor:
    name: str
    y: float
    chord_position: float


@dataclass(frozen=True)
class PointMass:
    y: float
    chord_position: float
    mass: float
    inertia: float  # about the attachment's spanwise axis through the mass [kg m^2]


@dataclass(frozen=True)
class Wing:
    """A validated wing. Station arrays have shape (n_stations,)."""

    name: str
    reference_chord: float
    balance_point: np.ndarray
    stations: dict[str, np.ndarray]
    point_masses: tuple[PointMass, ...]
    n_elements: int
    n_modes: int
    modal_damping: float
    spanwise_panels: int
    chordwise_panels: int
    reduced_frequencies: np.ndarray
    flaps: tuple[Flap, ...]
    sensors: tuple[Sensor, ...]

    @property
    def semi_span(self) -> float:
        return float(self.stations["y_m"][-1])

    def at(self, field: str, y: np.ndarray | float) -> np.ndarray:
        """A station property linearly interpolated at span positions ``y`` [m]."""
        return np.interp(y, self.stations["y_m"], self.stations[field])

    def leading_edge(self, y):
        return self.at("leading_edge_x_m", y)

    def chord(self, y):
        return self.at("chord_m", y)

    def chord_x(self, y, fraction):
        """x of the point at chord ``fraction`` at span ``y``."""
        return self.leading_edge(y) + np.asarray(fraction) * self.chord(y)

    def z(self, y):
        """Height of the (dihedralled) reference plane: integral of tan(dihedral) over y."""
        ys = self.stations["y_m"]
        slopes = np.tan(np.deg2rad(self.stations["dihedral_deg"]))
        zs = np.concatenate([[0.0], np.cumsum(np.diff(ys) * 0.5 * (slopes[1:] + slopes[:-1]))])
        return np.interp(y, ys, zs)

    def elastic_axis_point(self, y) -> np.ndarray:
        """Points on the elastic axis at span ``y``, shape (..., 3)."""
        y = np.asarray(y, dtype=float)
        return np.stack([self.chord_x(y, self.at("elastic_axis", y)), y, self.z(y)], axis=-1)


def wing_from_config(wing: WingConfig, source: str = "wing") -> Wing:
    """Build a :class:`Wing` from the typed ``wing`` group (:class:`~pipeline.settings.WingConfig`, a typed node
    of it, or a plain mapping checked by the schema; ``source`` is its key in errors).

    The schema checks the values and the geometry (one value per station, stations from the root, span
    positions on the wing, the four flaps and ten sensors in order, at most 6 modes per element), so the wing
    built here is consistent."""
    w = group(wing, WingConfig, source)
    stations = {name: np.asarray(getattr(w.stations, name), dtype=float) for name in STATION_FIELDS}
    return Wing(
        name=str(w.name),
        reference_chord=float(w.reference_chord_m),
        balance_point=np.asarray(w.balance_point_m, dtype=float),
        stations=stations,
        point_masses=tuple(PointMass(float(pm.y_m), float(pm.chord_position), float(pm.mass_kg),
                                     float(pm.inertia_kgm2)) for pm in w.non_structural_masses),
        n_elements=int(w.structure.n_elements),
        n_modes=int(w.structure.n_modes),
        modal_damping=float(w.structure.modal_damping),
        spanwise_panels=int(w.aero.spanwise_panels),
        chordwise_panels=int(w.aero.chordwise_panels),
        reduced_frequencies=np.asarray(w.aero.reduced_frequencies, dtype=float),
        flaps=tuple(Flap(str(f.name), float(f.y_start_m), float(f.y_end_m), float(f.chord_fraction))
                    for f in w.flaps),
        sensors=tuple(Sensor(str(x.name), float(x.y_m), float(x.chord_position)) for x in w.sensors),
    )
