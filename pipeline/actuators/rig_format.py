"""The actuator rig-data format: one netCDF4 file per flap, one group per ground test.

Layout (documented in ``docs/actuators.md``; real rig data written in this layout replaces the synthetic files)::

    <flap>.nc
      attrs: flap = "flap4", source = "synthetic" | "measured", sample_rate_hz = 10000.0
             (synthetic files also carry truth_<parameter> attrs, SI units)
      group frf     dims: time, dwell
                    time(time) [s], command(time), laser(time), hall(time) [rad or deg]
                    dwell_frequency(dwell) [Hz], dwell_start(dwell) [s], dwell_stop(dwell) [s]
      group static  time, command, laser, hall
      group step    time, command, laser, hall
      group cyclic  time, command, laser, hall; attr analysis_start_s

``command`` is the commanded deflection, ``laser`` the deflection measured by laser triangulation, ``hall`` the
deflection reported by the flap's Hall sensor. Every variable has a ``units`` attribute; angles may be in "rad" or
"deg" (converted to rad on reading). The time base of each group must be uniform at ``sample_rate_hz``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.actuators.rig_tests import TEST_TYPES
from pipeline.io.atomic import atomic_path
from pipeline.io.errors import InputError
from pipeline.io.formats import check_format
from pipeline.io.netcdf import masked_samples, open_netcdf
from pipeline.io.samples import flat_top

FORMAT_NAME = "gla-actuator-rig"
FORMAT_VERSION = 1
SUPPORTED_VERSION = "1"
SIGNALS = ("command", "laser", "hall")
MEASURED_SIGNALS = ("laser", "hall")   # checked for clipping (the command is flat wherever it holds a level)
ANGLE_UNITS = {"rad": 1.0, "radian": 1.0, "radians": 1.0, "deg": np.pi / 180.0, "degree": np.pi / 180.0,
               "degrees": np.pi / 180.0}
SOURCES = ("synthetic", "measured")
TIME_BASE_TOLERANCE = 1e-3  # relative deviation of a sample interval from 1/sample_rate_hz


@dataclass
class RigTest:
    """One ground test: time [s] and command/laser/hall deflections [rad], all of shape ``(n_t,)``."""

    name: str
    time: np.ndarray
    command: np.ndarray
    laser: np.ndarray
    hall: np.ndarray
    attrs: dict[str, Any] = field(default_factory=dict)
    dwells: dict[str, np.ndarray] | None = None  # FRF only: frequency_hz, start_s, stop_s


@dataclass
class RigRecord:
    """All ground tests of one flap, as read from (or to be written to) a rig file."""

    flap: str
    source: str
    sample_rate_hz: float
    tests: dict[str, RigTest]
    truth: dict[str, float] | None = None  # synthetic data only: the parameters the data were made with
    path: Path | None = None
    attrs: dict[str, Any] = field(default_factory=dict)


def write_rig_record(record: RigRecord, target: str | Path) -> None:
    """Write ``record`` in the rig-data format (angles in rad), atomically."""
    import netCDF4

    from pipeline.io.cf import PROJECT_ATTRS

    with atomic_path(target) as tmp:
        with netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
            nc.format_name = FORMAT_NAME
            nc.format_version = FORMAT_VERSION
            nc.setncatts(PROJECT_ATTRS)   # Conventions = CF-1.11 and the project attributes
            nc.flap = record.flap
            nc.source = record.source
            nc.sample_rate_hz = float(record.sample_rate_hz)
            for key, value in record.attrs.items():
                nc.setncattr(key, value)
            for key, value in (record.truth or {}).items():
                nc.setncattr(f"truth_{key}", float(value))
            for name in TEST_TYPES:
                _write_test(nc.createGroup(name), record.tests[name])


def _write_test(group, test: RigTest) -> None:
    group.createDimension("time", test.time.size)
    _variable(group, "time", ("time",), test.time, "s", "time since start of the test")
    descriptions = {"command": "commanded flap deflection", "laser": "flap deflection, laser triangulation",
                    "hall": "flap deflection, Hall sensor"}
    for signal in SIGNALS:
        _variable(group, signal, ("time",), getattr(test, signal), "rad", descriptions[signal])
    for key, value in test.attrs.items():
        group.setncattr(key, value)
    if test.dwells is not None:
        group.createDimension("dwell", test.dwells["frequency_hz"].size)
        _variable(group, "dwell_frequency", ("dwell",), test.dwells["frequency_hz"], "Hz", "sine frequency")
        _variable(group, "dwell_start", ("dwell",), test.dwells["start_s"], "s", "analysis window start")
        _variable(group, "dwell_stop", ("dwell",), test.dwells["stop_s"], "s", "analysis window end")


def _variable(group, name, dims, values, units, long_name) -> None:
    variable = group.createVariable(name, "f8", dims, zlib=True, complevel=1)
    variable.units = units
    variable.long_name = long_name
    variable[:] = values


# ---- reading and validation --------------------------------------------------------------------------------


def read_rig_record(path: str | Path) -> RigRecord:
    """Read and validate a rig file; any problem raises :class:`InputError` naming file, test and field."""
    path = Path(path)
    with open_netcdf(path, "a rig-data netCDF file (docs/actuators.md)") as nc:
        root = {key: nc.getncattr(key) for key in nc.ncattrs()}
        check_format(path, root.get("format_name"), root.get("format_version"), FORMAT_NAME, SUPPORTED_VERSION,
                     "docs/actuators.md, rig-data format")
        for key in ("flap", "source", "sample_rate_hz"):
            if key not in root:
                raise InputError(path, f"attribute {key}", "present (see docs/actuators.md)", "missing")
        source = str(root["source"])
        if source not in SOURCES:
            raise InputError(path, "attribute source", f"one of {SOURCES}", repr(source))
        sample_rate = _attribute_number(root["sample_rate_hz"])
        if sample_rate is None or not np.isfinite(sample_rate) or sample_rate <= 0:
            raise InputError(path, "attribute sample_rate_hz", "a positive number [Hz] (a numeric attribute)",
                             repr(_plain_attr(root["sample_rate_hz"])))
        missing = [name for name in TEST_TYPES if name not in nc.groups]
        if missing:
            raise InputError(path, f"test {missing[0]}", f"one group per test type {TEST_TYPES}",
                             f"groups {sorted(nc.groups)}")
        tests = {name: _read_test(path, name, nc.groups[name], sample_rate) for name in TEST_TYPES}
    truth = {key.removeprefix("truth_"): float(value) for key, value in root.items() if key.startswith("truth_")}
    return RigRecord(flap=str(root["flap"]), source=source, sample_rate_hz=sample_rate, tests=tests,
                     truth=truth or None, path=path)


def _plain_attr(value):
    value = np.asarray(value)
    return value.item() if value.size == 1 else value.tolist()


def _attribute_number(value) -> float | None:
    """A numeric netCDF attribute as a float; None for text (a number written as a string is refused too:
    the format says numeric) or for arrays of more than one value."""
    value = np.asarray(value)
    if value.size != 1 or value.dtype.kind not in "iuf":
        return None
    return float(value.item())


def _read_test(path: Path, name: str, group, sample_rate: float) -> RigTest:
    variables = group.variables
    arrays = {}
    for signal in ("time",) + SIGNALS:
        if signal not in variables:
            raise InputError(path, f"{name}/{signal}", "a variable of this name", f"variables {sorted(variables)}")
        arrays[signal] = _read_variable(path, name, variables[signal], "s" if signal == "time" else "angle")
    n = arrays["time"].size
    for signal in SIGNALS:
        if arrays[signal].shape != (n,):
            raise InputError(path, f"{name}/{signal}", f"shape ({n},) like {name}/time", str(arrays[signal].shape))
    for signal in MEASURED_SIGNALS:
        _check_not_clipped(path, name, signal, arrays[signal])
    if n < 2:
        raise InputError(path, f"{name}/time", "at least 2 samples", str(n))
    intervals = np.diff(arrays["time"])
    bad = np.flatnonzero(np.abs(intervals * sample_rate - 1.0) > TIME_BASE_TOLERANCE)
    if bad.size:
        k = bad[0]
        raise InputError(path, f"{name}/time", f"a uniform time base at sample_rate_hz = {sample_rate:g}",
                         f"interval {intervals[k]:.6g} s after t = {arrays['time'][k]:.6g} s")
    attrs = {key: group.getncattr(key) for key in group.ncattrs()}
    dwells = _read_dwells(path, name, group, arrays["time"]) if name == "frf" else None
    if name == "cyclic":
        if "analysis_start_s" not in attrs:
            raise InputError(path, "cyclic/attribute analysis_start_s", "the start of the settled cycles [s]",
                             "missing")
        start = _attribute_number(attrs["analysis_start_s"])
        if start is None or not arrays["time"][0] <= start < arrays["time"][-1]:
            raise InputError(path, "cyclic/attribute analysis_start_s",
                             f"a time [s] inside the test, in [{arrays['time'][0]:g}, {arrays['time'][-1]:g})",
                             repr(_plain_attr(attrs["analysis_start_s"])))
        attrs["analysis_start_s"] = start
    return RigTest(name, arrays["time"], arrays["command"], arrays["laser"], arrays["hall"], attrs, dwells)


def _read_variable(path: Path, test: str, variable, kind: str) -> np.ndarray:
    field_name = f"{test}/{variable.name}"
    units = getattr(variable, "units", None)
    if kind == "s":
        if units not in ("s", "second", "seconds"):
            raise InputError(path, f"{field_name} units", "'s'", repr(units))
        factor = 1.0
    elif kind == "Hz":
        if units not in ("Hz", "hz"):
            raise InputError(path, f"{field_name} units", "'Hz'", repr(units))
        factor = 1.0
    else:
        if units not in ANGLE_UNITS:
            raise InputError(path, f"{field_name} units", "'rad' or 'deg'", repr(units))
        factor = ANGLE_UNITS[units]
    raw, n_masked = masked_samples(variable)
    if raw.dtype.kind not in "iuf":
        raise InputError(path, field_name, "real numeric samples", f"values of type {raw.dtype}")
    values = raw.astype(float).ravel() * factor
    not_finite = np.flatnonzero(~np.isfinite(values))
    if not_finite.size:
        what = f"{n_masked} fill-value (masked) and {not_finite.size - n_masked} NaN/inf" if n_masked else \
            f"{not_finite.size} NaN/inf"
        raise InputError(path, field_name, "finite samples",
                         f"{what} samples, first at index {not_finite[0]}")
    return values


def _check_not_clipped(path: Path, test: str, signal: str, values: np.ndarray) -> None:
    """A measured channel piled at its extreme value is clipped (saturated sensor or DAQ range): what the
    identification would read as the actuator's position limit, scaling and lag (issue 23: a laser clipped at
    +-0.6 deg gave scaling 0.23 and tau 5.6 ms with no warning)."""
    clipped = flat_top(values)
    if clipped is not None:
        raise InputError(path, f"{test}/{signal}", "samples of an unclipped channel (no flat top at the edge of "
                         "the record: a saturated sensor or data-acquisition range)",
                         f"{clipped.count} samples ({100 * clipped.fraction:.1f} %) exactly at "
                         f"{math.degrees(clipped.value):.4g} deg, {clipped.neighbour} at the next value")


def _read_dwells(path: Path, test: str, group, time: np.ndarray) -> dict[str, np.ndarray]:
    dwells = {}
    for key, variable_name, kind in (("frequency_hz", "dwell_frequency", "Hz"), ("start_s", "dwell_start", "s"),
                                     ("stop_s", "dwell_stop", "s")):
        if variable_name not in group.variables:
            raise InputError(path, f"{test}/{variable_name}", "the FRF dwell table (see docs/actuators.md)",
                             "missing")
        dwells[key] = _read_variable(path, test, group.variables[variable_name], kind)
    if np.any(dwells["frequency_hz"] <= 0):
        raise InputError(path, f"{test}/dwell_frequency", "positive frequencies", str(dwells["frequency_hz"]))
    if np.any(dwells["start_s"] < time[0]) or np.any(dwells["stop_s"] > time[-1] + 1.5 * np.diff(time[:2])[0]) \
            or np.any(dwells["stop_s"] <= dwells["start_s"]):
        raise InputError(path, f"{test}/dwell_start, dwell_stop", "windows inside the test's time span",
                         f"{np.c_[dwells['start_s'], dwells['stop_s']].tolist()}")
    return dwells

