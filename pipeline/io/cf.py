"""CF attributes of every netCDF file the pipeline writes (CF-1.11).

Every variable and coordinate carries ``long_name`` and, when it is numeric, ``units`` (``"1"`` for
dimensionless numbers, as CF has it); every file carries ``Conventions = "CF-1.11"`` and the project attributes
(:data:`PROJECT_ATTRS`). Writers set ``long_name`` where they know better; :func:`long_name_for` supplies the
project's vocabulary for the names used across datasets (signals, axes, labels), and a writer's older
``description`` attribute becomes the ``long_name``. :func:`cf_problems` lists what a file still lacks
(``tests/test_netcdf_cf.py`` runs it over every output of a tiny-profile run).

Units are UDUNITS-2 strings, as CF requires, and the check parses every ``units`` attribute with ``cf-units``
(the library behind Iris): ``degree`` and ``degree/s`` (not ``deg``), ``1`` for dimensionless numbers, ``N m``,
``m/s^2``. Decibels have no UDUNITS spelling; a writer may say ``units = "dB"``, and :func:`with_cf_attributes`
writes ``units = "1"`` with ``comment = "decibel: 20 log10 of an amplitude ratio"`` (:data:`DECIBEL_COMMENT`).
"""

from __future__ import annotations

import re
from typing import Iterator

import numpy as np

CONVENTIONS = "CF-1.11"
PROJECT_ATTRS = {"Conventions": CONVENTIONS, "project": "gla-pipeline",
                 "project_description": "learning-based gust load alleviation of a flexible wing"}

_SENSOR = r"(?P<station>[1-5][ab])"
_EXACT = {
    "time": "time", "sim_time": "time of the simulation", "frequency": "frequency", "frequency_hz": "frequency",
    "airspeed": "airspeed", "controller": "controller name", "kind": "controller kind (sac or baseline)",
    "family": "controller family", "design_effort": "what the design time measures",
    "design_source": "timings file and key of the design time", "actuator_set":
    "actuator set (active flaps)", "flap": "flap", "loop": "loop (open or closed)", "plant": "plant model",
    "case": "scenario case", "generators": "number of gust generators", "run": "run", "repeat": "repeat",
    "n_repeats": "number of repeats", "schedule": "activation schedule", "segment": "segment",
    "segment_label": "active flaps in the segment", "segment_start": "start time of the segment",
    "observation": "observation signal", "command": "flap command", "command_amplitude": "command amplitude",
    "state": "state", "state_group": "state group", "state_to": "state (row)", "input": "model input",
    "output": "model output", "input_units": "units of the model input", "output_units": "units of the model output",
    "mode": "mode", "row": "row", "lag_poles": "lag poles of the rational function approximation",
    "max_real_root": "largest real part of the flutter roots", "root_real": "real part of the root",
    "root_imag": "imaginary part of the root", "Mx": "wing root bending moment",
    "gust_angle": "gust angle of attack", "measured": "measured deflection", "fitted": "fitted-model deflection",
    "hall": "Hall-sensor deflection", "measured_gain": "measured gain", "measured_phase": "measured phase",
    "fitted_gain": "fitted-model gain", "fitted_phase": "fitted-model phase",
    "used_in_linear_fit": "sample used in the linear fit", "wrbm_p2p": "peak-to-peak wing root bending moment",
    "wrbm_p2p_mean": "mean peak-to-peak wing root bending moment",
}
_PATTERNS = [
    (rf"acc_{_SENSOR}", "vertical acceleration at sensor {station}"),
    (r"flap(?P<n>[1-4])", "measured deflection of flap {n}"),
    (r"flap(?P<n>[1-4])_cmd", "commanded deflection of flap {n}"),
    (r"exp_(?P<x>\w+)", "measured {x}"),
    (r"sim_(?P<x>\w+)", "simulated {x}"),
    (r"(?P<x>\w+)_tabulated_re", "real part of the tabulated {x} aerodynamic influence"),
    (r"(?P<x>\w+)_tabulated_im", "imaginary part of the tabulated {x} aerodynamic influence"),
    (r"(?P<x>\w+)_fitted_re", "real part of the fitted {x} aerodynamic influence"),
    (r"(?P<x>\w+)_fitted_im", "imaginary part of the fitted {x} aerodynamic influence"),
    (r"rel_error_(?P<x>\w+)", "relative error of the {x} fit"),
]


