"""The measured-data format of a wind-tunnel test campaign: one netCDF4 file, one group per run.

A data-acquisition system records a campaign run by run, each run with its own length and settings, so the file
holds one netCDF4 *group per run* (group name = run id). The layout, documented for users in
``docs/windtunnel.md``::

    /                          root attributes: format_version, campaign, source (measured|synthetic), ...
    /<run_id>/                 one group per run
        dim   time
        var   time(time)       [s]      sample times, uniformly spaced at 1/sample_rate_hz
        var   Fx Fy Fz(time)   [N]      root-balance forces
        var   Mx My Mz(time)   [N m]    root-balance moments (Mx = wing-root bending moment, WRBM)
        var   acc_1a .. acc_5b [m/s^2]  the ten accelerometers
        var   flap1 .. flap4   [rad]    measured flap deflections (``deg`` accepted, converted)
        var   flap1_cmd .. flap4_cmd [rad]  commanded flap deflections (``deg`` accepted, converted)
        var   gust_angle       [rad]    gust-probe angle (``deg`` accepted, converted)
        attrs generators (int), frequency_hz, airspeed_ms, controller ("none" = GLA off), repeat (int, from 1),
              sample_rate_hz, source (measured|synthetic); optional: kind (harmonic | sequential_activation |
              rate_limit | ...), schedule (JSON list, see below), description

A run whose controller changes during the record (GLA switched on and off, policies switched one after the
other, a rate limit injected) has ``controller`` = the active controllers joined by ``>`` and a ``schedule``:
entries ``{"t_s": 5.0, "controller": "flap4"}`` (from ``t_s`` on, this controller -- or ``none`` -- is active)
and ``{"t_s": 21.0, "event": "rate_limit", "flap": "flap4", "rate_limit_degs": 400}``.

Any tool that writes netCDF4 groups (the plain ``netCDF4`` library, MATLAB, h5netcdf) can produce the file.
The root attribute ``format_version`` ("1.0") is required (``format_name``, "gla-windtunnel-campaign", is
optional and checked when present); a file of another or no version is refused as a whole.
Reading validates each run on its own: a run with a missing variable or attribute, wrong units, unequal lengths,
non-finite samples or a malformed schedule is rejected with an :class:`InputError` naming the run and the field,
and the good runs are kept. Two runs of the same test point with the same repeat index are both rejected, each
message naming the other (which one is right cannot be told from the file). A campaign in which no run survives
is an error.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from pipeline.io.ase_model import FLAP_NAMES, ROOT_LOAD_NAMES, SENSOR_NAMES
from pipeline.io.atomic import atomic_path
from pipeline.io.errors import InputError
from pipeline.io.formats import check_format
from pipeline.io.netcdf import masked_samples, open_netcdf
from pipeline.io.samples import flat_top
from pipeline.progress import logger

# the stages' one log format (pipeline.progress): a bare module logger has no handler, so its lines were lost
log = logger("windtunnel")

FORMAT_NAME = "gla-windtunnel-campaign"
FORMAT_VERSION = "1.0"
SOURCES = ("measured", "synthetic")
NO_CONTROLLER = "none"

# Accepted spellings of each physical unit and the factor that converts them to SI (radians for angles).
_ANGLE_UNITS = {"rad": 1.0, "radian": 1.0, "radians": 1.0, "deg": np.pi / 180.0, "degree": np.pi / 180.0,
                "degrees": np.pi / 180.0}
_UNIT_FAMILIES = {
    "N": {"N": 1.0, "newton": 1.0},
    "N m": {"N m": 1.0, "Nm": 1.0, "N*m": 1.0, "N.m": 1.0, "m N": 1.0},
    "m/s^2": {"m/s^2": 1.0, "m/s2": 1.0, "m s-2": 1.0, "m s^-2": 1.0, "m/s**2": 1.0},
    "rad": _ANGLE_UNITS,
    "s": {"s": 1.0, "second": 1.0, "seconds": 1.0},
}

FLAP_COMMAND_NAMES = tuple(f"{flap}_cmd" for flap in FLAP_NAMES)
ACCELERATION_NAMES = tuple(f"acc_{name}" for name in SENSOR_NAMES)

SIGNAL_UNITS: dict[str, str] = {
    **{name: ("N" if name.startswith("F") else "N m") for name in ROOT_LOAD_NAMES},
    **{name: "m/s^2" for name in ACCELERATION_NAMES},
    **{name: "rad" for name in FLAP_NAMES},
    **{name: "rad" for name in FLAP_COMMAND_NAMES},
    "gust_angle": "rad",
}
"""Every time history a run must contain, with its SI unit (the unit the reader converts to)."""

MEASURED_SIGNALS = ROOT_LOAD_NAMES + ACCELERATION_NAMES
"""Channels of sensors that can clip (balance and accelerometers; the flaps may rest at their stops, the commands
at their limits): checked for a flat top at the channel's extreme (:func:`pipeline.io.samples.flat_top`)."""


