"""The identified-actuator file: per-flap actuator parameters written by ``identify``, read by verification.

JSON, SI units and radians, one entry per flap::

    {
      "format": "gla-identified-actuators", "format_version": 1,
      "source": "synthetic" | "measured",
      "flaps": {
        "flap4": {"time_constant_s": 0.011, "dead_time_s": 0.006, "position_limit_rad": 0.279,
                  "rate_limit_rads": 12.2, "backlash_rad": 0.0175, "scaling": 1.0, ...diagnostics...},
        ...
      }
    }

The model parameters (:class:`ActuatorParams` fields, :data:`~pipeline.sim.actuators.PARAMETER_NAMES`) are the
keys of the chain's table (:data:`pipeline.settings.chain.CHAIN`); :data:`REQUIRED_KEYS` must be there; any other
per-flap keys are diagnostics (e.g. the FRF delay, the Hall-sensor gain) and are ignored when loading.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from pipeline.settings.chain import CHAIN
from pipeline.sim.actuators import PARAMETER_NAMES, ActuatorParams
from pipeline.io.atomic import write_json
from pipeline.io.errors import InputError, MissingInputError

FORMAT_NAME = "gla-identified-actuators"
FORMAT_VERSION = 1
REQUIRED_KEYS = tuple(e.param for e in CHAIN if e.required)
"""The parameters an identified file must give (the chain's table's ``required``); the others default."""


def write_identified_params(path: str | Path, per_flap: Mapping[str, Mapping[str, float]], source: str,
                            extra: Mapping[str, Any] | None = None) -> None:
    """Write ``per_flap`` (flap name -> parameters incl. :data:`REQUIRED_KEYS`) atomically."""
    for flap, values in per_flap.items():
        missing = [key for key in REQUIRED_KEYS if key not in values]
        if missing:
            raise ValueError(f"identified parameters of {flap} lack {missing}")
    payload = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, "source": source,
               "flaps": {flap: dict(values) for flap, values in per_flap.items()}}
    payload.update(extra or {})
    write_json(path, payload)


def read_identified_params(path: str | Path, flaps: Sequence[str] | None = None) -> ActuatorParams:
    """Load :class:`ActuatorParams` for ``flaps`` (default: every flap in the file, in file order)."""
    path = Path(path)
    if not path.exists():
        raise MissingInputError(path, "(file)", "an identified-actuator JSON file (run the `identify` stage)", "no such file")
    try:
        payload = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise InputError(path, "file", "valid JSON", str(error)) from None
    if payload.get("format") != FORMAT_NAME:
        raise InputError(path, "format", repr(FORMAT_NAME), repr(payload.get("format")))
    table = payload.get("flaps")
    if not isinstance(table, dict) or not table:
        raise InputError(path, "flaps", "a non-empty mapping flap name -> parameters", repr(table))
    names = tuple(flaps) if flaps is not None else tuple(table)
    columns: dict[str, list[float]] = {key: [] for key in PARAMETER_NAMES}
    for flap in names:
        if flap not in table:
            raise InputError(path, f"flaps.{flap}", f"one of the identified flaps {sorted(table)}", "missing")
        for e in CHAIN:
            value = table[flap].get(e.param)
            if value is None and not e.required:
                value = e.default   # an element added after this file was written: its default
            signed = e.sign == "any"
            if not isinstance(value, (int, float)) or not math.isfinite(value) or (value < 0 and not signed):
                raise InputError(path, f"flaps.{flap}.{e.param}", "a finite number" + ("" if signed else " >= 0"),
                                 repr(value))
            columns[e.param].append(float(value))
    return ActuatorParams(**{key: np.array(values) for key, values in columns.items()}, flaps=names)