def long_name_for(name: str) -> str | None:
    """The project's long name of a variable or coordinate called ``name``, or None if it has none."""
    if name in _EXACT:
        return _EXACT[name]
    for pattern, template in _PATTERNS:
        match = re.fullmatch(pattern, name)
        if match:
            parts = {k: (long_name_for(v) or v.replace("_", " ")) if k == "x" else v
                     for k, v in match.groupdict().items()}
            return template.format(**parts)
    return None


def _is_numeric(values) -> bool:
    return np.asarray(values).dtype.kind in "biufc"


DECIBEL = "dB"
DECIBEL_COMMENT = "decibel: 20 log10 of an amplitude ratio"


def unit_problem(units: str) -> str | None:
    """Why ``units`` is not a UDUNITS-2 unit string (``cf_units`` cannot parse it), or None if it is one."""
    import cf_units

    try:
        cf_units.Unit(str(units))
    except ValueError as exc:
        return f"units {units!r} are not UDUNITS-2 ({' '.join(str(exc).split())})"
    return None


def with_cf_attributes(dataset, extra: dict | None = None):
    """A copy of the xarray ``dataset`` with the CF attributes: global :data:`PROJECT_ATTRS` (and ``extra``),
    ``long_name`` on every variable and coordinate (``description`` or :func:`long_name_for`), ``units = "1"``
    on numeric ones that have none but whose names say they are counts, flags or ratios."""
    ds = dataset.copy()
    ds.attrs = {**ds.attrs, **PROJECT_ATTRS, **(extra or {})}
    for name in list(ds.variables):
        attrs = dict(ds[name].attrs)
        if "long_name" not in attrs:
            if "description" in attrs:
                attrs["long_name"] = attrs.pop("description")
            elif long_name_for(str(name)):
                attrs["long_name"] = long_name_for(str(name))
        if "units" not in attrs and _is_numeric(ds[name].values) and ds[name].dtype.kind in "biu":
            attrs["units"] = "1"     # integer counts, indices and flags are dimensionless
        if attrs.get("units") == DECIBEL:
            attrs["units"] = "1"
            attrs.setdefault("comment", DECIBEL_COMMENT)
        ds[name].attrs = attrs
    return ds


def cf_problems(path) -> Iterator[str]:
    """``"<file>:<group>/<variable>: no units"``-style lines for what a netCDF file lacks or gets wrong (units
    that are not UDUNITS-2 included; groups included)."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        if getattr(nc, "Conventions", None) != CONVENTIONS:
            yield f"{path}: Conventions is {getattr(nc, 'Conventions', None)!r}, expected {CONVENTIONS!r}"
        for key, value in PROJECT_ATTRS.items():
            if getattr(nc, key, None) != value:
                yield f"{path}: global attribute {key} missing or wrong"
        yield from _group_problems(path, nc, "")


def _group_problems(path, group, prefix: str) -> Iterator[str]:
    for name, var in group.variables.items():
        attrs = set(var.ncattrs())
        where = f"{path}:{prefix}{name}"
        if "long_name" not in attrs:
            yield f"{where}: no long_name"
        numeric = var.dtype is not str and np.dtype(var.dtype).kind in "biufc"
        if numeric and "units" not in attrs:
            yield f"{where}: no units"
        if "units" in attrs:
            problem = unit_problem(var.getncattr("units"))
            if problem:
                yield f"{where}: {problem}"
    for name, sub in group.groups.items():
        yield from _group_problems(path, sub, f"{prefix}{name}/")


def main(argv: list[str] | None = None) -> int:
    """``python -m pipeline.io.cf FOLDER|FILE ...``: list the CF problems of every netCDF file; exit 1 if any."""
    import argparse
    from pathlib import Path

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("paths", nargs="+", type=Path)
    args = parser.parse_args(argv)
    files = sorted(f for p in args.paths for f in ([p] if p.is_file() else p.rglob("*.nc")))
    problems = [line for f in files for line in cf_problems(f)]
    for line in problems:
        print(line)
    print(f"CF check: {len(files)} netCDF files, {len(problems)} problems")
    return 1 if problems or not files else 0


if __name__ == "__main__":
    raise SystemExit(main())