@dataclass(frozen=True)
class RunMeta:
    """The settings of one run (the per-run attributes of the file)."""

    generators: int
    frequency_hz: float
    airspeed_ms: float
    controller: str
    repeat: int
    sample_rate_hz: float
    source: str
    kind: str = "harmonic"
    schedule: tuple[dict, ...] = ()
    description: str = ""

    @property
    def gla_active(self) -> bool:
        return self.controller != NO_CONTROLLER


@dataclass
class CampaignRun:
    """One run: its settings, sample times ``time`` (n_t,) [s] and its time histories (n_t,) in SI units."""

    run_id: str
    meta: RunMeta
    time: np.ndarray
    signals: dict[str, np.ndarray]


@dataclass
class Campaign:
    """A campaign as read from file: the runs that passed validation and the errors of those that did not."""

    path: Path
    attrs: dict
    runs: list[CampaignRun]
    rejected: list[InputError] = field(default_factory=list)

    def select(self, **criteria) -> list[CampaignRun]:
        """Runs whose settings equal all ``criteria``, e.g. ``select(generators=1, kind="harmonic")``."""
        return [run for run in self.runs if all(getattr(run.meta, k) == v for k, v in criteria.items())]


# ---- writing -----------------------------------------------------------------------------------------------
def write_campaign(path: str | Path, runs: Sequence[CampaignRun], attrs: Mapping[str, object]) -> None:
    """Write ``runs`` to a campaign file atomically (time histories as float32, compressed).

    ``attrs`` are the root attributes; dicts and lists are stored as JSON strings. ``source`` must be given.
    """
    import netCDF4

    from pipeline.io.cf import PROJECT_ATTRS

    if attrs.get("source") not in SOURCES:
        raise InputError("campaign attrs", "source", f"one of {SOURCES}", repr(attrs.get("source")))
    with atomic_path(path) as tmp:
        with netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
            nc.setncatts({"format_name": FORMAT_NAME, "format_version": FORMAT_VERSION,
                          **{k: _attr_value(v) for k, v in attrs.items()}, **PROJECT_ATTRS})
            for run in runs:
                _write_run(nc, run)


def _write_run(nc, run: CampaignRun) -> None:
    from pipeline.io.cf import long_name_for

    group = nc.createGroup(run.run_id)
    group.createDimension("time", len(run.time))
    time = group.createVariable("time", "f8", ("time",))
    time[:] = run.time
    time.units = "s"
    time.long_name = "time since the start of the run"
    for name, unit in SIGNAL_UNITS.items():
        # 5 significant digits: finer than any DAQ channel's noise, and it lets zlib compress the noise.
        var = group.createVariable(name, "f4", ("time",), zlib=True, complevel=4, significant_digits=5)
        var[:] = run.signals[name]
        var.units = unit
        var.long_name = long_name_for(name) or name
    meta = run.meta
    group.setncatts({
        "generators": np.int32(meta.generators), "frequency_hz": float(meta.frequency_hz),
        "airspeed_ms": float(meta.airspeed_ms), "controller": meta.controller, "repeat": np.int32(meta.repeat),
        "sample_rate_hz": float(meta.sample_rate_hz), "source": meta.source, "kind": meta.kind,
        "schedule": json.dumps(list(meta.schedule)), "description": meta.description,
    })


def _attr_value(value):
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value)
    if isinstance(value, bool):
        return int(value)
    return value


# ---- reading and validation ---------------------------------------------------------------------------------
def read_campaign(path: str | Path, strict: bool = False) -> Campaign:
    """Read and validate a campaign file.

    Each run is validated on its own. With ``strict=False`` a bad run is logged, recorded in
    :attr:`Campaign.rejected` and left out; with ``strict=True`` the first bad run raises. Raises
    :class:`InputError` when the file is missing or unreadable, has no run groups, or no run is valid.
    """
    path = Path(path)
    with open_netcdf(path, "a campaign netCDF4 file (docs/windtunnel.md)") as nc:
        attrs = {k: _decode_attr(nc.getncattr(k)) for k in nc.ncattrs()}
        check_format(path, attrs.get("format_name"), attrs.get("format_version"), FORMAT_NAME, FORMAT_VERSION,
                     "docs/windtunnel.md, measured-data format")
        if not nc.groups:
            raise InputError(path, "(groups)", "one group per run", "no groups")
        runs, rejected = [], []
        for run_id, group in nc.groups.items():
            try:
                runs.append(_read_run(path, run_id, group))
            except InputError as err:
                if strict:
                    raise
                log.warning("skipping run: %s", err)
                rejected.append(err)
    runs, duplicates = reject_duplicates(path, runs)
    if duplicates and strict:
        raise duplicates[0]
    for err in duplicates:
        log.warning("skipping run: %s", err)
    rejected.extend(duplicates)
    if not runs:
        raise InputError(path, "(runs)", "at least one valid run",
                         f"all {len(rejected)} runs rejected; first: {rejected[0]}")
    return Campaign(path=path, attrs=attrs, runs=runs, rejected=rejected)


def test_point(meta: RunMeta) -> tuple:
    """What makes two runs repeats of one test point (everything but the repeat index)."""
    return (meta.kind, meta.generators, round(meta.frequency_hz, 3), meta.airspeed_ms, meta.controller,
            json.dumps(list(meta.schedule), sort_keys=True))


def reject_duplicates(path: Path, runs: list[CampaignRun]) -> tuple[list[CampaignRun], list[InputError]]:
    """Runs that share test point and repeat index are all rejected, each error naming the others."""
    groups: dict[tuple, list[CampaignRun]] = {}
    for run in runs:
        groups.setdefault(test_point(run.meta) + (run.meta.repeat,), []).append(run)
    kept, errors = [], []
    for run in runs:
        same = groups[test_point(run.meta) + (run.meta.repeat,)]
        if len(same) == 1:
            kept.append(run)
            continue
        others = ", ".join(f"'{o.run_id}'" for o in same if o is not run)
        errors.append(InputError(f"{path}:/{run.run_id}", "repeat",
                                 f"one run per test point and repeat index (give repeats distinct 'repeat' values)",
                                 f"repeat {run.meta.repeat} also in run {others} ({run.meta.kind}, "
                                 f"{run.meta.generators} generator(s), {run.meta.frequency_hz:g} Hz, "
                                 f"controller {run.meta.controller!r})"))
    return kept, errors


def _read_run(path: Path, run_id: str, group) -> CampaignRun:
    source = f"{path}:/{run_id}"
    meta = _read_meta(source, group)
    if "time" not in group.variables:
        raise InputError(source, "time", "a time variable [s]", "missing")
    time = _read_signal(source, group, "time", "s")
    if time.ndim != 1 or len(time) < 2:
        raise InputError(source, "time", "a 1-D time axis with at least 2 samples", f"shape {time.shape}")
    steps = np.diff(time)
    expected_step = 1.0 / meta.sample_rate_hz
    if np.any(steps <= 0) or abs(np.median(steps) - expected_step) > 0.01 * expected_step:
        raise InputError(source, "time", f"increasing samples every 1/sample_rate_hz = {expected_step:g} s",
                         f"median step {np.median(steps):g} s")
    signals = {}
    for name, unit in SIGNAL_UNITS.items():
        if name not in group.variables:
            raise InputError(source, name, f"a time history [{unit}]", "missing")
        values = _read_signal(source, group, name, unit)
        if values.shape != time.shape:
            raise InputError(source, name, f"shape {time.shape} like time", f"shape {values.shape}")
        if name in MEASURED_SIGNALS:
            _check_not_clipped(source, name, values, unit)
        signals[name] = values
    return CampaignRun(run_id=run_id, meta=meta, time=time, signals=signals)


def _check_not_clipped(source: str, name: str, values: np.ndarray, unit: str) -> None:
    """A sensor channel piled at its extreme value is clipped (saturated sensor or DAQ range): its peak-to-peak
    loads, which the comparison reads, would be the range's, not the wing's. The run is rejected, naming it.

    The file stores 5 significant digits (lossy compression), which can split one clipped level into two
    neighbouring values; the channel is compared at 4."""
    clipped = flat_top(values, significant_digits=4)
    if clipped is not None:
        raise InputError(source, name, "an unclipped channel (no flat top at the edge of its range)",
                         f"{clipped.count} samples ({100 * clipped.fraction:.1f} %) exactly at {clipped.value:.6g} "
                         f"{unit}, {clipped.neighbour} at the next value")


def _read_signal(source: str, group, name: str, si_unit: str) -> np.ndarray:
    var = group.variables[name]
    if "units" not in var.ncattrs():
        raise InputError(source, f"{name}.units", f"a units attribute ({si_unit})", "missing")
    unit = str(var.getncattr("units")).strip()
    factors = _UNIT_FAMILIES[si_unit]
    if unit not in factors:
        raise InputError(source, f"{name}.units", f"one of {sorted(factors)}", repr(unit))
    # masked samples (fill values) are missing samples (NaN) and reject the run below, as in every reader
    values, _ = masked_samples(var)
    values = values.astype(float)
    if not np.all(np.isfinite(values)):
        raise InputError(source, name, "finite samples", f"{int(np.sum(~np.isfinite(values)))} NaN/Inf/fill")
    return values * factors[unit]


def _read_meta(source: str, group) -> RunMeta:
    attrs = {k: _decode_attr(group.getncattr(k)) for k in group.ncattrs()}

    def required(name: str, kind: type, check, expected: str):
        if name not in attrs:
            raise InputError(source, name, f"a run attribute: {expected}", "missing")
        try:
            value = kind(attrs[name])
        except (TypeError, ValueError):
            raise InputError(source, name, expected, repr(attrs[name])) from None
        if kind is int and float(attrs[name]) != value:
            raise InputError(source, name, expected, repr(attrs[name]))
        if not check(value):
            raise InputError(source, name, expected, repr(attrs[name]))
        return value

    def positive(value):
        return np.isfinite(value) and value > 0

    schedule = attrs.get("schedule", "[]")
    try:
        schedule = tuple(json.loads(schedule) if isinstance(schedule, str) else schedule)
    except (json.JSONDecodeError, TypeError):
        raise InputError(source, "schedule", "a JSON list of {t_s, controller | event}", repr(schedule)) from None
    _check_schedule(source, schedule, attrs.get("controller"))
    return RunMeta(
        generators=required("generators", int, lambda v: v >= 1, "a positive integer gust-generator count"),
        frequency_hz=required("frequency_hz", float, positive, "a positive excitation frequency [Hz]"),
        airspeed_ms=required("airspeed_ms", float, positive, "a positive airspeed [m/s]"),
        controller=required("controller", str, lambda v: len(v) > 0, f"a controller name or '{NO_CONTROLLER}'"),
        repeat=required("repeat", int, lambda v: v >= 1, "a repeat index counted from 1"),
        sample_rate_hz=required("sample_rate_hz", float, positive, "a positive sample rate [Hz]"),
        source=required("source", str, lambda v: v in SOURCES, f"one of {SOURCES}"),
        kind=str(attrs.get("kind", "harmonic")),
        schedule=schedule,
        description=str(attrs.get("description", "")),
    )


def _check_schedule(source: str, schedule: tuple, controller) -> None:
    """Every entry ``{t_s, controller}`` or ``{t_s, event: rate_limit, flap, rate_limit_degs}``; a switching
    ``controller`` ("a>b") needs controller entries."""
    expected = "a JSON list of {t_s, controller} or {t_s, event: rate_limit, flap, rate_limit_degs}"
    for i, entry in enumerate(schedule):
        if not isinstance(entry, dict) or not _is_number(entry.get("t_s")) or entry["t_s"] < 0:
            raise InputError(source, f"schedule[{i}]", expected, repr(entry)[:80])
        if "controller" in entry:
            if not isinstance(entry["controller"], str) or not entry["controller"]:
                raise InputError(source, f"schedule[{i}].controller", "a controller name", repr(entry["controller"]))
        elif entry.get("event") == "rate_limit":
            if entry.get("flap") not in FLAP_NAMES or not _is_number(entry.get("rate_limit_degs")) \
                    or entry["rate_limit_degs"] <= 0:
                raise InputError(source, f"schedule[{i}]", f"a rate_limit event with flap in {FLAP_NAMES} and a "
                                 "positive rate_limit_degs", repr(entry)[:80])
        else:
            raise InputError(source, f"schedule[{i}]", expected, repr(entry)[:80])
    if isinstance(controller, str) and ">" in controller and not any("controller" in e for e in schedule):
        raise InputError(source, "schedule", f"controller entries for the switching controller {controller!r}",
                         "none")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)


def _decode_attr(value):
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.item()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bytes):
        value = value.decode()
    return value
